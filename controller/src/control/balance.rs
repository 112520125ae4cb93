//! Gyro-rate balance (`[feedback.gyro]`), the OP3 walking module's scheme: the torso's roll
//! rate onto hip and ankle roll, its pitch rate onto knee and ankle pitch, both legs, every tick.
//!
//! Directions (positive gains), for a torso rotating forward (pitch rate > 0): the knees flex
//! and the ankles press the toes down; rotating to the right (roll rate > 0): the hips roll the
//! legs to the right (−X relative to the torso) and the ankles roll the soles to the left (+X),
//! as ROBOTIS' `op3_walking_module` does (its defaults, with its internal factor 0.05: hip roll
//! 0.025, knee 0.015, ankle pitch 0.045, ankle roll 0.05 rad per rad/s). The rate is the gyro's
//! minus the gait's nominal rate at that phase ([`super::torso`]), low-passed.
//! Units: rad per rad/s, seconds; the tick does not allocate.

use serde::Deserialize;

use super::leg_joints::{add, LegJoints, ANK_PITCH_SIGN, ANK_ROLL_SIGN, HIP_ROLL_SIGN, KNEE_SIGN};
use super::torso::TorsoError;

/// `[feedback.gyro]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GyroConfig {
    /// On/off.
    pub enabled: bool,
    /// Hip roll per roll rate, rad per rad/s.
    pub hip_roll: f64,
    /// Knee flexion per pitch rate, rad per rad/s.
    pub knee: f64,
    /// Ankle pitch per pitch rate, rad per rad/s.
    pub ank_pitch: f64,
    /// Ankle roll per roll rate, rad per rad/s.
    pub ank_roll: f64,
    /// Low-pass time constant on the rates, s (0: none).
    pub lowpass_s: f64,
    /// Largest correction per joint, rad.
    pub max_rad: f64,
}

impl Default for GyroConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            hip_roll: 0.025,
            knee: 0.015,
            ank_pitch: 0.045,
            ank_roll: 0.05,
            lowpass_s: 0.02,
            max_rad: 0.15,
        }
    }
}

impl GyroConfig {
    /// Range checks: `Err((key, reason))`.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let range = |k: &str, v: f64, lo: f64, hi: f64| super::config::check_range("feedback.gyro", k, v, lo, hi);
        for (k, v) in [
            ("hip_roll", self.hip_roll),
            ("knee", self.knee),
            ("ank_pitch", self.ank_pitch),
            ("ank_roll", self.ank_roll),
        ] {
            range(k, v, -1.0, 1.0)?;
        }
        range("lowpass_s", self.lowpass_s, 0.0, 1.0)?;
        range("max_rad", self.max_rad, 0.0, 0.5)
    }
}

/// The gyro balance's state: the filtered rates.
#[derive(Debug, Clone)]
pub struct GyroBalance {
    cfg: GyroConfig,
    /// Filtered (pitch rate, roll rate), rad/s.
    rate: [f64; 2],
}

impl GyroBalance {
    /// Gyro balance as `cfg` says.
    pub fn new(cfg: &GyroConfig) -> Self {
        Self { cfg: *cfg, rate: [0.0; 2] }
    }

    /// Adds the corrections for the torso error `e` to `cmds` (bus order, rad), scaled by `gain`
    /// (the gait's weight, 0..1); `dt` is the control period, s. Nothing when off.
    pub fn apply(&mut self, legs: &LegJoints, e: &TorsoError, dt: f64, gain: f64, cmds: &mut [f64]) {
        let q = self.cfg;
        if !q.enabled {
            return;
        }
        let a = if q.lowpass_s > 0.0 { (dt / q.lowpass_s).min(1.0) } else { 1.0 };
        self.rate[0] += a * (e.pitch_rate - self.rate[0]);
        self.rate[1] += a * (e.roll_rate - self.rate[1]);
        let [pr, rr] = self.rate;
        let lim = q.max_rad;
        let d = |k: f64, x: f64| (k * x).clamp(-lim, lim) * gain;
        for leg in 0..2 {
            add(cmds, legs.knee[leg], KNEE_SIGN[leg] * d(q.knee, pr));
            add(cmds, legs.ank_pitch[leg], ANK_PITCH_SIGN[leg] * d(q.ank_pitch, pr));
            // Hip: the leg rolls about −X relative to the torso (r = −k·rate); ankle: +X.
            add(cmds, legs.hip_roll[leg], HIP_ROLL_SIGN[leg] * -d(q.hip_roll, rr));
            add(cmds, legs.ank_roll[leg], ANK_ROLL_SIGN[leg] * d(q.ank_roll, rr));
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
    fn pitch_rate_flexes_the_knees_and_presses_the_toes() {
        let cfg = GyroConfig { enabled: true, lowpass_s: 0.0, ..Default::default() };
        let mut g = GyroBalance::new(&cfg);
        let mut cmds = [0.0; 10];
        g.apply(&legs(), &TorsoError { pitch_rate: 1.0, ..Default::default() }, 0.008, 1.0, &mut cmds);
        // Knee flexion: right bus −, left +; ankle pitch +p: right +, left −.
        assert!((cmds[4] + 0.015).abs() < 1e-12 && (cmds[5] - 0.015).abs() < 1e-12, "{cmds:?}");
        assert!((cmds[6] - 0.045).abs() < 1e-12 && (cmds[7] + 0.045).abs() < 1e-12, "{cmds:?}");
        assert!(cmds[..4].iter().chain(&cmds[8..]).all(|c| *c == 0.0), "a pitch rate moves no roll joint: {cmds:?}");
    }

    #[test]
    fn roll_rate_rolls_hips_and_ankles_and_is_clamped_and_faded() {
        let cfg = GyroConfig { enabled: true, lowpass_s: 0.0, max_rad: 0.04, ..Default::default() };
        let mut g = GyroBalance::new(&cfg);
        let mut cmds = [0.0; 10];
        g.apply(&legs(), &TorsoError { roll_rate: 1.0, ..Default::default() }, 0.008, 0.5, &mut cmds);
        // Hip roll r = −0.025 → bus = −r = +0.025, × 0.5; ankle 0.05 clamped to 0.04, × 0.5.
        assert!((cmds[0] - 0.0125).abs() < 1e-12 && (cmds[1] - 0.0125).abs() < 1e-12, "{cmds:?}");
        assert!((cmds[8] - 0.02).abs() < 1e-12 && (cmds[9] - 0.02).abs() < 1e-12, "{cmds:?}");
        let mut off = GyroBalance::new(&GyroConfig::default());
        let mut c2 = [0.0; 10];
        off.apply(&legs(), &TorsoError { roll_rate: 1.0, ..Default::default() }, 0.008, 1.0, &mut c2);
        assert!(c2.iter().all(|c| *c == 0.0), "off: nothing");
    }
}
