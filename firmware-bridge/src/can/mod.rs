//! CAN backend for "MIT mode" actuators.
//!
//! - [`mit`]: the frame codec (16/12/12/12/12-bit fixed point over per-model ranges).
//! - [`transport`]: the [`transport::CanTransport`] seam, an in-memory bus with emulated
//!   actuators, and the SocketCAN socket.
//! - [`config`]: the TOML schema (per-model ranges, actuators).
//! - [`backend`]: [`backend::MitCanBus`], the [`crate::ServoBus`] implementation.

pub mod backend;
pub mod config;
pub mod mit;
pub mod transport;

pub use backend::MitCanBus;
