//! The walking pattern's TOML (`config/gaits/op3-walk.toml`): leg geometry, the standing pose of
//! the joints the pattern does not move, shared gait parameters (`[walk]`) and one `[[style]]`
//! table per demonstration, overriding any `[walk]` key.
//!
//! Units: metres, radians (angles given in degrees are named `_deg`), seconds, Hz.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::ik::LegGeometry;
use super::sole::Sole;

/// Errors reading a pattern config.
#[derive(Debug, thiserror::Error)]
pub enum PatternConfigError {
    /// The file cannot be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// TOML syntax or type error (the message names line and key).
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// A value out of its range.
    #[error("{path}: `{key}`: {reason}")]
    Key {
        /// The file.
        path: PathBuf,
        /// The offending key.
        key: String,
        /// What was expected.
        reason: String,
    },
}

/// Gait parameters of one style (all keys of `[walk]`; a `[[style]]` overrides any of them).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WalkParams {
    /// Double-step (gait cycle) period, s.
    pub period_s: f64,
    /// Forward body travel per single step, m.
    pub step_m: f64,
    /// Sideways body travel per single step, m (+ = to the left: the left foot steps out, the
    /// right one follows in). Optional in `[walk]` (0: no sideways stepping).
    #[serde(default)]
    pub lateral_m: f64,
    /// Heading change per double step, degrees (+ = turning left).
    pub turn_deg: f64,
    /// Swing foot lift, m.
    pub foot_height_m: f64,
    /// Lateral body sway amplitude (towards the stance foot), m.
    pub sway_m: f64,
    /// Sway phase lead over the step, fraction of a cycle.
    pub sway_lead: f64,
    /// Double-support fraction of each single step, 0..1.
    pub dsp_ratio: f64,
    /// Vertical hip-point-to-ankle-point distance in stance, m.
    pub height_m: f64,
    /// Fore-aft offset of both ankle points from below the hips, m (+ = feet forward).
    pub foot_x_m: f64,
    /// Extra lateral spacing of each foot outward from below its hip, m.
    pub foot_y_m: f64,
    /// Torso lean forward, rad (extra hip flexion; soles stay level).
    pub torso_pitch_rad: f64,
    /// Shoulder pitch swing amplitude, rad (arms swing opposite to the legs).
    pub arm_swing_rad: f64,
}

/// One demonstration to write: a name and its parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct StyleSpec {
    /// Style name (the CSV file stem and the model style name).
    pub name: String,
    /// Its parameters (`[walk]` with the style's overrides).
    pub params: WalkParams,
    /// Outward shift of each foot the `[limits]` need for this style, m (the ankle-point
    /// spacing, and the sole gap where a `[sole]` is given).
    pub widen_m: f64,
}

/// A parsed pattern config.
#[derive(Debug, Clone, PartialEq)]
pub struct PatternConfig {
    /// The file it came from.
    pub path: PathBuf,
    /// Leg geometry.
    pub geometry: LegGeometry,
    /// Sample rate of the written demonstrations, Hz.
    pub rate_hz: f64,
    /// Gait cycles per demonstration.
    pub cycles: usize,
    /// Standing pose (bus frame, rad) of the OP3 joints; the pattern writes the leg joints and
    /// shoulder pitches and leaves the others out of the CSV.
    pub stand: BTreeMap<String, f64>,
    /// The styles, in file order.
    pub styles: Vec<StyleSpec>,
    /// Smallest lateral distance between the two ankle points a style may bring them to, m
    /// (`[limits] min_foot_spacing_m`): sideways steps widen the stance to keep it.
    pub min_foot_spacing_m: f64,
    /// The sole's footprint (`[sole]`), if given.
    pub sole: Option<Sole>,
    /// Smallest clearance between the two soles a style may bring them to, m (`[limits]
    /// min_sole_gap_m`; 0 without a `[sole]`): turning styles widen the stance to keep it.
    pub min_sole_gap_m: f64,
}

/// `[limits]`: bounds every style keeps.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLimits {
    /// Smallest lateral ankle-point spacing, m.
    #[serde(default = "default_foot_spacing")]
    min_foot_spacing_m: f64,
    /// Smallest sole clearance, m (needs `[sole]`).
    #[serde(default)]
    min_sole_gap_m: f64,
}

/// The OP3's standing spacing: the two hip points 2 × 0.035 m apart.
fn default_foot_spacing() -> f64 {
    0.07
}

impl Default for RawLimits {
    fn default() -> Self {
        RawLimits { min_foot_spacing_m: default_foot_spacing(), min_sole_gap_m: 0.0 }
    }
}

/// The joints whose standing angle `[stand]` gives (the other joints are written by the pattern).
const STAND_KEYS: [&str; 2] = ["r_sho_pitch", "l_sho_pitch"];

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    geometry: LegGeometry,
    output: RawOutput,
    stand: BTreeMap<String, f64>,
    walk: WalkParams,
    #[serde(default)]
    limits: RawLimits,
    #[serde(default)]
    sole: Option<Sole>,
    style: Vec<toml::Table>,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct RawOutput {
    rate_hz: f64,
    cycles: usize,
}

impl PatternConfig {
    /// Read and validate `path`.
    pub fn load(path: &Path) -> Result<Self, PatternConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| PatternConfigError::Io { path: path.to_path_buf(), source })?;
        Self::parse(&text, path)
    }

    /// Parse and validate TOML `text` (errors name `path`).
    pub fn parse(text: &str, path: &Path) -> Result<Self, PatternConfigError> {
        let p = || path.to_path_buf();
        if let Some((key, reason)) = firmware_bridge::toml_bounds::first_out_of_range(text) {
            return Err(PatternConfigError::Key { path: p(), key, reason });
        }
        let raw: Raw =
            toml::from_str(text).map_err(|e| PatternConfigError::Parse { path: p(), message: e.to_string() })?;
        let key = |k: String, r: String| PatternConfigError::Key { path: p(), key: k, reason: r };
        if !(raw.output.rate_hz.is_finite() && raw.output.rate_hz >= 20.0) {
            return Err(key(
                "output.rate_hz".into(),
                format!("expected a rate >= 20 Hz, found {}", raw.output.rate_hz),
            ));
        }
        if raw.output.cycles < 2 {
            return Err(key(
                "output.cycles".into(),
                format!("expected at least 2 cycles, found {}", raw.output.cycles),
            ));
        }
        // Only the shoulder pitches' standing angles are read (the pattern swings them about it):
        // any other key, e.g. a misspelt joint, would be ignored without a word.
        if let Some(k) = raw.stand.keys().find(|k| !STAND_KEYS.contains(&k.as_str())) {
            return Err(key(format!("stand.{k}"), format!("unknown key (expected {})", STAND_KEYS.join(", "))));
        }
        let g = raw.geometry;
        for (k, v) in
            [("thigh_m", g.thigh_m), ("shin_m", g.shin_m), ("hip_y_m", g.hip_y_m), ("ankle_height_m", g.ankle_height_m)]
        {
            if !(v.is_finite() && v > 0.0) {
                return Err(key(format!("geometry.{k}"), format!("expected a length > 0 m, found {v}")));
            }
        }
        let gap = raw.limits.min_foot_spacing_m;
        if !(gap.is_finite() && (0.0..=0.2).contains(&gap)) {
            return Err(key("limits.min_foot_spacing_m".into(), format!("expected 0..=0.2 m, found {gap}")));
        }
        if let Some(sole) = &raw.sole {
            for (k, v, lo, hi) in [
                ("length_m", sole.length_m, 1e-3, 0.5),
                ("width_m", sole.width_m, 1e-3, 0.5),
                ("forward_m", sole.forward_m, -0.1, 0.1),
                ("outward_m", sole.outward_m, -0.1, 0.1),
            ] {
                if !(v.is_finite() && (lo..=hi).contains(&v)) {
                    return Err(key(format!("sole.{k}"), format!("expected {lo}..={hi} m, found {v}")));
                }
            }
        }
        let sole_gap = raw.limits.min_sole_gap_m;
        if !(sole_gap.is_finite() && (0.0..=0.1).contains(&sole_gap)) {
            return Err(key("limits.min_sole_gap_m".into(), format!("expected 0..=0.1 m, found {sole_gap}")));
        }
        if sole_gap > 0.0 && raw.sole.is_none() {
            return Err(key(
                "limits.min_sole_gap_m".into(),
                "needs a [sole] table (the footprint to keep apart: length_m, width_m, forward_m, outward_m)".into(),
            ));
        }
        let base = toml::Table::try_from(&raw.walk)
            .map_err(|e| PatternConfigError::Parse { path: p(), message: e.to_string() })?;
        let mut styles = Vec::with_capacity(raw.style.len());
        if raw.style.is_empty() {
            return Err(key("style".into(), "expected at least one [[style]] table".into()));
        }
        for (i, t) in raw.style.iter().enumerate() {
            let name = match t.get("name") {
                Some(toml::Value::String(s))
                    if !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_') =>
                {
                    s.clone()
                }
                other => {
                    return Err(key(
                        format!("style[{i}].name"),
                        format!("expected a name of letters, digits, '-' or '_', found {other:?}"),
                    ))
                }
            };
            if styles.iter().any(|s: &StyleSpec| s.name == name) {
                return Err(key(format!("style[{i}].name"), format!("style '{name}' is defined twice")));
            }
            let mut merged = base.clone();
            for (k, v) in t {
                if k == "name" {
                    continue;
                }
                if !base.contains_key(k) {
                    return Err(key(
                        format!("style[{i}].{k}"),
                        format!(
                            "unknown key (expected one of the [walk] keys: {})",
                            base.keys().cloned().collect::<Vec<_>>().join(", ")
                        ),
                    ));
                }
                merged.insert(k.clone(), v.clone());
            }
            let params: WalkParams =
                merged.try_into().map_err(|e: toml::de::Error| key(format!("style[{i}]"), e.to_string()))?;
            validate(&params).map_err(|(k, r)| key(format!("style[{i}] ({name}).{k}"), r))?;
            styles.push(StyleSpec { name, params, widen_m: 0.0 });
        }
        let mut cfg = PatternConfig {
            path: p(),
            geometry: g,
            rate_hz: raw.output.rate_hz,
            cycles: raw.output.cycles,
            stand: raw.stand,
            styles,
            min_foot_spacing_m: gap,
            sole: raw.sole,
            min_sole_gap_m: sole_gap,
        };
        for i in 0..cfg.styles.len() {
            let name = cfg.styles[i].name.clone();
            let pattern = super::Pattern::from_config(&cfg, &name).expect("a style of this config");
            cfg.styles[i].widen_m = pattern.limits_widening(cfg.sole.as_ref(), sole_gap).ok_or_else(|| {
                key(
                    format!("style[{i}] ({name})"),
                    format!(
                        "no stance up to 0.2 m wider keeps the soles {sole_gap} m apart ([limits] min_sole_gap_m): \
                         turn less per cycle (turn_deg) or lower the gap"
                    ),
                )
            })?;
        }
        Ok(cfg)
    }

    /// The style called `name`.
    pub fn style(&self, name: &str) -> Option<&StyleSpec> {
        self.styles.iter().find(|s| s.name == name)
    }
}

/// Range checks of one style's parameters: `Err((key, reason))`.
fn validate(w: &WalkParams) -> Result<(), (String, String)> {
    let check = |k: &str, v: f64, lo: f64, hi: f64| {
        if v.is_finite() && v >= lo && v <= hi {
            Ok(())
        } else {
            Err((k.to_string(), format!("expected {lo}..={hi}, found {v}")))
        }
    };
    check("period_s", w.period_s, 0.2, 5.0)?;
    check("step_m", w.step_m, -0.1, 0.1)?;
    check("lateral_m", w.lateral_m, -0.05, 0.05)?;
    check("turn_deg", w.turn_deg, -90.0, 90.0)?;
    check("foot_height_m", w.foot_height_m, 0.0, 0.1)?;
    check("sway_m", w.sway_m, 0.0, 0.06)?;
    check("sway_lead", w.sway_lead, -0.25, 0.25)?;
    check("dsp_ratio", w.dsp_ratio, 0.0, 0.8)?;
    check("height_m", w.height_m, 0.1, 0.22)?;
    check("foot_x_m", w.foot_x_m, -0.05, 0.05)?;
    check("foot_y_m", w.foot_y_m, -0.02, 0.05)?;
    check("torso_pitch_rad", w.torso_pitch_rad, -0.3, 0.5)?;
    check("arm_swing_rad", w.arm_swing_rad, 0.0, 1.0)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const SHIPPED: &str = include_str!("../../../config/gaits/op3-walk.toml");

    #[test]
    fn sideways_styles_and_limits_are_read_and_checked() {
        let c = PatternConfig::parse(SHIPPED, Path::new("walk.toml")).unwrap();
        assert_eq!(c.min_foot_spacing_m, 0.07);
        let side = c.style("side_left").unwrap();
        assert!(side.params.lateral_m > 0.0 && side.params.step_m == 0.0, "{side:?}");
        assert_eq!(c.style("straight").unwrap().params.lateral_m, 0.0, "no sideways part unless a style sets it");
        let bad = SHIPPED.replace("lateral_m = 0.025", "lateral_m = 0.2");
        let e = PatternConfig::parse(&bad, Path::new("walk.toml")).unwrap_err().to_string();
        assert!(e.contains("side_left") && e.contains("lateral_m") && e.contains("0.2"), "{e}");
        let bad = SHIPPED.replace("min_foot_spacing_m = 0.07", "min_foot_spacing_m = -0.01");
        let e = PatternConfig::parse(&bad, Path::new("walk.toml")).unwrap_err().to_string();
        assert!(e.contains("limits.min_foot_spacing_m"), "{e}");
    }

    #[test]
    fn the_sole_limit_widens_the_turning_styles_only_and_needs_a_sole() {
        let c = PatternConfig::parse(SHIPPED, Path::new("walk.toml")).unwrap();
        let sole = c.sole.expect("the shipped gait gives the OP3's sole");
        assert!(sole.length_m > 0.1 && sole.width_m > 0.05, "{sole:?}");
        let wide = |n: &str| c.style(n).unwrap().widen_m;
        for n in ["straight", "slow", "fast"] {
            assert_eq!(wide(n), 0.0, "{n}: straight walking keeps the standing gap");
        }
        for n in ["left", "right", "spot_left", "spot_right"] {
            assert!(wide(n) > 0.003, "{n}: the toed-in feet need a wider stance ({} m)", wide(n));
        }
        // Sideways styles keep the ankle spacing; their feet do not yaw, so the sole gap adds nothing.
        let no_sole = SHIPPED.replace("min_sole_gap_m = 0.017", "min_sole_gap_m = 0.0");
        let without = PatternConfig::parse(&no_sole, Path::new("walk.toml")).unwrap();
        assert_eq!(wide("side_left"), without.style("side_left").unwrap().widen_m);
        assert_eq!(without.style("left").unwrap().widen_m, 0.0);
        // A gap without a footprint, or out of range, is refused naming the key.
        let start = SHIPPED.find("[sole]").unwrap();
        let end = SHIPPED[start..].find("\n\n").unwrap() + start;
        let no_table = format!("{}{}", &SHIPPED[..start], &SHIPPED[end..]);
        let e = PatternConfig::parse(&no_table, Path::new("walk.toml")).unwrap_err().to_string();
        assert!(e.contains("limits.min_sole_gap_m") && e.contains("[sole]"), "{e}");
        let bad = SHIPPED.replace("width_m = 0.078", "width_m = -0.078");
        let e = PatternConfig::parse(&bad, Path::new("walk.toml")).unwrap_err().to_string();
        assert!(e.contains("sole.width_m") && e.contains("-0.078"), "{e}");
        // A wider gap widens the turning stance by half the difference per foot (at least: the
        // clearance is a lower bound that grows no faster than the feet move apart).
        let wider = SHIPPED.replace("min_sole_gap_m = 0.017", "min_sole_gap_m = 0.03");
        let c2 = PatternConfig::parse(&wider, Path::new("walk.toml")).unwrap();
        let more = c2.style("left").unwrap().widen_m - wide("left");
        assert!(more >= 0.5 * (0.03 - 0.017) - 1e-4, "{more} m more for a 13 mm wider gap");
        assert!(c2.style("straight").unwrap().widen_m > 0.006, "straight walking now needs it too");
    }
}
