//! The control-loop configuration (`config/control/default.toml`): rates, start-up ramp, safety
//! limits, fall detection, the final state at the end of a run, the standing and sitting poses,
//! the start tolerance on hardware and the channel → joint map.
//! Units: radians, seconds, Hz. Paths inside the file are relative to the file.
//!
//! The state the robot is left in at the end of a run has one key, `safety.shutdown`
//! ([`FinalState`]); on hardware it is authoritative, and `synergait run` refuses to start when
//! the robot config's own exit state (`faults.shutdown`, `can.shutdown`) disagrees with it.

use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use serde::Deserialize;

/// The shipped default, relative to the workspace root.
pub const DEFAULT_PATH: &str = "config/control/default.toml";

/// Errors loading or checking a control config; each names the file and the key.
#[derive(Debug, thiserror::Error)]
pub enum ControlConfigError {
    /// The file could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Not valid TOML for a control config.
    #[error("{path}: {source}")]
    Toml {
        /// The file.
        path: PathBuf,
        /// The parse error.
        source: toml::de::Error,
    },
    /// A key has a bad value.
    #[error("{path}: `{key}`: {reason}")]
    Key {
        /// The file.
        path: PathBuf,
        /// The key (dotted path).
        key: String,
        /// What is wrong.
        reason: String,
    },
}

/// What to do with the servos: on a fall or fault, and at the end of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SafePolicy {
    /// Torque on, hold the present pose.
    Hold,
    /// Torque off.
    TorqueOff,
}

impl SafePolicy {
    /// The config value: `hold` or `torque_off`.
    pub fn name(self) -> &'static str {
        match self {
            SafePolicy::Hold => "hold",
            SafePolicy::TorqueOff => "torque_off",
        }
    }
}

/// The state a run leaves the robot in when it ends normally (`--duration`, a stop request, the
/// Mode button): `safety.shutdown`. On hardware the gait fades out first; a fall or a bus fault
/// skips all of this and enters `safety.on_fall` / `safety.on_bus_fault` at once.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FinalState {
    /// Hardware: move to the `[sit]` pose (minimum-jerk, `startup.sit_s`), then torque off.
    /// Simulation: torque off (the run's numbers end with the run).
    SitThenTorqueOff,
    /// Torque on, hold the pose where the gait faded out (standing).
    Hold,
    /// Torque off where the gait faded out: a standing robot goes limp, so only if the config
    /// says so.
    TorqueOff,
}

impl FinalState {
    /// The safe-state command that ends it: [`SafePolicy::Hold`] for `hold`, else torque off.
    pub fn policy(self) -> SafePolicy {
        match self {
            FinalState::Hold => SafePolicy::Hold,
            FinalState::SitThenTorqueOff | FinalState::TorqueOff => SafePolicy::TorqueOff,
        }
    }

    /// True if the robot sits down before the final command (hardware).
    pub fn sits(self) -> bool {
        self == FinalState::SitThenTorqueOff
    }

    /// The final command's name: `hold` or `torque_off`.
    pub fn policy_name(self) -> &'static str {
        self.policy().name()
    }

    /// The config value: `sit_then_torque_off`, `hold`, `torque_off`.
    pub fn name(self) -> &'static str {
        match self {
            FinalState::SitThenTorqueOff => "sit_then_torque_off",
            FinalState::Hold => "hold",
            FinalState::TorqueOff => "torque_off",
        }
    }
}

/// One generator channel driving one robot joint: `target = offset + scale · channel`, rad.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointMap {
    /// Robot (bus) joint name.
    pub robot: String,
    /// Generator (model) channel name.
    pub channel: String,
    /// Scale, dimensionless.
    #[serde(default = "one")]
    pub scale: f64,
    /// Offset, rad.
    #[serde(default)]
    pub offset: f64,
}

/// A range check for the config tables' `validate`: `Err((table.key, reason))` unless `v` is
/// finite and within `lo..=hi`.
pub(crate) fn check_range(table: &str, k: &str, v: f64, lo: f64, hi: f64) -> Result<(), (String, String)> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err((format!("{table}.{k}"), format!("expected {lo}..={hi}, found {v}")))
    }
}

fn one() -> f64 {
    1.0
}

/// Loop rates.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rates {
    /// Control rate, Hz.
    pub control_hz: f64,
    /// Physics rate (sim), Hz; a whole multiple of `control_hz`.
    pub physics_hz: f64,
}

/// Start-up behaviour.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Startup {
    /// Ramp from the measured pose to the commanded pose, s.
    pub ramp_s: f64,
    /// After the ramp, the gait's deviation from the standing pose fades in over this time, s;
    /// on hardware it also fades out over this time when the run stops.
    #[serde(default)]
    pub gait_fade_s: f64,
    /// Hardware: `synergait run` refuses to start (unless `--force`) when a joint's present
    /// position is further than this from both the `[sit]` and the `[stand]` pose, rad.
    #[serde(default = "default_start_error")]
    pub max_start_error_rad: f64,
    /// Hardware: duration of the minimum-jerk move to the `[sit]` pose at the end of a run, s
    /// (at least [`MIN_MOVE_S`]; longer when a joint has far to go).
    #[serde(default = "default_sit_s")]
    pub sit_s: f64,
}

/// Largest `safety.fall_lead_s`, s: the fall criterion may look this far ahead, no further.
pub const MAX_FALL_LEAD_S: f64 = 0.05;

/// Allowed control rates (`rates.control_hz`), Hz: a servo bus cycle cannot be faster than
/// 1 kHz, and below 10 Hz the gait is no longer sampled.
pub const CONTROL_HZ_RANGE: (f64, f64) = (10.0, 1000.0);
/// Allowed physics rates (`rates.physics_hz`), Hz (MuJoCo time steps from 100 ms to 50 µs).
pub const PHYSICS_HZ_RANGE: (f64, f64) = (10.0, 20_000.0);
/// Largest `|scale|` of a `[[joints]]` entry: a channel amplified beyond it is not a gait.
pub const MAX_JOINT_SCALE: f64 = 10.0;

/// The shortest pose move on hardware (the stand-up over `startup.ramp_s`, the sit over
/// `startup.sit_s`), s.
pub const MIN_MOVE_S: f64 = 2.0;

fn default_start_error() -> f64 {
    0.5
}

fn default_sit_s() -> f64 {
    3.0
}

/// Safety limits and policies.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Safety {
    /// Per-joint target speed limit, rad/s.
    pub max_velocity_rad_s: f64,
    /// Fall detection: torso tilt from vertical, rad.
    pub max_tilt_rad: f64,
    /// Consecutive ticks above the tilt limit that count as a fall.
    pub fall_ticks: u32,
    /// How far ahead each tilt reading looks along its rise, s (0, the default: as read; at
    /// most [`MAX_FALL_LEAD_S`]). One control period makes up for the reading's age.
    #[serde(default)]
    pub fall_lead_s: f64,
    /// Safe state after a detected fall (`feedback.fall.enabled`).
    pub on_fall: SafePolicy,
    /// Safe state after a bus fault (a backend that reports a fault of its own has entered its
    /// configured state already; this is commanded for every other error).
    pub on_bus_fault: SafePolicy,
    /// The state a normal end of a run leaves the robot in (see [`FinalState`]).
    pub shutdown: FinalState,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    model: String,
    cpg: Option<String>,
    style: Option<String>,
    scene: String,
    robot: String,
    rates: Rates,
    startup: Startup,
    safety: Safety,
    stand: BTreeMap<String, f64>,
    #[serde(default)]
    sit: BTreeMap<String, f64>,
    limits: BTreeMap<String, crate::config::exact::Exact<2>>,
    #[serde(default)]
    joints: Vec<JointMap>,
    #[serde(default)]
    feedback: super::feedback::FeedbackConfig,
    #[serde(default)]
    behaviour: super::behaviour::BehaviourConfig,
    #[serde(default)]
    schedule: Vec<super::behaviour::ScheduleEvent>,
    #[serde(default)]
    odometry: super::dead_reckoning::OdometryConfig,
}

/// A validated control config.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlConfig {
    /// The file it came from.
    pub path: PathBuf,
    /// Synergy model, resolved.
    pub model: PathBuf,
    /// CPG config, resolved (`None`: built-in defaults).
    pub cpg: Option<PathBuf>,
    /// Style to run (`None`: the model's first style).
    pub style: Option<String>,
    /// MuJoCo scene config, resolved.
    pub scene: PathBuf,
    /// Dynamixel robot config, resolved.
    pub robot: PathBuf,
    /// Rates.
    pub rates: Rates,
    /// Start-up.
    pub startup: Startup,
    /// Safety.
    pub safety: Safety,
    /// Standing pose by robot joint name, rad.
    pub stand: BTreeMap<String, f64>,
    /// Sitting pose by robot joint name, rad (`[sit]`; empty if the file has none): where a
    /// hardware run may start from and where `sit_then_torque_off` ends.
    pub sit: BTreeMap<String, f64>,
    /// Joint limits by robot joint name, rad.
    pub limits: BTreeMap<String, [f64; 2]>,
    /// Channel → joint map.
    pub joints: Vec<JointMap>,
    /// Sensory feedback (`[feedback]`: phase resetting, posture, fall detector).
    pub feedback: super::feedback::FeedbackConfig,
    /// Behaviour (`[behaviour]`: heading dynamics).
    pub behaviour: super::behaviour::BehaviourConfig,
    /// Timed style changes and heading goals (`[[schedule]]`), in time order.
    pub schedule: Vec<super::behaviour::ScheduleEvent>,
    /// Where the loop's pose comes from and how it is estimated (`[odometry]`).
    pub odometry: super::dead_reckoning::OdometryConfig,
}

fn resolve(file: &Path, rel: &str) -> PathBuf {
    let p = Path::new(rel);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        file.parent().unwrap_or(Path::new(".")).join(p)
    }
}

impl ControlConfig {
    /// Load and validate a control config.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ControlConfigError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path)
            .map_err(|source| ControlConfigError::Io { path: path.to_path_buf(), source })?;
        Self::parse(&text, path)
    }

    /// Parse TOML `text` as if read from `path`.
    pub fn parse(text: &str, path: &Path) -> Result<Self, ControlConfigError> {
        if let Some((key, reason)) = firmware_bridge::toml_bounds::first_out_of_range(text) {
            return Err(ControlConfigError::Key { path: path.to_path_buf(), key, reason });
        }
        let f: File =
            toml::from_str(text).map_err(|source| ControlConfigError::Toml { path: path.to_path_buf(), source })?;
        let cfg = ControlConfig {
            path: path.to_path_buf(),
            model: resolve(path, &f.model),
            cpg: f.cpg.as_deref().map(|c| resolve(path, c)),
            style: f.style,
            scene: resolve(path, &f.scene),
            robot: resolve(path, &f.robot),
            rates: f.rates,
            startup: f.startup,
            safety: f.safety,
            stand: f.stand,
            sit: f.sit,
            limits: f.limits.into_iter().map(|(j, r)| (j, r.0)).collect(),
            joints: f.joints,
            feedback: f.feedback,
            behaviour: f.behaviour,
            schedule: f.schedule,
            odometry: f.odometry,
        };
        cfg.validate()?;
        Ok(cfg)
    }

    fn key(&self, key: impl Into<String>, reason: impl Into<String>) -> ControlConfigError {
        ControlConfigError::Key { path: self.path.clone(), key: key.into(), reason: reason.into() }
    }

    /// Check ranges and consistency (called by [`ControlConfig::parse`]).
    pub fn validate(&self) -> Result<(), ControlConfigError> {
        let pos = |k: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(self.key(k, format!("must be a positive finite number, got {v}")))
            }
        };
        let nonneg = |k: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(self.key(k, format!("must be a finite number >= 0, got {v}")))
            }
        };
        let within = |k: &str, v: f64, (lo, hi): (f64, f64), unit: &str| {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(self.key(k, format!("expected {lo}..={hi} {unit}, got {v}")))
            }
        };
        within("rates.control_hz", self.rates.control_hz, CONTROL_HZ_RANGE, "Hz")?;
        within("rates.physics_hz", self.rates.physics_hz, PHYSICS_HZ_RANGE, "Hz")?;
        self.substeps()?;
        nonneg("startup.ramp_s", self.startup.ramp_s)?;
        nonneg("startup.gait_fade_s", self.startup.gait_fade_s)?;
        pos("startup.max_start_error_rad", self.startup.max_start_error_rad)?;
        nonneg("startup.sit_s", self.startup.sit_s)?;
        pos("safety.max_velocity_rad_s", self.safety.max_velocity_rad_s)?;
        pos("safety.max_tilt_rad", self.safety.max_tilt_rad)?;
        if self.safety.fall_ticks == 0 {
            return Err(self.key("safety.fall_ticks", "must be at least 1"));
        }
        let lead = self.safety.fall_lead_s;
        if !(lead.is_finite() && (0.0..=MAX_FALL_LEAD_S).contains(&lead)) {
            return Err(self.key("safety.fall_lead_s", format!("expected 0 to {MAX_FALL_LEAD_S} s, found {lead}")));
        }
        // The limits first: an inverted range is the limit's fault, not the standing pose's.
        for (j, &[lo, hi]) in &self.limits {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(
                    self.key(format!("limits.{j}"), format!("expected [min, max] with min <= max, got [{lo}, {hi}]"))
                );
            }
            if !self.stand.contains_key(j) {
                return Err(self.key(format!("stand.{j}"), "missing: every joint in [limits] needs a standing pose"));
            }
        }
        for (j, &q) in &self.stand {
            if !q.is_finite() {
                return Err(self.key(format!("stand.{j}"), "must be finite"));
            }
            let Some(&[lo, hi]) = self.limits.get(j) else {
                return Err(self.key(format!("limits.{j}"), "missing: every joint in [stand] needs limits"));
            };
            if !(q >= lo && q <= hi) {
                return Err(self.key(format!("stand.{j}"), format!("{q} rad is outside limits [{lo}, {hi}]")));
            }
        }
        self.validate_sit()?;
        self.feedback.validate().map_err(|(k, r)| self.key(k, r))?;
        self.behaviour.validate(&self.schedule).map_err(|(k, r)| self.key(k, r))?;
        self.odometry.validate().map_err(|(k, r)| self.key(k, r))?;
        for (i, m) in self.joints.iter().enumerate() {
            within(&format!("joints[{i}].scale"), m.scale, (-MAX_JOINT_SCALE, MAX_JOINT_SCALE), "(dimensionless)")?;
            within(&format!("joints[{i}].offset"), m.offset, (-PI, PI), "rad")?;
            if !self.stand.contains_key(&m.robot) {
                return Err(self.key(format!("joints[{i}].robot"), format!("joint '{}' is not in [stand]", m.robot)));
            }
            if self.joints[..i].iter().any(|n| n.robot == m.robot) {
                return Err(self.key(format!("joints[{i}].robot"), format!("joint '{}' is mapped twice", m.robot)));
            }
        }
        Ok(())
    }

    /// `[sit]`, if given: finite, one entry per joint of `[stand]`. (Inside the limits is
    /// checked where the robot sits down, [`ControlConfig::sit_outside_limits`]: a live edit
    /// of `[limits]` may tighten them around the walk.)
    fn validate_sit(&self) -> Result<(), ControlConfigError> {
        if self.sit.is_empty() {
            return Ok(());
        }
        for (j, &q) in &self.sit {
            if !self.stand.contains_key(j) {
                return Err(self.key(format!("sit.{j}"), "not a joint of [stand]"));
            }
            if !q.is_finite() {
                return Err(self.key(format!("sit.{j}"), format!("{q} rad: expected a finite angle")));
            }
        }
        if let Some(j) = self.stand.keys().find(|j| !self.sit.contains_key(*j)) {
            return Err(self.key(format!("sit.{j}"), "missing: [sit] needs every joint of [stand]"));
        }
        Ok(())
    }

    /// The first `[sit]` entry outside its `[limits]` (the safety filter would clamp it), as the
    /// error naming it.
    pub fn sit_outside_limits(&self) -> Option<ControlConfigError> {
        self.sit.iter().find_map(|(j, &q)| {
            let &[lo, hi] = self.limits.get(j)?;
            (q < lo || q > hi).then(|| self.key(format!("sit.{j}"), format!("{q} rad is outside limits [{lo}, {hi}]")))
        })
    }

    /// Control period, s.
    pub fn control_dt(&self) -> f64 {
        1.0 / self.rates.control_hz
    }

    /// Physics steps per control tick (`physics_hz / control_hz`, a whole number ≥ 1).
    pub fn substeps(&self) -> Result<usize, ControlConfigError> {
        let r = self.rates.physics_hz / self.rates.control_hz;
        let n = r.round();
        if n < 1.0 || (r - n).abs() > 1e-9 * r.max(1.0) {
            return Err(self.key(
                "rates.physics_hz",
                format!("must be a whole multiple (>= 1) of rates.control_hz, ratio is {r}"),
            ));
        }
        Ok(n as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped() -> (String, PathBuf) {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(DEFAULT_PATH);
        (std::fs::read_to_string(&p).unwrap(), p)
    }

    #[test]
    fn the_shipped_config_has_a_sit_pose_and_the_final_state() {
        let (text, p) = shipped();
        let c = ControlConfig::parse(&text, &p).unwrap();
        assert_eq!(c.sit.len(), c.stand.len());
        assert_eq!(c.safety.shutdown, FinalState::SitThenTorqueOff);
        assert_eq!((c.safety.shutdown.policy(), c.safety.shutdown.sits()), (SafePolicy::TorqueOff, true));
        assert!(c.sit_outside_limits().is_none());
        assert!(c.startup.max_start_error_rad > 0.0 && c.startup.sit_s >= MIN_MOVE_S);
    }

    #[test]
    fn sit_pose_errors_name_the_key() {
        let (text, p) = shipped();
        let e = ControlConfig::parse(&text.replace("r_knee = -1.4\n", ""), &p).unwrap_err().to_string();
        assert!(e.contains("`sit.r_knee`") && e.contains("missing"), "{e}");
        let e = ControlConfig::parse(&text.replace("r_knee = -1.4\n", "r_knee = -1.4\nr_toe = 0.1\n"), &p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`sit.r_toe`"), "{e}");
        let c = ControlConfig::parse(&text.replace("r_knee = -1.4\n", "r_knee = -2.3\n"), &p).unwrap();
        let e = c.sit_outside_limits().unwrap().to_string();
        assert!(e.contains("`sit.r_knee`") && e.contains("outside limits"), "{e}");
        let e = ControlConfig::parse(&text.replace("shutdown = \"sit_then_torque_off\"", "shutdown = \"sit\""), &p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("sit_then_torque_off") && e.contains("hold"), "{e}");
        let e = ControlConfig::parse(&text.replace("max_start_error_rad = 0.5", "max_start_error_rad = 0"), &p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`startup.max_start_error_rad`"), "{e}");
    }

    #[test]
    fn out_of_range_values_are_refused_naming_the_key() {
        let (text, p) = shipped();
        let err = |from: &str, to: &str| {
            assert!(text.contains(from), "{from}");
            ControlConfig::parse(&text.replacen(from, to, 1), &p).unwrap_err().to_string()
        };
        let e = err("control_hz = 125.0", "control_hz = 1e9");
        assert!(e.contains("`rates.control_hz`") && e.contains("10..=1000 Hz"), "{e}");
        let e = err("physics_hz = 500.0", "physics_hz = 1e9");
        assert!(e.contains("`rates.physics_hz`"), "{e}");
        let e = err("scale = 1.0", "scale = 1e6");
        assert!(e.contains("`joints[0].scale`"), "{e}");
        let e = err("r_knee = [-2.199114857512855, 0.3141592653589793]", "r_knee = [-1.6, 0.0, 1.0]");
        assert!(e.contains("expected an array of exactly 2 numbers, found 3"), "{e}");
        // An inverted range blames the limit, not the standing pose inside it.
        let e = err(
            "r_knee = [-2.199114857512855, 0.3141592653589793]",
            "r_knee = [0.3141592653589793, -2.199114857512855]",
        );
        assert!(e.contains("`limits.r_knee`") && e.contains("min <= max"), "{e}");
        let e = err("fall_lead_s = 0.008", "fall_lead_s = 0.5");
        assert!(e.contains("`safety.fall_lead_s`") && e.contains("0 to 0.05 s"), "{e}");
        let e = err("fall_lead_s = 0.008", "fall_lead_s = -0.01");
        assert!(e.contains("`safety.fall_lead_s`"), "{e}");
        // Absent, the criterion takes the tilt as read.
        let c = ControlConfig::parse(&text.replacen("fall_lead_s = 0.008", "", 1), &p).unwrap();
        assert_eq!(c.safety.fall_lead_s, 0.0);
    }
}
