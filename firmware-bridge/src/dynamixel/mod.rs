//! ROBOTIS Dynamixel Protocol 2.0 backend.
//!
//! - [`protocol`]: framing, CRC, stuffing (shared with the emulator).
//! - [`control_table`]: XM430-W350 addresses and unit conversions.
//! - [`fast_sync_read`]: Fast Sync Read (0x8A) on dynamixel2's raw instruction layer, and a plain
//!   Sync Read that reports missing servos instead of dropping them.
//! - [`budget`]: wire time per cycle.
//! - [`backend`]: [`backend::DynamixelBus`], the [`crate::ServoBus`] implementation.
//!
//! dynamixel2 0.9.1 traps worked around here: `bulk_read` with several entries encodes its
//! parameters at the wrong offsets (so it is not used), the list `sync_read` silently drops
//! servos that did not answer (replies are matched to servos by ID here), its default 128-byte
//! buffers cannot hold a 20-servo read (4 KiB buffers are passed in), its fixed 34 ms reply
//! timeout is far longer than a control cycle (deadlines are computed from the wire time), and
//! serial2 rounds read timeouts down to whole milliseconds (the reply margin must be ≥ 1 ms).

pub mod backend;
pub mod budget;
pub mod control_table;
pub mod fast_sync_read;
pub mod protocol;

pub use backend::DynamixelBus;
