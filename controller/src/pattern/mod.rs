//! The OP3 walking pattern generator: demonstrations the robot can physically follow.
//!
//! A parametric gait (swing/stance foot trajectories, lateral body sway, foot yaw for curved
//! walking, arm swing) is turned into joint angles by analytic leg inverse kinematics for the
//! OP3's leg geometry and written as CSV joint logs, one per style (straight, curved left and
//! right, slow, fast). Those logs are demonstrations like any other: `synergait learn` turns them
//! into the synergy model the CPG runs. Nothing here runs at control time.
//!
//! - [`ik`]: leg inverse (and forward) kinematics, torso frame → bus joint angles.
//! - [`walk`]: the gait: phase → foot targets → joint angles.
//! - [`sole`]: the soles' footprints and the stance widening that keeps them apart.
//! - [`config`]: the TOML parameters (`config/gaits/op3-walk.toml`).
//! - `check` (feature `sim`): replay a pattern open-loop in MuJoCo (`synergait pattern --check`).
//!
//! Frames and units: torso frame (X forward, Y left, Z up, origin at the torso body's origin),
//! metres, radians, seconds. Joint angles are in the bus frame of `config/robots/op3-sim.toml`.

#[cfg(feature = "sim")]
pub mod check;
pub mod config;
pub mod ik;
pub mod sole;
pub mod walk;

pub use config::{PatternConfig, PatternConfigError, WalkParams};
pub use ik::{FootTarget, IkError, LegGeometry, Side};
pub use sole::Sole;
pub use walk::{Pattern, PatternError};
