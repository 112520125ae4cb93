//! Config of a MIT-mode CAN robot (see `config/robots/mit-can-example.toml`). Radians, seconds.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::mit::MitRanges;
use crate::config::{ConfigError, SafeState};

/// Bus-wide settings.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CanBusConfig {
    /// SocketCAN interface, e.g. `can0`.
    #[serde(default = "default_iface")]
    pub interface: String,
    /// Control period, s.
    pub control_period_s: f64,
    /// Time allowed for all replies of a cycle, s.
    #[serde(default = "default_reply")]
    pub reply_timeout_s: f64,
    /// Position gain sent with every command, N·m/rad.
    pub kp: f64,
    /// Damping gain sent with every command, N·m·s/rad.
    pub kd: f64,
    /// Start-up ramp from the present pose to the first targets, s.
    #[serde(default = "default_ramp")]
    pub ramp_time_s: f64,
    /// An actuator silent this many consecutive cycles is a fault.
    #[serde(default = "default_silent")]
    pub silent_cycles: u32,
    /// State entered on a fault (hold = stiff at the last position; torque_off = exit motor mode).
    #[serde(default = "default_safe")]
    pub safe_state: SafeState,
    /// State left at exit.
    #[serde(default = "default_shutdown")]
    pub shutdown: SafeState,
}

fn default_iface() -> String {
    "can0".into()
}
fn default_reply() -> f64 {
    0.001
}
fn default_ramp() -> f64 {
    1.0
}
fn default_silent() -> u32 {
    3
}
fn default_safe() -> SafeState {
    SafeState::Hold
}
fn default_shutdown() -> SafeState {
    SafeState::TorqueOff
}

/// One actuator.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorConfig {
    /// Joint name.
    pub name: String,
    /// CAN ID (1..=0x7FF, and it must fit the reply's one ID byte: 1..=255).
    pub id: u8,
    /// Key into `[models]`.
    pub model: String,
    /// +1 / -1: joint = direction × (motor − zero_offset).
    #[serde(default = "one")]
    pub direction: f64,
    /// Motor angle (rad) at joint zero.
    #[serde(default)]
    pub zero_offset: f64,
    /// Joint limits, rad.
    pub min: f64,
    /// Joint limits, rad.
    pub max: f64,
}

fn one() -> f64 {
    1.0
}

/// The whole file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CanRobotConfig {
    /// Robot name.
    pub name: String,
    /// Bus settings.
    pub can: CanBusConfig,
    /// Per-model fixed-point ranges.
    pub models: BTreeMap<String, MitRanges>,
    /// Actuators in joint-index order.
    pub actuator: Vec<ActuatorConfig>,
    /// The file it was read from.
    #[serde(skip)]
    pub source: PathBuf,
}

impl CanRobotConfig {
    /// Read and validate.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io { path: path.into(), source })?;
        Self::parse(&text, path)
    }

    /// Parse and validate TOML; `path` is for messages.
    pub fn parse(text: &str, path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let path = path.as_ref();
        if let Some((field, message)) = crate::toml_bounds::first_out_of_range(text) {
            return Err(ConfigError::Invalid { path: path.into(), field, message });
        }
        let mut c: CanRobotConfig =
            toml::from_str(text).map_err(|e| ConfigError::Parse { path: path.into(), message: e.to_string() })?;
        c.source = path.into();
        let bad = |field: String, message: String| ConfigError::Invalid { path: path.into(), field, message };
        if !(c.can.control_period_s > 0.0 && c.can.control_period_s.is_finite()) {
            return Err(bad("can.control_period_s".into(), "must be > 0 s".into()));
        }
        if !(c.can.reply_timeout_s > 0.0 && c.can.reply_timeout_s.is_finite()) {
            return Err(bad("can.reply_timeout_s".into(), "must be > 0 s".into()));
        }
        if c.can.silent_cycles == 0 {
            return Err(bad("can.silent_cycles".into(), "must be ≥ 1".into()));
        }
        for (k, m) in &c.models {
            if let Some((lo, a, hi, b)) = m.first_invalid() {
                return Err(bad(
                    format!("models.{k}"),
                    format!("`{lo}` = {a}, `{hi}` = {b}: every range needs finite min < max"),
                ));
            }
        }
        if c.actuator.is_empty() {
            return Err(bad("actuator".into(), "at least one actuator is required".into()));
        }
        for (i, a) in c.actuator.iter().enumerate() {
            let Some(m) = c.models.get(&a.model) else {
                return Err(bad(format!("actuator[{i}].model"), format!("no [models.{}] table", a.model)));
            };
            if !(c.can.kp >= m.kp_min && c.can.kp <= m.kp_max && c.can.kd >= m.kd_min && c.can.kd <= m.kd_max) {
                return Err(bad("can.kp".into(), format!("kp/kd outside the ranges of model {}", a.model)));
            }
            if a.id == 0 {
                return Err(bad(format!("actuator[{i}].id"), "0 is not a valid actuator ID".into()));
            }
            if a.direction != 1.0 && a.direction != -1.0 {
                return Err(bad(
                    format!("actuator[{i}].direction"),
                    format!("{} (actuator '{}'): expected 1 or -1 (the sign of the motor angle)", a.direction, a.name),
                ));
            }
            if !(a.min.is_finite() && a.max.is_finite() && a.min < a.max) {
                return Err(bad(format!("actuator[{i}].min"), "limits must be finite with min < max".into()));
            }
            if c.actuator[..i].iter().any(|o| o.id == a.id) {
                return Err(bad(format!("actuator[{i}].id"), format!("ID {} used twice", a.id)));
            }
        }
        Ok(c)
    }

    /// Ranges of actuator `i` (validated to exist).
    pub fn ranges(&self, i: usize) -> MitRanges {
        self.models.get(&self.actuator[i].model).copied().unwrap_or(MitRanges::AK80_6)
    }
}
