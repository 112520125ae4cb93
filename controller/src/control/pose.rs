//! Where robots and obstacles are on the floor, as the navigation sees them: a robot's planar
//! pose, what one robot knows of another, and the obstacles of a scene.
//!
//! Frame: the world frame of the scene (X forward at yaw 0, Y left, Z up), metres and radians;
//! yaw counter-clockwise about Z seen from above, 0 along +X. On hardware without a scene the
//! world frame is the robot's start pose.

use serde::Serialize;

/// A robot's planar pose (world frame): position in metres, heading in radians.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Pose2 {
    /// X, m.
    pub x: f64,
    /// Y, m.
    pub y: f64,
    /// Heading about world Z, rad (counter-clockwise, 0 = +X), wrapped to (−π, π].
    pub yaw: f64,
}

impl Pose2 {
    /// The position as `[x, y]`, m.
    pub fn xy(&self) -> [f64; 2] {
        [self.x, self.y]
    }

    /// Distance to `p` (`[x, y]`, m), m.
    pub fn distance_to(&self, p: [f64; 2]) -> f64 {
        (p[0] - self.x).hypot(p[1] - self.y)
    }
}

/// What the robots of a scene know of each other each tick (as if broadcast on a network): the
/// pose and planar velocity each robot estimates for itself.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Agent {
    /// Estimated pose, world frame.
    pub pose: Pose2,
    /// Estimated velocity over the floor, m/s, world frame.
    pub velocity: [f64; 2],
    /// False for a robot that has no estimate yet or has entered its safe state (others still
    /// avoid it where it stands).
    pub walking: bool,
}

/// A static obstacle the robots sense by position (a scene object), as a circle on the floor:
/// a cylinder's own footprint, a box's circumscribed circle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Obstacle {
    /// Centre X, m, world frame.
    pub x: f64,
    /// Centre Y, m, world frame.
    pub y: f64,
    /// Radius of the footprint, m.
    pub radius: f64,
}
