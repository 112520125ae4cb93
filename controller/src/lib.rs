#![warn(missing_docs)]
//! synergait: a humanoid gait controller built on learned movement synergies.
//!
//! Reading order for one control tick, sensors to servo commands, follows the module list:
//!
//! - [`demo`]: demonstrations in (BVH motion capture, CSV joint logs) → data matrices.
//! - [`pattern`]: the OP3 walking pattern generator (foot trajectories, leg IK) → demonstrations the robot can follow.
//! - [`synergy`]: learning: the anechoic mixture model (and the PCA / ICA baselines) → a synergy model.
//! - [`plot`]: figures (the paper's Fig. 1 quality curves).
//! - [`config`]: validated TOML configuration (the CPG: oscillators, observers, morphing, coupling).
//! - [`cpg`]: van der Pol oscillators, their coupling inside and between robots (eq. 6, 10, 17).
//! - [`observer`]: oscillator state → delayed sources (eq. 7–8: phase observer, ε-SVR / kernel ridge).
//! - [`generator`]: the online generator: synthesis (eq. 9), style morphing (eq. 11–12), `tick(dt)`.
//! - [`experiments`]: the paper's §V experiments on the generator (errors against a demonstration, multi-robot synchronisation).
//! - [`control`]: the fixed-rate control loop shared by simulation and hardware (sensors → generator → safety filter → servos).
//! - [`scenario`]: what one run does (config, model, robots, seed, duration, schedule, perturbations) and the runner
//!   that runs it in MuJoCo (feature `sim`) or on a servo bus, returning a report.
//! - [`cli`]: the `synergait` command-line program; [`files`]: outputs that never overwrite an input, written whole.
//!
//! Units everywhere: radians and seconds.

pub mod cli;
pub mod config;
pub mod control;
pub mod cpg;
pub mod demo;
pub mod experiments;
pub mod files;
pub mod generator;
pub mod observer;
pub mod pattern;
pub mod plot;
pub mod scenario;
pub mod synergy;
