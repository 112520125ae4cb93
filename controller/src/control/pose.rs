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

/// A planar velocity estimate from the pose over time: the position differenced tick to tick
/// and low-pass filtered (first order, time constant `tau_s`), so the step-to-step sway of the
/// torso averages out. Metres per second, world frame. Allocation-free, `Copy`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityEstimate {
    tau_s: f64,
    last: Option<(f64, [f64; 2])>,
    v: [f64; 2],
}

impl VelocityEstimate {
    /// An estimate with filter time constant `tau_s`, s (e.g. one gait cycle); no sample yet.
    pub fn new(tau_s: f64) -> Self {
        VelocityEstimate { tau_s: if tau_s.is_finite() && tau_s > 0.0 { tau_s } else { 0.5 }, last: None, v: [0.0; 2] }
    }

    /// Feeds the position `p` (m, world frame) at time `t` (s); the new estimate, m/s. A
    /// repeated or earlier time changes nothing.
    pub fn update(&mut self, t: f64, p: [f64; 2]) -> [f64; 2] {
        if let Some((t0, p0)) = self.last {
            let dt = t - t0;
            if dt.is_nan() || dt <= 0.0 {
                return self.v;
            }
            let a = 1.0 - (-dt / self.tau_s).exp();
            for k in 0..2 {
                self.v[k] += ((p[k] - p0[k]) / dt - self.v[k]) * a;
            }
        }
        self.last = Some((t, p));
        self.v
    }

    /// The present estimate, m/s (zero before two samples).
    pub fn velocity(&self) -> [f64; 2] {
        self.v
    }

    /// True once at least one sample was fed.
    pub fn has_samples(&self) -> bool {
        self.last.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_velocity_estimate_converges_through_sway() {
        let mut e = VelocityEstimate::new(0.6);
        let dt = 0.008;
        for k in 0..2000 {
            let t = k as f64 * dt;
            // 0.2 m/s along +X, with a 3 cm sideways sway at 1.7 Hz.
            let p = [0.2 * t, 0.03 * (std::f64::consts::TAU * 1.7 * t).sin()];
            e.update(t, p);
        }
        let v = e.velocity();
        assert!((v[0] - 0.2).abs() < 1e-3, "{v:?}");
        assert!(v[1].abs() < 0.07, "{v:?}");
        assert_eq!(e.update(15.0, [0.0, 0.0]), v, "an earlier time changes nothing");
    }

    #[test]
    fn distances() {
        let p = Pose2 { x: 1.0, y: 2.0, yaw: 0.0 };
        assert_eq!(p.xy(), [1.0, 2.0]);
        assert!((p.distance_to([4.0, 6.0]) - 5.0).abs() < 1e-12);
    }
}
