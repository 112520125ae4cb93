//! synergait: a humanoid gait controller built on learned movement synergies.
//!
//! Reading order for one control tick, sensors to servo commands, follows the module list:
//!
//! - [`demo`]: demonstrations in (BVH motion capture, CSV joint logs) → data matrices.
//! - [`synergy`]: learning: the anechoic mixture model (and the PCA / ICA baselines) → a synergy model.
//! - [`plot`]: figures (the paper's Fig. 1 quality curves).
//! - [`cli`]: the `synergait` command-line program.
//!
//! Units everywhere: radians and seconds.

pub mod cli;
pub mod demo;
pub mod plot;
pub mod synergy;
