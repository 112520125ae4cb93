//! The online trajectory generator (paper §III): oscillators + observers + synthesis + style
//! morphing, one [`Generator::tick`] per control tick.
//!
//! - [`synthesis`]: eq. 9 with the style blend of eq. 11.
//! - [`morph`]: the smooth, multi-style blend (eq. 11–12).
//! - [`generator`]: the whole per-tick pipeline for one or more coupled robots.

#[allow(clippy::module_inception)]
pub mod generator;
pub mod morph;
pub mod synthesis;

pub use generator::{train_observers, FaultReport, Generator, GeneratorError, StepCheck};
pub use morph::{Morph, MorphError};
pub use synthesis::Synthesis;

#[cfg(test)]
mod tests;
