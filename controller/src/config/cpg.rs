//! CPG configuration: van der Pol parameters, observer kind and hyper-parameters, style morphing,
//! coupling between robots and the distance → frequency input (eq. 17).
//!
//! Read from TOML (`config/gaits/default-cpg.toml` is the default). Every key is optional and has
//! a documented default; unknown keys are rejected by the parser with their name, and
//! out-of-range values are rejected by [`CpgConfig::validate`] with the key and its allowed range.
//!
//! Units: seconds, radians, rad/s, metres.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// Errors reading or validating a CPG configuration.
#[derive(Debug, thiserror::Error)]
pub enum CpgConfigError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not valid TOML for a CPG configuration (unknown key, wrong type, …).
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message (names the key, line and column).
        message: String,
    },
    /// A value is outside its allowed range.
    #[error("{path}: key '{key}' = {value}: allowed {allowed}")]
    Range {
        /// The file (`<built-in>` for programmatic configs).
        path: PathBuf,
        /// The dotted key, e.g. `oscillator.lambda`.
        key: String,
        /// The offending value as written.
        value: String,
        /// The allowed range, in words.
        allowed: String,
    },
}

/// Van der Pol oscillator parameters (eq. 6), shared by every unit of a robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OscillatorConfig {
    /// Damping gain λ, 1/s, at the reference style's frequency (the first style of the model).
    /// Every style uses `λ · ω₀(style)/ω₀(reference)` so that the limit cycle has the same shape
    /// in the normalised plane `(y, ẏ/ω₀)` for every style and one observer set serves all of
    /// them. Allowed `(0, 50]`.
    pub lambda: f64,
    /// Amplitude parameter k (limit-cycle amplitude ≈ 2√k), dimensionless. Allowed `(0, 100]`.
    pub k: f64,
    /// Velocity coupling α between the units of one robot (eq. 10), 1/s. Allowed `[0, 100]`.
    pub alpha: f64,
    /// Largest integration step, seconds; a longer tick is split into equal RK4 sub-steps.
    /// Allowed `(0, 0.02]`.
    pub max_step_s: f64,
    /// Per-style eigenfrequency overrides ω₀, rad/s, by style name. A style not listed gets the
    /// ω₀ whose *numerically measured* limit-cycle period equals the model's `period_s`.
    /// Allowed `(0, 200]`.
    pub omega0_rad_s: BTreeMap<String, f64>,
}

impl Default for OscillatorConfig {
    fn default() -> Self {
        OscillatorConfig { lambda: 1.0, k: 1.0, alpha: 40.0, max_step_s: 0.004, omega0_rad_s: BTreeMap::new() }
    }
}

/// Which observer maps oscillator states to delayed sources (eq. 7–8).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObserverKind {
    /// Phase of the oscillator → Fourier series of the source (exact on the limit cycle).
    Phase,
    /// ε-SVR with an RBF kernel per (channel, source) (the paper's choice).
    Svr,
    /// Multi-output kernel ridge regression with the same RBF kernel (cheaper training).
    KernelRidge,
}

/// Observer settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObserverConfig {
    /// Observer kind.
    pub kind: ObserverKind,
    /// Training states sampled equidistantly in time over one stationary cycle. Allowed
    /// `[16, 1000]`.
    pub training_samples: usize,
    /// Phase observer: bins of the geometric-angle → time-phase table. Allowed `[64, 65536]`.
    pub lut_size: usize,
    /// Phase observer: off the limit cycle the output is scaled by `min(r/r_cycle(θ), this)`
    /// (r = radius in the normalised plane), so a collapsed oscillator gives zero output and
    /// a kicked one a bounded one. 0 disables the scaling (pure phase). Allowed `[0, 10]`.
    pub amplitude_gain_max: f64,
    /// Harmonics of the sources kept online (`0`: all of the model's). Allowed `[0, 1000]`.
    pub max_harmonics: usize,
    /// Phase observer: the highest harmonics are dropped while the dropped share of every
    /// source's energy stays below this (1e-7 → RMS error ≤ 3·10⁻⁴ of the source RMS; 0 keeps
    /// all). Allowed `[0, 0.01]`.
    pub harmonic_energy_tol: f64,
    /// SVR box constraint C (standardised targets). Allowed `(0, 1e6]`.
    pub svr_c: f64,
    /// SVR insensitivity ε, in units of the target's standard deviation. Allowed `[0, 1)`.
    pub svr_epsilon: f64,
    /// RBF width γ on the normalised inputs `(y/2√k, ẏ/(2√k ω₀))`: `exp(−γ‖z−z'‖²)`. Allowed
    /// `(0, 1000]`.
    pub rbf_gamma: f64,
    /// Kernel ridge regulariser μ (also a tiny jitter for the SVR). Allowed `(0, 1]`.
    pub ridge: f64,
}

impl Default for ObserverConfig {
    fn default() -> Self {
        ObserverConfig {
            kind: ObserverKind::Phase,
            training_samples: 100,
            lut_size: 1024,
            amplitude_gain_max: 1.5,
            max_harmonics: 0,
            harmonic_energy_tol: 1e-7,
            svr_c: 100.0,
            svr_epsilon: 0.005,
            rbf_gamma: 2.0,
            ridge: 1e-6,
        }
    }
}

/// Style morphing (eq. 11–12).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MorphConfig {
    /// Time constant of the critically damped second-order filter that moves the style blend
    /// towards its target, seconds (the blend and its rate stay continuous). Allowed `(0, 60]`.
    pub time_constant_s: f64,
}

impl Default for MorphConfig {
    fn default() -> Self {
        MorphConfig { time_constant_s: 0.3 }
    }
}

/// Coupling graph between robots.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Topology {
    /// No coupling between robots.
    None,
    /// Every pair of robots, both directions (lock-step).
    Symmetric,
    /// Robot 0 drives every other robot; the leader is unaffected.
    Leader,
    /// Robot r drives robot r+1 (a chain).
    Chain,
}

/// Coupling between robots (Fig. 3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CouplingConfig {
    /// Graph shape.
    pub topology: Topology,
    /// Velocity-coupling strength per edge, 1/s. Allowed `[0, 100]`.
    pub strength: f64,
    /// Which oscillator of each robot is coupled (0 = the lowest-frequency source, as in the
    /// paper). Allowed `[0, sources)`.
    pub unit: usize,
    /// Time at which the coupling switches on, seconds (`sync` subcommand). Allowed `[0, 1e6]`.
    pub start_s: f64,
}

impl Default for CouplingConfig {
    fn default() -> Self {
        CouplingConfig { topology: Topology::Leader, strength: 16.0, unit: 0, start_s: 1.0 }
    }
}

/// Distance → frequency input (eq. 17, signed-error form of ../shared/reference/ALGORITHMS.md §8):
/// `λ = 1/(1+exp(−γ (d − d_ref)))`, `ω₀ = λ ω_fast + (1−λ) ω_slow`, with
/// `ω_fast/slow = ω_leader (1 ± band)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DistanceConfig {
    /// Sigmoid gain γ, 1/m. Allowed `(0, 100]`.
    pub gamma_per_m: f64,
    /// Distance to keep, metres. Allowed `(0, 100]`.
    pub d_ref_m: f64,
    /// Relative frequency band around the leader's ω₀. Allowed `(0, 0.5]`.
    pub band: f64,
    /// Distance walked per gait cycle, metres. Allowed `(0, 10]`.
    pub stride_m: f64,
}

impl Default for DistanceConfig {
    fn default() -> Self {
        DistanceConfig { gamma_per_m: 6.0, d_ref_m: 1.5, band: 0.2, stride_m: 1.2 }
    }
}

/// The whole CPG configuration.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CpgConfig {
    /// Oscillators.
    pub oscillator: OscillatorConfig,
    /// Observers.
    pub observer: ObserverConfig,
    /// Morphing.
    pub morph: MorphConfig,
    /// Coupling between robots.
    pub coupling: CouplingConfig,
    /// Distance → frequency input.
    pub distance: DistanceConfig,
}

/// Path of the shipped default configuration, relative to the workspace root.
pub const DEFAULT_PATH: &str = "config/gaits/default-cpg.toml";

impl CpgConfig {
    /// Read and validate a TOML file.
    pub fn load(path: &Path) -> Result<CpgConfig, CpgConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| CpgConfigError::Io { path: path.into(), source })?;
        Self::from_toml_str(&text, path)
    }

    /// Parse and validate TOML text; `path` is only used in error messages.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<CpgConfig, CpgConfigError> {
        if let Some((key, reason)) = firmware_bridge::toml_bounds::first_out_of_range(text) {
            return Err(CpgConfigError::Parse { path: path.into(), message: format!("key '{key}': {reason}") });
        }
        let cfg: CpgConfig =
            toml::from_str(text).map_err(|e| CpgConfigError::Parse { path: path.into(), message: e.to_string() })?;
        cfg.validate(path)?;
        Ok(cfg)
    }

    /// Check every value against its allowed range (see the field docs).
    pub fn validate(&self, path: &Path) -> Result<(), CpgConfigError> {
        let err = |key: &str, value: String, allowed: &str| CpgConfigError::Range {
            path: path.into(),
            key: key.into(),
            value,
            allowed: allowed.into(),
        };
        let open_closed = |key: &str, v: f64, lo: f64, hi: f64| -> Result<(), CpgConfigError> {
            if v.is_finite() && v > lo && v <= hi {
                Ok(())
            } else {
                Err(err(key, v.to_string(), &format!("({lo}, {hi}]")))
            }
        };
        let closed = |key: &str, v: f64, lo: f64, hi: f64| -> Result<(), CpgConfigError> {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err(err(key, v.to_string(), &format!("[{lo}, {hi}]")))
            }
        };
        let int = |key: &str, v: usize, lo: usize, hi: usize| -> Result<(), CpgConfigError> {
            if (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(err(key, v.to_string(), &format!("integer in [{lo}, {hi}]")))
            }
        };
        let o = &self.oscillator;
        open_closed("oscillator.lambda", o.lambda, 0.0, 50.0)?;
        open_closed("oscillator.k", o.k, 0.0, 100.0)?;
        closed("oscillator.alpha", o.alpha, 0.0, 100.0)?;
        open_closed("oscillator.max_step_s", o.max_step_s, 0.0, 0.02)?;
        for (name, &w) in &o.omega0_rad_s {
            open_closed(&format!("oscillator.omega0_rad_s.{name}"), w, 0.0, 200.0)?;
        }
        let b = &self.observer;
        int("observer.training_samples", b.training_samples, 16, 1000)?;
        int("observer.lut_size", b.lut_size, 64, 65536)?;
        closed("observer.amplitude_gain_max", b.amplitude_gain_max, 0.0, 10.0)?;
        int("observer.max_harmonics", b.max_harmonics, 0, 1000)?;
        closed("observer.harmonic_energy_tol", b.harmonic_energy_tol, 0.0, 0.01)?;
        open_closed("observer.svr_c", b.svr_c, 0.0, 1e6)?;
        if !(b.svr_epsilon.is_finite() && (0.0..1.0).contains(&b.svr_epsilon)) {
            return Err(err("observer.svr_epsilon", b.svr_epsilon.to_string(), "[0, 1)"));
        }
        open_closed("observer.rbf_gamma", b.rbf_gamma, 0.0, 1000.0)?;
        open_closed("observer.ridge", b.ridge, 0.0, 1.0)?;
        open_closed("morph.time_constant_s", self.morph.time_constant_s, 0.0, 60.0)?;
        closed("coupling.strength", self.coupling.strength, 0.0, 100.0)?;
        int("coupling.unit", self.coupling.unit, 0, 63)?;
        closed("coupling.start_s", self.coupling.start_s, 0.0, 1e6)?;
        let d = &self.distance;
        open_closed("distance.gamma_per_m", d.gamma_per_m, 0.0, 100.0)?;
        open_closed("distance.d_ref_m", d.d_ref_m, 0.0, 100.0)?;
        open_closed("distance.band", d.band, 0.0, 0.5)?;
        open_closed("distance.stride_m", d.stride_m, 0.0, 10.0)?;
        Ok(())
    }

    /// Check the settings that depend on the model: `coupling.unit < sources` and every
    /// `oscillator.omega0_rad_s` key names a style of the model.
    pub fn validate_for_model(&self, path: &Path, sources: usize, styles: &[&str]) -> Result<(), CpgConfigError> {
        if self.coupling.unit >= sources {
            return Err(CpgConfigError::Range {
                path: path.into(),
                key: "coupling.unit".into(),
                value: self.coupling.unit.to_string(),
                allowed: format!("integer in [0, {})", sources),
            });
        }
        for name in self.oscillator.omega0_rad_s.keys() {
            if !styles.contains(&name.as_str()) {
                return Err(CpgConfigError::Range {
                    path: path.into(),
                    key: format!("oscillator.omega0_rad_s.{name}"),
                    value: name.clone(),
                    allowed: format!("a style of the model: {}", styles.join(", ")),
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_default_parses_and_equals_builtin_defaults_where_documented() {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(DEFAULT_PATH);
        let c = CpgConfig::load(&p).expect("default config");
        assert_eq!(c, CpgConfig::default(), "config/gaits/default-cpg.toml and CpgConfig::default() agree");
    }

    #[test]
    fn out_of_range_names_key_and_range() {
        let e = CpgConfig::from_toml_str("[oscillator]\nlambda = -1.0\n", Path::new("x.toml")).unwrap_err();
        let s = e.to_string();
        assert!(s.contains("oscillator.lambda") && s.contains("(0, 50]") && s.contains("x.toml"), "{s}");
        let e = CpgConfig::from_toml_str("[observer]\ntraining_samples = 3\n", Path::new("x.toml")).unwrap_err();
        assert!(e.to_string().contains("observer.training_samples"), "{e}");
    }

    #[test]
    fn unknown_key_is_named() {
        let e = CpgConfig::from_toml_str("[oscillator]\nlamda = 1.0\n", Path::new("x.toml")).unwrap_err();
        assert!(e.to_string().contains("lamda"), "{e}");
    }

    #[test]
    fn model_dependent_checks() {
        let mut c = CpgConfig::default();
        c.coupling.unit = 3;
        assert!(c.validate_for_model(Path::new("c"), 3, &["a"]).unwrap_err().to_string().contains("coupling.unit"));
        c.coupling.unit = 0;
        c.oscillator.omega0_rad_s.insert("zz".into(), 5.0);
        assert!(c.validate_for_model(Path::new("c"), 3, &["a"]).unwrap_err().to_string().contains("omega0_rad_s.zz"));
    }
}
