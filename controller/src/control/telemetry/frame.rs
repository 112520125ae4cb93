//! One robot's telemetry for one tick as a fixed-size, `Copy` value: what the control loop hands
//! to the writer thread through the ring ([`super::stream`]). Filling a frame copies numbers
//! into arrays sized at compile time; nothing is allocated.

use firmware_bridge::sensors::{BaseState, BoardReading, FootContacts, ImuReading};
use firmware_bridge::JointState;

use super::Row;
use crate::control::clock::TickTiming;

/// Most joints a frame holds (the OP3 has 20).
pub const MAX_JOINTS: usize = 32;
/// Most oscillator units a frame holds.
pub const MAX_UNITS: usize = 16;
/// Most style weights a frame holds.
pub const MAX_STYLES: usize = 16;

/// One robot's telemetry for one tick (see the module docs). Units: s, rad, rad/s, m, N.
#[derive(Debug, Clone, Copy)]
pub struct Frame {
    /// Loop time, s (simulated time in simulation).
    pub t: f64,
    /// Robot index.
    pub robot: usize,
    /// Tick index.
    pub tick: u64,
    /// The CSV's `mode` column: the safety filter's mode, or the hardware run's phase.
    pub mode: &'static str,
    /// Joints in use in `targets` and `joints`.
    pub n_joints: usize,
    /// Oscillator units in use in `osc`.
    pub n_units: usize,
    /// Styles in use in `styles`.
    pub n_styles: usize,
    /// Oscillator states `(y, ẏ)`.
    pub osc: [(f64, f64); MAX_UNITS],
    /// Style weights β.
    pub styles: [f64; MAX_STYLES],
    /// Targets written, rad (bus order).
    pub targets: [f64; MAX_JOINTS],
    /// Measured joints (bus order).
    pub joints: [JointState; MAX_JOINTS],
    /// IMU, if the plant has one.
    pub imu: Option<ImuReading>,
    /// Foot contacts, if the plant measures them.
    pub contacts: Option<FootContacts>,
    /// Ground-truth base pose (simulation).
    pub base: Option<BaseState>,
    /// The sensor board (hardware with a board).
    pub board: Option<BoardReading>,
    /// The velocity command followed, `[vx m/s, vy m/s (+ = left), wz rad/s (+ = left)]`, if
    /// any.
    pub command: Option<[f64; 3]>,
    /// The heading goal, rad from the start heading (+ = left), if it holds one.
    pub heading_goal_rad: Option<f64>,
    /// The loop's timing of the previous tick.
    pub timing: TickTiming,
}

impl Default for Frame {
    fn default() -> Self {
        Frame {
            t: 0.0,
            robot: 0,
            tick: 0,
            mode: "",
            n_joints: 0,
            n_units: 0,
            n_styles: 0,
            osc: [(0.0, 0.0); MAX_UNITS],
            styles: [0.0; MAX_STYLES],
            targets: [0.0; MAX_JOINTS],
            joints: [JointState::default(); MAX_JOINTS],
            imu: None,
            contacts: None,
            base: None,
            board: None,
            command: None,
            heading_goal_rad: None,
            timing: TickTiming::default(),
        }
    }
}

/// Checks that a run of `joints` joints, `units` oscillators and `styles` styles fits a frame;
/// the error says which does not.
pub fn check_fits(joints: usize, units: usize, styles: usize) -> Result<(), String> {
    for (what, n, max) in
        [("joints", joints, MAX_JOINTS), ("oscillators", units, MAX_UNITS), ("styles", styles, MAX_STYLES)]
    {
        if n > max {
            return Err(format!("the run has {n} {what}; an MCAP or live telemetry frame holds at most {max}"));
        }
    }
    Ok(())
}

impl Frame {
    /// Fills the frame from `r` (its mode column `mode`) and the loop's `timing` (a row larger
    /// than the frame is cut to it; [`check_fits`] refuses such runs at set-up).
    pub fn fill(&mut self, r: &Row<'_>, mode: &'static str, timing: TickTiming) {
        self.t = r.t;
        self.robot = r.robot;
        self.tick = r.tick;
        self.mode = mode;
        self.n_units = r.oscillators.len().min(MAX_UNITS);
        self.osc[..self.n_units].copy_from_slice(&r.oscillators[..self.n_units]);
        self.n_styles = r.styles.len().min(MAX_STYLES);
        self.styles[..self.n_styles].copy_from_slice(&r.styles[..self.n_styles]);
        let n = r.targets.len().min(r.measured.len()).min(MAX_JOINTS);
        self.n_joints = n;
        for (o, c) in self.targets[..n].iter_mut().zip(r.targets) {
            *o = c.position;
        }
        self.joints[..n].copy_from_slice(&r.measured[..n]);
        self.imu = r.sense.imu;
        self.contacts = r.sense.contacts;
        self.base = r.sense.base;
        self.board = r.sense.board;
        self.command = r.command.map(|c| [c.vx, c.vy, c.wz]);
        self.heading_goal_rad = r.heading_goal_rad;
        self.timing = timing;
    }
}
