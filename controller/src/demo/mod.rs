//! Demonstrations in: BVH motion capture and CSV joint logs → [`DataMatrix`].
//! (Owned by the demonstrations work; see the module files.)

pub mod matrix;

pub use matrix::DataMatrix;
