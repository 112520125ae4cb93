//! The fixed-rate control loop shared by simulation (`synergait sim`) and hardware
//! (`synergait run`). One tick, in the order the files run it:
//!
//! 1. [`plant`]: what the loop drives — the [`Plant`] trait, [`BusPlant`] (one robot on a servo
//!    bus) and, with the `sim` feature, `sim_plant::SimPlant` (a MuJoCo world and its per-tick
//!    hooks).
//! 2. [`sense`]: one robot's readings per tick (joints, IMU, contacts, base pose).
//! 3. [`dead_reckoning`]: the robot's pose from its joints, IMU and contacts (leg odometry), or
//!    the ground truth, into [`sense::Sense::pose`]; [`odometry`]: distance, speed, drift,
//!    heading change, turning radius from the base pose, and the estimate's error.
//! 4. [`behaviour`]: timed style changes and what steers by morphing: heading hold, goals with
//!    avoidance ([`navigation`], eq. 13–16) and velocity commands ([`command`]; [`command_hold`]:
//!    their heading and forward speed held on the robot's own estimate).
//! 5. [`feedback`]: sensory feedback on the gait (phase resetting from foot contacts; [`torso`]:
//!    the torso against the gait's nominal; [`stability_stop`]: pause and stand on a large error;
//!    [`balance`]: gyro-rate balance; posture feedback onto the standing legs; [`capture_point`]:
//!    step adjustment; [`recovery`]: wide and crossing steps, phase advance and a crouch while a
//!    push lasts; [`leg_joints`]: the leg joints they drive; the fall detector switch).
//! 6. [`joint_plan`]: generator channels → bus joints around the standing pose.
//! 7. [`safety`]: the per-robot safety filter (ramp, limits, velocity limit, fall check).
//! 8. [`telemetry`]: per-tick CSV through a buffered writer.
//!
//! [`robot_loop`] runs steps 2–8 for one robot; [`control_loop`] runs every robot's tick, the
//! bus-fault reaction, the plant's advance and the clock ([`clock`]: absolute wall-clock deadlines
//! and timing statistics), and ends with a [`summary`]. On hardware, [`sequence`] adds the
//! phases around the gait (stand up, wait for the confirmation, walk; on a stop: fade out, sit,
//! the final state), with whole-pose moves from [`motion`] (minimum-jerk) and the torso
//! orientation from the sensor board through [`attitude`] (in [`plant`]). Around it: [`config`]
//! (`config/control/*.toml`), [`reload`] and [`watch`] (live reload of the gait parameters,
//! `--watch`), [`rt`] (optional SCHED_FIFO priority, memory locking and CPU pinning),
//! [`stall_watch`] (a bystander thread that tells the machine's stalls from the loop's own
//! overruns).
//!
//! Units: radians, seconds, Hz.

pub mod attitude;
pub mod balance;
pub mod behaviour;
pub mod capture_point;
pub mod clock;
pub mod command;
pub mod command_hold;
pub mod config;
pub mod control_loop;
pub mod dead_reckoning;
pub mod feedback;
pub mod joint_plan;
pub mod lean_trim;
pub mod leg_joints;
pub mod motion;
pub mod navigation;
pub mod odometry;
pub mod plant;
pub mod pose;
pub mod recovery;
pub mod reload;
pub mod robot_loop;
pub mod rt;
pub mod safety;
pub mod sense;
pub mod sequence;
#[cfg(feature = "sim")]
pub mod sim_plant;
pub mod stability_stop;
pub mod stall_watch;
pub mod status;
pub mod summary;
pub mod sway_watch;
pub mod task;
pub mod telemetry;
#[cfg(test)]
pub(crate) mod test_bus;
pub mod torso;
pub mod watch;

pub use config::{ControlConfig, ControlConfigError, FinalState, SafePolicy};
pub use control_loop::{run, run_watched, ControlLoop, LoopOptions};
pub use plant::{Advance, BusPlant, ImuSource, Plant, PlantError};
pub use sequence::{Sequence, SequenceConfig};
#[cfg(feature = "sim")]
pub use sim_plant::SimPlant;
pub use summary::{Divergence, HardwareSummary, JointReport, RobotSummary, RunSummary, SafeStateFailure, StopReason};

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

/// Smooth 0 → 1 ramp `3x² − 2x³` of `x` clamped to [0, 1] (the gait fade-in, reload blends).
pub(crate) fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}
