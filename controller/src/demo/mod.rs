//! Demonstrations in: BVH motion capture and CSV joint logs → [`DataMatrix`].
//!
//! Entry point: [`load`] (`.bvh` or `.csv` by extension) with [`LoadOptions`] gives a
//! [`Demonstration`]: the whole clip resampled to a common rate (120 Hz by default), the
//! detected gait cycles, and [`Demonstration::average_cycle`].
//!
//! Channels and frames (BVH):
//! - one rotation vector (axis · angle, radians, x/y/z in the file's frames) per joint of the
//!   [`JointSet`] (default: the paper's 17 joints → 51 channels `<joint>.x/.y/.z`),
//!   continuous in time (no 2π jumps);
//! - the root joint (pelvis) is the pelvis's GLOBAL orientation with the heading about the
//!   vertical axis removed (swing–twist, `q = twist_up · swing`, swing kept), so walking
//!   direction never enters the data;
//! - every other joint is its LOCAL rotation relative to its parent in the file,
//!   `R = R_c1 · R_c2 · R_c3` for `CHANNELS ... c1 c2 c3` (degrees), even when that parent is an
//!   unmapped intermediate joint (CMU `LowerBack`/`Spine`/`Spine1`, clavicles): the
//!   intermediates' rotations are not in the data;
//! - [`Demonstration::root_translation_m`] holds the pelvis's world position in metres.
//!
//! Joint names are mapped by per-family alias tables (`config/joints/default.toml`, which
//! documents the design). CSV logs: `time`/`t` (s) plus one column per joint (radians).

pub mod bvh;
pub mod csv;
pub mod error;
pub mod joints;
pub mod load;
pub mod matrix;
pub mod names;
pub mod retarget;
pub mod rotation;
pub mod signal;
pub mod structure;

pub use error::DemoError;
pub use joints::{IfMissing, JointSet, JointSpec, MappedBy};
pub use load::{
    load, load_bvh_str, load_csv_str, Demonstration, LoadOptions, SourceFormat, SourceInfo, TposeMode, Units,
};
pub use matrix::DataMatrix;
pub use rotation::Axis;
pub use signal::{CycleOptions, Cycles};
