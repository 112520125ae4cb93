//! The loading pipeline: file → joint rotations → resampled clip → gait cycles.

use super::bvh::Bvh;
use super::csv::parse_csv;
use super::error::DemoError;
use super::joints::{JointMapping, JointSet, MappedBy};
use super::rotation::{continuous_rotvecs, remove_heading, Axis};
use super::signal::{average_cycles, detect_cycles, resample, CycleOptions, Cycles};
use super::DataMatrix;
use nalgebra::{DMatrix, UnitQuaternion, Vector3};
use std::path::{Path, PathBuf};

/// Nominal adult leg length (hip joint to ankle joint), metres, for unit auto-detection.
pub const NOMINAL_LEG_LENGTH_M: f64 = 0.85;

/// What to do with a T-pose reference frame at frame 0 (cgspeed CMU conversions have one).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TposeMode {
    /// Drop frame 0 if it is detected as a T-pose: its joint rotations jump grossly to frame 1
    /// (RMS joint angle change > 0.25 rad and > 5× the clip's median frame-to-frame change)
    /// and both upper arms point within ~25° of horizontal.
    #[default]
    Auto,
    /// Always drop frame 0.
    Drop,
    /// Never drop a frame.
    Keep,
}

/// Length unit of a BVH file.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Units {
    /// Detect from the leg length (hip→knee→ankle OFFSETs ≈ 0.85 m); snapped to m, cm, mm,
    /// inch or foot when within 20 % of one, otherwise the continuous scale is used (CMU
    /// cgspeed files are in inches/0.45, ≈ 0.057 m per unit).
    #[default]
    Auto,
    /// Metres per file unit (e.g. 0.01 for centimetres).
    MetresPerUnit(f64),
}

/// Options for [`load`].
#[derive(Debug, Clone, PartialEq)]
pub struct LoadOptions {
    /// Joints to extract and how to find them (default: `config/joints/default.toml`).
    pub joint_set: JointSet,
    /// Common output rate of the whole-clip matrix, Hz (120).
    pub rate_hz: f64,
    /// Samples per average cycle (100).
    pub cycle_samples: usize,
    /// T-pose frame handling (Auto).
    pub drop_tpose: TposeMode,
    /// World vertical axis of BVH files, for heading removal (Y).
    pub up_axis: Axis,
    /// BVH length unit (Auto).
    pub units: Units,
    /// Treat `if_missing = "identity"` joints as required (false).
    pub strict: bool,
    /// CSV: the joint columns to use, in order (None = all non-time columns).
    pub csv_columns: Option<Vec<String>>,
    /// Gait-cycle detection settings (plausible period 0.5–2.5 s, reference `l_hip.`).
    pub cycle: CycleOptions,
}

impl Default for LoadOptions {
    fn default() -> Self {
        LoadOptions {
            joint_set: JointSet::default_set(),
            rate_hz: 120.0,
            cycle_samples: 100,
            drop_tpose: TposeMode::Auto,
            up_axis: Axis::Y,
            units: Units::Auto,
            strict: false,
            csv_columns: None,
            cycle: CycleOptions::default(),
        }
    }
}

/// Source file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SourceFormat {
    /// Biovision hierarchy.
    Bvh,
    /// CSV joint log.
    Csv,
}

/// What the loader found out about the source.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceInfo {
    /// File format.
    pub format: SourceFormat,
    /// BVH skeleton family (from the joint set), if BVH.
    pub family: Option<String>,
    /// Per joint-set joint: the file joint (BVH) or column (CSV) it came from (`None` = identity fill).
    pub joint_sources: Vec<(String, Option<String>)>,
    /// Joints filled with the identity rotation because the file lacks them.
    pub filled_identity: Vec<String>,
    /// BVH: per joint-set joint, how it was found (alias, skeleton structure, identity fill).
    /// CSV: every column by name.
    pub mapped_by: Vec<(String, MappedBy)>,
    /// BVH: the family detected by name whose aliases mapped fewer joints than the catch-all
    /// family's, which was used instead (`family` is then the catch-all).
    pub family_fallback_from: Option<String>,
    /// Things the loader accepted but the user should know (a frame count one off its header,
    /// joints mapped by structure, cycles dropped); the command-line tools print them.
    pub warnings: Vec<String>,
    /// Whether a T-pose frame 0 was dropped.
    pub tpose_dropped: bool,
    /// Frame rate of the file, Hz (BVH: 1 / `Frame Time:`, snapped to a whole number of Hz
    /// when within 1e-4 relative, since exporters print e.g. 0.0333333; CSV: mean step).
    pub source_rate_hz: f64,
    /// Frames (rows) in the file.
    pub source_frames: usize,
    /// Metres per file length unit (BVH).
    pub metres_per_unit: Option<f64>,
    /// Name of the detected unit (`"cm"`, `"in"`, `"0.0571 m"`, ...), BVH.
    pub units_label: Option<String>,
}

/// A loaded demonstration.
#[derive(Debug, Clone, PartialEq)]
pub struct Demonstration {
    /// The file it came from.
    pub source: PathBuf,
    /// The whole clip at `LoadOptions::rate_hz` (first column = first kept file frame, t = 0).
    /// BVH: 3 rotation-vector channels per joint (radians, continuous in time); CSV: one
    /// channel per column (radians).
    pub clip: DataMatrix,
    /// Gait cycles detected in `clip` (boundaries are column indices of `clip`).
    pub cycles: Cycles,
    /// BVH: world position of the pelvis joint, metres, 3 × frames (x, y, z in the file's
    /// world axes), same columns as `clip`. `None` for CSV.
    pub root_translation_m: Option<DMatrix<f64>>,
    /// Samples per average cycle requested at load time.
    pub cycle_samples: usize,
    /// Provenance details.
    pub info: SourceInfo,
}

impl Demonstration {
    /// The average gait cycle: each accepted whole cycle resampled to `samples` columns
    /// (phases j/samples), averaged, end-point gap removed by a linear ramp so the matrix is
    /// exactly periodic. `rate_hz` = samples / mean cycle duration; `period_s` = that duration.
    pub fn average_cycle(&self, samples: usize) -> Result<DataMatrix, DemoError> {
        if samples < 2 {
            return Err(DemoError::InvalidOption {
                file: self.source.clone(),
                message: format!("expected at least 2 samples per cycle, found {samples}"),
            });
        }
        let cyc = self.cycles.whole_cycles_s();
        if cyc.is_empty() {
            let reason = match (self.cycles.period_s, self.cycles.implausible_period_s) {
                (_, Some((p, r))) => format!(
                    "the legs repeat every {p:.2} s (autocorrelation {r:.2}), outside human walking; {}",
                    match self.info.format {
                        SourceFormat::Bvh => format!(
                            "the header's `Frame Time:` ({:.6} s, {:.1} frames per second) may be wrong",
                            1.0 / self.info.source_rate_hz,
                            self.info.source_rate_hz
                        ),
                        SourceFormat::Csv => "the time column may not be in seconds".to_string(),
                    }
                ),
                (None, None) => format!(
                    "no autocorrelation peak in the plausible range (clip {:.2} s)",
                    self.clip.frames() as f64 / self.clip.rate_hz
                ),
                (Some(p), None) => {
                    let why: Vec<String> = self.cycles.rejected.iter().map(|(_, w)| w.clone()).collect();
                    format!(
                        "period {p:.3} s detected but no boundary pair spans a clean whole cycle{}",
                        if why.is_empty() {
                            String::new()
                        } else {
                            format!(" (every interval dropped: {})", why.join("; "))
                        }
                    )
                }
            };
            return Err(DemoError::NoCycles { file: self.source.clone(), reason });
        }
        let period = cyc.iter().map(|(a, b)| b - a).sum::<f64>() / cyc.len() as f64;
        let data = average_cycles(&self.clip.data, self.clip.rate_hz, &cyc, samples);
        Ok(DataMatrix {
            channel_names: self.clip.channel_names.clone(),
            rate_hz: samples as f64 / period,
            data,
            period_s: Some(period),
            cycles: cyc.len(),
        })
    }

    /// The k-th accepted whole cycle alone, resampled to `samples` columns (not ramp-corrected
    /// against other cycles; its own end-point gap is removed the same way).
    pub fn cycle_matrix(&self, k: usize, samples: usize) -> Result<DataMatrix, DemoError> {
        let cyc = self.cycles.whole_cycles_s();
        let Some(&c) = cyc.get(k) else {
            return Err(DemoError::NoCycles {
                file: self.source.clone(),
                reason: format!("cycle {k} requested, {} whole cycles", cyc.len()),
            });
        };
        let data = average_cycles(&self.clip.data, self.clip.rate_hz, &[c], samples.max(2));
        Ok(DataMatrix {
            channel_names: self.clip.channel_names.clone(),
            rate_hz: samples as f64 / (c.1 - c.0),
            data,
            period_s: Some(c.1 - c.0),
            cycles: 1,
        })
    }
}

/// Load a demonstration: `.bvh` or `.csv` by extension (case-insensitive).
pub fn load(path: &Path, opts: &LoadOptions) -> Result<Demonstration, DemoError> {
    let ext = path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase());
    let read = || -> Result<String, DemoError> {
        let bytes = std::fs::read(path).map_err(|source| DemoError::Io { file: path.to_path_buf(), source })?;
        Ok(String::from_utf8_lossy(&bytes).into_owned())
    };
    match ext.as_deref() {
        Some("bvh") => load_bvh_str(&read()?, path, opts),
        Some("csv") => load_csv_str(&read()?, path, opts),
        _ => Err(DemoError::UnsupportedFormat { file: path.to_path_buf() }),
    }
}

fn check_opts(file: &Path, opts: &LoadOptions) -> Result<(), DemoError> {
    let bad = |m: String| Err(DemoError::InvalidOption { file: file.to_path_buf(), message: m });
    if !(opts.rate_hz.is_finite() && opts.rate_hz > 0.0 && opts.rate_hz <= 100_000.0) {
        return bad(format!("expected rate_hz in (0, 1e5], found {}", opts.rate_hz));
    }
    if opts.cycle_samples < 2 {
        return bad(format!("expected cycle_samples ≥ 2, found {}", opts.cycle_samples));
    }
    if let Units::MetresPerUnit(s) = opts.units {
        if !(s.is_finite() && s > 0.0) {
            return bad(format!("expected metres per unit > 0, found {s}"));
        }
    }
    if !(opts.cycle.min_period_s > 0.0 && opts.cycle.max_period_s > opts.cycle.min_period_s) {
        return bad("expected 0 < min_period_s < max_period_s".into());
    }
    Ok(())
}

/// Load BVH text (`file` names it in errors and in [`Demonstration::source`]).
pub fn load_bvh_str(text: &str, file: &Path, opts: &LoadOptions) -> Result<Demonstration, DemoError> {
    check_opts(file, opts)?;
    let (bvh, parse_warnings) = Bvh::parse_lenient(text, file)?;
    let mut d = from_bvh(&bvh, file, opts)?;
    d.info.warnings.splice(0..0, parse_warnings);
    Ok(d)
}

/// Per-frame rotations of the mapped joints (pelvis: global without heading; others local).
fn joint_rotations(
    bvh: &Bvh,
    set: &JointSet,
    map: &JointMapping,
    up: &Vector3<f64>,
    f: usize,
) -> Vec<UnitQuaternion<f64>> {
    set.joints
        .iter()
        .zip(&map.bvh_joint)
        .map(|(spec, bj)| match bj {
            None => UnitQuaternion::identity(),
            Some(b) if spec.root => remove_heading(&bvh.global(*b, f).0, up),
            Some(b) => bvh.local_rotation(*b, f),
        })
        .collect()
}

fn rms_angle(a: &[UnitQuaternion<f64>], b: &[UnitQuaternion<f64>]) -> f64 {
    let s: f64 = a.iter().zip(b).map(|(x, y)| x.angle_to(y).powi(2)).sum();
    (s / a.len().max(1) as f64).sqrt()
}

/// T-pose test for frame 0 (see [`TposeMode::Auto`]).
pub fn frame0_is_tpose(bvh: &Bvh, set: &JointSet, map: &JointMapping, up: &Vector3<f64>) -> bool {
    let n = bvh.frames();
    if n < 3 {
        return false;
    }
    let m = n.min(241);
    let rots: Vec<_> = (0..m).map(|f| joint_rotations(bvh, set, map, up, f)).collect();
    let d0 = rms_angle(&rots[0], &rots[1]);
    let mut rest: Vec<f64> = (1..m - 1).map(|f| rms_angle(&rots[f], &rots[f + 1])).collect();
    rest.sort_by(f64::total_cmp);
    let median = rest[rest.len() / 2];
    let jump = d0 > 0.25 && d0 > 5.0 * median;
    // arms horizontal in frame 0: shoulder → wrist direction within ~25° of the horizontal plane
    let arm = |s: &str, w: &str| -> Option<bool> {
        let (si, wi) = (set.index_of(s)?, set.index_of(w)?);
        let (bs, bw) = (map.bvh_joint[si]?, map.bvh_joint[wi]?);
        let d = bvh.global(bw, 0).1 - bvh.global(bs, 0).1;
        let l = d.norm();
        (l > 0.0).then(|| (d.dot(up) / l).abs() < 0.42)
    };
    let arms = match (arm("l_shoulder", "l_wrist"), arm("r_shoulder", "r_wrist")) {
        (Some(a), Some(b)) => a && b,
        (Some(a), None) | (None, Some(a)) => a,
        (None, None) => true,
    };
    jump && arms
}

fn detect_units(bvh: &Bvh, set: &JointSet, map: &JointMapping) -> (f64, String) {
    let chain = |h: &str, a: &str| -> Option<f64> {
        let (hi, ai) = (set.index_of(h)?, set.index_of(a)?);
        let (bh, ba) = (map.bvh_joint[hi]?, map.bvh_joint[ai]?);
        bvh.chain_length(bh, ba).filter(|l| *l > 0.0)
    };
    let Some(leg) = chain("l_hip", "l_ankle").or_else(|| chain("r_hip", "r_ankle")) else {
        return (1.0, "m (assumed: no hip→ankle chain to measure)".into());
    };
    let scale = NOMINAL_LEG_LENGTH_M / leg;
    for (name, s) in [("m", 1.0), ("cm", 0.01), ("mm", 0.001), ("in", 0.0254), ("ft", 0.3048)] {
        let r = scale / s;
        if (0.8..=1.25).contains(&r) {
            return (s, name.into());
        }
    }
    (scale, format!("{scale:.4} m (from leg length {leg:.3} units)"))
}

/// Turn a parsed BVH into a demonstration (see module docs of [`super`]).
pub fn from_bvh(bvh: &Bvh, file: &Path, opts: &LoadOptions) -> Result<Demonstration, DemoError> {
    check_opts(file, opts)?;
    let set = &opts.joint_set;
    let up = opts.up_axis.unit();
    let map = set.map_bvh_up(bvh, opts.strict, &up, file)?;
    let n = bvh.frames();
    if n < 2 {
        return Err(DemoError::TooFewFrames { file: file.to_path_buf(), found: n });
    }
    let drop = match opts.drop_tpose {
        TposeMode::Keep => false,
        TposeMode::Drop => true,
        TposeMode::Auto => frame0_is_tpose(bvh, set, &map, &up),
    };
    let first = usize::from(drop);
    if n - first < 2 {
        return Err(DemoError::TooFewFrames { file: file.to_path_buf(), found: n - first });
    }
    let (mpu, ulabel) = match opts.units {
        Units::MetresPerUnit(s) => (s, format!("{s} m (given)")),
        Units::Auto => detect_units(bvh, set, &map),
    };
    let frames: Vec<usize> = (first..n).collect();
    let nj = set.joints.len();
    let per_frame: Vec<Vec<UnitQuaternion<f64>>> =
        frames.iter().map(|&f| joint_rotations(bvh, set, &map, &up, f)).collect();
    let mut data = DMatrix::zeros(3 * nj, frames.len());
    for j in 0..nj {
        let qs: Vec<_> = per_frame.iter().map(|r| r[j]).collect();
        for (c, r) in continuous_rotvecs(&qs).iter().enumerate() {
            for a in 0..3 {
                data[(3 * j + a, c)] = r[a];
            }
        }
    }
    let root_bvh = set.root_index().and_then(|r| map.bvh_joint[r]).unwrap_or(0);
    let mut root = DMatrix::zeros(3, frames.len());
    for (c, &f) in frames.iter().enumerate() {
        let p = bvh.global(root_bvh, f).1 * mpu;
        for a in 0..3 {
            root[(a, c)] = p[a];
        }
    }
    // `Frame Time: 0.0333333` means 30 Hz: snap rates within 1e-4 of a whole number of Hz.
    let src_rate = {
        let r = 1.0 / bvh.frame_time_s;
        if r >= 1.0 && ((r - r.round()) / r).abs() < 1e-4 {
            r.round()
        } else {
            r
        }
    };
    let raw_rate = 1.0 / bvh.frame_time_s;
    let (data, root) = if src_rate == opts.rate_hz || ((raw_rate - opts.rate_hz) / opts.rate_hz).abs() < 1e-4 {
        (data, root)
    } else {
        let times: Vec<f64> = (0..frames.len()).map(|k| k as f64 / src_rate).collect();
        (resample(&data, &times, opts.rate_hz), resample(&root, &times, opts.rate_hz))
    };
    let names = set.channel_names();
    let cycles = detect_cycles(&data, &names, opts.rate_hz, &opts.cycle);
    let joint_sources = set
        .joints
        .iter()
        .zip(&map.bvh_joint)
        .map(|(s, b)| (s.name.clone(), b.map(|b| bvh.joints[b].name.clone())))
        .collect::<Vec<_>>();
    let filled_identity = joint_sources.iter().filter(|(_, b)| b.is_none()).map(|(j, _)| j.clone()).collect();
    let mapped_by: Vec<(String, MappedBy)> =
        set.joints.iter().zip(&map.by).map(|(j, b)| (j.name.clone(), *b)).collect();
    let mut warnings = Vec::new();
    let by_shape: Vec<String> = joint_sources
        .iter()
        .zip(&map.by)
        .filter(|(_, b)| **b == MappedBy::Structure)
        .filter_map(|((j, s), _)| s.as_ref().map(|s| format!("{j} = {s}")))
        .collect();
    if !by_shape.is_empty() {
        warnings.push(format!(
            "{}: joint names not in the alias table; mapped by the skeleton's shape: {} (a joint-set file's [[family]] alias table overrides this)",
            file.display(),
            by_shape.join(", ")
        ));
    }
    warnings.extend(cycle_warning(file, &cycles));
    if let Some(f) = &map.fallback_from {
        warnings.push(format!(
            "{}: the skeleton looks like family `{f}` by its names but that family's aliases do not map it; used family `{}`",
            file.display(),
            map.family
        ));
    }
    Ok(Demonstration {
        source: file.to_path_buf(),
        clip: DataMatrix {
            channel_names: names,
            rate_hz: opts.rate_hz,
            period_s: cycles.period_s,
            cycles: cycles.count(),
            data,
        },
        cycles,
        root_translation_m: Some(root),
        cycle_samples: opts.cycle_samples,
        info: SourceInfo {
            format: SourceFormat::Bvh,
            family: Some(map.family.clone()),
            joint_sources,
            filled_identity,
            mapped_by,
            family_fallback_from: map.fallback_from.clone(),
            warnings,
            tpose_dropped: drop,
            source_rate_hz: src_rate,
            source_frames: n,
            metres_per_unit: Some(mpu),
            units_label: Some(ulabel),
        },
    })
}

/// The warning that some detected cycles were dropped: how many, which and why.
fn cycle_warning(file: &Path, cycles: &Cycles) -> Option<String> {
    if cycles.rejected.is_empty() || cycles.count() == 0 {
        return None;
    }
    let each: Vec<String> = cycles
        .rejected
        .iter()
        .map(|(k, why)| format!("{:.2}–{:.2} s {why}", cycles.boundary_times_s[*k], cycles.boundary_times_s[*k + 1]))
        .collect();
    Some(format!(
        "{}: kept {} gait cycle(s), dropped {}: {}",
        file.display(),
        cycles.count(),
        cycles.rejected.len(),
        each.join("; ")
    ))
}

/// Load CSV text (`file` names it in errors). Columns are resampled (cubic Hermite on the
/// time column, so uneven logs are fine) to `opts.rate_hz` starting at the first time stamp.
pub fn load_csv_str(text: &str, file: &Path, opts: &LoadOptions) -> Result<Demonstration, DemoError> {
    check_opts(file, opts)?;
    let log = parse_csv(text, file, opts.csv_columns.as_deref())?;
    let raw = DMatrix::from_fn(log.columns.len(), log.times.len(), |r, c| log.values[c][r]);
    let data = resample(&raw, &log.times, opts.rate_hz);
    let span = log.times[log.times.len() - 1] - log.times[0];
    if data.ncols() < 2 {
        return Err(DemoError::TimeSpanTooShort {
            file: file.to_path_buf(),
            rows: log.times.len(),
            first_s: log.times[0],
            last_s: log.times[log.times.len() - 1],
            rate_hz: opts.rate_hz,
            frames: data.ncols(),
        });
    }
    let cycles = detect_cycles(&data, &log.columns, opts.rate_hz, &opts.cycle);
    let warnings: Vec<String> = cycle_warning(file, &cycles).into_iter().collect();
    Ok(Demonstration {
        source: file.to_path_buf(),
        clip: DataMatrix {
            channel_names: log.columns.clone(),
            rate_hz: opts.rate_hz,
            period_s: cycles.period_s,
            cycles: cycles.count(),
            data,
        },
        cycles,
        root_translation_m: None,
        cycle_samples: opts.cycle_samples,
        info: SourceInfo {
            format: SourceFormat::Csv,
            family: None,
            joint_sources: log.columns.iter().map(|c| (c.clone(), Some(c.clone()))).collect(),
            filled_identity: vec![],
            mapped_by: log.columns.iter().map(|c| (c.clone(), MappedBy::Alias)).collect(),
            family_fallback_from: None,
            warnings,
            tpose_dropped: false,
            source_rate_hz: (log.times.len() - 1) as f64 / span,
            source_frames: log.times.len(),
            metres_per_unit: None,
            units_label: None,
        },
    })
}
