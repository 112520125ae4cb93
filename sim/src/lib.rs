//! MuJoCo harness for synergait: replaces the servo bus in simulation.
//!
//! - [`config`]: robot configs (joint-name map onto an MJCF model) and scene configs (TOML).
//! - [`scene`]: builds one MJCF scene with a floor and N prefixed robot copies.
//! - [`contacts`]: robot–robot and robot–obstacle body contacts, counted as collisions.
//! - [`model`]: resolves a robot's names to MuJoCo indices once.
//! - [`servo`]: servo model (bus latency, velocity limit, position limits; the XM430-W350
//!   model: P loop, PWM saturation, torque–speed curve at the supply voltage).
//! - [`sensors`]: IMU, foot contacts, ground truth.
//! - [`soles`]: the clearance between a robot's two feet (whether or not they may collide).
//! - [`perturb`]: pushes on the torso, floor friction, random initial joint offsets, and a
//!   robot's sim-to-real [`perturb::Variation`] (gains, masses, payload, latency, IMU noise).
//! - [`harness`]: [`World`] (N robots stepped in lock-step by [`World::tick`]) and
//!   [`RobotBus`], each robot's [`firmware_bridge::ServoBus`] (`world.bus(r)`).
//! - [`mujoco_log`]: MuJoCo's warnings on stderr with the run's context, counted per world
//!   (instead of MuJoCo's `MUJOCO_LOG.TXT` in the working directory).
//! - [`hook`]: [`TickHook`], sim-only work done every tick around the step ([`Hooks`] calls
//!   them around [`World::tick`]): pushes, frame recording, the viewer.
//! - `render` (feature `render`, default): offscreen PNG frames through EGL; `RecordHook`
//!   records a run (PNG frames, then `sim.mp4`).
//! - `viewer` (feature `viewer`): MuJoCo's native viewer window; `ViewHook` shows a run.
//!
//! Units: radians, rad/s, N·m, N, metres, seconds. World frame: Z up, floor at z = 0.
//!
//! MuJoCo (3.17.0) is linked dynamically through `mujoco-rs`; install it once with
//! `scripts/setup-mujoco.sh`.

#![warn(missing_docs)]

pub mod config;
pub mod contacts;
pub mod error;
pub mod harness;
pub mod hook;
pub mod model;
pub mod mujoco_log;
pub mod perturb;
#[cfg(feature = "render")]
pub mod render;
pub mod scene;
pub mod sensors;
pub mod servo;
pub mod soles;
#[cfg(feature = "viewer")]
pub mod viewer;

pub use config::{
    ImuSource, Integrator, JointConfig, ObstacleConfig, ObstacleShape, Placement, RobotConfig, SceneConfig, ServoConfig,
};
pub use error::{Result, SimError};
pub use harness::{RobotBus, World};
pub use hook::{HookFlow, Hooks, TickHook};
pub use sensors::{BaseState, FootContact, FootContacts, ImuReading};

/// The MuJoCo library version this crate runs against (e.g. `"3.17.0"`).
pub fn mujoco_version() -> &'static str {
    mujoco_rs::mujoco_version()
}
