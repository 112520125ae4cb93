//! Retargeting human motion capture onto a robot: anatomical joint angles from a BVH clip by
//! forward kinematics, then a per-robot-joint linear map (config `config/retarget/op3.toml`)
//! into the robot's bus frame, clamped to its joint limits, written as a CSV demonstration
//! (`time,<robot joints…>`, radians) that [`super::load`] reads like any other.
//!
//! # Why anatomical angles and not the BVH channels
//! BVH local rotations are relative to each file's rest frames: Bandai's bone axes lie along
//! local X with non-identity rest frames, so a straight knee reads near π on some channel and
//! flexion shows up on another. Every angle here comes from GLOBAL joint positions and segment
//! orientations (FK of the whole hierarchy), expressed in frames built from the skeleton itself,
//! so the same code serves Bandai, CMU (both cgspeed families) and Xia clips, in any length unit
//! and with any rest frames.
//!
//! # Frames (all right-handed, robot-like axes: x forward, y left, z up)
//! - **Pelvis** `P`: y = left hip joint − right hip joint; z = the trunk axis (mid-hip → neck,
//!   head if there is no neck) made orthogonal to y; x = y × z. Hip angles are relative to `P`,
//!   as the robot's hip joints are relative to its torso, so a trunk lean shows up as hip flexion.
//! - **Torso** `T`: y = left shoulder (upper-arm) joint − right one; z = the trunk axis; x = y × z.
//! - **Thigh / shank**: z = up along the segment (knee → hip, ankle → knee), **foot**: x = ankle →
//!   toe (the ankle joint's first child joint, or its End Site). Their lateral axis (y) is a
//!   fixed axis in the BVH joint's own frame, calibrated per clip (this removes each file's
//!   rest-frame convention): the mean hinge axis of the knee (thigh × shank, for thigh and shank)
//!   or of the ankle (foot × shank), which points left when the joint flexes; where a hinge hardly
//!   bends in the clip, the direction that on average matches the pelvis's y. It is then made
//!   orthogonal to the segment's long axis.
//!
//! # Angles (radians; the same sign convention on both sides, mirrored)
//! Positive = hip flexion (thigh forward), hip abduction (foot away from the midline), hip
//! internal rotation (toes inward), knee flexion, ankle dorsiflexion (toes up), ankle inversion
//! (sole facing inward), shoulder flexion (arm forward), shoulder abduction (arm out to the side;
//! 0 = hanging), elbow flexion (0 = straight), neck flexion (head forward/down relative to the
//! torso), trunk flexion (trunk axis forward of the world vertical).
//! The hip is decomposed as the robot's chain, `R_P→thigh = Rz(yaw) · Rx(roll) · Ry(pitch)`, so
//! the thigh direction is reproduced exactly by yaw/roll/pitch joints; the ankle as
//! `R_shank→foot = Ry(pitch) · Rx(roll)` (ankle pitch then roll); the knee as the pitch of
//! `R_thigh→shank`. The foot vector of a human points forward and down in neutral stance, so
//! dorsiflexion has a constant offset (≈ −0.3…−0.5 rad); retargeting uses deviations from a
//! mean, so offsets of this kind cancel.
//!
//! # Mapping onto the robot
//! Per robot joint: `q = offset + sign · Σ scale_i · (a_i − mean_i)`, then clamped to the joint's
//! limits. `mean_i` is the clip's own mean of the anatomical angle (or a reference clip's, so a
//! style's posture relative to a neutral walk is kept). A human walks on a nearly straight
//! stance leg and the OP3 crouched, so the motion is carried as deviations scaled onto the
//! robot's standing pose (`offset` = the standing angle), not as absolute angles.

use super::bvh::Bvh;
use super::error::DemoError;
use super::joints::JointSet;
use super::load::frame0_is_tpose;
use super::rotation::Axis;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Names of the anatomical angles [`anatomical_angles`] computes, in output order (radians;
/// sign conventions in the module docs).
pub const ANGLE_NAMES: [&str; 20] = [
    "l_hip_flexion",
    "l_hip_abduction",
    "l_hip_rotation",
    "l_knee_flexion",
    "l_ankle_dorsiflexion",
    "l_ankle_inversion",
    "l_shoulder_flexion",
    "l_shoulder_abduction",
    "l_elbow_flexion",
    "r_hip_flexion",
    "r_hip_abduction",
    "r_hip_rotation",
    "r_knee_flexion",
    "r_ankle_dorsiflexion",
    "r_ankle_inversion",
    "r_shoulder_flexion",
    "r_shoulder_abduction",
    "r_elbow_flexion",
    "neck_flexion",
    "trunk_flexion",
];

/// Errors of retargeting. Each names the file and, for configs, the key and what was expected.
#[derive(Debug, thiserror::Error)]
pub enum RetargetError {
    /// Reading or parsing the BVH failed.
    #[error(transparent)]
    Demo(#[from] DemoError),
    /// A file could not be read.
    #[error("{}: cannot read file: {error}", .file.display())]
    Io {
        /// The file.
        file: PathBuf,
        /// The OS error (in the message, not chained, so it prints once).
        error: std::io::Error,
    },
    /// A retarget config (or the limits file it names) is malformed or inconsistent.
    #[error("{}: `{key}`: expected {expected}, found {found}", .file.display())]
    Config {
        /// The TOML file.
        file: PathBuf,
        /// The key (e.g. `joint[3].source`).
        key: String,
        /// What was expected.
        expected: String,
        /// What was found.
        found: String,
    },
    /// The skeleton lacks a joint the anatomical angles need.
    #[error("{}: skeleton (family `{family}`) has no {what}", .file.display())]
    MissingJoint {
        /// The BVH file.
        file: PathBuf,
        /// Detected skeleton family.
        family: String,
        /// The missing joint and the names tried.
        what: String,
    },
    /// A frame or segment has no defined direction (zero-length bone, coincident hip joints).
    #[error("{}: frame {frame}: {what}", .file.display())]
    Degenerate {
        /// The BVH file.
        file: PathBuf,
        /// 0-based frame (of the kept frames).
        frame: usize,
        /// What is degenerate.
        what: String,
    },
}

/// Options of [`anatomical_angles`].
#[derive(Debug, Clone, PartialEq)]
pub struct AnatomyOptions {
    /// Joint set whose per-family alias tables find the joints (default: the paper's 17).
    pub joint_set: JointSet,
    /// World vertical axis of the file (Y for every dataset here); used for trunk flexion only.
    pub up_axis: Axis,
    /// Drop a cgspeed T-pose frame 0: `None` = auto-detect, `Some(b)` = always / never.
    pub drop_frame0: Option<bool>,
}

impl Default for AnatomyOptions {
    fn default() -> Self {
        AnatomyOptions { joint_set: JointSet::default_set(), up_axis: Axis::Y, drop_frame0: None }
    }
}

/// Anatomical joint angles of a clip, one series per [`ANGLE_NAMES`] entry.
#[derive(Debug, Clone, PartialEq)]
pub struct AnatomicalAngles {
    /// The BVH file.
    pub source: PathBuf,
    /// Skeleton family detected.
    pub family: String,
    /// Angle names ([`ANGLE_NAMES`]).
    pub names: Vec<String>,
    /// Seconds per frame (the file's `Frame Time:`).
    pub frame_time_s: f64,
    /// Whether a T-pose frame 0 was dropped.
    pub tpose_dropped: bool,
    /// `values[a][f]`: angle `a` at kept frame `f`, radians.
    pub values: Vec<Vec<f64>>,
    /// What reading the file let pass with a warning (e.g. a MOTION section one frame off its
    /// `Frames:` header); empty for a clean file.
    pub warnings: Vec<String>,
}

impl AnatomicalAngles {
    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.values.first().map_or(0, Vec::len)
    }
    /// The series of the angle called `name`, radians.
    pub fn get(&self, name: &str) -> Option<&[f64]> {
        self.names.iter().position(|n| n == name).map(|i| self.values[i].as_slice())
    }
    /// Mean of every angle over the clip, radians, in [`Self::names`] order.
    pub fn means(&self) -> Vec<f64> {
        self.values.iter().map(|v| v.iter().sum::<f64>() / v.len().max(1) as f64).collect()
    }
}

/// Global rotations and positions (file units) of every joint at frame `f`, one pass.
fn fk(bvh: &Bvh, f: usize) -> (Vec<UnitQuaternion<f64>>, Vec<Vector3<f64>>) {
    let n = bvh.joints.len();
    let mut q = vec![UnitQuaternion::identity(); n];
    let mut p = vec![Vector3::zeros(); n];
    for j in 0..n {
        let (pq, pp) = match bvh.joints[j].parent {
            Some(par) => (q[par], p[par]),
            None => (UnitQuaternion::identity(), Vector3::zeros()),
        };
        p[j] = pp + pq * bvh.local_translation(j, f);
        q[j] = pq * bvh.local_rotation(j, f);
    }
    (q, p)
}

/// Frame with `z` primary and `y` made orthogonal to it (columns x, y, z).
fn frame_zy(z: &Vector3<f64>, y: &Vector3<f64>) -> Option<Matrix3<f64>> {
    let z = z.try_normalize(1e-12)?;
    let y = (y - z * y.dot(&z)).try_normalize(1e-9)?;
    Some(Matrix3::from_columns(&[y.cross(&z), y, z]))
}

/// Frame with `x` primary and `y` made orthogonal to it (columns x, y, z).
fn frame_xy(x: &Vector3<f64>, y: &Vector3<f64>) -> Option<Matrix3<f64>> {
    let x = x.try_normalize(1e-12)?;
    let y = (y - x * y.dot(&x)).try_normalize(1e-9)?;
    Some(Matrix3::from_columns(&[x, y, x.cross(&y)]))
}

/// Per side: BVH indices of hip, knee, ankle, toe, shoulder, elbow, wrist.
struct Side {
    hip: usize,
    knee: usize,
    ankle: usize,
    toe: Toe,
    shoulder: usize,
    elbow: usize,
    wrist: usize,
}

/// The point that gives the foot's direction.
#[derive(Clone, Copy)]
enum Toe {
    /// A child joint of the ankle.
    Joint(usize),
    /// The ankle's End Site, offset in the ankle frame (file units).
    EndSite(Vector3<f64>),
}

/// Compute the anatomical angles of every kept frame of `bvh` (see the module docs).
/// `file` names the clip in errors.
pub fn anatomical_angles(bvh: &Bvh, file: &Path, opts: &AnatomyOptions) -> Result<AnatomicalAngles, RetargetError> {
    let set = &opts.joint_set;
    let map = set.map_bvh(bvh, false, file)?;
    let family = map.family.clone();
    let joint = |name: &str| -> Result<usize, RetargetError> {
        set.index_of(name).and_then(|i| map.bvh_joint[i]).ok_or_else(|| RetargetError::MissingJoint {
            file: file.to_path_buf(),
            family: family.clone(),
            what: format!("`{name}` joint (joint set `{}`)", set.name),
        })
    };
    let side = |s: &str| -> Result<Side, RetargetError> {
        let ankle = joint(&format!("{s}_ankle"))?;
        let toe = match bvh.joints.iter().position(|j| j.parent == Some(ankle)) {
            Some(c) => Toe::Joint(c),
            None => match bvh.joints[ankle].end_sites.first() {
                Some(e) => Toe::EndSite(*e),
                None => {
                    return Err(RetargetError::MissingJoint {
                        file: file.to_path_buf(),
                        family: family.clone(),
                        what: format!(
                            "toe for the foot direction (a child joint or End Site of `{}`)",
                            bvh.joints[ankle].name
                        ),
                    })
                }
            },
        };
        Ok(Side {
            hip: joint(&format!("{s}_hip"))?,
            knee: joint(&format!("{s}_knee"))?,
            ankle,
            toe,
            shoulder: joint(&format!("{s}_shoulder"))?,
            elbow: joint(&format!("{s}_elbow"))?,
            wrist: joint(&format!("{s}_wrist"))?,
        })
    };
    let (left, right) = (side("l")?, side("r")?);
    let head = joint("head")?;
    let neck = set.index_of("neck").and_then(|i| map.bvh_joint[i]).unwrap_or(head);
    let up = opts.up_axis.unit();
    let n = bvh.frames();
    let drop = match opts.drop_frame0 {
        Some(b) => b,
        None => frame0_is_tpose(bvh, set, &map, &up),
    };
    let first = usize::from(drop);
    if n < first + 2 {
        return Err(DemoError::TooFewFrames { file: file.to_path_buf(), found: n.saturating_sub(first) }.into());
    }
    #[allow(clippy::type_complexity)] // (joint rotations, joint positions) per frame
    let frames: Vec<(Vec<UnitQuaternion<f64>>, Vec<Vector3<f64>>)> = (first..n).map(|f| fk(bvh, f)).collect();
    let degenerate = |frame: usize, what: &str| RetargetError::Degenerate {
        file: file.to_path_buf(),
        frame,
        what: what.to_string(),
    };
    // Pelvis and torso frames per frame.
    let mut pelvis = Vec::with_capacity(frames.len());
    let mut torso = Vec::with_capacity(frames.len());
    for (k, (_, p)) in frames.iter().enumerate() {
        let mid_hip = (p[left.hip] + p[right.hip]) * 0.5;
        let trunk = p[neck] - mid_hip;
        pelvis.push(
            frame_zy(&trunk, &(p[left.hip] - p[right.hip]))
                .ok_or_else(|| degenerate(k, "hip joints coincide or the trunk axis is along the hip axis"))?,
        );
        torso.push(
            frame_zy(&trunk, &(p[left.shoulder] - p[right.shoulder]))
                .ok_or_else(|| degenerate(k, "shoulder joints coincide or lie on the trunk axis"))?,
        );
    }
    // Calibrated lateral axis of a segment carried by BVH joint `j`: mean of the pelvis y in j's frame.
    let lateral = |j: usize, what: &str| -> Result<Vector3<f64>, RetargetError> {
        let s: Vector3<f64> =
            frames.iter().zip(&pelvis).map(|((q, _), pf)| q[j].inverse() * pf.column(1).into_owned()).sum();
        s.try_normalize(1e-9).ok_or_else(|| degenerate(0, &format!("cannot calibrate the lateral axis of the {what}")))
    };
    // Hinge-calibrated lateral axis of the segment carried by BVH joint `j`: the mean, in j's
    // frame, of the hinge axis `a × b` (knee: thigh × shank; ankle: foot × shank), weighted by
    // the hinge's sine, which points left when the joint flexes. Falls back to `lateral` when the
    // hinge hardly bends in the clip (mean sine < 0.05 rad).
    let hinge =
        |j: usize, axes: &dyn Fn(&[Vector3<f64>]) -> Vector3<f64>, what: &str| -> Result<Vector3<f64>, RetargetError> {
            let s: Vector3<f64> = frames.iter().map(|(q, p)| q[j].inverse() * axes(p)).sum();
            if s.norm() > 0.05 * frames.len() as f64 {
                Ok(s.normalize())
            } else {
                lateral(j, what)
            }
        };
    let mut values = vec![Vec::with_capacity(frames.len()); ANGLE_NAMES.len()];
    for (si, s) in [&left, &right].into_iter().enumerate() {
        let m = if si == 0 { 1.0 } else { -1.0 };
        let toe_of = |q: &[UnitQuaternion<f64>], p: &[Vector3<f64>]| match s.toe {
            Toe::Joint(c) => p[c],
            Toe::EndSite(o) => p[s.ankle] + q[s.ankle] * o,
        };
        let unit = |v: Vector3<f64>| v.try_normalize(1e-12).unwrap_or_else(Vector3::zeros);
        let knee_axis = |p: &[Vector3<f64>]| unit(p[s.knee] - p[s.hip]).cross(&unit(p[s.ankle] - p[s.knee]));
        let lat_thigh = hinge(s.hip, &knee_axis, "thigh")?;
        let lat_shank = hinge(s.knee, &knee_axis, "shank")?;
        let lat_foot = {
            let sum: Vector3<f64> = frames
                .iter()
                .map(|(q, p)| {
                    q[s.ankle].inverse() * unit(toe_of(q, p) - p[s.ankle]).cross(&unit(p[s.ankle] - p[s.knee]))
                })
                .sum();
            if sum.norm() > 0.05 * frames.len() as f64 {
                sum.normalize()
            } else {
                lateral(s.ankle, "foot")?
            }
        };
        let base = 9 * si;
        for (k, (q, p)) in frames.iter().enumerate() {
            let pf = &pelvis[k];
            let toe = toe_of(q, p);
            let thigh_v = p[s.knee] - p[s.hip];
            let shank_v = p[s.ankle] - p[s.knee];
            let foot_v = toe - p[s.ankle];
            let thigh =
                frame_zy(&-thigh_v, &(q[s.hip] * lat_thigh)).ok_or_else(|| degenerate(k, "zero-length thigh"))?;
            let shank =
                frame_zy(&-shank_v, &(q[s.knee] * lat_shank)).ok_or_else(|| degenerate(k, "zero-length shank"))?;
            let foot = frame_xy(&foot_v, &(q[s.ankle] * lat_foot)).ok_or_else(|| degenerate(k, "zero-length foot"))?;
            // Hip: P^T·thigh = Rz(yaw)·Rx(roll)·Ry(pitch).
            let r = pf.transpose() * thigh;
            let roll = r[(2, 1)].clamp(-1.0, 1.0).asin();
            let yaw = (-r[(0, 1)]).atan2(r[(1, 1)]);
            let pitch = (-r[(2, 0)]).atan2(r[(2, 2)]);
            values[base].push(-pitch);
            values[base + 1].push(m * roll);
            values[base + 2].push(-m * yaw);
            // Knee: pitch of thigh^T·shank (rotation about +y = shank backwards = flexion).
            let rk = thigh.transpose() * shank;
            values[base + 3].push((-rk[(2, 0)]).atan2(rk[(0, 0)]));
            // Ankle: shank^T·foot = Ry(pitch)·Rx(roll).
            let ra = shank.transpose() * foot;
            values[base + 4].push(-(-ra[(2, 0)]).atan2(ra[(0, 0)]));
            values[base + 5].push(-m * (-ra[(1, 2)]).atan2(ra[(1, 1)]));
            // Shoulder and elbow from the arm vectors in the torso frame.
            let tf = &torso[k];
            let upper = tf.transpose() * (p[s.elbow] - p[s.shoulder]);
            let fore = tf.transpose() * (p[s.wrist] - p[s.elbow]);
            let (un, fnorm) = (upper.norm(), fore.norm());
            if un < 1e-12 || fnorm < 1e-12 {
                return Err(degenerate(k, "zero-length upper arm or forearm"));
            }
            values[base + 6].push(upper.x.atan2(-upper.z));
            values[base + 7].push((m * upper.y / un).clamp(-1.0, 1.0).asin());
            values[base + 8].push((upper.dot(&fore) / (un * fnorm)).clamp(-1.0, 1.0).acos());
        }
    }
    for (k, (_, p)) in frames.iter().enumerate() {
        let tf = &torso[k];
        let h = tf.transpose() * (p[head] - p[neck]);
        // Head joint at the neck (no neck joint): no neck angle.
        values[18].push(if h.norm() < 1e-12 { 0.0 } else { h.x.atan2(h.z) });
        let pf = &pelvis[k];
        let trunk = pf.column(2).into_owned();
        let fwd = pf.column(1).cross(&up);
        values[19].push(match fwd.try_normalize(1e-9) {
            Some(fw) => trunk.dot(&fw).atan2(trunk.dot(&up)),
            None => 0.0,
        });
    }
    Ok(AnatomicalAngles {
        source: file.to_path_buf(),
        family,
        names: ANGLE_NAMES.iter().map(|s| s.to_string()).collect(),
        frame_time_s: bvh.frame_time_s,
        tpose_dropped: drop,
        values,
        warnings: Vec::new(),
    })
}

/// Read and parse a BVH file and compute its anatomical angles. The parse is as lenient as
/// `learn`'s (a MOTION section one frame off its header passes, recorded in `warnings`).
pub fn anatomical_angles_file(path: &Path, opts: &AnatomyOptions) -> Result<AnatomicalAngles, RetargetError> {
    let bytes = std::fs::read(path).map_err(|error| RetargetError::Io { file: path.to_path_buf(), error })?;
    let (bvh, warnings) = Bvh::parse_lenient(&String::from_utf8_lossy(&bytes), path)?;
    Ok(AnatomicalAngles { warnings, ..anatomical_angles(&bvh, path, opts)? })
}

/// One term of a robot joint's map: `scale · (angle − mean)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Term {
    /// Anatomical angle name (one of [`ANGLE_NAMES`]).
    pub source: String,
    /// Gain, rad per rad.
    pub scale: f64,
}

/// The map of one robot joint: `q = offset + sign · Σ terms`, clamped to `limits`.
#[derive(Debug, Clone, PartialEq)]
pub struct JointMap {
    /// Robot (bus) joint name.
    pub robot: String,
    /// ±1: the bus direction of the anatomical angle (from the robot's joint axes).
    pub sign: f64,
    /// Bus angle at the anatomical mean (the robot's standing angle), rad.
    pub offset: f64,
    /// Terms summed before `sign`.
    pub terms: Vec<Term>,
    /// Bus limits `[min, max]`, rad.
    pub limits: [f64; 2],
}

/// A retarget config: robot joints in output (CSV column) order.
#[derive(Debug, Clone, PartialEq)]
pub struct RetargetConfig {
    /// The file it came from.
    pub path: PathBuf,
    /// Robot joint maps.
    pub joints: Vec<JointMap>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ConfigFile {
    /// Read separately by [`RetargetConfig::load`] (the path is resolved there).
    #[serde(rename = "limits")]
    _limits: String,
    #[serde(rename = "joint")]
    joints: Vec<JointFile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JointFile {
    op3: String,
    source: Option<String>,
    scale: Option<f64>,
    terms: Option<Vec<TermFile>>,
    sign: f64,
    offset: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TermFile {
    source: String,
    scale: f64,
}

impl RetargetConfig {
    /// Read a retarget config; its `limits` path is relative to the config's folder.
    pub fn load(path: &Path) -> Result<Self, RetargetError> {
        let text =
            std::fs::read_to_string(path).map_err(|error| RetargetError::Io { file: path.to_path_buf(), error })?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let cfg_err = |key: &str, expected: &str, found: String| RetargetError::Config {
            file: path.to_path_buf(),
            key: key.into(),
            expected: expected.into(),
            found,
        };
        let raw: toml::Value = toml::from_str(&text).map_err(|e| cfg_err("<file>", "valid TOML", e.to_string()))?;
        let lpath = match raw.get("limits").and_then(|v| v.as_str()) {
            Some(l) => dir.join(l),
            None => {
                return Err(cfg_err(
                    "limits",
                    "a path (string) to a control config with a [limits] table",
                    "nothing".into(),
                ))
            }
        };
        let ltext =
            std::fs::read_to_string(&lpath).map_err(|error| RetargetError::Io { file: lpath.clone(), error })?;
        Self::from_toml_str(&text, path, &ltext, &lpath)
    }

    /// Parse a retarget config from `text` (`path` names it in errors) with the limits file's
    /// text `limits_text` (`limits_path` names it; its `[limits]` table gives `name = [min, max]`
    /// in radians).
    pub fn from_toml_str(
        text: &str,
        path: &Path,
        limits_text: &str,
        limits_path: &Path,
    ) -> Result<Self, RetargetError> {
        let err = |file: &Path, key: String, expected: &str, found: String| RetargetError::Config {
            file: file.to_path_buf(),
            key,
            expected: expected.into(),
            found,
        };
        let file: ConfigFile = toml::from_str(text).map_err(|e| {
            let msg = e.to_string();
            err(path, "<file>".into(), "a retarget config (`limits = \"…\"` and [[joint]] tables with op3, source+scale or terms, sign, offset)", msg.trim().replace('\n', " "))
        })?;
        let lval: toml::Value =
            toml::from_str(limits_text).map_err(|e| err(limits_path, "<file>".into(), "valid TOML", e.to_string()))?;
        let Some(ltable) = lval.get("limits").and_then(|v| v.as_table()) else {
            return Err(err(
                limits_path,
                "limits".into(),
                "a [limits] table of `joint = [min, max]` (rad)",
                "none".into(),
            ));
        };
        let mut limits: BTreeMap<String, [f64; 2]> = BTreeMap::new();
        for (k, v) in ltable {
            let pair = v.as_array().and_then(|a| match a.as_slice() {
                [a, b] => Some([
                    a.as_float().or(a.as_integer().map(|i| i as f64))?,
                    b.as_float().or(b.as_integer().map(|i| i as f64))?,
                ]),
                _ => None,
            });
            match pair {
                Some([lo, hi]) if lo.is_finite() && hi.is_finite() && lo <= hi => {
                    limits.insert(k.clone(), [lo, hi]);
                }
                _ => {
                    return Err(err(
                        limits_path,
                        format!("limits.{k}"),
                        "[min, max] with finite min ≤ max (rad)",
                        v.to_string(),
                    ))
                }
            }
        }
        if file.joints.is_empty() {
            return Err(err(path, "joint".into(), "at least one [[joint]]", "none".into()));
        }
        let mut joints = Vec::new();
        for (i, j) in file.joints.into_iter().enumerate() {
            let key = |k: &str| format!("joint[{i}].{k}");
            if joints.iter().any(|m: &JointMap| m.robot == j.op3) {
                return Err(err(path, key("op3"), "each robot joint once", format!("`{}` again", j.op3)));
            }
            let Some(&lim) = limits.get(&j.op3) else {
                return Err(err(
                    path,
                    key("op3"),
                    &format!("a joint with limits in {}", limits_path.display()),
                    format!("`{}` (known: {})", j.op3, limits.keys().cloned().collect::<Vec<_>>().join(", ")),
                ));
            };
            if j.sign != 1.0 && j.sign != -1.0 {
                return Err(err(path, key("sign"), "1.0 or -1.0", j.sign.to_string()));
            }
            if !j.offset.is_finite() {
                return Err(err(path, key("offset"), "a finite angle (rad)", j.offset.to_string()));
            }
            let terms = match (j.source, j.scale, j.terms) {
                (Some(s), Some(sc), None) => vec![Term { source: s, scale: sc }],
                (None, None, Some(t)) if !t.is_empty() => {
                    t.into_iter().map(|t| Term { source: t.source, scale: t.scale }).collect()
                }
                _ => {
                    return Err(err(
                        path,
                        key("source"),
                        "either `source` and `scale`, or a non-empty `terms` list",
                        "neither or both".into(),
                    ))
                }
            };
            for (t, term) in terms.iter().enumerate() {
                if !ANGLE_NAMES.contains(&term.source.as_str()) {
                    return Err(err(
                        path,
                        format!("joint[{i}] ({}) source #{t}", j.op3),
                        &format!("one of {}", ANGLE_NAMES.join(", ")),
                        format!("`{}`", term.source),
                    ));
                }
                if !term.scale.is_finite() {
                    return Err(err(
                        path,
                        format!("joint[{i}] ({}) scale #{t}", j.op3),
                        "a finite gain",
                        term.scale.to_string(),
                    ));
                }
            }
            joints.push(JointMap { robot: j.op3, sign: j.sign, offset: j.offset, terms, limits: lim });
        }
        Ok(RetargetConfig { path: path.to_path_buf(), joints })
    }
}

/// A retargeted clip in the robot's bus frame.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotMotion {
    /// Robot joint names (CSV columns after `time`).
    pub joints: Vec<String>,
    /// Sample times, s (0 at the first kept frame).
    pub times: Vec<f64>,
    /// `values[j][f]`: joint `j` at `times[f]`, rad (bus frame, within the limits).
    pub values: Vec<Vec<f64>>,
    /// Per joint: samples clamped to the limits.
    pub clamped: Vec<usize>,
}

impl RobotMotion {
    /// CSV text: header `time,<joints>`, one row per frame, radians.
    pub fn to_csv(&self) -> String {
        let mut s = String::from("time");
        for j in &self.joints {
            s.push(',');
            s.push_str(j);
        }
        s.push('\n');
        for (f, t) in self.times.iter().enumerate() {
            let _ = write!(s, "{t:.6}");
            for v in &self.values {
                let _ = write!(s, ",{:.6}", v[f]);
            }
            s.push('\n');
        }
        s
    }
}

/// Map anatomical angles onto the robot (see the module docs). `means`: the per-angle means to
/// take deviations from ([`AnatomicalAngles::means`] of this clip or of a reference clip), in
/// [`ANGLE_NAMES`] order; `None` (or a slice of another length) = this clip's.
pub fn retarget(angles: &AnatomicalAngles, cfg: &RetargetConfig, means: Option<&[f64]>) -> RobotMotion {
    let own = angles.means();
    let means = means.filter(|m| m.len() == own.len()).unwrap_or(&own);
    let n = angles.frames();
    let mut values = Vec::with_capacity(cfg.joints.len());
    let mut clamped = Vec::with_capacity(cfg.joints.len());
    for j in &cfg.joints {
        let idx: Vec<(usize, f64)> = j
            .terms
            .iter()
            .filter_map(|t| angles.names.iter().position(|a| *a == t.source).map(|i| (i, t.scale)))
            .collect();
        let mut c = 0;
        let v: Vec<f64> = (0..n)
            .map(|f| {
                let dev: f64 = idx.iter().map(|&(i, s)| s * (angles.values[i][f] - means[i])).sum();
                let q = j.offset + j.sign * dev;
                let qc = q.clamp(j.limits[0], j.limits[1]);
                if qc != q {
                    c += 1;
                }
                qc
            })
            .collect();
        values.push(v);
        clamped.push(c);
    }
    RobotMotion {
        joints: cfg.joints.iter().map(|j| j.robot.clone()).collect(),
        times: (0..n).map(|f| f as f64 * angles.frame_time_s).collect(),
        values,
        clamped,
    }
}
