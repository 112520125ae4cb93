//! The robot's servo bus, chosen from its config file: one loader for `config/robots/*.toml`
//! ([`RobotBackendConfig`]) that recognises the Dynamixel form (a `[bus]` table and `[[joint]]`
//! entries, e.g. `op3-dynamixel.toml`) and the MIT-mode CAN form (a `[can]` table, `[models]` and
//! `[[actuator]]` entries, e.g. `mit-can-example.toml`), and one [`open`] that opens and starts
//! the right backend behind `Box<dyn ServoBus + Send>`.
//!
//! Units: radians and seconds, as everywhere on the [`ServoBus`] side.

use std::path::{Path, PathBuf};

use crate::bus::{BusError, DeviceInfo, ServoBus};
use crate::can::config::CanRobotConfig;
use crate::can::transport::{CanTransport, SocketCanTransport};
use crate::can::MitCanBus;
use crate::config::{ConfigError, RobotConfig};
use crate::dynamixel::DynamixelBus;

/// A robot config file of either backend.
#[derive(Debug, Clone, PartialEq)]
pub enum RobotBackendConfig {
    /// Dynamixel Protocol 2.0 servos on a serial port (`[bus]`, `[[joint]]`).
    Dynamixel(RobotConfig),
    /// MIT-mode actuators on a SocketCAN interface (`[can]`, `[models]`, `[[actuator]]`).
    Can(CanRobotConfig),
}

impl RobotBackendConfig {
    /// Read a robot config file and validate it as the backend its tables name.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io { path: path.into(), source })?;
        Self::parse(&text, path)
    }

    /// Parse TOML text (`path` is only used in messages): a `[bus]` table means Dynamixel, a
    /// `[can]` table MIT-mode CAN; a file with both or neither is refused naming the field.
    pub fn parse(text: &str, path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let path = path.as_ref();
        let table: toml::Table =
            toml::from_str(text).map_err(|e| ConfigError::Parse { path: path.into(), message: e.to_string() })?;
        let invalid = |field: &str, message: &str| ConfigError::Invalid {
            path: path.into(),
            field: field.into(),
            message: message.into(),
        };
        match (table.contains_key("bus"), table.contains_key("can")) {
            (true, false) => RobotConfig::parse(text, path).map(Self::Dynamixel),
            (false, true) => CanRobotConfig::parse(text, path).map(Self::Can),
            (true, true) => Err(invalid(
                "can",
                "a robot file describes one bus: either [bus] (Dynamixel servos) or [can] (MIT-mode CAN actuators), not both",
            )),
            (false, false) => Err(invalid(
                "bus",
                "missing: expected a [bus] table (Dynamixel servos, with [[joint]] entries) or a [can] table \
                 (MIT-mode CAN actuators, with [models] and [[actuator]] entries)",
            )),
        }
    }

    /// The file this was read from.
    pub fn source(&self) -> &Path {
        match self {
            Self::Dynamixel(c) => &c.source,
            Self::Can(c) => &c.source,
        }
    }

    /// The robot's name (field `name`).
    pub fn name(&self) -> &str {
        match self {
            Self::Dynamixel(c) => &c.name,
            Self::Can(c) => &c.name,
        }
    }

    /// Joint names in bus order.
    pub fn joint_names(&self) -> Vec<String> {
        match self {
            Self::Dynamixel(c) => c.joint.iter().map(|j| j.name.clone()).collect(),
            Self::Can(c) => c.actuator.iter().map(|a| a.name.clone()).collect(),
        }
    }

    /// Control period, seconds (`bus.control_period_s` or `can.control_period_s`).
    pub fn control_period_s(&self) -> f64 {
        match self {
            Self::Dynamixel(c) => c.bus.control_period_s,
            Self::Can(c) => c.can.control_period_s,
        }
    }

    /// Set the control period, seconds (e.g. to the control loop's rate; the ramp is counted in
    /// cycles of it). Refused unless finite and positive, and on Dynamixel unless two periods fit
    /// in the servos' Bus Watchdog (`bus.bus_watchdog_s`; see [`crate::config::watchdog_problem`]).
    pub fn set_control_period_s(&mut self, period_s: f64) -> Result<(), ConfigError> {
        if !(period_s > 0.0 && period_s.is_finite()) {
            let field = match self {
                Self::Dynamixel(_) => "bus.control_period_s",
                Self::Can(_) => "can.control_period_s",
            };
            return Err(ConfigError::Invalid {
                path: self.source().into(),
                field: field.into(),
                message: format!("must be a positive number of seconds, got {period_s}"),
            });
        }
        if let Self::Dynamixel(c) = self {
            if let Some(m) = c.watchdog_problem(period_s) {
                return Err(ConfigError::Invalid {
                    path: c.source.clone(),
                    field: "bus.bus_watchdog_s".into(),
                    message: m,
                });
            }
        }
        match self {
            Self::Dynamixel(c) => c.bus.control_period_s = period_s,
            Self::Can(c) => c.can.control_period_s = period_s,
        }
        Ok(())
    }

    /// The serial port or CAN interface the file names (`bus.port` or `can.interface`).
    pub fn port(&self) -> &str {
        match self {
            Self::Dynamixel(c) => &c.bus.port,
            Self::Can(c) => &c.can.interface,
        }
    }
}

/// A started bus from [`open`], with what start-up found.
pub struct OpenedBus {
    /// The bus, started: torque on, holding the present pose, start-up ramp armed. Dropping it
    /// runs the robot file's shutdown (torque off or hold).
    pub bus: Box<dyn ServoBus + Send>,
    /// The devices that answered at start-up, in joint order.
    pub devices: Vec<DeviceInfo>,
    /// Warnings for the person at the robot (bus budget, USB latency timer, measured round trips
    /// that hardly fit, a low battery).
    pub warnings: Vec<String>,
    /// One line for the start-up message, e.g. "20 Dynamixel servos and the OpenCR (ID 200) on
    /// /dev/ttyUSB0 at 2000000 baud, Fast Sync Read + OpenCR Read, 3.475 ms wire time per 8.0 ms
    /// cycle; servo read round trip p50 2.9 ms, p99 3.1 ms, deadline 5.1 ms; OpenCR read …".
    pub description: String,
}

impl std::fmt::Debug for OpenedBus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OpenedBus")
            .field("devices", &self.devices)
            .field("warnings", &self.warnings)
            .field("description", &self.description)
            .finish_non_exhaustive()
    }
}

/// Why [`open`] failed; every variant names the robot file.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    /// The CAN interface does not exist or cannot be opened.
    #[error(
        "{}: cannot open CAN interface '{interface}' ({origin}): {source}; bring it up first \
         (`ip link set {interface} up type can bitrate 1000000`, or a virtual one with \
         `ip link add dev vcan0 type vcan && ip link set up vcan0`) or pass another interface",
        robot.display()
    )]
    CanInterface {
        /// The robot file.
        robot: PathBuf,
        /// The interface tried.
        interface: String,
        /// Where the name came from: the field `can.interface` or the override.
        origin: &'static str,
        /// The OS error.
        source: std::io::Error,
    },
    /// Opening or starting the bus failed.
    #[error("{}: {stage} on {port}: {source}", robot.display())]
    Bus {
        /// The robot file.
        robot: PathBuf,
        /// The serial port or CAN interface.
        port: String,
        /// "opening the bus" or "starting the bus".
        stage: &'static str,
        /// What went wrong.
        source: BusError,
    },
}

/// Open and start the bus `robot` describes: the serial port or CAN interface of the file, or
/// `port` instead when given (e.g. an emulator's pty). Start-up checks the devices, holds the
/// present pose with torque on and arms the start-up ramp, so the first targets are approached
/// smoothly. The bus implements the [`ServoBus`] contract; drop it to run the file's shutdown.
pub fn open(robot: RobotBackendConfig, port: Option<&str>) -> Result<OpenedBus, OpenError> {
    match robot {
        RobotBackendConfig::Dynamixel(cfg) => open_dynamixel(cfg, port),
        RobotBackendConfig::Can(cfg) => open_can(cfg, port),
    }
}

fn open_dynamixel(cfg: RobotConfig, port: Option<&str>) -> Result<OpenedBus, OpenError> {
    let port = port.map_or_else(|| cfg.bus.port.clone(), str::to_string);
    let robot = cfg.source.clone();
    let (baud, period_s) = (cfg.bus.baud, cfg.bus.control_period_s);
    let fail = |stage, source| OpenError::Bus { robot: robot.clone(), port: port.clone(), stage, source };
    let mut bus = DynamixelBus::open_port(cfg, &port).map_err(|e| fail("opening the bus", e))?;
    let wire_s = bus.open_report().wire_time_s;
    let devices = bus.start().map_err(|e| fail("starting the bus", e))?;
    let warnings = bus.open_report().warnings.clone();
    let read = if ServoBus::health(&bus).fast_sync_read { "Fast Sync Read" } else { "Sync Read" };
    let (board, board_read) = match bus.board_info() {
        Some(d) => (format!(" and the OpenCR (ID {})", d.id), " + OpenCR Read"),
        None => (String::new(), ""),
    };
    let timing =
        bus.reply_timing().map_or_else(|| "; fixed reply deadlines".to_string(), |t| format!("; {}", t.summary()));
    let description = format!(
        "{} Dynamixel servos{board} on {port} at {baud} baud, {read}{board_read}, {:.3} ms wire time per {:.1} ms cycle{timing}",
        devices.len(),
        wire_s * 1e3,
        period_s * 1e3
    );
    Ok(OpenedBus { bus: Box::new(bus), devices, warnings, description })
}

fn open_can(cfg: CanRobotConfig, port: Option<&str>) -> Result<OpenedBus, OpenError> {
    let (interface, origin) = match port {
        Some(p) => (p.to_string(), "the interface override"),
        None => (cfg.can.interface.clone(), "field can.interface"),
    };
    let robot = cfg.source.clone();
    let link = SocketCanTransport::open(&interface).map_err(|source| OpenError::CanInterface {
        robot: robot.clone(),
        interface: interface.clone(),
        origin,
        source,
    })?;
    open_can_on(cfg, link, &interface)
}

/// Starts the MIT-mode CAN robot `cfg` on the transport `link`, which reaches `interface`: what
/// [`open`] does once the SocketCAN interface is open, for any [`CanTransport`] (e.g. the
/// in-memory bus of emulated actuators, [`crate::can::transport::MemoryBus`]).
pub fn open_can_on<T: CanTransport + Send + 'static>(
    mut cfg: CanRobotConfig,
    link: T,
    interface: &str,
) -> Result<OpenedBus, OpenError> {
    let robot = cfg.source.clone();
    cfg.can.interface = interface.to_string();
    let (n, period_s) = (cfg.actuator.len(), cfg.can.control_period_s);
    let mut bus = MitCanBus::new(cfg, link);
    let devices = bus.start().map_err(|source| OpenError::Bus {
        robot,
        port: interface.to_string(),
        stage: "starting the bus",
        source,
    })?;
    let description = format!("{n} MIT-mode CAN actuators on {interface}, {:.1} ms cycle", period_s * 1e3);
    Ok(OpenedBus { bus: Box::new(bus), devices, warnings: Vec::new(), description })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/robots").join(name)
    }

    #[test]
    fn both_shipped_robot_files_load_as_their_backend() {
        let d = RobotBackendConfig::load(shipped("op3-dynamixel.toml")).unwrap();
        assert!(matches!(&d, RobotBackendConfig::Dynamixel(c) if c.joint.len() == 20));
        assert_eq!(d.port(), "/dev/ttyUSB0");
        assert_eq!(d.joint_names()[6], "r_hip_yaw");
        let c = RobotBackendConfig::load(shipped("mit-can-example.toml")).unwrap();
        assert!(matches!(&c, RobotBackendConfig::Can(c) if c.actuator.len() == 6));
        assert_eq!((c.name(), c.port(), c.control_period_s()), ("mit_can_example", "can0", 0.002));
        assert!(c.source().ends_with("mit-can-example.toml"));
    }

    #[test]
    fn a_file_of_neither_or_both_forms_is_refused_naming_the_field() {
        let e = RobotBackendConfig::parse("name = \"x\"\n", "r.toml").unwrap_err().to_string();
        assert!(e.contains("r.toml") && e.contains("`bus`") && e.contains("[can]"), "{e}");
        let e = RobotBackendConfig::parse("name = \"x\"\n[bus]\n[can]\n", "r.toml").unwrap_err().to_string();
        assert!(e.contains("r.toml") && e.contains("`can`") && e.contains("not both"), "{e}");
        let e = RobotBackendConfig::parse("name = ", "r.toml").unwrap_err().to_string();
        assert!(e.contains("r.toml"), "{e}");
    }

    #[test]
    fn backend_errors_still_name_the_file_and_field() {
        let text = std::fs::read_to_string(shipped("mit-can-example.toml")).unwrap();
        let bad = text.replacen("kp = 30.0", "kp = 30.0\nkq = 1.0", 1);
        let e = RobotBackendConfig::parse(&bad, "can.toml").unwrap_err().to_string();
        assert!(e.contains("can.toml") && e.contains("kq"), "{e}");
        let text = std::fs::read_to_string(shipped("op3-dynamixel.toml")).unwrap();
        let bad = text.replacen("id = 3", "id = 0", 1);
        let e = RobotBackendConfig::parse(&bad, "dxl.toml").unwrap_err().to_string();
        assert!(e.contains("dxl.toml") && e.contains("joint[2].id"), "{e}");
    }

    #[test]
    fn control_period_override_is_checked() {
        let mut c = RobotBackendConfig::load(shipped("mit-can-example.toml")).unwrap();
        c.set_control_period_s(0.004).unwrap();
        assert_eq!(c.control_period_s(), 0.004);
        let e = c.set_control_period_s(f64::NAN).unwrap_err().to_string();
        assert!(e.contains("can.control_period_s") && e.contains("mit-can-example.toml"), "{e}");
    }

    #[test]
    fn a_period_the_bus_watchdog_would_trip_on_is_refused() {
        let mut d = RobotBackendConfig::load(shipped("op3-dynamixel.toml")).unwrap();
        d.set_control_period_s(0.05).expect("two 50 ms cycles fit the shipped 100 ms watchdog");
        let e = d.set_control_period_s(0.2).unwrap_err().to_string();
        assert!(
            e.contains("op3-dynamixel.toml")
                && e.contains("bus.bus_watchdog_s")
                && e.contains("0.2000 s (5.00 Hz)")
                && e.contains("0.1 s")
                && e.contains("at least 20.00 Hz"),
            "{e}"
        );
        assert_eq!(d.control_period_s(), 0.05, "kept");
    }

    #[test]
    fn a_can_direction_other_than_plus_or_minus_one_is_refused_with_its_value() {
        let text = std::fs::read_to_string(shipped("mit-can-example.toml")).unwrap();
        let bad = text.replacen("direction = -1", "direction = 0.5", 1);
        let e = RobotBackendConfig::parse(&bad, "can.toml").unwrap_err().to_string();
        assert!(
            e.contains("can.toml") && e.contains("].direction") && e.contains("0.5") && e.contains("expected 1 or -1"),
            "{e}"
        );
    }
}
