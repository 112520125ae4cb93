//! Figures.
pub mod fig1;
pub mod gait;
