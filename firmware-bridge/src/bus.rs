//! The one interface between the control loop and any servo backend (hardware or simulation).
//!
//! Units: positions in radians (joint frame, after direction and zero offset are applied by the
//! backend), velocities in rad/s, effort in N·m where the backend can estimate it, current in
//! amperes, temperature in °C, ages in seconds.

use std::time::Duration;

/// Errors any servo bus can report. Backends add detail in the message fields.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The transport (serial port, CAN socket, simulator) is gone or failed.
    #[error("bus transport failed: {0}")]
    Transport(String),
    /// A servo did not answer in time.
    #[error("servo {id} did not answer: {detail}")]
    Timeout {
        /// Servo ID on the bus.
        id: u8,
        /// What was asked.
        detail: String,
    },
    /// A servo reported a hardware error (overload, overheating, ...).
    #[error("servo {id} reports hardware error 0x{flags:02x} ({}); reboot it to clear", crate::dynamixel::control_table::hw_error::describe(*flags))]
    Hardware {
        /// Servo ID on the bus.
        id: u8,
        /// Raw hardware-error flags as reported by the servo.
        flags: u8,
    },
    /// The configuration does not match the bus (wrong model, missing ID, bad limit).
    #[error("bus configuration: {0}")]
    Config(String),
    /// A joint name that the bus does not know.
    #[error("unknown joint '{0}'")]
    UnknownJoint(String),
    /// A fault put the bus in its safe state; targets are no longer passed through.
    #[error("bus in safe state ({mode:?}) after: {event}")]
    Fault {
        /// What happened.
        event: crate::fault::FaultEvent,
        /// The safe state entered.
        mode: crate::fault::BusMode,
    },
    /// The whole bus is gone (port closed or unplugged, no servo answers).
    #[error("bus lost: {0}; the robot was put in its safe state where still possible")]
    BusLost(String),
    /// The bus cannot carry the configured control rate.
    #[error("bus budget: {0}")]
    Budget(String),
    /// A slice passed in has the wrong length.
    #[error("expected {expected} joints, got {got}")]
    Length {
        /// Joints on the bus.
        expected: usize,
        /// Length passed in.
        got: usize,
    },
}

/// One device found by [`ServoBus::scan`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct DeviceInfo {
    /// Bus ID.
    pub id: u8,
    /// Model number (1020 = XM430-W350).
    pub model: u16,
    /// Firmware version.
    pub firmware: u8,
}

/// One joint's commanded target, in the joint frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointCommand {
    /// Target position, radians.
    pub position: f64,
}

/// One joint's measured state, in the joint frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointState {
    /// Present position, radians.
    pub position: f64,
    /// Present velocity, rad/s.
    pub velocity: f64,
    /// Effort: N·m where known, else the motor current in amperes (see [`JointState::effort_is_current`]).
    pub effort: f64,
    /// True if [`JointState::effort`] is a current in amperes rather than a torque.
    pub effort_is_current: bool,
    /// Temperature, °C (NaN if the backend cannot read it).
    pub temperature_c: f64,
    /// Hardware-error flags as reported by the servo (0 = none).
    pub hardware_error: u8,
    /// Age of this reading at the time it was returned, seconds.
    pub age_s: f64,
}

/// A servo bus as the control loop sees it. Joints are addressed by index into
/// [`ServoBus::joint_names`], fixed for the lifetime of the bus, so the hot path never looks up
/// names or allocates.
///
/// Per cycle the loop calls [`ServoBus::write_targets`] then [`ServoBus::read_states`]. On a fault
/// the backend enters its configured safe state within that same call and returns
/// [`BusError::Fault`] (or [`BusError::BusLost`]); `out` then still holds the last good states
/// (their `age_s` keeps growing). A MuJoCo harness implements the same trait with the simulator
/// as the "bus".
pub trait ServoBus {
    /// Joint names in the bus's index order.
    fn joint_names(&self) -> &[String];
    /// Enable (true) or disable (false) torque on all servos.
    fn set_torque(&mut self, enabled: bool) -> Result<(), BusError>;
    /// Send one position target per joint (slice in [`ServoBus::joint_names`] order, radians).
    fn write_targets(&mut self, targets: &[JointCommand]) -> Result<(), BusError>;
    /// Read the state of every joint into `out` (same order), without allocating.
    fn read_states(&mut self, out: &mut [JointState]) -> Result<(), BusError>;
    /// Put the robot in its configured safe state (hold the present pose or torque off).
    fn safe_state(&mut self) -> Result<(), BusError>;
    /// Nominal duration of one bus cycle (write + read), for budgeting the control rate.
    fn cycle_time(&self) -> Duration;
    /// Find the devices on the bus (not for the control loop's hot path: it allocates).
    fn scan(&mut self) -> Result<Vec<DeviceInfo>, BusError>;
    /// Counters, mode and the latest fault. Backends without faults report the default.
    fn health(&self) -> crate::fault::BusHealth {
        crate::fault::BusHealth::default()
    }
}
