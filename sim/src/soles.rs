//! Clearance between a robot's two feet: the distance between its left and right foot collision
//! geoms (the soles), measured by MuJoCo's narrow phase whether or not the MJCF lets them
//! collide. The real robot's feet cannot pass through each other, so a gait whose soles meet
//! stubs one foot on the other; the project's OP3 model makes its soles collide for that reason
//! (a `<contact><pair>`), and a model that lets them pass shows it only here.

use mujoco_rs::prelude::*;

/// Distances beyond this are not resolved, m (the clearance reads this much at most).
pub const SOLE_DISTMAX_M: f64 = 0.1;

/// The clearance between one robot's soles over the control ticks since the last reset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoleClearance {
    /// Smallest distance between a left and a right sole geom at the end of a control tick, m;
    /// negative: they overlapped that deep. At most [`SOLE_DISTMAX_M`].
    pub min_m: f64,
    /// Control ticks at whose end the soles touched or overlapped (distance ≤ 0).
    pub touching_ticks: u64,
    /// Control ticks measured.
    pub ticks: u64,
}

impl Default for SoleClearance {
    fn default() -> Self {
        Self { min_m: SOLE_DISTMAX_M, touching_ticks: 0, ticks: 0 }
    }
}

impl SoleClearance {
    /// Adds one control tick's distance `d`, m.
    pub fn add(&mut self, d: f64) {
        self.min_m = self.min_m.min(d);
        self.touching_ticks += u64::from(d <= 0.0);
        self.ticks += 1;
    }

    /// Share of the measured ticks in which the soles touched (0 without ticks).
    pub fn touching_share(&self) -> f64 {
        if self.ticks == 0 {
            0.0
        } else {
            self.touching_ticks as f64 / self.ticks as f64
        }
    }
}

/// Smallest distance between any geom of `left` and any of `right` in the current state of
/// `data` (positions as of the last forward pass), m, capped at [`SOLE_DISTMAX_M`]. No allocation
/// (MuJoCo's narrow phase works on the data's stack).
pub(crate) fn distance(data: &mut MjData<Box<MjModel>>, left: &[usize], right: &[usize]) -> f64 {
    let mut d = SOLE_DISTMAX_M;
    for &l in left {
        for &r in right {
            // SAFETY: both indices are geoms of this model (collected from it at build time);
            // `fromto` may be null (MuJoCo's API), and the call only reads the model and uses
            // the data's stack.
            let x = unsafe {
                let m: *const mujoco_rs::mujoco_c::mjModel = data.model().ffi();
                mujoco_rs::mujoco_c::mj_geomDistance(
                    m,
                    data.ffi_mut(),
                    l as i32,
                    r as i32,
                    SOLE_DISTMAX_M,
                    std::ptr::null_mut(),
                )
            };
            d = d.min(x);
        }
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_clearance_keeps_the_smallest_distance_and_counts_touching_ticks() {
        let mut c = SoleClearance::default();
        assert_eq!(c.touching_share(), 0.0);
        for d in [0.02, -0.003, 0.0, 0.01] {
            c.add(d);
        }
        assert_eq!((c.min_m, c.touching_ticks, c.ticks), (-0.003, 2, 4));
        assert_eq!(c.touching_share(), 0.5);
    }
}
