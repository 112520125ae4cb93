//! The lean trim (`[feedback.lean]`): a robot whose servos give way more than the gait was tuned
//! for stands leaning back, and falls backwards once the gait fades in; the trim tilts it forward
//! again through both ankles.
//!
//! While the robot stands before the gait (the start-up ramp on `synergait sim`; the stand-up
//! and the wait for the start on `synergait run`), each tick measures the legs' sagittal sag:
//! per leg the sum of hip pitch, knee and ankle pitch (each as a rotation about +Y, see
//! [`super::leg_joints`]) as measured, less the same sum as commanded, averaged over both legs.
//! With the soles flat that sum is the torso's pitch relative to them (+ = leaning back), so the
//! difference is how far the servos let the torso lean back beyond the standing pose. It needs
//! only the joint positions, no IMU, and is low-passed over `measure_s`. When the gait starts
//! the lean is frozen. A lean within `tolerance_rad` is left alone (the compliance the gait was
//! tuned with: the nominal robots lean less, so on them the trim is 0 and nothing changes); a
//! larger one is trimmed down to `target_rad`, by at most `max_rad`, through both ankle pitches,
//! which tilts the whole robot forward (or back) about its ankles. The trim fades in with the
//! gait (the start-up weight, not the stability stop's) and stays for the run.
//!
//! The joint directions are the OP3's ([`super::leg_joints`]), as for the other balance parts: on
//! a robot whose pitch joints turn the other way, check them or switch the trim off.
//!
//! Units: radians, seconds; joint targets in the bus frame. Fixed-size state: the tick does not
//! allocate.

use firmware_bridge::{JointCommand, JointState};
use serde::Deserialize;

use super::leg_joints::{PitchJoints, ANK_PITCH_SIGN, HIP_PITCH_SIGN, KNEE_SIGN};

/// `[feedback.lean]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LeanConfig {
    /// On/off.
    pub enabled: bool,
    /// Lean beyond the standing pose (either way) left alone, rad.
    pub tolerance_rad: f64,
    /// A lean beyond the tolerance is trimmed down to this, rad (at most `tolerance_rad`).
    pub target_rad: f64,
    /// Largest trim, rad.
    pub max_rad: f64,
    /// Time constant of the lean's low-pass while standing, s.
    pub measure_s: f64,
}

impl Default for LeanConfig {
    fn default() -> Self {
        Self { enabled: false, tolerance_rad: 0.07, target_rad: 0.07, max_rad: 0.15, measure_s: 0.25 }
    }
}

impl LeanConfig {
    /// Range checks: `Err((key, reason))`.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let range = |k: &str, v: f64, lo: f64, hi: f64| super::config::check_range("feedback.lean", k, v, lo, hi);
        range("tolerance_rad", self.tolerance_rad, 0.0, 0.5)?;
        range("target_rad", self.target_rad, 0.0, self.tolerance_rad)?;
        range("max_rad", self.max_rad, 0.0, 0.3)?;
        range("measure_s", self.measure_s, 0.01, 5.0)
    }
}

/// What the lean trim measured and applies.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct LeanReport {
    /// The lean measured while standing, rad (+ = back; `None`: not measured, off).
    pub lean_rad: Option<f64>,
    /// The trim taken off both ankle pitches once the gait runs, rad (+ = forward).
    pub trim_rad: f64,
}

/// One robot's lean trim.
#[derive(Debug, Clone)]
pub struct LeanTrim {
    cfg: LeanConfig,
    legs: Option<PitchJoints>,
    /// Low-passed lean while standing, rad.
    lean: Option<f64>,
    /// Frozen trim once the gait runs, rad.
    trim: Option<f64>,
}

impl LeanTrim {
    /// The trim for bus joint `names` (an error names `feedback.lean` and the missing joints
    /// when it is on).
    pub fn new(cfg: &LeanConfig, names: &[String]) -> Result<Self, String> {
        let legs = if cfg.enabled { Some(PitchJoints::resolve("feedback.lean", names)?) } else { None };
        Ok(Self { cfg: *cfg, legs, lean: None, trim: None })
    }

    /// Per leg (right, left): hip pitch + knee + ankle pitch of `q` (bus order, rad), as
    /// rotations about +Y.
    fn sagittal(legs: &PitchJoints, q: impl Fn(usize) -> f64) -> [f64; 2] {
        [0, 1].map(|i| {
            HIP_PITCH_SIGN[i] * q(legs.hip_pitch[i])
                + KNEE_SIGN[i] * q(legs.knee[i])
                + ANK_PITCH_SIGN[i] * q(legs.ank_pitch[i])
        })
    }

    /// Updates from the measured joint states `measured` and the targets commanded `commanded`
    /// (bus order, rad) over the control period `dt` (s): measures while `!gait_on`, freezes
    /// the trim when the gait starts.
    pub fn observe(&mut self, dt: f64, gait_on: bool, measured: &[JointState], commanded: &[JointCommand]) {
        let Some(legs) = self.legs else {
            return;
        };
        if self.trim.is_some() {
            // Frozen for the run (a sit after the walk does not measure again).
            return;
        }
        if gait_on {
            let lean = self.lean.unwrap_or(0.0);
            let excess = if lean.abs() > self.cfg.tolerance_rad {
                (lean.abs() - self.cfg.target_rad).min(self.cfg.max_rad)
            } else {
                0.0
            };
            self.trim = Some(excess.copysign(lean));
            return;
        }
        let m = Self::sagittal(&legs, |j| measured[j].position);
        let c = Self::sagittal(&legs, |j| commanded[j].position);
        let x = 0.5 * ((m[0] - c[0]) + (m[1] - c[1]));
        if !x.is_finite() {
            return;
        }
        let a = (dt / self.cfg.measure_s).min(1.0);
        self.lean = Some(self.lean.map_or(x, |l| l + a * (x - l)));
    }

    /// Takes `gain` (the gait's start-up weight, 0..1) × the trim off both ankle pitches of
    /// `cmds` (bus order, rad).
    pub fn apply(&self, gain: f64, cmds: &mut [f64]) {
        let (Some(legs), Some(trim)) = (self.legs, self.trim) else {
            return;
        };
        if trim == 0.0 {
            return;
        }
        for i in 0..2 {
            cmds[legs.ank_pitch[i]] -= ANK_PITCH_SIGN[i] * gain * trim;
        }
    }

    /// What it measured and applies.
    pub fn report(&self) -> LeanReport {
        LeanReport { lean_rad: self.lean, trim_rad: self.trim.unwrap_or(0.0) }
    }
}

#[cfg(test)]
mod tests {
    use super::super::leg_joints::tests::names;
    use super::*;

    /// The OP3's stand pose (bus values) in the order of [`names`] (the roll joints are not
    /// needed: a robot with pitch joints only is trimmed too).
    const STAND: [f64; 10] = [0.0, 0.0, 0.3, -0.3, -0.6, 0.6, -0.3, 0.3, 0.0, 0.0];

    /// The stand pose with every leg's ankle `sag` rad further back (p = +sag).
    fn sagging(sag: f64) -> Vec<f64> {
        let mut q = STAND.to_vec();
        q[6] += ANK_PITCH_SIGN[0] * sag;
        q[7] += ANK_PITCH_SIGN[1] * sag;
        q
    }

    fn states(q: &[f64]) -> Vec<JointState> {
        q.iter().map(|&position| JointState { position, ..Default::default() }).collect()
    }

    fn commands(q: &[f64]) -> Vec<JointCommand> {
        q.iter().map(|&position| JointCommand { position }).collect()
    }

    fn run(cfg: &LeanConfig, sag: f64) -> LeanTrim {
        let mut t = LeanTrim::new(cfg, &names()).unwrap();
        for _ in 0..250 {
            t.observe(0.008, false, &states(&sagging(sag)), &commands(&STAND));
        }
        t.observe(0.008, true, &states(&sagging(sag)), &commands(&STAND));
        t
    }

    #[test]
    fn a_robot_leaning_back_beyond_the_tolerance_is_trimmed_forward_by_the_excess() {
        let cfg = LeanConfig { enabled: true, ..Default::default() };
        let t = run(&cfg, 0.12);
        let r = t.report();
        assert!((r.lean_rad.unwrap() - 0.12).abs() < 1e-9, "{r:?}");
        assert!((r.trim_rad - 0.05).abs() < 1e-9, "{r:?}");
        // With a target below the tolerance it is trimmed further, down to the target.
        let low = LeanConfig { target_rad: 0.03, ..cfg };
        assert!((run(&low, 0.12).report().trim_rad - 0.09).abs() < 1e-9);
        assert_eq!(run(&low, 0.065).report().trim_rad, 0.0, "within the tolerance");
        // Both ankle pitches turn forward (p −0.05), half of it at half the start-up weight.
        let mut cmds = STAND.to_vec();
        t.apply(0.5, &mut cmds);
        assert!(
            (cmds[6] - (STAND[6] - 0.025)).abs() < 1e-12 && (cmds[7] - (STAND[7] + 0.025)).abs() < 1e-12,
            "{cmds:?}"
        );
        assert_eq!(&cmds[..6], &STAND[..6], "only the ankle pitches");
        // A later change of the measured pose, walking or sitting, changes neither the trim
        // nor the measured lean.
        let mut t = t;
        t.observe(0.008, true, &states(&STAND), &commands(&STAND));
        t.observe(0.008, false, &states(&STAND), &commands(&STAND));
        assert_eq!(t.report(), r);
    }

    #[test]
    fn within_the_tolerance_or_switched_off_nothing_changes() {
        let on = LeanConfig { enabled: true, ..Default::default() };
        for (cfg, sag) in [(on, 0.06), (on, -0.06), (LeanConfig::default(), 0.2)] {
            let t = run(&cfg, sag);
            let mut cmds = STAND.to_vec();
            t.apply(1.0, &mut cmds);
            assert_eq!(cmds, STAND.to_vec(), "{cfg:?} sag {sag}");
            assert_eq!(t.report().trim_rad, 0.0);
        }
    }

    #[test]
    fn the_trim_is_capped_and_a_forward_lean_is_trimmed_back() {
        let cfg = LeanConfig { enabled: true, max_rad: 0.1, ..Default::default() };
        assert!((run(&cfg, 0.4).report().trim_rad - 0.1).abs() < 1e-9);
        assert!((run(&cfg, -0.1).report().trim_rad + 0.03).abs() < 1e-9);
    }

    #[test]
    fn bad_values_name_the_key_and_missing_joints_the_part() {
        let c = LeanConfig { tolerance_rad: -0.1, ..Default::default() };
        assert_eq!(c.validate().unwrap_err().0, "feedback.lean.tolerance_rad");
        let c = LeanConfig { measure_s: 0.0, ..Default::default() };
        assert_eq!(c.validate().unwrap_err().0, "feedback.lean.measure_s");
        let c = LeanConfig { target_rad: 0.08, ..Default::default() };
        assert_eq!(c.validate().unwrap_err().0, "feedback.lean.target_rad");
        let on = LeanConfig { enabled: true, ..Default::default() };
        let e = LeanTrim::new(&on, &["head_pan".to_string()]).unwrap_err();
        assert!(e.contains("feedback.lean"), "{e}");
        assert!(LeanTrim::new(&LeanConfig::default(), &["head_pan".to_string()]).is_ok());
        // The pitch joints are enough (a planar leg, as the CAN example robot's).
        let pitch: Vec<String> =
            ["r_hip_pitch", "r_knee", "r_ank_pitch", "l_hip_pitch", "l_knee", "l_ank_pitch"].map(String::from).to_vec();
        assert!(LeanTrim::new(&on, &pitch).is_ok());
    }
}
