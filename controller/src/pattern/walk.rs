//! The gait itself: cycle phase → foot targets (torso frame) → joint angles (bus frame).
//!
//! Timing in one cycle (phase φ ∈ [0, 1), period `period_s`): the right foot swings during
//! φ ∈ [d/4, 1/2 − d/4], the left during [1/2 + d/4, 1 − d/4] (d = `dsp_ratio`), both feet
//! are on the ground around φ = 0 and φ = 1/2. In stance a foot moves backwards under the
//! body at constant speed (the body travels `step_m` per single step); in swing it moves
//! forwards on a cosine profile and lifts by `foot_height_m` (raised cosine, zero vertical
//! speed at lift-off and touch-down). Curved walking turns the feet the same way about the
//! vertical (hip yaw): `turn_deg` per cycle. Sideways stepping moves the feet across the same
//! way as forward walking moves them fore and aft (`lateral_m` per single step, + = left): the
//! leading foot steps out, the other follows in, and if that would bring the ankle points closer
//! than `[limits] min_foot_spacing_m` both feet stand wider by the difference. With a `[sole]`
//! footprint and `[limits] min_sole_gap_m`, a style whose soles would come closer than that at
//! some phase (the toed-in feet of a turning style) stands wider until they do not. The body sways
//! sideways over the stance foot by `sway_m` (sinusoid, phase lead `sway_lead`); the shoulders
//! swing opposite to the legs.

use std::f64::consts::PI;
use std::path::Path;

use super::config::{PatternConfig, WalkParams};
use super::ik::{leg_ik, FootTarget, IkError, LegGeometry, Side};
use super::sole::{widening_for_gap, FootPose, Sole};

/// Errors generating or writing a pattern.
#[derive(Debug, thiserror::Error)]
pub enum PatternError {
    /// The IK has no solution for some phase (the message names the style, time and leg).
    #[error("style '{style}': at t = {t:.3} s the {side} foot target has no IK solution: {source}")]
    Ik {
        /// Style name.
        style: String,
        /// Time in the demonstration, s.
        t: f64,
        /// "left" or "right".
        side: &'static str,
        /// The IK's reason.
        source: IkError,
    },
    /// The output file cannot be written.
    #[error("{path}: cannot write: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// The joints a pattern writes, in output (CSV column) order: the twelve leg joints and the two
/// shoulder pitches, OP3 bus names.
pub const JOINTS: [&str; 14] = [
    "r_hip_yaw",
    "l_hip_yaw",
    "r_hip_roll",
    "l_hip_roll",
    "r_hip_pitch",
    "l_hip_pitch",
    "r_knee",
    "l_knee",
    "r_ank_pitch",
    "l_ank_pitch",
    "r_ank_roll",
    "l_ank_roll",
    "r_sho_pitch",
    "l_sho_pitch",
];

/// One style's gait, ready to sample.
#[derive(Debug, Clone)]
pub struct Pattern {
    /// Style name.
    pub name: String,
    /// Leg geometry.
    pub geometry: LegGeometry,
    /// Gait parameters.
    pub params: WalkParams,
    /// Standing shoulder pitches (right, left), rad (the arm swing's centre).
    pub shoulder_stand: [f64; 2],
    /// Smallest lateral distance between the ankle points, m.
    pub min_foot_spacing_m: f64,
    /// Outward shift of each foot from its place below the hip (beyond `foot_y_m`), m: what the
    /// spacing and sole limits need ([`Pattern::limits_widening`]).
    widen_m: f64,
}

/// Phases per cycle at which the sole clearance is checked.
const SOLE_PHASES: usize = 400;

/// Where one foot is at a phase relative to its standing place: fore-aft, sideways (+ = left)
/// and lift (m), yaw (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
struct FootPhase {
    x: f64,
    y: f64,
    z: f64,
    yaw: f64,
}

impl Pattern {
    /// The pattern of style `name` in `cfg`.
    pub fn from_config(cfg: &PatternConfig, name: &str) -> Option<Pattern> {
        let s = cfg.style(name)?;
        let sho = |k: &str| cfg.stand.get(k).copied().unwrap_or(0.0);
        Some(Pattern {
            name: s.name.clone(),
            geometry: cfg.geometry,
            params: s.params.clone(),
            shoulder_stand: [sho("r_sho_pitch"), sho("l_sho_pitch")],
            min_foot_spacing_m: cfg.min_foot_spacing_m,
            widen_m: s.widen_m,
        })
    }

    /// The outward shift of each foot, m, that keeps the ankle points `min_foot_spacing_m` apart
    /// sideways and, with a `sole`, the two footprints `min_sole_gap_m` apart at every phase
    /// (checked at [`SOLE_PHASES`] phases, swing feet counted as if on the ground); `None` if no
    /// widening up to 0.2 m keeps the soles apart.
    pub fn limits_widening(&self, sole: Option<&Sole>, min_sole_gap_m: f64) -> Option<f64> {
        let spacing = self.spacing_widening();
        let Some(sole) = sole else { return Some(spacing) };
        let feet = |phi: f64| (self.ground_pose(Side::Left, phi, 0.0), self.ground_pose(Side::Right, phi, 0.0));
        widening_for_gap(sole, min_sole_gap_m, spacing, SOLE_PHASES, feet)
    }

    /// Foot `side` on the ground plane at phase `phi` with each foot `widen_m` outward (m): its
    /// ankle point relative to the torso origin (no sway) and its yaw.
    fn ground_pose(&self, side: Side, phi: f64, widen_m: f64) -> FootPose {
        let (w, f) = (&self.params, self.foot(side, phi));
        FootPose {
            x: w.foot_x_m + f.x,
            y: side.sign() * (self.geometry.hip_y_m + w.foot_y_m + widen_m) + f.y,
            yaw: f.yaw,
        }
    }

    /// The outward shift of each foot the limits need, m (fixed when the pattern is made).
    pub fn widening(&self) -> f64 {
        self.widen_m
    }

    /// Half the sideways stance travel of each foot relative to the body, m (signed as
    /// `lateral_m`).
    fn y_amp(&self) -> f64 {
        self.params.lateral_m * (1.0 - self.swing_fraction())
    }

    /// Extra outward offset of each foot, m, so that the ankle points never come closer than
    /// `min_foot_spacing_m`, from both feet's sideways extremes (a bound: in double support the
    /// feet never reach them at once, so the stance ends up a few millimetres wider).
    fn spacing_widening(&self) -> f64 {
        let nominal = 2.0 * (self.geometry.hip_y_m + self.params.foot_y_m);
        let narrowest = nominal - 2.0 * self.y_amp().abs();
        (0.5 * (self.min_foot_spacing_m - narrowest)).max(0.0)
    }

    /// Lateral distance between the ankle points at phase `phi` ∈ [0, 1), m.
    pub fn foot_spacing(&self, phi: f64) -> f64 {
        self.ground_pose(Side::Left, phi, self.widen_m).y - self.ground_pose(Side::Right, phi, self.widen_m).y
    }

    /// Fraction of a cycle one foot swings.
    fn swing_fraction(&self) -> f64 {
        0.5 * (1.0 - self.params.dsp_ratio)
    }

    /// Foot `side` at phase `phi` ∈ [0, 1).
    fn foot(&self, side: Side, phi: f64) -> FootPhase {
        let w = &self.params;
        let d = w.dsp_ratio;
        let f = self.swing_fraction();
        // Swing start of this foot; stance is the rest of the cycle.
        let start = match side {
            Side::Right => 0.25 * d,
            Side::Left => 0.5 + 0.25 * d,
        };
        let u = (phi - start).rem_euclid(1.0);
        // Half the stance travel (relative to the body), m and rad.
        let x_amp = w.step_m * (1.0 - f);
        let y_amp = self.y_amp();
        let yaw_amp = 0.5 * w.turn_deg.to_radians() * (1.0 - f);
        if u < f {
            let s = u / f;
            let e = 0.5 * (1.0 - (PI * s).cos());
            FootPhase {
                x: -x_amp + 2.0 * x_amp * e,
                y: -y_amp + 2.0 * y_amp * e,
                z: w.foot_height_m * 0.5 * (1.0 - (2.0 * PI * s).cos()),
                yaw: -yaw_amp + 2.0 * yaw_amp * e,
            }
        } else {
            let s = (u - f) / (1.0 - f);
            FootPhase {
                x: x_amp - 2.0 * x_amp * s,
                y: y_amp - 2.0 * y_amp * s,
                z: 0.0,
                yaw: yaw_amp - 2.0 * yaw_amp * s,
            }
        }
    }

    /// Joint angles at time `t` (s) in [`JOINTS`] order, bus frame, rad.
    pub fn pose(&self, t: f64) -> Result<[f64; 14], PatternError> {
        let w = &self.params;
        let phi = (t / w.period_s).rem_euclid(1.0);
        let sway = w.sway_m * (2.0 * PI * (phi + w.sway_lead)).sin();
        let wide = self.widen_m;
        let mut q = [0.0; 14];
        for (k, side) in [Side::Right, Side::Left].into_iter().enumerate() {
            let fp = self.foot(side, phi);
            let target = FootTarget {
                ankle: [w.foot_x_m + fp.x, side.sign() * (w.foot_y_m + wide) + fp.y - sway, -w.height_m + fp.z],
                yaw: fp.yaw,
            };
            let a = leg_ik(&self.geometry, side, &target, w.torso_pitch_rad).map_err(|source| PatternError::Ik {
                style: self.name.clone(),
                t,
                side: if side == Side::Left { "left" } else { "right" },
                source,
            })?;
            q[k] = a.hip_yaw;
            q[2 + k] = a.hip_roll;
            q[4 + k] = a.hip_pitch;
            q[6 + k] = a.knee;
            q[8 + k] = a.ank_pitch;
            q[10 + k] = a.ank_roll;
        }
        // Arms: a shoulder is forward when the same-side leg is back (cos 2πφ = 1 at φ = 0,
        // where the right foot is rearmost). Both bus axes mirror, so both get the same sign.
        let arm = w.arm_swing_rad * (2.0 * PI * phi).cos();
        q[12] = self.shoulder_stand[0] + arm;
        q[13] = self.shoulder_stand[1] + arm;
        Ok(q)
    }

    /// Sample `cycles` whole cycles at `rate_hz`: (times s, poses).
    pub fn sample(&self, rate_hz: f64, cycles: usize) -> Result<(Vec<f64>, Vec<[f64; 14]>), PatternError> {
        let n = (cycles as f64 * self.params.period_s * rate_hz).round() as usize;
        let mut times = Vec::with_capacity(n + 1);
        let mut poses = Vec::with_capacity(n + 1);
        for k in 0..=n {
            let t = k as f64 / rate_hz;
            times.push(t);
            poses.push(self.pose(t)?);
        }
        Ok((times, poses))
    }

    /// Write the demonstration CSV (`time,<JOINTS>`, s and rad) to `path` (whole: written
    /// beside it, then renamed over it).
    pub fn write_csv(&self, path: &Path, rate_hz: f64, cycles: usize) -> Result<usize, PatternError> {
        use std::fmt::Write as _;
        let (times, poses) = self.sample(rate_hz, cycles)?;
        let mut text = String::from("# synergait walking pattern, style '");
        text.push_str(&self.name);
        text.push_str("' (synergait pattern; radians, bus frame)\ntime");
        for j in JOINTS {
            text.push(',');
            text.push_str(j);
        }
        text.push('\n');
        for (t, q) in times.iter().zip(&poses) {
            let _ = write!(text, "{t:.6}");
            for v in q {
                let _ = write!(text, ",{v:.6}");
            }
            text.push('\n');
        }
        crate::files::write_atomic(path, text.as_bytes())
            .map_err(|source| PatternError::Io { path: path.to_path_buf(), source })?;
        Ok(times.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> WalkParams {
        WalkParams {
            period_s: 0.6,
            step_m: 0.04,
            lateral_m: 0.0,
            turn_deg: 0.0,
            foot_height_m: 0.04,
            sway_m: 0.02,
            sway_lead: 0.0,
            dsp_ratio: 0.2,
            height_m: 0.2,
            foot_x_m: 0.0,
            foot_y_m: 0.0,
            torso_pitch_rad: 0.0,
            arm_swing_rad: 0.2,
        }
    }

    fn pat(p: WalkParams) -> Pattern {
        let mut pt = Pattern {
            name: "t".into(),
            geometry: LegGeometry::OP3,
            params: p,
            shoulder_stand: [0.0, 0.0],
            min_foot_spacing_m: 0.07,
            widen_m: 0.0,
        };
        pt.widen_m = pt.limits_widening(None, 0.0).unwrap();
        pt
    }

    #[test]
    fn feet_alternate_and_travel_continuously() {
        let p = pat(params());
        let n = 600;
        let mut prev = (p.foot(Side::Right, 0.0), p.foot(Side::Left, 0.0));
        let (mut both_up, mut max_jump) = (0, 0.0f64);
        for k in 1..=n {
            let phi = k as f64 / n as f64;
            let (r, l) = (p.foot(Side::Right, phi % 1.0), p.foot(Side::Left, phi % 1.0));
            if r.z > 1e-9 && l.z > 1e-9 {
                both_up += 1;
            }
            max_jump = max_jump.max((r.x - prev.0.x).abs()).max((l.x - prev.1.x).abs()).max((r.z - prev.0.z).abs());
            prev = (r, l);
        }
        assert_eq!(both_up, 0, "never both feet in the air");
        assert!(max_jump < 0.002, "foot trajectories are continuous (largest step {max_jump} m per 1/600 cycle)");
        // The right foot is lifted at a quarter cycle, the left at three quarters.
        assert!(p.foot(Side::Right, 0.25).z > 0.03 && p.foot(Side::Left, 0.25).z == 0.0);
        assert!(p.foot(Side::Left, 0.75).z > 0.03 && p.foot(Side::Right, 0.75).z == 0.0);
    }

    #[test]
    fn stance_foot_moves_back_at_walking_speed() {
        let w = params();
        let p = pat(w.clone());
        // Left stance around φ = 0.25: d x / d t = −(2·step)/period.
        let h = 1e-4;
        let v = (p.foot(Side::Left, 0.25 + h).x - p.foot(Side::Left, 0.25 - h).x) / (2.0 * h * w.period_s);
        assert!((v + 2.0 * w.step_m / w.period_s).abs() < 1e-9, "{v}");
    }

    #[test]
    fn turning_yaws_both_feet_and_straight_does_not() {
        let p = pat(WalkParams { turn_deg: 30.0, ..params() });
        let (_, poses) = p.sample(100.0, 2).unwrap();
        let max_yaw = poses.iter().map(|q| q[0].abs().max(q[1].abs())).fold(0.0, f64::max);
        assert!(max_yaw > 0.05, "{max_yaw}");
        let (_, straight) = pat(params()).sample(100.0, 2).unwrap();
        assert!(straight.iter().all(|q| q[0] == 0.0 && q[1] == 0.0));
    }

    #[test]
    fn sideways_steps_lead_out_follow_in_and_keep_the_spacing() {
        let w = WalkParams { step_m: 0.0, lateral_m: 0.025, ..params() };
        let p = pat(w.clone());
        // Left stance around φ = 0.25: the foot moves right under the body at 2 · lateral / period.
        let h = 1e-4;
        let v = (p.foot(Side::Left, 0.25 + h).y - p.foot(Side::Left, 0.25 - h).y) / (2.0 * h * w.period_s);
        assert!((v + 2.0 * w.lateral_m / w.period_s).abs() < 1e-9, "{v}");
        // The left (leading) foot swings outward (+y), the right one follows inward (+y too).
        assert!(p.foot(Side::Left, 0.95).y > p.foot(Side::Left, 0.55).y);
        assert!(p.foot(Side::Right, 0.45).y > p.foot(Side::Right, 0.05).y);
        // Wide after the leading step (φ = 0), narrow after the following one (φ = 0.5), never
        // below the minimum spacing. The widening is taken from both feet's sideways extremes,
        // which they never reach at once (the double support), so the narrowest moment is up to
        // 2 · |a| · d / (2 (1 − f)) = 5 mm wider here.
        let spacing: Vec<f64> = (0..600).map(|k| p.foot_spacing(k as f64 / 600.0)).collect();
        let min = spacing.iter().copied().fold(f64::INFINITY, f64::min);
        assert!((0.07 - 1e-9..0.07 + 0.0051).contains(&min), "narrowest {min}");
        assert!(p.foot_spacing(0.0) > p.foot_spacing(0.5) + 0.04, "{} vs {}", p.foot_spacing(0.0), p.foot_spacing(0.5));
        // Stepping right mirrors it.
        let r = pat(WalkParams { lateral_m: -0.025, ..w });
        assert!(r.foot_spacing(0.5) > r.foot_spacing(0.0) + 0.04);
        assert!((0..600).all(|k| r.foot_spacing(k as f64 / 600.0) >= 0.07 - 1e-9));
    }

    #[test]
    fn sideways_poses_solve_and_the_ankles_follow_the_feet() {
        use crate::pattern::ik::{leg_fk, LegAngles};
        let p = pat(WalkParams { step_m: 0.0, lateral_m: 0.025, sway_m: 0.0, ..params() });
        let g = LegGeometry::OP3;
        let (_, poses) = p.sample(100.0, 1).unwrap();
        let mut max_roll = 0.0f64;
        for (k, q) in poses.iter().enumerate() {
            let leg = |i: usize| LegAngles {
                hip_yaw: q[i],
                hip_roll: q[2 + i],
                hip_pitch: q[4 + i],
                knee: q[6 + i],
                ank_pitch: q[8 + i],
                ank_roll: q[10 + i],
            };
            let (_, right) = leg_fk(&g, Side::Right, &leg(0));
            let (_, left) = leg_fk(&g, Side::Left, &leg(1));
            // Ankle points in the torso frame, their lateral distance as the pattern meant it.
            let gap = (g.hip_y_m + left[1]) - (-g.hip_y_m + right[1]);
            let phi = (k as f64 / 100.0 / p.params.period_s).rem_euclid(1.0);
            assert!(
                (gap - p.foot_spacing(phi)).abs() < 1e-9,
                "t = {} s: {gap} vs {}",
                k as f64 / 100.0,
                p.foot_spacing(phi)
            );
            max_roll = max_roll.max(q[2].abs()).max(q[3].abs());
        }
        assert!(max_roll > 0.05, "the hips roll to step sideways ({max_roll} rad)");
    }

    #[test]
    fn pose_is_periodic_and_errors_name_the_style() {
        let p = pat(params());
        let (a, b) = (p.pose(0.1).unwrap(), p.pose(0.1 + 0.6).unwrap());
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-9);
        }
        let e = pat(WalkParams { height_m: 0.2205, step_m: 0.08, ..params() }).sample(100.0, 2).unwrap_err();
        assert!(e.to_string().contains("style 't'") && e.to_string().contains("out of reach"), "{e}");
    }

    #[test]
    fn with_the_sole_limit_the_turning_feet_keep_the_gap_at_every_phase() {
        use crate::pattern::sole::gap;
        let sole = Sole { length_m: 0.127, width_m: 0.078, forward_m: 0.0, outward_m: 0.0125 };
        for (step, turn) in [(0.05, 45.0), (0.0, 45.0), (0.0, -45.0), (0.05, -30.0)] {
            let mut p = pat(WalkParams { step_m: step, turn_deg: turn, ..params() });
            // The soles' gap over a cycle with the pattern's widening.
            let narrowest = |p: &Pattern| {
                (0..1000)
                    .map(|k| {
                        let phi = k as f64 / 1000.0;
                        gap(
                            &sole,
                            p.ground_pose(Side::Left, phi, p.widen_m),
                            p.ground_pose(Side::Right, phi, p.widen_m),
                        )
                    })
                    .fold(f64::INFINITY, f64::min)
            };
            let before = narrowest(&p);
            assert!(before < 0.01, "step {step} turn {turn}: without the limit the soles come close ({before} m)");
            p.widen_m = p.limits_widening(Some(&sole), 0.017).unwrap();
            let after = narrowest(&p);
            assert!(after >= 0.017 - 1e-4, "step {step} turn {turn}: {after} m at {} m wider", p.widen_m);
            // ... and the poses solve with the ankle points as wide as the widening says.
            let (_, poses) = p.sample(100.0, 1).unwrap();
            assert!(poses.iter().all(|q| q.iter().all(|v| v.is_finite())));
            assert!(
                (p.foot_spacing(0.0)
                    - (0.07 + 2.0 * p.widen_m)
                    - (p.foot(Side::Left, 0.0).y - p.foot(Side::Right, 0.0).y))
                    .abs()
                    < 1e-12
            );
        }
    }
}
