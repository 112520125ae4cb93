//! Options and helpers shared by the subcommands that read demonstrations.

use std::path::{Path, PathBuf};

use anyhow::Context;
use sha2::{Digest, Sha256};

use crate::demo::{load, Demonstration, JointSet, LoadOptions, TposeMode};

/// How to read demonstration files (BVH or CSV).
#[derive(Debug, Clone, clap::Args)]
pub struct DemoArgs {
    /// Joint set and alias table (TOML); default: the paper's 17 joints (config/joints/default.toml).
    #[arg(long, value_name = "FILE")]
    pub joints: Option<PathBuf>,
    /// Common sampling rate of whole clips, Hz.
    #[arg(long, default_value_t = 120.0, value_name = "HZ")]
    pub rate: f64,
    /// Samples per average gait cycle.
    #[arg(long, default_value_t = 100, value_name = "N")]
    pub samples: usize,
    /// T-pose reference frame 0 (cgspeed CMU files): auto-detect, always drop, or keep.
    #[arg(long, value_enum, default_value_t = Tpose::Auto)]
    pub tpose: Tpose,
    /// Shortest gait cycle (double step) the period search accepts, s: 0.5 suits human clips;
    /// a robot demonstration with a shorter cycle needs it lower, or a double cycle is found.
    #[arg(long = "min-period", default_value_t = 0.5, value_name = "SECONDS")]
    pub min_period_s: f64,
}

/// Fewest samples per average cycle (`--samples`).
pub const MIN_SAMPLES: usize = 8;
/// Most samples per average cycle (`--samples`): far above what a gait's harmonics need, and it
/// bounds the memory of a fit.
pub const MAX_SAMPLES: usize = 2000;
/// Highest common sampling rate of whole clips (`--rate`), Hz.
pub const MAX_RATE_HZ: f64 = 10_000.0;
/// Most sources or components a fit is asked for (`--sources`, `--max-sources`); also never
/// more than the data's channels.
pub const MAX_SOURCES: usize = 24;

/// Refuses `n` sources (`flag`) when it exceeds [`MAX_SOURCES`] or the `channels` of the data: with
/// as many sources as channels every fit is exact (q = 1) and says nothing.
pub fn check_sources(flag: &str, n: usize, channels: usize) -> anyhow::Result<()> {
    anyhow::ensure!(n >= 1, "{flag}: expected at least 1, found 0");
    anyhow::ensure!(n <= MAX_SOURCES, "{flag}: expected at most {MAX_SOURCES}, found {n}");
    anyhow::ensure!(
        n < channels,
        "{flag}: expected fewer sources than the data's {channels} channels, found {n} (as many sources as channels fit any data exactly)"
    );
    Ok(())
}

/// T-pose frame handling on the command line.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum Tpose {
    /// Drop frame 0 when it is detected as a T-pose.
    Auto,
    /// Always drop frame 0.
    Drop,
    /// Keep every frame.
    Keep,
}

impl DemoArgs {
    /// The loader options these arguments describe.
    pub fn load_options(&self) -> anyhow::Result<LoadOptions> {
        anyhow::ensure!(
            self.rate.is_finite() && self.rate > 0.0 && self.rate <= MAX_RATE_HZ,
            "--rate: expected a sampling rate in (0, {MAX_RATE_HZ}] Hz, found {}",
            self.rate
        );
        anyhow::ensure!(
            (MIN_SAMPLES..=MAX_SAMPLES).contains(&self.samples),
            "--samples: expected {MIN_SAMPLES}..={MAX_SAMPLES} samples per cycle, found {}",
            self.samples
        );
        let defaults = crate::demo::CycleOptions::default();
        anyhow::ensure!(
            self.min_period_s.is_finite() && self.min_period_s > 0.0 && self.min_period_s < defaults.max_period_s,
            "--min-period: expected a period in (0, {}) s, found {}",
            defaults.max_period_s,
            self.min_period_s
        );
        let joint_set = match &self.joints {
            Some(p) => JointSet::from_toml_file(p)?,
            None => JointSet::default_set(),
        };
        Ok(LoadOptions {
            joint_set,
            rate_hz: self.rate,
            cycle_samples: self.samples,
            drop_tpose: match self.tpose {
                Tpose::Auto => TposeMode::Auto,
                Tpose::Drop => TposeMode::Drop,
                Tpose::Keep => TposeMode::Keep,
            },
            cycle: crate::demo::CycleOptions { min_period_s: self.min_period_s, ..defaults },
            ..LoadOptions::default()
        })
    }
}

/// Load one demonstration and hash its bytes (SHA-256, hex); the loader's warnings go to stderr.
pub fn load_hashed(path: &Path, opts: &LoadOptions) -> anyhow::Result<(Demonstration, String)> {
    let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let hash = Sha256::digest(&bytes).iter().map(|b| format!("{b:02x}")).collect();
    let demo = load(path, opts)?;
    for w in &demo.info.warnings {
        eprintln!("warning: {w}");
    }
    Ok((demo, hash))
}
