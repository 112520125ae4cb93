//! What the loop reads each tick from one robot: joint states from the bus, and where the plant
//! has them the IMU (simulation; hardware: from the sensor board through the attitude filter),
//! the sensor board itself (buttons, supply voltage), foot contacts and ground-truth base pose.

use firmware_bridge::sensors::{BaseState, BoardReading, FootContacts, ImuReading};
use firmware_bridge::JointState;

use super::pose::Pose2;

/// One robot's sensor readings for one tick (preallocated; refilled in place).
#[derive(Debug, Clone, Default)]
pub struct Sense {
    /// Joint states, bus order (rad, rad/s).
    pub joints: Vec<JointState>,
    /// IMU (world-frame orientation, gyro rad/s, accelerometer m/s²), if the plant has one.
    pub imu: Option<ImuReading>,
    /// Foot contacts, if the plant measures them.
    pub contacts: Option<FootContacts>,
    /// Ground-truth base pose (simulation only).
    pub base: Option<BaseState>,
    /// The sensor board's reading (hardware with a board: gyro and accelerometer in the torso
    /// frame, buttons, supply voltage).
    pub board: Option<BoardReading>,
    /// The robot's planar pose, world frame, as the loop estimates it this tick (filled by the
    /// robot loop after reading the plant: the leg-odometry estimate from the joints, the IMU and
    /// the contacts, [`super::dead_reckoning`], or the ground-truth base pose, as
    /// `odometry.source` says).
    pub pose: Option<Pose2>,
    /// The robot's planar velocity over the floor, m/s, world frame, from the same source as
    /// `pose` (`odometry.source`): the mean over the last `odometry.velocity_window_s` (about a
    /// gait cycle, so the sway cancels). `None` until there are two poses.
    pub velocity: Option<[f64; 2]>,
}

impl Sense {
    /// Buffers for `joints` joints.
    pub fn new(joints: usize) -> Self {
        Self {
            joints: vec![JointState::default(); joints],
            imu: None,
            contacts: None,
            base: None,
            board: None,
            pose: None,
            velocity: None,
        }
    }

    /// Torso tilt from vertical, rad: the IMU's if present, else `None` (no fall detection).
    pub fn tilt(&self) -> Option<f64> {
        self.imu.map(|i| i.tilt())
    }
}
