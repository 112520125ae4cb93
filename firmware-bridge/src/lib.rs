//! Servo buses for synergait.
//!
//! The control loop talks to every backend through the [`bus::ServoBus`] trait: joint targets in
//! (radians), joint states out (radians, rad/s, N·m or A, °C). Ticks and protocol units exist only
//! inside the individual backends.

pub mod bus;

pub use bus::{BusError, JointCommand, JointState, ServoBus};
