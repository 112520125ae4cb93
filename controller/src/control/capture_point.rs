//! Step adjustment from the capture point (`[feedback.step]`): a pushed robot steps to recover.
//!
//! The capture point of a linear inverted pendulum of height `com_height_m` (ω = √(g/z)) moves
//! with a push by z·(Δθ + Δθ̇/ω), where Δθ is the torso's tilt beyond the gait's nominal and Δθ̇
//! its rate ([`super::torso`]). Beyond `deadband_m` that error, × `gain_x`/`gain_y`, becomes
//! where the swing foot should land relative to where the gait puts it: forward/backward through
//! the swing leg's hip pitch, sideways through its hip roll (the ankle undoes each, so the sole
//! lands flat), over a leg of `leg_length_m`. The shift follows the target while a leg swings
//! (weighted by how far into its swing it is: [`super::leg_joints::LegJoints::swing`]) and decays
//! with `stance_decay_s` once the leg stands (the body then moves over the new foot). The swing
//! leg also turns back by `tilt_gain_pitch` (`tilt_gain_roll`) × the torso's tilt error, so a torso tipped by the push
//! does not carry the swing foot with it. A foot
//! never crosses more than `max_inward_m` under the body. `phase_gain` advances the oscillator
//! phase by that many cycles per second per metre of error, so the next step comes sooner.
//!
//! Frames: the torso's heading frame, x forward, y left, metres; joint targets in the bus frame
//! (signs in [`super::leg_joints`]). The tick does not allocate.

use serde::Deserialize;

use super::leg_joints::{add, LegJoints, ANK_PITCH_SIGN, ANK_ROLL_SIGN, HIP_PITCH_SIGN, HIP_ROLL_SIGN};
use super::torso::TorsoError;

/// `[feedback.step]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StepConfig {
    /// On/off.
    pub enabled: bool,
    /// Pendulum height (centre of mass above the ankles), m.
    pub com_height_m: f64,
    /// Foot shift forward per m of capture-point error forward, m/m.
    pub gain_x: f64,
    /// Foot shift sideways per m of capture-point error sideways, m/m.
    pub gain_y: f64,
    /// Capture-point error ignored (per axis), m.
    pub deadband_m: f64,
    /// Largest foot shift per axis, m.
    pub max_m: f64,
    /// Largest shift of a foot towards the other (under the body), m.
    pub max_inward_m: f64,
    /// The swing leg also turns back by this fraction of the torso's pitch error (1: the leg keeps
    /// its direction in the world while the torso tips), rad/rad.
    pub tilt_gain_pitch: f64,
    /// The same for the roll error (hip roll), rad/rad.
    pub tilt_gain_roll: f64,
    /// Largest tilt compensation, rad.
    pub max_tilt_rad: f64,
    /// Hip-to-ankle length for the shift → hip angle, m.
    pub leg_length_m: f64,
    /// A leg counts as fully swinging when its knee flexes this much more than the other, rad.
    pub swing_knee_rad: f64,
    /// Time for the swing foot's shift to follow the target, s.
    pub track_s: f64,
    /// Decay time of a standing leg's shift, s.
    pub stance_decay_s: f64,
    /// Phase advance, cycles per second per m of capture-point error (0: off).
    pub phase_gain: f64,
}

impl Default for StepConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            com_height_m: 0.23,
            gain_x: 1.0,
            gain_y: 1.0,
            deadband_m: 0.01,
            max_m: 0.05,
            max_inward_m: 0.01,
            tilt_gain_pitch: 1.0,
            tilt_gain_roll: 0.0,
            max_tilt_rad: 0.3,
            leg_length_m: 0.2,
            swing_knee_rad: 0.3,
            track_s: 0.04,
            stance_decay_s: 0.4,
            phase_gain: 0.0,
        }
    }
}

impl StepConfig {
    /// Range checks: `Err((key, reason))`.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let range = |k: &str, v: f64, lo: f64, hi: f64| super::config::check_range("feedback.step", k, v, lo, hi);
        range("com_height_m", self.com_height_m, 0.05, 2.0)?;
        range("gain_x", self.gain_x, -5.0, 5.0)?;
        range("gain_y", self.gain_y, -5.0, 5.0)?;
        range("deadband_m", self.deadband_m, 0.0, 0.5)?;
        range("max_m", self.max_m, 0.0, 0.2)?;
        range("max_inward_m", self.max_inward_m, 0.0, 0.2)?;
        range("tilt_gain_pitch", self.tilt_gain_pitch, 0.0, 2.0)?;
        range("tilt_gain_roll", self.tilt_gain_roll, 0.0, 2.0)?;
        range("max_tilt_rad", self.max_tilt_rad, 0.0, 0.8)?;
        range("leg_length_m", self.leg_length_m, 0.05, 2.0)?;
        range("swing_knee_rad", self.swing_knee_rad, 0.01, 2.0)?;
        range("track_s", self.track_s, 0.0, 2.0)?;
        range("stance_decay_s", self.stance_decay_s, 0.01, 10.0)?;
        range("phase_gain", self.phase_gain, 0.0, 100.0)
    }

    /// The capture point's displacement by the torso error `e`, m (x forward, y left).
    pub fn capture_point(&self, e: &TorsoError) -> [f64; 2] {
        let z = self.com_height_m;
        let w = (9.81 / z).sqrt();
        // Pitch forward moves it forward; roll to the right (+X) moves it to −Y.
        [z * (e.pitch + e.pitch_rate / w), -z * (e.roll + e.roll_rate / w)]
    }
}

/// `x` with `band` cut out around 0.
fn dead(x: f64, band: f64) -> f64 {
    x.signum() * (x.abs() - band).max(0.0)
}

/// The step adjustment's state: each foot's shift (right, left), m, and its leg's tilt
/// compensation (pitch, roll), rad.
#[derive(Debug, Clone)]
pub struct StepAdjust {
    cfg: StepConfig,
    shift: [[f64; 2]; 2],
    tilt: [[f64; 2]; 2],
    cp: [f64; 2],
    /// Per leg (outward, inward) sideways limits replacing `max_m`/`max_inward_m`, m.
    lateral: Option<[[f64; 2]; 2]>,
}

impl StepAdjust {
    /// Step adjustment as `cfg` says.
    pub fn new(cfg: &StepConfig) -> Self {
        Self { cfg: *cfg, shift: [[0.0; 2]; 2], tilt: [[0.0; 2]; 2], cp: [0.0; 2], lateral: None }
    }

    /// The capture-point error of the last update beyond the deadband, m (x forward, y left).
    pub fn error(&self) -> [f64; 2] {
        self.cp
    }

    /// The feet's present shifts, m, (right, left) × (x, y).
    pub fn shifts(&self) -> [[f64; 2]; 2] {
        self.shift
    }

    /// Replaces (Some) or restores (None) the sideways limits per leg (right, left) as
    /// (outward, inward), m: a push recovery ([`super::recovery`]) widens them while it lasts.
    pub fn set_lateral_limits(&mut self, limits: Option<[[f64; 2]; 2]>) {
        self.lateral = limits;
    }

    /// Phase advance for this tick, cycles (`phase_gain` × |error| × `dt`; 0 when off).
    pub fn phase_advance(&self, dt: f64) -> f64 {
        if !self.cfg.enabled {
            return 0.0;
        }
        self.cfg.phase_gain * self.cp[0].hypot(self.cp[1]) * dt
    }

    /// Updates the feet's shifts from the torso error `e` with the legs' swing weights `swing`
    /// (right, left; 0..1) and adds them to `cmds` (bus order, rad), scaled by `gain` (the gait's
    /// weight); `dt` is the control period, s. Nothing when off.
    pub fn apply(&mut self, legs: &LegJoints, e: &TorsoError, swing: [f64; 2], dt: f64, gain: f64, cmds: &mut [f64]) {
        let q = self.cfg;
        if !q.enabled {
            return;
        }
        let cp = q.capture_point(e);
        self.cp = [dead(cp[0], q.deadband_m), dead(cp[1], q.deadband_m)];
        let target_x = (q.gain_x * self.cp[0]).clamp(-q.max_m, q.max_m);
        let track = if q.track_s > 0.0 { (dt / q.track_s).min(1.0) } else { 1.0 };
        let decay = (dt / q.stance_decay_s).min(1.0);
        let lim = q.max_tilt_rad;
        let tilt = [
            (q.tilt_gain_pitch * dead(e.pitch, q.deadband_m / q.com_height_m)).clamp(-lim, lim),
            (q.tilt_gain_roll * dead(e.roll, q.deadband_m / q.com_height_m)).clamp(-lim, lim),
        ];
        for (leg, w) in swing.into_iter().enumerate() {
            // Outward is −Y for the right leg, +Y for the left.
            let out = if leg == 0 { -1.0 } else { 1.0 };
            let [outward, inward] = self.lateral.map_or([q.max_m, q.max_inward_m.min(q.max_m)], |l| l[leg]);
            let ty = q.gain_y * self.cp[1];
            let ty = if ty * out < 0.0 { ty.clamp(-inward, inward) } else { ty.clamp(-outward, outward) };
            let (s, c) = (&mut self.shift[leg], &mut self.tilt[leg]);
            if w > 0.0 {
                let a = (track * w).min(1.0);
                s[0] += a * (target_x - s[0]);
                s[1] += a * (ty - s[1]);
                c[0] += a * (tilt[0] - c[0]);
                c[1] += a * (tilt[1] - c[1]);
            } else {
                for v in s.iter_mut().chain(c.iter_mut()) {
                    *v -= decay * *v;
                }
            }
            // Foot forward by dx: p_hip = −dx/L (about +Y), less the torso's pitch error (the
            // leg keeps its direction in the world); the ankle undoes the shift's angle, so the
            // sole lands as the gait sets it. Foot to the left by dy: r_hip = dy/L (about +X),
            // less the roll error; the ankle undoes the shift's angle.
            let (ps, rs) = (-s[0] / q.leg_length_m * gain, s[1] / q.leg_length_m * gain);
            let (pt, rt) = (-c[0] * gain, -c[1] * gain);
            add(cmds, legs.hip_pitch[leg], HIP_PITCH_SIGN[leg] * (ps + pt));
            add(cmds, legs.ank_pitch[leg], ANK_PITCH_SIGN[leg] * -ps);
            add(cmds, legs.hip_roll[leg], HIP_ROLL_SIGN[leg] * (rs + rt));
            add(cmds, legs.ank_roll[leg], ANK_ROLL_SIGN[leg] * -rs);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn legs() -> LegJoints {
        LegJoints { hip_roll: [0, 1], hip_pitch: [2, 3], knee: [4, 5], ank_pitch: [6, 7], ank_roll: [8, 9] }
    }

    #[test]
    fn a_forward_fall_moves_the_capture_point_forward_and_a_right_roll_to_the_right() {
        let c = StepConfig::default();
        let cp = c.capture_point(&TorsoError { pitch: 0.1, pitch_rate: 0.5, ..Default::default() });
        let w = (9.81f64 / 0.23).sqrt();
        assert!((cp[0] - 0.23 * (0.1 + 0.5 / w)).abs() < 1e-12 && cp[1] == 0.0, "{cp:?}");
        let cp = c.capture_point(&TorsoError { roll: 0.1, ..Default::default() });
        assert!(cp[1] < 0.0 && cp[0] == 0.0, "{cp:?}");
    }

    #[test]
    fn pushed_backward_the_swing_foot_steps_back_and_the_stance_foot_does_not() {
        let cfg =
            StepConfig { enabled: true, deadband_m: 0.0, track_s: 0.0, tilt_gain_pitch: 0.0, ..Default::default() };
        let mut s = StepAdjust::new(&cfg);
        let mut cmds = [0.0; 10];
        // Falling backwards, right leg swinging.
        let e = TorsoError { pitch: -0.1, ..Default::default() };
        s.apply(&legs(), &e, [1.0, 0.0], 0.008, 1.0, &mut cmds);
        let dx = s.shifts()[0][0];
        assert!((dx + 0.023).abs() < 1e-12, "shift = gain × z × tilt: {dx}");
        // Foot back: p_hip = +dx/L about +Y → right hip pitch bus = −p < 0; the ankle undoes
        // it (p_ank = −p_hip; right ankle bus = +p_ank, so the same bus value).
        assert!(cmds[2] < 0.0 && (cmds[2] - cmds[6]).abs() < 1e-12, "{cmds:?}");
        assert!(cmds[3] == 0.0 && cmds[7] == 0.0, "the stance leg is not shifted: {cmds:?}");
        assert!(s.shifts()[1] == [0.0, 0.0]);
    }

    #[test]
    fn the_swing_leg_keeps_its_direction_while_the_torso_tips_back() {
        let cfg = StepConfig { enabled: true, deadband_m: 0.0, track_s: 0.0, gain_x: 0.0, ..Default::default() };
        let mut s = StepAdjust::new(&cfg);
        let mut cmds = [0.0; 10];
        // Torso tipped back 0.1 rad, left leg swinging: its hip extends 0.1 rad (p = +0.1 about
        // +Y, the foot swings back under the hip; left hip pitch bus = +p); the ankle is not moved.
        s.apply(&legs(), &TorsoError { pitch: -0.1, ..Default::default() }, [0.0, 1.0], 0.008, 1.0, &mut cmds);
        assert!((cmds[3] - 0.1).abs() < 1e-12 && cmds[7] == 0.0, "{cmds:?}");
        assert!(cmds[2] == 0.0, "the standing right leg is not turned: {cmds:?}");
    }

    #[test]
    fn feet_do_not_cross_and_shifts_decay_in_stance() {
        let cfg = StepConfig { enabled: true, deadband_m: 0.0, track_s: 0.0, gain_y: 5.0, ..Default::default() };
        let mut s = StepAdjust::new(&cfg);
        let mut cmds = [0.0; 10];
        // Pushed to the left (roll to the left): the capture point moves to +Y.
        let e = TorsoError { roll: -0.2, ..Default::default() };
        s.apply(&legs(), &e, [1.0, 1.0], 0.008, 1.0, &mut cmds);
        let [r, l] = s.shifts();
        assert!((l[1] - 0.05).abs() < 1e-12, "the left foot steps out by max_m: {l:?}");
        assert!((r[1] - 0.01).abs() < 1e-12, "the right foot moves in by max_inward_m only: {r:?}");
        for _ in 0..500 {
            s.apply(&legs(), &e, [0.0, 0.0], 0.008, 1.0, &mut cmds);
        }
        assert!(s.shifts()[1][1].abs() < 1e-4, "standing legs' shifts decay: {:?}", s.shifts());
        assert!(s.phase_advance(0.008) == 0.0, "no phase gain configured");
    }
}
