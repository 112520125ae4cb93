//! The fixed-rate control loop shared by simulation (`synergait sim`) and hardware
//! (`synergait run`): read sensors → generator (CPG, observers, morph) → joint map → safety filter
//! (joint limits, velocity limit, start-up ramp, fall detection → safe state) → write targets.
//!
//! - [`config`]: `config/control/*.toml` (rates, ramp, limits, fall detection, policies, standing
//!   pose, channel → joint map).
//! - [`sense`]: one robot's readings per tick (joints, IMU, contacts, base pose).
//! - [`feedback`]: sensory feedback on the gait (phase resetting from foot contacts, IMU posture
//!   feedback onto hips and ankles, the fall detector switch).
//! - [`behaviour`]: timed style changes and the heading dynamics (steering by morphing).
//! - [`safety`]: the per-robot safety filter.
//! - [`clock`]: absolute wall-clock deadlines (sleep, then spin) and timing statistics.
//! - [`telemetry`]: per-tick CSV through a buffered writer.
//! - [`rt`]: optional SCHED_FIFO priority, memory locking and CPU pinning for hardware runs.
//! - [`run_loop`]: the [`run_loop::Plant`] trait (MuJoCo world or servo bus) and [`run_loop::run`].
//! - [`odometry`]: ground-truth distance, speed, drift, heading change, turning radius.
//! - [`perturb`]: a simulated plant with torso pushes (robustness tests).
//! - [`watch`]: live reload of the gait parameters (`--watch`), blended in without target jumps.
//!
//! Units: radians, seconds, Hz.

pub mod behaviour;
pub mod clock;
pub mod config;
pub mod feedback;
pub mod odometry;
pub mod perturb;
pub mod rt;
pub mod run_loop;
pub mod safety;
pub mod sense;
pub mod telemetry;
pub mod watch;

pub use config::{ControlConfig, ControlConfigError, SafePolicy};
pub use run_loop::{run, run_watched, BusPlant, LoopOptions, Plant, RunSummary, SimPlant};

/// Errors of the control loop (set-up and run).
#[derive(Debug, thiserror::Error)]
pub enum ControlError {
    /// The control config is inconsistent with the bus or the model.
    #[error(transparent)]
    Config(#[from] ControlConfigError),
    /// The plant and the generator do not fit together.
    #[error("control loop set-up: {0}")]
    Setup(String),
    /// Writing telemetry failed.
    #[error("telemetry: {0}")]
    Telemetry(std::io::Error),
}
