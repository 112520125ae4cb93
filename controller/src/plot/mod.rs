//! Figures.
pub mod fig1;
