//! The robot's servo map and bus settings, read from TOML (see `config/robots/op3-dynamixel.toml`).
//!
//! Units: radians for every angle and limit, seconds for every time, bits/s for the baud rate.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::dynamixel::control_table as ct;

/// Errors reading or checking a robot config; each names the file and the field.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read robot config {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is not valid TOML for this schema.
    #[error("robot config {path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message (names the field).
        message: String,
    },
    /// A field has a value the bridge cannot use.
    #[error("robot config {path}: field `{field}`: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// Dotted field path, e.g. `joint[3].id`.
        field: String,
        /// What is wrong.
        message: String,
    },
}

/// A table of joint limits or poses from another file (a control config's `[limits]` or
/// `[stand]`) that does not fit the robot's joint limits; names that file and the key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{path}: key `{key}`: {message}")]
pub struct LimitsError {
    /// The file the table came from.
    pub path: PathBuf,
    /// The dotted key, e.g. `limits.r_knee`.
    pub key: String,
    /// What is wrong and what was expected.
    pub message: String,
}

/// Servo models the bridge knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub enum ServoModel {
    /// ROBOTIS XM430-W350 (Protocol 2.0, model number 1020).
    #[serde(rename = "XM430-W350")]
    Xm430W350,
}

impl ServoModel {
    /// Protocol 2.0 model number.
    pub fn model_number(self) -> u16 {
        match self {
            ServoModel::Xm430W350 => crate::dynamixel::control_table::XM430_W350_MODEL,
        }
    }
}

/// One joint: name ↔ servo, with the mapping from servo angle to joint angle.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointConfig {
    /// Joint name (OP3 convention, e.g. `r_hip_yaw`).
    pub name: String,
    /// Servo ID on the bus (1..=252).
    pub id: u8,
    /// +1 or -1: joint angle = direction × (servo angle − zero_offset).
    #[serde(default = "one")]
    pub direction: f64,
    /// Servo angle (rad, 0 = centre tick 2048) at which the joint angle is zero.
    #[serde(default)]
    pub zero_offset: f64,
    /// Lower joint limit, rad.
    pub min: f64,
    /// Upper joint limit, rad.
    pub max: f64,
    /// Servo model.
    pub model: ServoModel,
}

fn one() -> f64 {
    1.0
}

/// What to do when a servo raises its alert bit (hardware error).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HardwareErrorPolicy {
    /// Torque off every servo (the robot goes limp).
    TorqueOff,
    /// Hold every other servo at its present position (the faulted one is off by itself).
    Hold,
    /// Reboot the faulted servo, re-apply its configuration, torque it on at its present pose, resume.
    RebootAndResume,
}

/// The defined state the robot is put in on a bus fault or at exit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SafeState {
    /// Torque off every servo.
    TorqueOff,
    /// Keep torque on and command the last measured position.
    Hold,
}

/// Whether an infeasible control rate is refused or only warned about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BudgetPolicy {
    /// Refuse to start.
    Refuse,
    /// Print a warning and start.
    Warn,
}

/// How the reply deadline of the per-cycle reads is set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReplyDeadline {
    /// Measured at start-up: the round trip of the cycle's reads (servos, and the sensor board)
    /// over `bus.reply_samples` transfers; deadline = the larger of the 99th percentile and the
    /// wire time, plus `bus.reply_margin_s`. A control rate the measured round trips do not fit
    /// is refused (or warned about, per `bus.budget`).
    Measured,
    /// Wire time plus `bus.reply_margin_s`, nothing measured.
    Fixed,
}

/// Bus and start-up settings.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BusConfig {
    /// Serial device, e.g. `/dev/ttyUSB0` (U2D2) or `/dev/ttyACM0` (OpenCR).
    #[serde(default = "default_port")]
    pub port: String,
    /// Baud rate, bits/s.
    #[serde(default = "default_baud")]
    pub baud: u32,
    /// Control period, seconds (OP3: 0.008).
    #[serde(default = "default_period")]
    pub control_period_s: f64,
    /// Return Delay Time written to every servo, seconds (unit 2 µs on the wire; 0 = reply at once).
    #[serde(default)]
    pub return_delay_s: f64,
    /// Operating mode written to every servo (3 = position, 4 = extended position).
    #[serde(default = "default_mode")]
    pub operating_mode: u8,
    /// Profile velocity, raw units of 0.229 rev/min (0 = unlimited by profile).
    #[serde(default)]
    pub profile_velocity: u32,
    /// Profile acceleration, raw units of 214.577 rev/min² (0 = unlimited).
    #[serde(default)]
    pub profile_acceleration: u32,
    /// Bus watchdog, seconds (multiple of 0.02 s, 0 = off): servos stop if the host goes silent.
    #[serde(default)]
    pub bus_watchdog_s: f64,
    /// Duration of the start-up ramp from the present pose to the first target, seconds.
    #[serde(default = "default_ramp")]
    pub ramp_time_s: f64,
    /// Also read Present Temperature every cycle (reads 21 instead of 10 bytes per servo).
    #[serde(default = "yes")]
    pub read_temperature: bool,
    /// Use Fast Sync Read (one combined reply) instead of Sync Read.
    #[serde(default = "yes")]
    pub fast_sync_read: bool,
    /// Extra time allowed for the per-cycle replies beyond their expected time, seconds: beyond
    /// the measured round trip (`reply_deadline = "measured"`) or beyond the wire time (`"fixed"`).
    #[serde(default = "default_margin")]
    pub reply_margin_s: f64,
    /// How the per-cycle reply deadline is set (measured at start-up, or fixed).
    #[serde(default = "default_deadline")]
    pub reply_deadline: ReplyDeadline,
    /// Transfers timed at start-up to set a measured deadline (10..=1000).
    #[serde(default = "default_samples")]
    pub reply_samples: u32,
    /// Refuse or warn when the bus cannot carry the control rate.
    #[serde(default = "default_budget")]
    pub budget: BudgetPolicy,
    /// Largest share of the control period the bus may be busy (0..1].
    #[serde(default = "default_util")]
    pub max_utilisation: f64,
}

/// Fault handling.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultConfig {
    /// Reaction to a servo's alert bit.
    #[serde(default = "default_hw_policy")]
    pub hardware_error: HardwareErrorPolicy,
    /// A servo that misses this many consecutive cycles is faulted.
    #[serde(default = "default_silent")]
    pub silent_cycles: u32,
    /// State to enter on a servo or bus fault.
    #[serde(default = "default_safe")]
    pub safe_state: SafeState,
    /// State to leave the robot in on exit or Ctrl-C.
    #[serde(default = "default_shutdown")]
    pub shutdown: SafeState,
}

/// The sensor board on the servo bus that also switches the servos' power: the OP3's OpenCR
/// (table `[opencr]`). A robot file without the table has no board (`present = false`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpenCrConfig {
    /// The board is on the bus: start-up switches servo power on through it before looking for
    /// the servos, and every cycle reads its IMU, buttons and voltage. false: no board.
    #[serde(default = "yes")]
    pub present: bool,
    /// Its bus ID (the OP3: 200).
    #[serde(default = "default_opencr_id")]
    pub id: u8,
    /// Writes of servo power on (register 24) tried until one is acknowledged (1..=20).
    #[serde(default = "default_power_attempts")]
    pub power_on_attempts: u32,
    /// Wait after switching servo power on, before the servos are pinged, seconds (0..=5).
    #[serde(default = "default_power_wait")]
    pub power_on_wait_s: f64,
    /// Supply voltage below which the battery counts as low, V (the board's own warning level:
    /// 11.1 V, a 3-cell LiPo's nominal voltage).
    #[serde(default = "default_low_voltage")]
    pub low_voltage_v: f64,
    /// How long the voltage must stay below `low_voltage_v` before the battery counts as low,
    /// seconds (walking draws dips shorter than this).
    #[serde(default = "default_low_voltage_s")]
    pub low_voltage_s: f64,
}

impl OpenCrConfig {
    /// No board on the bus (what a robot file without an `[opencr]` table means).
    pub fn absent() -> Self {
        Self { present: false, ..Self::op3() }
    }

    /// The OP3's OpenCR with the defaults of the `[opencr]` table.
    pub fn op3() -> Self {
        Self {
            present: true,
            id: default_opencr_id(),
            power_on_attempts: default_power_attempts(),
            power_on_wait_s: default_power_wait(),
            low_voltage_v: default_low_voltage(),
            low_voltage_s: default_low_voltage_s(),
        }
    }
}

/// The whole robot config file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// Robot name.
    pub name: String,
    /// Bus settings.
    pub bus: BusConfig,
    /// Fault policy.
    #[serde(default = "FaultConfig::default_value")]
    pub faults: FaultConfig,
    /// The sensor board / servo power switch (absent: no board).
    #[serde(default = "OpenCrConfig::absent")]
    pub opencr: OpenCrConfig,
    /// Joints, in the index order used by [`crate::ServoBus`].
    pub joint: Vec<JointConfig>,
    /// File this was read from (set by [`RobotConfig::load`]).
    #[serde(skip)]
    pub source: PathBuf,
}

fn default_port() -> String {
    "/dev/ttyUSB0".into()
}
fn default_baud() -> u32 {
    2_000_000
}
fn default_period() -> f64 {
    0.008
}
fn default_mode() -> u8 {
    3
}
fn default_ramp() -> f64 {
    2.0
}
fn yes() -> bool {
    true
}
fn default_margin() -> f64 {
    0.003
}
fn default_deadline() -> ReplyDeadline {
    ReplyDeadline::Measured
}
fn default_samples() -> u32 {
    50
}
fn default_opencr_id() -> u8 {
    crate::opencr::ID
}
fn default_power_attempts() -> u32 {
    5
}
fn default_power_wait() -> f64 {
    0.1
}
fn default_low_voltage() -> f64 {
    11.1
}
fn default_low_voltage_s() -> f64 {
    5.0
}
fn default_budget() -> BudgetPolicy {
    BudgetPolicy::Refuse
}
fn default_util() -> f64 {
    0.8
}
fn default_hw_policy() -> HardwareErrorPolicy {
    HardwareErrorPolicy::TorqueOff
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

impl FaultConfig {
    fn default_value() -> Self {
        Self {
            hardware_error: default_hw_policy(),
            silent_cycles: default_silent(),
            safe_state: default_safe(),
            shutdown: default_shutdown(),
        }
    }
}

impl Default for FaultConfig {
    fn default() -> Self {
        Self::default_value()
    }
}

impl RobotConfig {
    /// Read and validate a robot config file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io { path: path.into(), source })?;
        Self::parse(&text, path)
    }

    /// Parse and validate TOML text; `path` is only used in error messages.
    pub fn parse(text: &str, path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let path = path.as_ref();
        if let Some((field, message)) = crate::toml_bounds::first_out_of_range(text) {
            return Err(ConfigError::Invalid { path: path.into(), field, message });
        }
        let mut cfg: RobotConfig =
            toml::from_str(text).map_err(|e| ConfigError::Parse { path: path.into(), message: e.to_string() })?;
        cfg.source = path.into();
        cfg.validate()?;
        Ok(cfg)
    }

    /// The message for a control period the bus watchdog would trip on, if it is one.
    pub fn watchdog_problem(&self, period_s: f64) -> Option<String> {
        watchdog_problem(period_s, self.bus.bus_watchdog_s)
    }

    fn invalid(&self, field: impl Into<String>, message: impl Into<String>) -> ConfigError {
        ConfigError::Invalid { path: self.source.clone(), field: field.into(), message: message.into() }
    }

    /// Check ranges and uniqueness.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.joint.is_empty() {
            return Err(self.invalid("joint", "at least one joint is required"));
        }
        if !(self.bus.control_period_s > 0.0 && self.bus.control_period_s.is_finite()) {
            return Err(self.invalid("bus.control_period_s", "must be a positive number of seconds"));
        }
        if !(0.0..=0.000508).contains(&self.bus.return_delay_s) {
            return Err(self.invalid("bus.return_delay_s", "must be within 0..=0.000508 s (254 × 2 µs)"));
        }
        if !(0.0..=2.54).contains(&self.bus.bus_watchdog_s) {
            return Err(self.invalid("bus.bus_watchdog_s", "must be within 0..=2.54 s (127 × 20 ms)"));
        }
        if let Some(m) = watchdog_problem(self.bus.control_period_s, self.bus.bus_watchdog_s) {
            return Err(self.invalid("bus.control_period_s", m));
        }
        if !(self.bus.ramp_time_s >= 0.0 && self.bus.ramp_time_s.is_finite()) {
            return Err(self.invalid("bus.ramp_time_s", "must be ≥ 0 s"));
        }
        if !(self.bus.max_utilisation > 0.0 && self.bus.max_utilisation <= 1.0) {
            return Err(self.invalid("bus.max_utilisation", "must be in (0, 1]"));
        }
        if !(self.bus.reply_margin_s >= 0.0 && self.bus.reply_margin_s < 1.0) {
            return Err(self.invalid("bus.reply_margin_s", "must be in [0, 1) s"));
        }
        if ![9_600, 57_600, 115_200, 1_000_000, 2_000_000, 3_000_000, 4_000_000, 4_500_000].contains(&self.bus.baud) {
            return Err(
                self.invalid("bus.baud", "not a Dynamixel X baud rate (9600, 57600, 115200, 1M, 2M, 3M, 4M, 4.5M)")
            );
        }
        if ![1, 3, 4, 16].contains(&self.bus.operating_mode) {
            return Err(self.invalid("bus.operating_mode", "this bridge drives position modes only (3 or 4)"));
        }
        if !(10..=1000).contains(&self.bus.reply_samples) {
            return Err(self.invalid("bus.reply_samples", "must be within 10..=1000 transfers"));
        }
        let oc = &self.opencr;
        if oc.present {
            if oc.id == 0 || oc.id > 252 {
                return Err(self.invalid("opencr.id", format!("{} is not a valid bus ID (1..=252)", oc.id)));
            }
            if let Some((i, j)) = self.joint.iter().enumerate().find(|(_, j)| j.id == oc.id) {
                return Err(self.invalid(
                    "opencr.id",
                    format!("ID {} is also joint[{i}] '{}': the board needs its own", oc.id, j.name),
                ));
            }
            if !(1..=20).contains(&oc.power_on_attempts) {
                return Err(self.invalid("opencr.power_on_attempts", "must be within 1..=20"));
            }
            if !(0.0..=5.0).contains(&oc.power_on_wait_s) {
                return Err(self.invalid("opencr.power_on_wait_s", "must be within 0..=5 s"));
            }
            if !(0.0..=25.5).contains(&oc.low_voltage_v) {
                return Err(self.invalid("opencr.low_voltage_v", "must be within 0..=25.5 V (the register's range)"));
            }
            if !(oc.low_voltage_s >= 0.0 && oc.low_voltage_s.is_finite()) {
                return Err(self.invalid("opencr.low_voltage_s", "must be ≥ 0 s"));
            }
        }
        if self.faults.silent_cycles == 0 {
            return Err(self.invalid("faults.silent_cycles", "must be ≥ 1"));
        }
        for (i, j) in self.joint.iter().enumerate() {
            if j.id == 0 || j.id > 252 {
                return Err(
                    self.invalid(format!("joint[{i}].id"), format!("{} is not a valid servo ID (1..=252)", j.id))
                );
            }
            if j.direction != 1.0 && j.direction != -1.0 {
                return Err(self.invalid(
                    format!("joint[{i}].direction"),
                    format!("{} (joint '{}'): expected 1 or -1 (the sign of the servo angle)", j.direction, j.name),
                ));
            }
            if !(j.min.is_finite() && j.max.is_finite() && j.min < j.max) {
                return Err(self.invalid(format!("joint[{i}].min"), "limits must be finite with min < max (radians)"));
            }
            if !j.zero_offset.is_finite() {
                return Err(self.invalid(format!("joint[{i}].zero_offset"), "must be finite (radians)"));
            }
            if self.bus.operating_mode == 3 {
                // Position mode reaches one turn only: ticks 0..=4095, i.e. [-π, π) about the centre.
                let (lo, hi) = (ct::ticks_to_rad(0), ct::ticks_to_rad(4095));
                for (field, q) in [("min", j.min), ("max", j.max)] {
                    let s = j.direction * q + j.zero_offset;
                    if !(lo - 1e-9..=hi + 1e-9).contains(&s) {
                        return Err(self.invalid(
                            format!("joint[{i}].{field}"),
                            format!(
                                "joint '{}': {field} {q} rad with zero_offset {} rad and direction {} is servo \
                                 angle {s:.4} rad, beyond position mode's [{lo:.4}, {hi:.4}] rad (ticks 0..=4095)",
                                j.name, j.zero_offset, j.direction
                            ),
                        ));
                    }
                }
            }
            for (k, o) in self.joint.iter().enumerate().take(i) {
                if o.id == j.id {
                    return Err(self.invalid(
                        format!("joint[{i}].id"),
                        format!("ID {} already used by joint[{k}] '{}'", j.id, o.name),
                    ));
                }
                if o.name == j.name {
                    return Err(
                        self.invalid(format!("joint[{i}].name"), format!("'{}' already used by joint[{k}]", j.name))
                    );
                }
            }
        }
        Ok(())
    }

    /// Servo IDs in joint-index order.
    pub fn ids(&self) -> Vec<u8> {
        self.joint.iter().map(|j| j.id).collect()
    }

    /// The joint called `name`, if any.
    pub fn joint(&self, name: &str) -> Option<&JointConfig> {
        self.joint.iter().find(|j| j.name == name)
    }

    /// The robot's joint limits `[min, max]` (rad, bus frame) by joint name.
    pub fn limits(&self) -> BTreeMap<String, [f64; 2]> {
        self.joint.iter().map(|j| (j.name.clone(), [j.min, j.max])).collect()
    }

    fn names(&self) -> String {
        self.joint.iter().map(|j| j.name.as_str()).collect::<Vec<_>>().join(", ")
    }

    /// Check a table of joint limits `[min, max]` by joint name (rad, bus frame), read from
    /// `path` under the key `table` (a control config's `[limits]`), against this robot's
    /// limits: every robot joint must have an entry, every entry must name a robot joint, and
    /// each range must lie within the robot's (it may narrow a joint, never widen it). The
    /// first offending entry is reported with its key, e.g. `limits.r_knee`.
    pub fn check_limits(
        &self,
        path: &Path,
        table: &str,
        limits: &BTreeMap<String, [f64; 2]>,
    ) -> Result<(), LimitsError> {
        let err =
            |joint: &str, message: String| LimitsError { path: path.into(), key: format!("{table}.{joint}"), message };
        for (name, &[lo, hi]) in limits {
            let Some(j) = self.joint(name) else {
                return Err(err(
                    name,
                    format!("'{name}' is not a joint of robot config {} ({})", self.source.display(), self.names()),
                ));
            };
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(err(name, format!("expected finite [min, max] with min <= max (rad), got [{lo}, {hi}]")));
            }
            if lo < j.min || hi > j.max {
                return Err(err(
                    name,
                    format!(
                        "[{lo}, {hi}] rad reaches outside the robot's limits [{}, {}] rad for '{name}' in {}; a \
                         table may narrow a joint's range, not widen it",
                        j.min,
                        j.max,
                        self.source.display()
                    ),
                ));
            }
        }
        if let Some(j) = self.joint.iter().find(|j| !limits.contains_key(&j.name)) {
            return Err(err(
                &j.name,
                format!(
                    "missing: robot joint '{}' needs limits (the robot's: [{}, {}] rad, {})",
                    j.name,
                    j.min,
                    j.max,
                    self.source.display()
                ),
            ));
        }
        Ok(())
    }

    /// Check a pose by joint name (rad, bus frame), read from `path` under the key `table` (a
    /// control config's `[stand]`): every entry must name a robot joint and lie within its
    /// limits. Joints the pose leaves out are not an error here.
    pub fn check_pose(&self, path: &Path, table: &str, pose: &BTreeMap<String, f64>) -> Result<(), LimitsError> {
        let err =
            |joint: &str, message: String| LimitsError { path: path.into(), key: format!("{table}.{joint}"), message };
        for (name, &q) in pose {
            let Some(j) = self.joint(name) else {
                return Err(err(
                    name,
                    format!("'{name}' is not a joint of robot config {} ({})", self.source.display(), self.names()),
                ));
            };
            if !(q >= j.min && q <= j.max) {
                return Err(err(
                    name,
                    format!(
                        "{q} rad is outside the robot's limits [{}, {}] rad for '{name}' in {}",
                        j.min,
                        j.max,
                        self.source.display()
                    ),
                ));
            }
        }
        Ok(())
    }
}

impl JointConfig {
    /// Joint angle (rad) from a servo angle (rad, 0 at the centre tick).
    pub fn joint_from_servo(&self, servo_rad: f64) -> f64 {
        self.direction * (servo_rad - self.zero_offset)
    }

    /// Servo angle (rad) for a joint angle (rad); the joint angle is clamped to [min, max] first.
    pub fn servo_from_joint(&self, joint_rad: f64) -> f64 {
        let q = if joint_rad.is_nan() { 0.0f64.clamp(self.min, self.max) } else { joint_rad.clamp(self.min, self.max) };
        self.direction * q + self.zero_offset
    }
}

/// Why a control period of `period_s` s does not fit a Bus Watchdog of `watchdog_s` s (0: off):
/// a servo stops (torque off until the watchdog is cleared) when no instruction reaches it within
/// the watchdog time, so every cycle must come at most half of it apart (one lost or late cycle
/// must not trip it). `None` when it fits.
pub fn watchdog_problem(period_s: f64, watchdog_s: f64) -> Option<String> {
    if watchdog_s <= 0.0 || 2.0 * period_s <= watchdog_s {
        return None;
    }
    Some(format!(
        "a control period of {period_s:.4} s ({:.2} Hz) is too slow for the servos' Bus Watchdog of {watchdog_s} s \
         (bus.bus_watchdog_s): they stop when no instruction arrives in time, so two cycles must fit in it; \
         expected a control rate of at least {:.2} Hz (a period of at most {:.4} s, e.g. --rate or rates.control_hz), \
         or a longer bus.bus_watchdog_s (up to 2.54 s; 0 turns it off)",
        1.0 / period_s,
        2.0 / watchdog_s,
        watchdog_s / 2.0
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINI: &str = r#"
name = "mini"
[bus]
port = "/dev/null"
[[joint]]
name = "a"
id = 1
min = -1.0
max = 1.0
model = "XM430-W350"
"#;

    #[test]
    fn defaults_fill_in() {
        let c = RobotConfig::parse(MINI, "mini.toml").unwrap();
        assert_eq!(c.bus.baud, 2_000_000);
        assert_eq!(c.faults.silent_cycles, 3);
        assert_eq!(c.joint[0].direction, 1.0);
    }

    #[test]
    fn errors_name_file_and_field() {
        let bad = MINI.replace("id = 1", "id = 0");
        let e = RobotConfig::parse(&bad, "mini.toml").unwrap_err().to_string();
        assert!(e.contains("mini.toml") && e.contains("joint[0].id"), "{e}");
        let bad = MINI.replace("model = \"XM430-W350\"", "model = \"MX-28\"");
        let e = RobotConfig::parse(&bad, "mini.toml").unwrap_err().to_string();
        assert!(e.contains("mini.toml") && e.contains("model"), "{e}");
    }

    #[test]
    fn a_direction_other_than_plus_or_minus_one_is_refused_with_its_value() {
        for v in ["0.5", "2.0", "0.0", "-1.5"] {
            let bad = MINI.replace("model = \"XM430-W350\"", &format!("model = \"XM430-W350\"\ndirection = {v}"));
            let e = RobotConfig::parse(&bad, "mini.toml").unwrap_err().to_string();
            let shown = v.parse::<f64>().unwrap().to_string();
            assert!(
                e.contains("mini.toml")
                    && e.contains("joint[0].direction")
                    && e.contains(&shown)
                    && e.contains("expected 1 or -1"),
                "{v}: {e}"
            );
        }
        let ok = MINI.replace("model = \"XM430-W350\"", "model = \"XM430-W350\"\ndirection = -1");
        assert_eq!(RobotConfig::parse(&ok, "mini.toml").unwrap().joint[0].direction, -1.0);
    }

    #[test]
    fn a_control_period_the_bus_watchdog_would_trip_on_is_refused_with_both_figures() {
        let slow =
            MINI.replace("port = \"/dev/null\"", "port = \"/dev/null\"\ncontrol_period_s = 0.06\nbus_watchdog_s = 0.1");
        let e = RobotConfig::parse(&slow, "mini.toml").unwrap_err().to_string();
        assert!(
            e.contains("0.0600 s (16.67 Hz)") && e.contains("Bus Watchdog of 0.1 s") && e.contains("at least 20.00 Hz"),
            "{e}"
        );
        let fits = slow.replace("control_period_s = 0.06", "control_period_s = 0.05");
        let c = RobotConfig::parse(&fits, "mini.toml").unwrap();
        assert!(c.watchdog_problem(0.05).is_none() && c.watchdog_problem(0.051).is_some());
        let off = slow.replace("bus_watchdog_s = 0.1", "bus_watchdog_s = 0.0");
        RobotConfig::parse(&off, "mini.toml").expect("watchdog off: any period");
    }

    #[test]
    fn joint_mapping_inverts_and_clamps() {
        let mut c = RobotConfig::parse(MINI, "m").unwrap();
        c.joint[0].direction = -1.0;
        c.joint[0].zero_offset = 0.25;
        let j = &c.joint[0];
        let s = j.servo_from_joint(0.5);
        assert!((j.joint_from_servo(s) - 0.5).abs() < 1e-12);
        assert!((j.joint_from_servo(j.servo_from_joint(5.0)) - 1.0).abs() < 1e-12);
        assert!((j.joint_from_servo(j.servo_from_joint(f64::NAN))).abs() < 1e-12);
    }

    #[test]
    fn limits_beyond_the_servo_turn_are_refused() {
        let bad = MINI.replace("max = 1.0", "max = 3.0").replace("[[joint]]", "[[joint]]\nzero_offset = 0.2");
        let e = RobotConfig::parse(&bad, "mini.toml").unwrap_err().to_string();
        assert!(e.contains("mini.toml") && e.contains("joint[0].max") && e.contains("ticks 0..=4095"), "{e}");
        // Extended position mode is multi-turn: no such bound.
        let ext = bad.replace("port = \"/dev/null\"", "port = \"/dev/null\"\noperating_mode = 4");
        RobotConfig::parse(&ext, "mini.toml").unwrap();
    }

    #[test]
    fn limit_tables_may_narrow_but_not_widen() {
        let c = RobotConfig::parse(MINI, "mini.toml").unwrap();
        let p = Path::new("control.toml");
        let ok: BTreeMap<String, [f64; 2]> = [("a".to_string(), [-0.5, 1.0])].into();
        c.check_limits(p, "limits", &ok).unwrap();
        let wide: BTreeMap<String, [f64; 2]> = [("a".to_string(), [-1.5, 1.0])].into();
        let e = c.check_limits(p, "limits", &wide).unwrap_err();
        assert_eq!(e.key, "limits.a");
        let s = e.to_string();
        assert!(s.contains("control.toml") && s.contains("[-1.5, 1]") && s.contains("mini.toml"), "{s}");
        let unknown: BTreeMap<String, [f64; 2]> =
            [("a".to_string(), [-1.0, 1.0]), ("z".to_string(), [0.0, 0.1])].into();
        assert_eq!(c.check_limits(p, "limits", &unknown).unwrap_err().key, "limits.z");
        let e = c.check_limits(p, "limits", &BTreeMap::new()).unwrap_err();
        assert!(e.key == "limits.a" && e.message.contains("missing"), "{e}");
        let inverted: BTreeMap<String, [f64; 2]> = [("a".to_string(), [0.5, 0.1])].into();
        assert!(c.check_limits(p, "limits", &inverted).unwrap_err().message.contains("min <= max"));
        let stand: BTreeMap<String, f64> = [("a".to_string(), 1.2)].into();
        let e = c.check_pose(p, "stand", &stand).unwrap_err();
        assert!(e.key == "stand.a" && e.message.contains("outside"), "{e}");
        c.check_pose(p, "stand", &[("a".to_string(), 0.9)].into()).unwrap();
    }

    #[test]
    fn no_opencr_table_means_no_board_and_the_table_is_checked() {
        let c = RobotConfig::parse(MINI, "mini.toml").unwrap();
        assert!(!c.opencr.present);
        let with = format!("{MINI}\n[opencr]\n");
        let c = RobotConfig::parse(&with, "mini.toml").unwrap();
        assert_eq!(c.opencr, OpenCrConfig::op3());
        assert_eq!((c.opencr.id, c.opencr.power_on_attempts, c.opencr.low_voltage_v), (200, 5, 11.1));
        let e = RobotConfig::parse(&format!("{MINI}\n[opencr]\nid = 1\n"), "mini.toml").unwrap_err().to_string();
        assert!(e.contains("mini.toml") && e.contains("opencr.id") && e.contains("joint[0]"), "{e}");
        let e = RobotConfig::parse(&format!("{MINI}\n[opencr]\npower = 1\n"), "mini.toml").unwrap_err().to_string();
        assert!(e.contains("mini.toml") && e.contains("power"), "{e}");
        let e = RobotConfig::parse(&format!("{MINI}\n[opencr]\npower_on_attempts = 0\n"), "m.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("opencr.power_on_attempts"), "{e}");
        // Absent board: its other fields are not checked.
        assert!(RobotConfig::parse(&format!("{MINI}\n[opencr]\npresent = false\nid = 1\n"), "m.toml").is_ok());
    }

    #[test]
    fn shipped_op3_config_is_valid() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/robots/op3-dynamixel.toml");
        let c = RobotConfig::load(path).unwrap();
        assert_eq!(c.joint.len(), 20);
        assert_eq!(c.ids(), (1..=20).collect::<Vec<u8>>());
        assert_eq!(c.joint[6].name, "r_hip_yaw");
        assert_eq!(c.bus.baud, 2_000_000);
        assert_eq!(c.opencr, OpenCrConfig::op3());
        assert_eq!(c.bus.reply_deadline, ReplyDeadline::Measured);
    }
}
