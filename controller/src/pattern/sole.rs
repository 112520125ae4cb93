//! Keeping the two soles apart. A turning style yaws the feet: in double support both toes point
//! inwards, and a front corner of one sole reaches across to the other foot long before the two
//! ankle points come close. On a robot whose feet cannot pass through each other that stubs a
//! toe on the other foot. A [`Sole`] is the footprint of one foot; [`gap`] the clearance between
//! two footprints; [`widening_for_gap`] the stance widening a style needs to keep a clearance.
//!
//! Frames: the torso frame's ground plane (X forward, Y left); a foot's pose is its ankle point
//! (x, y, m) and its yaw about Z (rad, + = toes to the left).

/// The footprint of one sole: a rectangle fixed to the foot. Lengths in metres, in the foot's
/// frame (origin at the ankle point, X towards the toes, Y to the robot's left).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sole {
    /// Heel to toe, m.
    pub length_m: f64,
    /// Side to side, m.
    pub width_m: f64,
    /// The footprint's centre ahead of the ankle point, m.
    pub forward_m: f64,
    /// The footprint's centre outward of the ankle point, m (the left foot's +Y, the right's −Y).
    pub outward_m: f64,
}

/// A foot on the ground plane: ankle point (x, y, m, torso frame) and yaw (rad about Z).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FootPose {
    /// Ankle point ahead of the torso origin, m.
    pub x: f64,
    /// Ankle point left of the torso origin, m.
    pub y: f64,
    /// Yaw about Z, rad (+ = toes to the left).
    pub yaw: f64,
}

impl Sole {
    /// The four corners of the footprint of the foot at `pose` (`outward` = +1 left, −1 right),
    /// torso frame, m.
    fn corners(&self, pose: FootPose, outward: f64) -> [[f64; 2]; 4] {
        let (s, c) = pose.yaw.sin_cos();
        let (hx, hy) = (0.5 * self.length_m, 0.5 * self.width_m);
        let centre = [self.forward_m, outward * self.outward_m];
        let mut out = [[0.0; 2]; 4];
        for (k, (dx, dy)) in [(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)].into_iter().enumerate() {
            let (u, v) = (centre[0] + dx, centre[1] + dy);
            out[k] = [pose.x + c * u - s * v, pose.y + s * u + c * v];
        }
        out
    }
}

/// Clearance between the left foot's footprint at `left` and the right foot's at `right`, m:
/// the widest gap along the four edge normals of the two rectangles (separating axes), negative
/// when they overlap (then minus the shallowest penetration along those axes). A lower bound of
/// the true distance: exact where an edge faces the other sole, short where two corners face.
pub fn gap(sole: &Sole, left: FootPose, right: FootPose) -> f64 {
    let a = sole.corners(left, 1.0);
    let b = sole.corners(right, -1.0);
    let mut best = f64::NEG_INFINITY;
    for yaw in [left.yaw, right.yaw] {
        let (s, c) = yaw.sin_cos();
        for n in [[c, s], [-s, c]] {
            let project = |p: &[[f64; 2]; 4]| {
                p.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| {
                    let d = n[0] * q[0] + n[1] * q[1];
                    (lo.min(d), hi.max(d))
                })
            };
            let ((alo, ahi), (blo, bhi)) = (project(&a), project(&b));
            best = best.max((blo - ahi).max(alo - bhi));
        }
    }
    best
}

/// The smallest outward shift `w` ≥ `from` of each foot (m; the left foot +w, the right −w) for
/// which `feet(phase)` keeps the footprints at least `min_gap_m` apart at every sampled phase;
/// `feet` gives (left, right) poses without the shift. Found by bisection to 0.1 mm (the gap
/// never shrinks as the feet move apart sideways); `None` if 0.2 m of widening is not enough.
pub fn widening_for_gap(
    sole: &Sole,
    min_gap_m: f64,
    from: f64,
    phases: usize,
    feet: impl Fn(f64) -> (FootPose, FootPose),
) -> Option<f64> {
    let poses: Vec<(FootPose, FootPose)> = (0..phases).map(|k| feet(k as f64 / phases as f64)).collect();
    let keeps = |w: f64| {
        poses.iter().all(|&(l, r)| gap(sole, FootPose { y: l.y + w, ..l }, FootPose { y: r.y - w, ..r }) >= min_gap_m)
    };
    if keeps(from) {
        return Some(from);
    }
    let (mut lo, mut hi) = (from, from + 0.2);
    if !keeps(hi) {
        return None;
    }
    while hi - lo > 1e-4 {
        let mid = 0.5 * (lo + hi);
        if keeps(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The OP3's sole (config/gaits/op3-walk.toml).
    const OP3: Sole = Sole { length_m: 0.127, width_m: 0.078, forward_m: 0.0, outward_m: 0.0125 };

    fn at(x: f64, y: f64, yaw: f64) -> FootPose {
        FootPose { x, y, yaw }
    }

    #[test]
    fn standing_soles_are_the_spacing_minus_a_width_plus_both_offsets_apart() {
        // Ankle points 0.07 m apart: 0.07 − 0.078 + 2 × 0.0125 = 0.017 m, as MuJoCo measures
        // between the OP3 model's sole geoms.
        let g = gap(&OP3, at(0.0, 0.035, 0.0), at(0.0, -0.035, 0.0));
        assert!((g - 0.017).abs() < 1e-12, "{g}");
        // One foot a step ahead changes nothing sideways.
        let g = gap(&OP3, at(0.05, 0.035, 0.0), at(-0.05, -0.035, 0.0));
        assert!((g - 0.017).abs() < 1e-12, "{g}");
        // Feet in line, far apart fore and aft: the fore-aft gap counts.
        let g = gap(&OP3, at(0.2, 0.0, 0.0), at(0.0, 0.0, 0.0));
        assert!((g - (0.2 - 0.127)).abs() < 1e-12, "{g}");
    }

    #[test]
    fn yawed_feet_side_by_side_overlap_at_the_toes_or_the_heels() {
        let yaw = 0.25;
        // Toes in: the left foot's toes to the right (−yaw), the right's to the left (+yaw).
        let toed_in = gap(&OP3, at(0.0, 0.035, -yaw), at(0.0, -0.035, yaw));
        assert!(toed_in < -0.01, "{toed_in}");
        // Toes out brings the heels together as far (the footprint is centred on the ankle).
        let toed_out = gap(&OP3, at(0.0, 0.035, yaw), at(0.0, -0.035, -yaw));
        assert!((toed_out - toed_in).abs() < 1e-12, "{toed_out} vs {toed_in}");
        // Both turned the same way (the body turning over planted feet) keeps them parallel.
        let parallel = gap(&OP3, at(0.0, 0.035, yaw), at(0.0, -0.035, yaw));
        assert!(parallel > 0.0 && parallel < 0.017, "{parallel}");
        // A step apart fore and aft, toed in: the right toe passes beside the left heel.
        let stepped = gap(&OP3, at(-0.04, 0.035, -yaw), at(0.04, -0.035, yaw));
        assert!(stepped > toed_in, "{stepped} vs {toed_in}");
    }

    #[test]
    fn the_widening_is_the_smallest_shift_that_keeps_the_gap() {
        let yaw = 0.25;
        let feet = |_: f64| (at(0.0, 0.035, -yaw), at(0.0, -0.035, yaw));
        let w = widening_for_gap(&OP3, 0.017, 0.0, 4, feet).unwrap();
        let with = |w: f64| gap(&OP3, at(0.0, 0.035 + w, -yaw), at(0.0, -0.035 - w, yaw));
        assert!(with(w) >= 0.017 && with(w - 2e-4) < 0.017, "{w}: {} / {}", with(w), with(w - 2e-4));
        // Already clear: the starting widening is kept.
        let straight = |_: f64| (at(0.0, 0.035, 0.0), at(0.0, -0.035, 0.0));
        assert_eq!(widening_for_gap(&OP3, 0.017, 0.003, 4, straight), Some(0.003));
        // A gap no widening reaches with feet yawed across each other's path: none.
        let crossed = |_: f64| (at(0.0, 0.035, -1.5), at(0.0, -0.035, 1.5));
        assert!(widening_for_gap(&OP3, 0.5, 0.0, 4, crossed).is_none());
    }
}
