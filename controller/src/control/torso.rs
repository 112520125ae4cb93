//! The torso's tilt and tilt rate against the gait's own nominal (`[feedback.nominal]`): the first
//! step of the balance feedback each tick.
//!
//! A walking robot's torso sways with the gait (roll towards the stance foot, pitch with each
//! step). The nominal is learned online per gait phase: the oscillator phase is cut into
//! `phase_bins` bins and each bin keeps a running mean (time constant `reference_tau_s`) of the
//! IMU's pitch, roll and rates at that phase. The error is the reading minus its bin's mean, so
//! the feedback parts see a push and not the gait's own sway. The nominal is frozen while
//! [`TorsoReference::freeze`] says so (the stability stop stands the robot: standing is not
//! the gait).
//!
//! Frames: pitch about +Y (+ = leaning forward), roll about +X (+ = leaning to the right, −Y),
//! rates from the gyro in the torso frame (x = roll rate, y = pitch rate). Radians, rad/s,
//! seconds. Fixed-size state: the tick does not allocate.

use firmware_bridge::sensors::ImuReading;
use serde::Deserialize;

use super::feedback::pitch_roll;

/// Largest number of phase bins.
pub const MAX_BINS: usize = 64;

/// `[feedback.nominal]`: the gait's nominal torso tilt, learned per phase.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NominalConfig {
    /// Phase bins per gait cycle, 1..=64 (1: one running mean, no phase dependence).
    pub phase_bins: usize,
    /// Time constant of each bin's running mean, s.
    pub reference_tau_s: f64,
}

impl Default for NominalConfig {
    fn default() -> Self {
        Self { phase_bins: 16, reference_tau_s: 2.0 }
    }
}

impl NominalConfig {
    /// Range checks: `Err((key, reason))`.
    pub fn validate(&self) -> Result<(), (String, String)> {
        if !(1..=MAX_BINS).contains(&self.phase_bins) {
            return Err((
                "feedback.nominal.phase_bins".into(),
                format!("expected 1..={MAX_BINS}, found {}", self.phase_bins),
            ));
        }
        let t = self.reference_tau_s;
        if !(t.is_finite() && (0.05..=100.0).contains(&t)) {
            return Err(("feedback.nominal.reference_tau_s".into(), format!("expected 0.05..=100, found {t}")));
        }
        Ok(())
    }
}

/// The torso against its nominal this tick (rad, rad/s).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TorsoError {
    /// Pitch minus the nominal pitch, rad (+ = more forward than the gait leans).
    pub pitch: f64,
    /// Roll minus the nominal roll, rad (+ = more to the right).
    pub roll: f64,
    /// Pitch rate minus the nominal, rad/s.
    pub pitch_rate: f64,
    /// Roll rate minus the nominal, rad/s.
    pub roll_rate: f64,
}

/// Per bin: (pitch, roll, pitch rate, roll rate) means and whether the bin has data.
#[derive(Debug, Clone, Copy, Default)]
struct Bin {
    mean: [f64; 4],
    seen: bool,
}

/// The learned nominal and this tick's error.
#[derive(Debug, Clone)]
pub struct TorsoReference {
    cfg: NominalConfig,
    bins: [Bin; MAX_BINS],
    error: Option<TorsoError>,
}

impl TorsoReference {
    /// An empty nominal (the first reading of each bin becomes its mean).
    pub fn new(cfg: &NominalConfig) -> Self {
        Self { cfg: *cfg, bins: [Bin::default(); MAX_BINS], error: None }
    }

    /// Updates with this tick's `imu` reading at gait phase `phase` (cycles, any real number,
    /// taken modulo one cycle) over the control period `dt`, s; the bin's mean is not moved when
    /// `freeze`. Returns the error (`None` without an IMU).
    pub fn update(&mut self, imu: Option<&ImuReading>, phase: f64, dt: f64, freeze: bool) -> Option<TorsoError> {
        let Some(imu) = imu else {
            self.error = None;
            return None;
        };
        let (pitch, roll) = pitch_roll(&imu.quat);
        let x = [pitch, roll, imu.gyro[1], imu.gyro[0]];
        let n = self.cfg.phase_bins.clamp(1, MAX_BINS);
        let b = ((phase.rem_euclid(1.0) * n as f64) as usize).min(n - 1);
        let bin = &mut self.bins[b];
        if !bin.seen {
            bin.mean = x;
            bin.seen = true;
        } else if !freeze {
            // Each bin is visited 1/n of the time: its samples weigh n times as much.
            let a = (dt * n as f64 / self.cfg.reference_tau_s).min(1.0);
            for (m, v) in bin.mean.iter_mut().zip(x) {
                *m += a * (v - *m);
            }
        }
        let m = bin.mean;
        let e = TorsoError { pitch: x[0] - m[0], roll: x[1] - m[1], pitch_rate: x[2] - m[2], roll_rate: x[3] - m[3] };
        self.error = Some(e);
        Some(e)
    }

    /// The last error (`None` without an IMU).
    pub fn error(&self) -> Option<TorsoError> {
        self.error
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn imu(pitch: f64, roll_rate: f64) -> ImuReading {
        let h = pitch / 2.0;
        ImuReading { quat: [h.cos(), 0.0, h.sin(), 0.0], gyro: [roll_rate, 0.0, 0.0], accel: [0.0, 0.0, 9.81] }
    }

    #[test]
    fn the_gaits_own_sway_is_no_error_but_a_push_is() {
        let cfg = NominalConfig { phase_bins: 8, reference_tau_s: 0.5 };
        let mut t = TorsoReference::new(&cfg);
        let dt = 0.008;
        // A gait that leans forward 0.1 rad in the first half of its 0.64 s cycle, 0 in the second.
        let sway = |ph: f64| if ph.rem_euclid(1.0) < 0.5 { 0.1 } else { 0.0 };
        let mut worst = 0.0f64;
        for k in 0..2000 {
            let ph = k as f64 * dt / 0.64;
            let e = t.update(Some(&imu(sway(ph), 0.0)), ph, dt, false).unwrap();
            if k > 1000 {
                worst = worst.max(e.pitch.abs());
            }
        }
        assert!(worst < 1e-9, "the learned sway leaves no error: {worst}");
        // A push leans the torso 0.2 rad more: that is the error, whatever the phase.
        let ph = 2000.0 * dt / 0.64;
        let e = t.update(Some(&imu(sway(ph) + 0.2, 0.3)), ph, dt, true).unwrap();
        assert!((e.pitch - 0.2).abs() < 1e-9 && (e.roll_rate - 0.3).abs() < 1e-9, "{e:?}");
        assert!(t.update(None, ph, dt, false).is_none());
    }

    #[test]
    fn freezing_keeps_the_nominal() {
        let mut t = TorsoReference::new(&NominalConfig { phase_bins: 1, reference_tau_s: 0.1 });
        t.update(Some(&imu(0.0, 0.0)), 0.0, 0.008, false);
        for _ in 0..100 {
            t.update(Some(&imu(0.3, 0.0)), 0.0, 0.008, true);
        }
        assert!((t.error().unwrap().pitch - 0.3).abs() < 1e-9);
    }

    #[test]
    fn validation_names_the_key() {
        let (k, r) = NominalConfig { phase_bins: 0, ..Default::default() }.validate().unwrap_err();
        assert_eq!(k, "feedback.nominal.phase_bins");
        assert!(r.contains("found 0"), "{r}");
    }
}
