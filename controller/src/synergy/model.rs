//! The learned synergy model as written by `synergait learn` (TOML or JSON, serde).
//!
//! Conventions (all stored in the file, so it is self-describing):
//! - Gait phase `φ` in cycles, `[0, 1)`; one cycle lasts the style's `period_s` seconds.
//! - Source `j`: `s_j(φ) = Σ_{k=1..K} (re_jk cos 2πkφ − im_jk sin 2πkφ)`, scaled to unit RMS over a
//!   cycle.
//! - Channel `i` of style `σ`: `x_i(φ) = m_σi + Σ_j w_σij s_j(φ − δ_ij)` radians, where the delays
//!   `δ_ij` (cycles, `[−½, ½)`) and the sources are shared by all styles.

use std::path::{Path, PathBuf};

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::synergy::anechoic::AnechoicFit;

/// Largest magnitude of a mean or mixing weight in a model file, radians (two full turns: a
/// joint angle beyond it is a corrupt file, not a gait).
pub const MAX_ANGLE_RAD: f64 = 4.0 * std::f64::consts::PI;
/// Largest magnitude of a source's Fourier coefficient (sources have unit RMS over a cycle, so
/// no coefficient exceeds √2 in a learned model).
pub const MAX_SOURCE_COEFFICIENT: f64 = 10.0;
/// Range of a style's period, seconds.
pub const PERIOD_RANGE_S: (f64, f64) = (0.1, 20.0);

/// Identifier written into every model file.
pub const FORMAT: &str = "synergait-model/1";

/// Errors reading or writing a model file.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not valid TOML / JSON for a model.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// What the parser said (with line and column where it has them).
        message: String,
    },
    /// The file parsed but its contents are inconsistent.
    #[error("{path}: field '{field}': {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The offending field.
        field: String,
        /// What was expected.
        message: String,
    },
}

/// One input demonstration file and its content hash.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputFile {
    /// Style the file was used for.
    pub style: String,
    /// Path as given on the command line.
    pub path: String,
    /// SHA-256 of the file's bytes, hex.
    pub sha256: String,
    /// Whole gait cycles used from this file.
    pub cycles: usize,
}

/// One source signal as Fourier coefficients (see the module doc for the convention).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SourceSignal {
    /// Cosine coefficients of harmonics `1..=K`.
    pub re: Vec<f64>,
    /// Sine coefficients (with the sign convention above) of harmonics `1..=K`.
    pub im: Vec<f64>,
}

/// Per-style part of the model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Style {
    /// Style name (e.g. `neutral`, `happy`, `turn_left`).
    pub name: String,
    /// Gait period, seconds per cycle (double step).
    pub period_s: f64,
    /// Mean of every channel, radians.
    pub means: Vec<f64>,
    /// Mixing weights, one row per channel, one column per source, radians.
    pub weights: Vec<Vec<f64>>,
    /// Fit quality of this style's rows: `1 − ‖D − F‖/‖D‖` (mean-removed average cycle).
    pub quality: f64,
    /// Where this style's phase 0 lies in its demonstrations' detected cycle, cycles: the style's
    /// average cycle was rotated by this much to align it with the first style.
    pub phase_offset_cycles: f64,
}

/// A learned synergy model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SynergyModel {
    /// Always [`FORMAT`].
    pub format: String,
    /// Units of channel values.
    pub units: String,
    /// Joint names, in channel order (each contributes its channels).
    pub joints: Vec<String>,
    /// Channel names (`<joint>.x|y|z` for rotation vectors, or joint names for scalar joints).
    pub channels: Vec<String>,
    /// Samples per cycle of the average cycles the model was fitted on.
    pub samples_per_cycle: usize,
    /// Whether every style has its own delays (false: delays shared by all styles).
    pub per_style_delays: bool,
    /// Shared sources.
    pub sources: Vec<SourceSignal>,
    /// Delays `δ_ij`, cycles, one row per channel (per style·channel if `per_style_delays`).
    pub delays_cycles: Vec<Vec<f64>>,
    /// Styles.
    pub styles: Vec<Style>,
    /// Overall fit quality over all styles' rows.
    pub quality: f64,
    /// Demonstrations the model was learned from.
    pub inputs: Vec<InputFile>,
    /// Trained RBF observers (ε-SVR or kernel ridge) written by `synergait observe`; absent, the
    /// generator trains them when it loads the model.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub observers: Option<StoredObservers>,
}

/// RBF observers trained for one oscillator and observer configuration (paper eq. 7–8). The
/// generator uses them only when its configuration equals the one they were trained with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StoredObservers {
    /// The oscillator settings the limit cycle was computed with.
    pub oscillator: crate::config::cpg::OscillatorConfig,
    /// The observer settings (kind and hyper-parameters) used for training.
    pub observer: crate::config::cpg::ObserverConfig,
    /// The trained evaluator.
    pub rbf: crate::observer::svr::RbfObserver,
}

/// The first repeated entry of `items`: `(first index, repeat index)`.
fn first_repeat<T: PartialEq>(items: &[T]) -> Option<(usize, usize)> {
    (1..items.len()).find_map(|k| items[..k].iter().position(|x| *x == items[k]).map(|i| (i, k)))
}

/// Joint name of a channel name (`l_knee.x` → `l_knee`).
pub fn joint_of(channel: &str) -> &str {
    channel.rsplit_once('.').map_or(channel, |(j, axis)| if matches!(axis, "x" | "y" | "z") { j } else { channel })
}

/// What [`SynergyModel::from_fit`] needs besides the fit.
pub struct StyleData<'a> {
    /// Style name.
    pub name: &'a str,
    /// Period, seconds.
    pub period_s: f64,
    /// Channel means, radians.
    pub means: &'a [f64],
    /// Quality of this style's rows.
    pub quality: f64,
    /// Phase alignment of this style, cycles (see [`Style::phase_offset_cycles`]).
    pub phase_offset_cycles: f64,
}

impl SynergyModel {
    /// Build a model from a fit over `styles.len()` style blocks of `channels.len()` rows each
    /// (style-major), converting sources to unit RMS and delays to cycles.
    pub fn from_fit(
        fit: &AnechoicFit,
        channels: &[String],
        styles: &[StyleData],
        quality: f64,
        inputs: Vec<InputFile>,
    ) -> SynergyModel {
        let t = fit.samples as f64;
        let (n, k) = (fit.n, fit.harmonics);
        let mut sources = Vec::with_capacity(n);
        let mut rms = Vec::with_capacity(n);
        for j in 0..n {
            let c: Vec<Complex64> = (0..k).map(|kk| fit.sources[(j, kk)] * (2.0 / t)).collect();
            let r = (c.iter().map(|v| v.norm_sqr()).sum::<f64>() / 2.0).sqrt().max(1e-300);
            rms.push(r);
            sources.push(SourceSignal {
                re: c.iter().map(|v| v.re / r).collect(),
                im: c.iter().map(|v| v.im / r).collect(),
            });
        }
        let nch = channels.len();
        let styles_out = styles
            .iter()
            .enumerate()
            .map(|(s, sd)| Style {
                name: sd.name.to_string(),
                period_s: sd.period_s,
                means: sd.means.to_vec(),
                weights: (0..nch).map(|c| (0..n).map(|j| fit.weights[(s * nch + c, j)] * rms[j]).collect()).collect(),
                quality: sd.quality,
                phase_offset_cycles: sd.phase_offset_cycles,
            })
            .collect();
        let mut model = SynergyModel::new(
            channels.to_vec(),
            fit.samples,
            fit.delays.nrows() != nch,
            sources,
            (0..fit.delays.nrows()).map(|c| (0..n).map(|j| fit.delays[(c, j)] / t).collect()).collect(),
            styles_out,
        );
        model.quality = quality;
        model.inputs = inputs;
        model
    }

    /// A model from its parts: joints are derived from the channel names, the overall quality is
    /// the mean of the styles' qualities, no inputs and no stored observers. Call
    /// [`SynergyModel::validate`] before relying on the shapes.
    pub fn new(
        channels: Vec<String>,
        samples_per_cycle: usize,
        per_style_delays: bool,
        sources: Vec<SourceSignal>,
        delays_cycles: Vec<Vec<f64>>,
        styles: Vec<Style>,
    ) -> SynergyModel {
        let mut joints: Vec<String> = Vec::new();
        for c in &channels {
            let j = joint_of(c);
            if joints.last().map(String::as_str) != Some(j) {
                joints.push(j.to_string());
            }
        }
        let quality =
            if styles.is_empty() { 0.0 } else { styles.iter().map(|s| s.quality).sum::<f64>() / styles.len() as f64 };
        SynergyModel {
            format: FORMAT.into(),
            units: "rad".into(),
            joints,
            channels,
            samples_per_cycle,
            per_style_delays,
            sources,
            delays_cycles,
            styles,
            quality,
            inputs: Vec::new(),
            observers: None,
        }
    }

    /// Number of sources.
    pub fn n_sources(&self) -> usize {
        self.sources.len()
    }

    /// Source `j` at phase `phi` (cycles).
    pub fn source(&self, j: usize, phi: f64) -> f64 {
        let s = &self.sources[j];
        let mut acc = 0.0;
        for (k, (re, im)) in s.re.iter().zip(&s.im).enumerate() {
            let (sn, cs) = (2.0 * std::f64::consts::PI * (k + 1) as f64 * phi).sin_cos();
            acc += re * cs - im * sn;
        }
        acc
    }

    /// Channel `i` of style index `style` at phase `phi` (cycles), radians.
    pub fn channel(&self, style: usize, i: usize, phi: f64) -> f64 {
        let st = &self.styles[style];
        let drow = if self.per_style_delays { style * self.channels.len() + i } else { i };
        let mut x = st.means[i];
        for j in 0..self.n_sources() {
            x += st.weights[i][j] * self.source(j, phi - self.delays_cycles[drow][j]);
        }
        x
    }

    /// Write as TOML (`.toml`) or JSON (anything else).
    pub fn save(&self, path: &Path) -> Result<(), ModelError> {
        let text = if path.extension().and_then(|e| e.to_str()) == Some("toml") {
            toml::to_string(self).map_err(|e| ModelError::Parse { path: path.into(), message: e.to_string() })?
        } else {
            serde_json::to_string_pretty(self)
                .map_err(|e| ModelError::Parse { path: path.into(), message: e.to_string() })?
        };
        crate::files::write_atomic(path, text.as_bytes()).map_err(|source| ModelError::Io { path: path.into(), source })
    }

    /// Read a model (TOML if the extension is `.toml`, else JSON) and check its consistency.
    pub fn load(path: &Path) -> Result<SynergyModel, ModelError> {
        let text = std::fs::read_to_string(path).map_err(|source| ModelError::Io { path: path.into(), source })?;
        let model: SynergyModel = if path.extension().and_then(|e| e.to_str()) == Some("toml") {
            toml::from_str(&text).map_err(|e| ModelError::Parse { path: path.into(), message: e.to_string() })?
        } else {
            serde_json::from_str(&text).map_err(|e| ModelError::Parse { path: path.into(), message: e.to_string() })?
        };
        model.validate(path)?;
        Ok(model)
    }

    /// Check shapes and finiteness; errors name the field.
    pub fn validate(&self, path: &Path) -> Result<(), ModelError> {
        let bad =
            |field: &str, message: String| ModelError::Invalid { path: path.into(), field: field.into(), message };
        if self.format != FORMAT {
            return Err(bad("format", format!("expected \"{FORMAT}\", found \"{}\"", self.format)));
        }
        let (nch, n) = (self.channels.len(), self.sources.len());
        if nch == 0 {
            return Err(bad("channels", "expected at least one channel".into()));
        }
        if let Some((i, k)) = first_repeat(&self.channels) {
            return Err(bad(
                &format!("channels[{k}]"),
                format!("`{}` appears twice (also channels[{i}]); expected unique names", self.channels[k]),
            ));
        }
        if let Some((i, k)) = first_repeat(&self.joints) {
            return Err(bad(
                &format!("joints[{k}]"),
                format!("`{}` appears twice (also joints[{i}]); expected unique names", self.joints[k]),
            ));
        }
        for (c, ch) in self.channels.iter().enumerate() {
            if !self.joints.iter().any(|j| j == joint_of(ch)) {
                return Err(bad(
                    &format!("channels[{c}]"),
                    format!("channel `{ch}` belongs to joint `{}`, which `joints` does not list", joint_of(ch)),
                ));
            }
        }
        for (k, j) in self.joints.iter().enumerate() {
            if !self.channels.iter().any(|c| joint_of(c) == j) {
                return Err(bad(&format!("joints[{k}]"), format!("joint `{j}` has no channel in `channels`")));
            }
        }
        if self.samples_per_cycle < 2 {
            return Err(bad(
                "samples_per_cycle",
                format!("expected at least 2 samples per cycle, found {}", self.samples_per_cycle),
            ));
        }
        if n == 0 {
            return Err(bad("sources", "expected at least one source".into()));
        }
        for (j, s) in self.sources.iter().enumerate() {
            if s.re.is_empty()
                || s.re.len() != s.im.len()
                || s.re.iter().chain(&s.im).any(|v| !(v.is_finite() && v.abs() <= MAX_SOURCE_COEFFICIENT))
            {
                return Err(bad(
                    &format!("sources[{j}]"),
                    format!("expected non-empty equal-length re/im arrays of numbers within ±{MAX_SOURCE_COEFFICIENT}"),
                ));
            }
        }
        let drows = if self.per_style_delays { nch * self.styles.len() } else { nch };
        if self.delays_cycles.len() != drows
            || self.delays_cycles.iter().any(|r| r.len() != n || r.iter().any(|v| !(v.is_finite() && v.abs() <= 1.0)))
        {
            return Err(bad("delays_cycles", format!("expected {drows} rows of {n} numbers within ±1 cycle")));
        }
        if self.styles.is_empty() {
            return Err(bad("styles", "expected at least one style".into()));
        }
        let names: Vec<&str> = self.styles.iter().map(|s| s.name.as_str()).collect();
        if let Some((i, k)) = first_repeat(&names) {
            return Err(bad(
                &format!("styles[{k}].name"),
                format!("style `{}` appears twice (also styles[{i}]); expected unique names", names[k]),
            ));
        }
        let angle = |v: &f64| v.is_finite() && v.abs() <= MAX_ANGLE_RAD;
        // q = 1 − ‖D − F‖/‖D‖ of a least-squares fit: at most 1, and a fit worse than −1 is no fit.
        let quality = |field: &str, q: f64| {
            if q.is_finite() && (-1.0..=1.0).contains(&q) {
                Ok(())
            } else {
                Err(bad(field, format!("expected a fit quality within -1..=1, found {q}")))
            }
        };
        quality("quality", self.quality)?;
        for (s, st) in self.styles.iter().enumerate() {
            quality(&format!("styles[{s}].quality"), st.quality)?;
            let (lo, hi) = PERIOD_RANGE_S;
            if !(st.period_s.is_finite() && (lo..=hi).contains(&st.period_s)) {
                return Err(bad(
                    &format!("styles[{s}].period_s"),
                    format!("expected {lo}..={hi} seconds per cycle, found {}", st.period_s),
                ));
            }
            if st.means.len() != nch || !st.means.iter().all(angle) {
                return Err(bad(
                    &format!("styles[{s}].means"),
                    format!("expected {nch} numbers within ±{MAX_ANGLE_RAD:.4} rad"),
                ));
            }
            if st.weights.len() != nch || st.weights.iter().any(|r| r.len() != n || !r.iter().all(angle)) {
                return Err(bad(
                    &format!("styles[{s}].weights"),
                    format!("expected {nch} rows of {n} numbers within ±{MAX_ANGLE_RAD:.4} rad"),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(super) fn tiny() -> SynergyModel {
        SynergyModel::new(
            vec!["l_knee.x".into(), "l_knee.y".into()],
            100,
            false,
            vec![SourceSignal { re: vec![1.0, 0.0], im: vec![0.0, 0.0] }],
            vec![vec![0.0], vec![0.25]],
            vec![Style {
                name: "neutral".into(),
                period_s: 1.0,
                means: vec![0.1, 0.0],
                weights: vec![vec![1.0], vec![0.5]],
                quality: 1.0,
                phase_offset_cycles: 0.0,
            }],
        )
    }

    #[test]
    fn channels_follow_the_documented_convention() {
        let m = tiny();
        // s(φ) = cos 2πφ; channel 1 is delayed by a quarter cycle: 0.5·cos(2π(φ − ¼)) = 0.5·sin 2πφ
        assert!((m.channel(0, 0, 0.0) - 1.1).abs() < 1e-12);
        assert!((m.channel(0, 1, 0.25) - 0.5).abs() < 1e-12);
        assert_eq!(joint_of("l_knee.z"), "l_knee");
        assert_eq!(joint_of("l_knee"), "l_knee");
    }

    #[test]
    fn round_trips_through_toml_and_json() {
        let dir = tempfile::tempdir().unwrap();
        for name in ["m.toml", "m.json"] {
            let p = dir.path().join(name);
            tiny().save(&p).unwrap();
            assert_eq!(SynergyModel::load(&p).unwrap(), tiny());
        }
    }

    #[test]
    fn inconsistent_files_name_the_field() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.toml");
        let mut m = tiny();
        m.styles[0].weights.pop();
        m.save(&p).unwrap();
        let e = SynergyModel::load(&p).unwrap_err().to_string();
        assert!(e.contains("bad.toml") && e.contains("styles[0].weights"), "{e}");
        std::fs::write(&p, "format = \"synergait-model/1\"\nunits = 3\n").unwrap();
        let e = SynergyModel::load(&p).unwrap_err().to_string();
        assert!(e.contains("bad.toml") && e.contains("line 2"), "{e}");
        let mut m = tiny();
        m.styles[0].period_s = -1.0;
        m.save(&p).unwrap();
        assert!(SynergyModel::load(&p).unwrap_err().to_string().contains("period_s"));
    }
}

#[cfg(test)]
mod validation_tests {
    use super::*;

    fn model() -> SynergyModel {
        super::tests::tiny()
    }

    fn field_of(m: &SynergyModel) -> String {
        match m.validate(Path::new("m.toml")) {
            Err(ModelError::Invalid { field, message, .. }) => format!("{field}: {message}"),
            other => panic!("expected an invalid-field error, got {other:?}"),
        }
    }

    #[test]
    fn a_valid_model_passes() {
        model().validate(Path::new("m.toml")).unwrap();
    }

    #[test]
    fn repeats_magnitudes_and_shapes_are_refused_by_field() {
        let mut m = model();
        m.channels[1] = "l_knee.x".into();
        assert!(field_of(&m).starts_with("channels[1]: `l_knee.x` appears twice"), "{}", field_of(&m));
        let mut m = model();
        m.styles.push(m.styles[0].clone());
        assert!(field_of(&m).starts_with("styles[1].name: style `neutral` appears twice"), "{}", field_of(&m));
        let mut m = model();
        m.joints.push("r_knee".into());
        assert!(field_of(&m).starts_with("joints[1]: joint `r_knee` has no channel"), "{}", field_of(&m));
        let mut m = model();
        m.samples_per_cycle = 0;
        assert!(field_of(&m).starts_with("samples_per_cycle"), "{}", field_of(&m));
        let mut m = model();
        m.styles[0].means[0] = 1e300;
        assert!(field_of(&m).starts_with("styles[0].means"), "{}", field_of(&m));
        let mut m = model();
        m.styles[0].weights[1][0] = -1e300;
        assert!(field_of(&m).starts_with("styles[0].weights"), "{}", field_of(&m));
        let mut m = model();
        m.sources[0].im[1] = 1e300;
        assert!(field_of(&m).starts_with("sources[0]"), "{}", field_of(&m));
        let mut m = model();
        m.styles[0].period_s = 1e9;
        assert!(field_of(&m).starts_with("styles[0].period_s"), "{}", field_of(&m));
    }

    #[test]
    fn unknown_keys_in_a_model_file_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.toml");
        model().save(&p).unwrap();
        let text = std::fs::read_to_string(&p).unwrap().replacen("samples_per_cycle", "sample_per_cycle", 1);
        std::fs::write(&p, text).unwrap();
        let e = SynergyModel::load(&p).unwrap_err().to_string();
        assert!(e.contains("unknown field `sample_per_cycle`"), "{e}");
    }
}
