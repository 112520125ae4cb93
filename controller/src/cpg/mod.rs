//! Central pattern generator: van der Pol units (eq. 6), their coupling inside a robot (eq. 10)
//! and between robots (Fig. 3), the Wang–Slotine stability check and the distance → frequency
//! input (eq. 17).
//!
//! - [`oscillator`]: one unit, RK4, the numerically measured limit cycle.
//! - [`network`]: many robots' units integrated together, allocation-free, with a fault guard.
//! - [`coupling`]: coupling graphs, stability conditions, eq. 17.

pub mod coupling;
pub mod network;
pub mod oscillator;

pub use coupling::{CouplingGraph, DistanceFrequency, Edge, StabilityWarning};
pub use network::{Fault, Network};
pub use oscillator::{LimitCycle, OscillatorError, VdpParams, VdpState};
