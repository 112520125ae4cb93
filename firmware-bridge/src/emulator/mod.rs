//! An emulated chain of XM430-W350 servos speaking Dynamixel Protocol 2.0 on a pseudo-terminal,
//! with fault injection. Any Protocol 2.0 client can open the printed `/dev/pts/N` unchanged.

pub mod chain;
pub mod pty;
pub mod servo;
pub mod spec;

pub use chain::{Chain, ChainOptions, ChainStats, ScheduledFault, TimeMode};
pub use pty::{Emulator, PtyError};
pub use servo::Servo;
