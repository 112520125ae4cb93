//! Servo buses for synergait.
//!
//! The control loop talks to every backend through the [`bus::ServoBus`] trait: joint targets in
//! (radians), joint states out (radians, rad/s, N·m or A, °C). Ticks and protocol units exist only
//! inside the individual backends. The trait's documentation is the contract every backend keeps
//! (wrong lengths, non-finite targets, faults); finding devices is the separate
//! [`bus::Discover`] trait.
//!
//! - [`robot`]: one loader for `config/robots/*.toml` of either backend and [`robot::open`], which
//!   opens and starts the right one.
//! - [`dynamixel`]: ROBOTIS Protocol 2.0 over a serial port (`dynamixel2` + `serial2`), with Fast
//!   Sync Read, fault policies and the bus budget.
//! - [`can`]: MIT-mode CAN actuators over SocketCAN (or an in-memory bus of emulated ones).
//! - [`supervise`]: the start-up ramp and the silent-servo watch both hardware backends share.
//! - [`emulator`]: a chain of emulated XM430-W350 servos on a pseudo-terminal.
//! - [`config`]: the Dynamixel joint map and bus settings.
//! - [`fault`]: fault events, error-byte meanings, health counters, Ctrl-C handling.
//! - [`opencr`]: the OP3's OpenCR board on the bus (control table, units, board → torso frame).
//! - [`sensors`]: IMU, foot contact and base-state readings (no simulator needed).
//! - [`toml_bounds`]: the finite, ±1e9 backstop every TOML config reader applies first.
//! - [`tools`]: the operations behind `synergait bus …` (scan, read, write, torque, pose).
//! - [`calibrate`]: zero offsets measured in a reference pose or imported from ROBOTIS'
//!   `offset.yaml`, written into the robot config in place; the joint-direction check.

#![warn(missing_docs)]

pub mod bus;
pub mod calibrate;
pub mod can;
pub mod config;
pub mod dynamixel;
pub mod emulator;
pub mod fault;
pub mod opencr;
pub mod robot;
pub mod sensors;
pub mod supervise;
pub mod toml_bounds;
pub mod tools;

pub use bus::{BusError, DeviceInfo, Discover, JointCommand, JointState, ServoBus};
pub use config::RobotConfig;
pub use fault::{BusHealth, BusMode, ErrorCodes, FaultEvent};
pub use robot::{open, OpenError, OpenedBus, RobotBackendConfig};
