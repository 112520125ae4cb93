//! `synergait learn`: learn a multi-style synergy model and write it (TOML or JSON).

use std::path::PathBuf;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};

use super::compare::Delays;
use super::inputs::{load_hashed, DemoArgs};
use crate::synergy::anechoic::{fit, AnechoicOptions};
use crate::synergy::fourier::{max_harmonics, Spectrum};
use crate::synergy::learn::{groups_for, model_from, stack, CycleInput, StyleInput};

/// Arguments of `synergait learn`.
#[derive(Debug, clap::Args)]
pub struct LearnArgs {
    /// A style and its demonstrations: `NAME=FILE[,FILE…]` (repeat for several styles). Styles
    /// share sources (and delays); each has its own weights, means and period.
    #[arg(long = "style", required = true, value_name = "NAME=FILE[,FILE…]")]
    pub styles: Vec<String>,
    /// Number of shared sources.
    #[arg(long, default_value_t = 3, value_name = "N")]
    pub sources: usize,
    /// Output model; `.toml` writes TOML, anything else JSON.
    #[arg(short = 'o', long = "output", value_name = "MODEL")]
    pub output: PathBuf,
    /// Delays: one set per style (default: the joint fit reaches q ≥ 0.94, morphing interpolates
    /// delays circularly) or shared by all styles (q ≈ 0.87 on the Bandai styles).
    #[arg(long, value_enum, default_value_t = Delays::PerRow)]
    pub delays: Delays,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// How to read the files.
    #[command(flatten)]
    pub demo: DemoArgs,
}

/// Parse `NAME=FILE[,FILE…]`.
pub fn parse_style(spec: &str) -> anyhow::Result<(String, Vec<PathBuf>)> {
    let (name, files) =
        spec.split_once('=').with_context(|| format!("--style '{spec}': expected NAME=FILE[,FILE…]"))?;
    let name = name.trim();
    anyhow::ensure!(!name.is_empty(), "--style '{spec}': the style name is empty");
    let files: Vec<PathBuf> = files.split(',').map(str::trim).filter(|f| !f.is_empty()).map(PathBuf::from).collect();
    anyhow::ensure!(!files.is_empty(), "--style '{spec}': expected at least one file after '='");
    Ok((name.to_string(), files))
}

/// Run `synergait learn`.
pub fn run(a: LearnArgs) -> anyhow::Result<()> {
    anyhow::ensure!(a.sources >= 1, "--sources: expected at least 1, found 0");
    let opts = a.demo.load_options()?;
    let specs = a.styles.iter().map(|s| parse_style(s)).collect::<anyhow::Result<Vec<_>>>()?;
    let inputs =
        specs.iter().flat_map(|(n, fs)| fs.iter().map(move |f| (format!("a demonstration of style {n}"), f.as_path())));
    crate::files::check_not_input("--output", &a.output, inputs)?;
    let mut styles = Vec::new();
    for (name, files) in specs {
        anyhow::ensure!(!styles.iter().any(|s: &StyleInput| s.name == name), "--style: style '{name}' given twice");
        let mut inputs = Vec::new();
        for f in files {
            let (demo, sha256) = load_hashed(&f, &opts)?;
            let cycle = demo.average_cycle(a.demo.samples)?;
            inputs.push(CycleInput { path: f.display().to_string(), sha256, cycle });
        }
        styles.push(StyleInput { name, inputs });
    }
    let stacked = stack(&styles)?;
    super::inputs::check_sources("--sources", a.sources, stacked.channels.len())?;
    let spec = Spectrum::from_matrix(&stacked.data, max_harmonics(stacked.data.ncols()));
    let groups = groups_for(&stacked, a.delays.into());
    let aopts = AnechoicOptions { seed: a.seed, ..AnechoicOptions::default() };
    let pb = ProgressBar::new(a.sources as u64);
    pb.set_style(
        ProgressStyle::with_template("{spinner} fitting {msg} [{bar:30}] {pos}/{len} sources")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut prev = None;
    for n in 1..=a.sources {
        pb.set_message(format!("{} rows", stacked.data.nrows()));
        let f = fit(&spec, &groups, n, prev.as_ref(), &aopts, &mut |_| {});
        pb.inc(1);
        prev = Some(f);
    }
    pb.finish_and_clear();
    let fitted = prev.context("no fit")?;
    let model = model_from(&stacked, &styles, &fitted);
    model.save(&a.output)?;
    println!(
        "model: {} sources, {} channels, {} styles -> {}",
        model.n_sources(),
        model.channels.len(),
        model.styles.len(),
        a.output.display()
    );
    println!("{:<24} {:>9} {:>7} {:>8}", "style", "period s", "cycles", "quality");
    for (s, st) in model.styles.iter().enumerate() {
        println!("{:<24} {:>9.3} {:>7} {:>8.4}", st.name, st.period_s, stacked.cycles[s], st.quality);
    }
    println!("{:<24} {:>9} {:>7} {:>8.4}", "overall", "", stacked.cycles.iter().sum::<usize>(), model.quality);
    Ok(())
}
