//! Sensory feedback on the gait (`[feedback]` of the control config; each part switchable,
//! gains in config; off unless the config switches it on; the shipped configs switch on the
//! fall detector, the sway watch and the lean trim, and leave the rest off):
//!
//! - **Phase resetting** (`[feedback.phase_reset]`): entrainment of the oscillators by foot
//!   contact. During a calibration window after the gait has faded in, the oscillator phase at
//!   each touch-down of each foot is averaged (circular mean): that is the gait's own
//!   touch-down phase. Afterwards every touch-down pulls the phase towards it by `gain` × the
//!   phase error (a delayed touch-down after a push slows the cycle down, an early one speeds
//!   it up), so the rhythm follows the body instead of running open-loop.
//! - **Nominal torso** (`[feedback.nominal]`, [`super::torso`]): the gait's own torso pitch,
//!   roll and rates, learned per gait phase; the parts below see the error against it, so they
//!   correct a push and not the gait's sway.
//! - **Gyro balance** (`[feedback.gyro]`, [`super::balance`]): roll rate → hip and ankle roll,
//!   pitch rate → knee and ankle pitch, both legs (the OP3 walking module's scheme).
//! - **Posture** (`[feedback.posture]`): torso pitch and roll error beyond a deadband, plus
//!   `kd_s` × the rate error, low-passed, onto hip and ankle pitch and roll of the standing
//!   legs, in the direction that rotates the torso back upright. Correction clamped to `max_rad`.
//! - **Step adjustment** (`[feedback.step]`, [`super::capture_point`]): the capture point's
//!   error shifts where the swing foot lands, and may advance the oscillator phase.
//! - **Push recovery** (`[feedback.recover]`, [`super::recovery`]): while a large capture-point
//!   error lasts, the pushed-side leg is hurried into a wide step, the feet may cross, the
//!   phase may advance after a backward push, and the knees may bend.
//! - **Stability stop** (`[feedback.stop]`, [`super::stability_stop`]): a tilt or capture-point
//!   error over its bound pauses the gait (stand), which resumes after a hold.
//! - **Sway watch** (`[feedback.sway]`, [`super::sway_watch`]): a torso tilt well beyond the
//!   standing tilt once the gait runs switches the gyro balance on (with `[feedback.gyro]`'s
//!   gains) for the rest of the run.
//! - **Lean trim** (`[feedback.lean]`, [`super::lean_trim`]; run by the robot's loop beside
//!   these): a lean back beyond the tolerance while standing tilts the robot forward through
//!   both ankles for the run.
//! - **Fall detector** (`[feedback.fall]`): torso tilt over `safety.max_tilt_rad` for
//!   `safety.fall_ticks` ticks → the safe state (`safety.on_fall`). On by default.
//!
//! Frames: IMU orientation is torso-to-world (`[w, x, y, z]`); pitch = rotation about +Y
//! (positive = leaning forward), roll about +X (positive = leaning to the right, −Y). Joint
//! corrections are in the bus frame of the OP3 (see `crate::pattern::ik` for the signs).
//! Units: radians, seconds, newtons. The per-tick path does not allocate.

use firmware_bridge::sensors::ImuReading;
use serde::Deserialize;

use super::balance::GyroBalance;
use super::capture_point::StepAdjust;
use super::leg_joints::{add, LegJoints, ANK_PITCH_SIGN, ANK_ROLL_SIGN, HIP_PITCH_SIGN, HIP_ROLL_SIGN};
use super::recovery::Recovery;
use super::sense::Sense;
use super::stability_stop::{StabilityStop, StopReport};
use super::sway_watch::{SwayReport, SwayWatch};
use super::torso::{TorsoError, TorsoReference};
use crate::generator::Generator;

/// `[feedback]`: the switchable feedback parts.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct FeedbackConfig {
    /// Phase resetting from foot contacts.
    pub phase_reset: PhaseResetConfig,
    /// IMU posture feedback onto the standing legs' hips and ankles.
    pub posture: PostureConfig,
    /// Fall detector → safe state.
    pub fall: FallConfig,
    /// The gait's nominal torso tilt (what the balance parts correct against).
    pub nominal: super::torso::NominalConfig,
    /// Gyro-rate balance.
    pub gyro: super::balance::GyroConfig,
    /// Step adjustment from the capture point.
    pub step: super::capture_point::StepConfig,
    /// Stability stop.
    pub stop: super::stability_stop::StopConfig,
    /// Push recovery.
    pub recover: super::recovery::RecoverConfig,
    /// Lean trim of a robot whose servos let it lean back while standing.
    pub lean: super::lean_trim::LeanConfig,
    /// Sway watch: the gyro balance for a robot that sways beyond the bounds.
    pub sway: super::sway_watch::SwayConfig,
}

/// `[feedback.phase_reset]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhaseResetConfig {
    /// On/off.
    pub enabled: bool,
    /// Fraction of the phase error corrected at each touch-down, 0..=1.
    pub gain: f64,
    /// Calibration window after the gait fade-in, s (at least two cycles).
    pub calibrate_s: f64,
    /// A foot counts as touching down when it has been off the ground for at least this long, s.
    pub min_swing_s: f64,
}

impl Default for PhaseResetConfig {
    fn default() -> Self {
        Self { enabled: false, gain: 0.5, calibrate_s: 3.0, min_swing_s: 0.08 }
    }
}

/// `[feedback.posture]`: torso orientation onto the standing legs' hips and ankles.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PostureConfig {
    /// On/off.
    pub enabled: bool,
    /// Hip pitch correction per rad of torso pitch error, rad/rad.
    pub pitch_hip: f64,
    /// Ankle pitch correction per rad of torso pitch error, rad/rad.
    pub pitch_ankle: f64,
    /// Hip roll correction per rad of torso roll error, rad/rad.
    pub roll_hip: f64,
    /// Ankle roll correction per rad of torso roll error, rad/rad.
    pub roll_ankle: f64,
    /// Derivative time: error + `kd_s` × the rate error, s.
    pub kd_s: f64,
    /// Tilt error (beyond the gait's nominal) ignored, rad.
    pub deadband_rad: f64,
    /// Low-pass time constant on the error, s (0: none).
    pub lowpass_s: f64,
    /// Largest correction per joint, rad.
    pub max_rad: f64,
    /// Correct a leg only while it stands (weighted by 1 − its swing, from the commanded knees).
    pub stance_only: bool,
}

impl Default for PostureConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            pitch_hip: 0.3,
            pitch_ankle: 0.3,
            roll_hip: 0.3,
            roll_ankle: 0.3,
            kd_s: 0.05,
            deadband_rad: 0.02,
            lowpass_s: 0.02,
            max_rad: 0.2,
            stance_only: true,
        }
    }
}

/// `[feedback.fall]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FallConfig {
    /// On/off (thresholds in `[safety]`).
    pub enabled: bool,
}

impl Default for FallConfig {
    fn default() -> Self {
        Self { enabled: true }
    }
}

impl FeedbackConfig {
    /// Range checks: `Err((key, reason))`.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let range = |k: &str, v: f64, lo: f64, hi: f64| super::config::check_range("feedback", k, v, lo, hi);
        let p = &self.phase_reset;
        range("phase_reset.gain", p.gain, 0.0, 1.0)?;
        range("phase_reset.calibrate_s", p.calibrate_s, 0.5, 60.0)?;
        range("phase_reset.min_swing_s", p.min_swing_s, 0.0, 1.0)?;
        let q = &self.posture;
        for (k, v) in [
            ("pitch_hip", q.pitch_hip),
            ("pitch_ankle", q.pitch_ankle),
            ("roll_hip", q.roll_hip),
            ("roll_ankle", q.roll_ankle),
        ] {
            range(&format!("posture.{k}"), v, -5.0, 5.0)?;
        }
        range("posture.kd_s", q.kd_s, 0.0, 1.0)?;
        range("posture.deadband_rad", q.deadband_rad, 0.0, 0.5)?;
        range("posture.lowpass_s", q.lowpass_s, 0.0, 1.0)?;
        range("posture.max_rad", q.max_rad, 0.0, 0.5)?;
        self.nominal.validate()?;
        self.gyro.validate()?;
        self.step.validate()?;
        self.stop.validate()?;
        self.recover.validate()?;
        self.sway.validate()?;
        self.lean.validate()
    }
}

/// Torso pitch (about +Y, + = forward) and roll (about +X, + = to the right), rad, of a
/// torso-to-world quaternion `[w, x, y, z]` (Z-Y-X Euler angles).
pub fn pitch_roll(q: &[f64; 4]) -> (f64, f64) {
    let [w, x, y, z] = *q;
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    (pitch, roll)
}

/// `x` with `band` cut out around 0.
fn dead(x: f64, band: f64) -> f64 {
    x.signum() * (x.abs() - band).max(0.0)
}

/// One robot's feedback state (preallocated; updated in place every tick).
#[derive(Debug, Clone)]
pub struct Feedback {
    cfg: FeedbackConfig,
    /// The leg joints, when a part that drives them is on.
    legs: Option<LegJoints>,
    /// Per foot (left, right): in contact last tick, time it left the ground (s).
    was_down: [bool; 2],
    lifted_at: [f64; 2],
    /// Calibration sums (cos, sin, count) per foot, and the calibrated touch-down phases.
    sums: [(f64, f64, u32); 2],
    reference: [Option<f64>; 2],
    /// Phase resets applied.
    resets: u64,
    torso: TorsoReference,
    gyro: GyroBalance,
    step: StepAdjust,
    stop: StabilityStop,
    recovery: Recovery,
    sway: SwayWatch,
    /// The legs' swing weights (right, left) of the last corrected tick.
    swing: [f64; 2],
    /// Posture: the low-passed (pitch, roll) errors, rad.
    posture_err: [f64; 2],
}

impl Feedback {
    /// Feedback for one robot with bus joint `names` (posture, gyro balance and step adjustment
    /// need the OP3 leg joints: an error names the part and the missing joints).
    pub fn new(cfg: &FeedbackConfig, names: &[String]) -> Result<Feedback, String> {
        let part = [
            (cfg.posture.enabled, "feedback.posture"),
            (cfg.gyro.enabled, "feedback.gyro"),
            (cfg.step.enabled, "feedback.step"),
            (cfg.recover.enabled, "feedback.recover"),
        ]
        .into_iter()
        .find(|p| p.0);
        let mut sway_cfg = cfg.sway;
        let legs = match part {
            Some((_, name)) => Some(LegJoints::resolve(name, names)?),
            // The sway watch alone: a robot without the OP3's leg joints runs without it
            // (`SwayReport::active` says so) rather than being refused for a safety net.
            None if sway_cfg.enabled => {
                let legs = LegJoints::resolve("feedback.sway", names).ok();
                sway_cfg.enabled = legs.is_some();
                legs
            }
            None => None,
        };
        Ok(Feedback {
            cfg: cfg.clone(),
            legs,
            was_down: [false; 2],
            lifted_at: [0.0; 2],
            sums: [(0.0, 0.0, 0); 2],
            reference: [None; 2],
            resets: 0,
            torso: TorsoReference::new(&cfg.nominal),
            // The sway watch runs the gyro balance once it trips (its weight until then: 0).
            gyro: GyroBalance::new(&super::balance::GyroConfig {
                enabled: cfg.gyro.enabled || sway_cfg.enabled,
                ..cfg.gyro
            }),
            step: StepAdjust::new(&cfg.step),
            stop: StabilityStop::new(&cfg.stop),
            recovery: Recovery::new(&cfg.recover),
            sway: SwayWatch::new(&sway_cfg),
            swing: [0.0; 2],
            posture_err: [0.0; 2],
        })
    }

    /// Phase resets applied so far.
    pub fn resets(&self) -> u64 {
        self.resets
    }

    /// Push recoveries started so far.
    pub fn recoveries(&self) -> u64 {
        self.recovery.count()
    }

    /// What the stability stop did so far.
    pub fn stops(&self) -> StopReport {
        self.stop.report()
    }

    /// What the sway watch saw so far.
    pub fn sway(&self) -> SwayReport {
        self.sway.report()
    }

    /// The sway watch at loop time `t` (s) over the control period `dt` (s): measures the
    /// standing tilt from the `imu` while `!walking`, watches the tilt once the gait runs. Call
    /// each tick before [`Feedback::correct`].
    pub fn watch_sway(&mut self, t: f64, dt: f64, walking: bool, imu: Option<&ImuReading>) {
        self.sway.observe(t, dt, walking, imu.map(|i| pitch_roll(&i.quat)));
    }

    /// The torso against the gait's nominal, at gait `phase` (cycles) from the `imu`, and the
    /// stability stop at loop time `t` (s; `armed` once the gait runs): returns the gait's
    /// weight from the stop, 0..1 (1 when it is off). `dt` is the control period, s. Call each
    /// tick before the targets are commanded.
    pub fn observe(&mut self, t: f64, dt: f64, phase: f64, imu: Option<&ImuReading>, armed: bool) -> f64 {
        let Some(e) = self.torso.update(imu, phase, dt, self.stop.active()) else {
            return self.stop.update(t, dt, [0.0; 2], 0.0, armed);
        };
        let cp = self.cfg.step.capture_point(&e);
        self.recovery.update(t, dt, cp, armed);
        self.step.set_lateral_limits(self.recovery.lateral_limits());
        self.stop.update(t, dt, [e.pitch, e.roll], cp[0].abs().max(cp[1].abs()), armed)
    }

    /// Step adjustment's phase advance for robot `r` over the control period `dt`, s.
    pub fn advance_phase(&self, r: usize, dt: f64, generator: &mut Generator) {
        let d = self.step.phase_advance(dt) + self.recovery.phase_advance(self.swing, dt);
        if d > 0.0 {
            generator.set_phase(r, generator.phase(r, 0) + d);
        }
    }

    /// Phase resetting for robot `r` at loop time `t` (s); `gait_from_s` is when the gait has
    /// fully faded in. Call after the generator advanced and before its targets are used.
    pub fn phase_reset(&mut self, r: usize, t: f64, gait_from_s: f64, sense: &Sense, generator: &mut Generator) {
        let p = self.cfg.phase_reset;
        let Some(c) = sense.contacts.as_ref().filter(|_| p.enabled) else {
            return;
        };
        for (f, down) in [c.left.in_contact, c.right.in_contact].into_iter().enumerate() {
            let touchdown = down && !self.was_down[f] && t - self.lifted_at[f] >= p.min_swing_s;
            if !down && self.was_down[f] {
                self.lifted_at[f] = t;
            }
            self.was_down[f] = down;
            if !touchdown || t < gait_from_s {
                continue;
            }
            let phi = generator.phase(r, 0);
            let a = std::f64::consts::TAU * phi;
            if t < gait_from_s + p.calibrate_s {
                let s = &mut self.sums[f];
                s.0 += a.cos();
                s.1 += a.sin();
                s.2 += 1;
                continue;
            }
            if self.reference[f].is_none() {
                let s = self.sums[f];
                if s.2 < 2 {
                    continue;
                }
                self.reference[f] = Some((s.1.atan2(s.0) / std::f64::consts::TAU).rem_euclid(1.0));
            }
            if let Some(rf) = self.reference[f] {
                let err = (rf - phi + 0.5).rem_euclid(1.0) - 0.5;
                generator.set_phase(r, phi + p.gain * err);
                self.resets += 1;
            }
        }
    }

    /// The joint corrections of this tick onto the commanded pose `cmds` (bus order, rad), after
    /// [`Feedback::observe`]: gyro balance, posture, step adjustment, each scaled by `gain`
    /// (the gait's weight, 0..1). `dt` is the control period, s. Nothing without an IMU.
    pub fn correct(&mut self, dt: f64, gain: f64, cmds: &mut [f64]) {
        let (Some(legs), Some(e)) = (self.legs, self.torso.error()) else {
            return;
        };
        let swing = legs.swing(cmds, self.cfg.step.swing_knee_rad);
        self.swing = swing;
        self.recovery.apply(&legs, gain, cmds);
        // On in the config, or switched on by the sway watch (fading in once it trips).
        let gyro = if self.cfg.gyro.enabled { 1.0 } else { self.sway.weight() };
        if gyro > 0.0 {
            self.gyro.apply(&legs, &e, dt, gain * gyro, cmds);
        }
        self.posture(&legs, &e, swing, dt, gain, cmds);
        self.step.apply(&legs, &e, swing, dt, gain, cmds);
    }

    /// Posture feedback (see the module docs) with the legs' swing weights `swing`.
    fn posture(&mut self, legs: &LegJoints, e: &TorsoError, swing: [f64; 2], dt: f64, gain: f64, cmds: &mut [f64]) {
        let q = self.cfg.posture;
        if !q.enabled {
            return;
        }
        let ep = dead(e.pitch, q.deadband_rad) + q.kd_s * e.pitch_rate;
        let er = dead(e.roll, q.deadband_rad) + q.kd_s * e.roll_rate;
        let a = if q.lowpass_s > 0.0 { (dt / q.lowpass_s).min(1.0) } else { 1.0 };
        self.posture_err[0] += a * (ep - self.posture_err[0]);
        self.posture_err[1] += a * (er - self.posture_err[1]);
        let [ep, er] = self.posture_err;
        let lim = q.max_rad;
        for (leg, w) in swing.into_iter().enumerate() {
            let on = if q.stance_only { 1.0 - w } else { 1.0 } * gain;
            let d = |k: f64, x: f64| (k * x).clamp(-lim, lim) * on;
            add(cmds, legs.hip_pitch[leg], HIP_PITCH_SIGN[leg] * d(q.pitch_hip, ep));
            add(cmds, legs.ank_pitch[leg], ANK_PITCH_SIGN[leg] * d(q.pitch_ankle, ep));
            add(cmds, legs.hip_roll[leg], HIP_ROLL_SIGN[leg] * d(q.roll_hip, er));
            add(cmds, legs.ank_roll[leg], ANK_ROLL_SIGN[leg] * d(q.roll_ankle, er));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pitch_and_roll_signs() {
        let h = 0.1f64 / 2.0;
        // Rotation about +Y by 0.1 rad: leaning forward.
        let (p, r) = pitch_roll(&[h.cos(), 0.0, h.sin(), 0.0]);
        assert!((p - 0.1).abs() < 1e-12 && r.abs() < 1e-12);
        let (p, r) = pitch_roll(&[h.cos(), h.sin(), 0.0, 0.0]);
        assert!(p.abs() < 1e-12 && (r - 0.1).abs() < 1e-12);
    }

    use crate::control::leg_joints::tests::names;

    #[test]
    fn the_sway_watch_alone_runs_without_it_on_a_robot_without_the_op3_legs() {
        let cfg = FeedbackConfig {
            sway: super::super::sway_watch::SwayConfig { enabled: true, ..Default::default() },
            ..Default::default()
        };
        assert!(Feedback::new(&cfg, &names()).unwrap().sway().active, "the OP3's legs");
        let planar: Vec<String> =
            ["r_hip_pitch", "r_knee", "r_ank_pitch", "l_hip_pitch", "l_knee", "l_ank_pitch"].map(String::from).to_vec();
        let fb = Feedback::new(&cfg, &planar).expect("not refused for the safety net");
        assert!(!fb.sway().active, "and says it runs without it");
        // The gyro balance asked for itself is still refused on it, naming the joints.
        let gyro =
            FeedbackConfig { gyro: super::super::balance::GyroConfig { enabled: true, ..Default::default() }, ..cfg };
        let e = Feedback::new(&gyro, &planar).err().unwrap();
        assert!(e.contains("feedback.gyro") && e.contains("r_hip_roll"), "{e}");
    }

    fn upright() -> ImuReading {
        ImuReading { quat: [1.0, 0.0, 0.0, 0.0], gyro: [0.0; 3], accel: [0.0, 0.0, 9.81] }
    }

    fn lean(pitch: f64) -> ImuReading {
        let h = pitch / 2.0;
        ImuReading { quat: [h.cos(), 0.0, h.sin(), 0.0], ..upright() }
    }

    fn posture_only(p: PostureConfig) -> Feedback {
        let cfg = FeedbackConfig {
            posture: PostureConfig { enabled: true, lowpass_s: 0.0, deadband_rad: 0.0, kd_s: 0.0, ..p },
            nominal: super::super::torso::NominalConfig { phase_bins: 1, reference_tau_s: 100.0 },
            ..Default::default()
        };
        Feedback::new(&cfg, &names()).unwrap()
    }

    #[test]
    fn forward_lean_extends_the_standing_hips_and_presses_the_toes() {
        let mut fb = posture_only(PostureConfig { stance_only: false, ..Default::default() });
        let mut cmds = vec![0.0; 10];
        fb.observe(0.0, 0.008, 0.0, Some(&upright()), true);
        fb.correct(0.008, 1.0, &mut cmds);
        assert!(cmds.iter().all(|c| *c == 0.0), "no error, no correction");
        fb.observe(0.008, 0.008, 0.0, Some(&lean(0.05)), true);
        fb.correct(0.008, 1.0, &mut cmds);
        // Right hip pitch (bus = −p) decreases: less hip flexion; left increases (mirrored).
        assert!(cmds[2] < 0.0 && cmds[3] > 0.0, "{cmds:?}");
        assert!((cmds[2] + cmds[3]).abs() < 1e-12 && (cmds[6] + cmds[7]).abs() < 1e-12);
        // Rolls untouched by a pure pitch.
        assert!(cmds[..2].iter().chain(&cmds[8..]).all(|c| c.abs() < 1e-12), "{cmds:?}");
    }

    #[test]
    fn corrections_have_a_deadband_are_clamped_and_faded() {
        let mut fb =
            posture_only(PostureConfig { pitch_hip: 5.0, max_rad: 0.05, stance_only: false, ..Default::default() });
        fb.cfg.posture.deadband_rad = 0.03;
        let mut cmds = vec![0.0; 10];
        fb.observe(0.0, 0.008, 0.0, Some(&upright()), true);
        fb.observe(0.008, 0.008, 0.0, Some(&lean(0.02)), true);
        fb.correct(0.008, 1.0, &mut cmds);
        assert!(cmds.iter().all(|c| *c == 0.0), "inside the deadband: {cmds:?}");
        fb.observe(0.016, 0.008, 0.0, Some(&lean(0.2)), true);
        fb.correct(0.008, 0.5, &mut cmds);
        assert!((cmds[2].abs() - 0.025).abs() < 1e-12, "clamped to 0.05 then × 0.5: {cmds:?}");
    }

    #[test]
    fn stance_only_corrects_the_standing_leg() {
        let mut fb = posture_only(PostureConfig::default());
        let mut cmds = vec![0.0; 10];
        // The right knee flexed 0.4 rad more than the left: the right leg swings.
        cmds[4] = -1.0;
        cmds[5] = 0.6;
        fb.observe(0.0, 0.008, 0.0, Some(&upright()), true);
        fb.observe(0.008, 0.008, 0.0, Some(&lean(0.05)), true);
        fb.correct(0.008, 1.0, &mut cmds);
        assert!(cmds[2] == 0.0 && cmds[6] == 0.0, "the swinging right leg untouched: {cmds:?}");
        assert!(cmds[3] != 0.0 && cmds[7] != 0.0, "the standing left leg corrected: {cmds:?}");
    }

    #[test]
    fn the_leg_parts_need_the_leg_joints() {
        for (cfg, part) in [
            (
                FeedbackConfig { posture: PostureConfig { enabled: true, ..Default::default() }, ..Default::default() },
                "feedback.posture",
            ),
            (
                FeedbackConfig {
                    step: super::super::capture_point::StepConfig { enabled: true, ..Default::default() },
                    ..Default::default()
                },
                "feedback.step",
            ),
        ] {
            let e = Feedback::new(&cfg, &["r_knee".to_string()]).unwrap_err();
            assert!(e.starts_with(part) && e.contains("r_hip_pitch") && e.contains("r_knee"), "{e}");
        }
        assert!(Feedback::new(&FeedbackConfig::default(), &["r_knee".to_string()]).is_ok());
    }

    #[test]
    fn a_push_stops_the_gait_when_the_stop_is_on() {
        let cfg = FeedbackConfig {
            stop: super::super::stability_stop::StopConfig { enabled: true, tilt_rad: 0.2, ..Default::default() },
            nominal: super::super::torso::NominalConfig { phase_bins: 1, reference_tau_s: 100.0 },
            ..Default::default()
        };
        let mut fb = Feedback::new(&cfg, &names()).unwrap();
        assert_eq!(fb.observe(0.0, 0.008, 0.0, Some(&upright()), true), 1.0);
        let mut w = 1.0;
        for k in 1..40 {
            w = fb.observe(k as f64 * 0.008, 0.008, 0.0, Some(&lean(0.3)), true);
        }
        assert_eq!(w, 0.0, "tilted 0.3 rad beyond the nominal: standing");
        assert_eq!(fb.stops().count, 1);
    }

    #[test]
    fn validation_names_the_key() {
        let mut c = FeedbackConfig::default();
        c.phase_reset.gain = 1.5;
        let (k, r) = c.validate().unwrap_err();
        assert_eq!(k, "feedback.phase_reset.gain");
        assert!(r.contains("1.5"));
        let mut c = FeedbackConfig::default();
        c.step.max_m = 1.0;
        assert_eq!(c.validate().unwrap_err().0, "feedback.step.max_m");
    }
}
