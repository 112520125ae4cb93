//! `synergait pattern`: write the OP3 walking demonstrations (one CSV per style) from
//! `config/gaits/op3-walk.toml`, or (`--check`) replay each style open-loop in MuJoCo to see
//! whether the demonstration itself is physically followable (no CPG, no feedback).

use std::path::PathBuf;

use crate::pattern::{Pattern, PatternConfig};
use anyhow::Context;

/// The shipped pattern config, relative to the repository root.
pub const DEFAULT_CONFIG: &str = "config/gaits/op3-walk.toml";
/// The default simulation scene for `--check`.
pub const DEFAULT_SCENE: &str = "config/scenes/op3.toml";

/// Arguments of `synergait pattern`.
#[derive(Debug, Clone, clap::Args)]
#[command(
    after_help = "Examples:\n  synergait pattern -o out/demos                 # out/demos/<style>.csv for every style\n  synergait pattern --style straight -o out/demos\n  synergait pattern --check --duration 20        # replay open-loop in MuJoCo, per style"
)]
pub struct PatternArgs {
    /// Pattern config [default: config/gaits/op3-walk.toml].
    #[arg(long, value_name = "TOML")]
    pub config: Option<PathBuf>,
    /// Only these styles (repeatable; default: all).
    #[arg(long = "style", value_name = "NAME")]
    pub styles: Vec<String>,
    /// Output folder for `<style>.csv`.
    #[arg(short = 'o', long = "out-dir", value_name = "DIR")]
    pub out_dir: Option<PathBuf>,
    /// Replay each style open-loop in MuJoCo and report distance, drift, heading and falls.
    #[arg(long)]
    pub check: bool,
    /// `--check`: simulated seconds per style.
    #[arg(long, default_value_t = 20.0, value_name = "SECONDS")]
    pub duration: f64,
    /// `--check`: the scene [default: config/scenes/op3.toml].
    #[arg(long, value_name = "TOML")]
    pub scene: Option<PathBuf>,
}

/// Run `synergait pattern`.
pub fn run(a: PatternArgs) -> anyhow::Result<()> {
    let cfg = PatternConfig::load(&super::shipped(a.config.as_ref(), DEFAULT_CONFIG))?;
    for s in &a.styles {
        anyhow::ensure!(
            cfg.style(s).is_some(),
            "--style {s}: {} has no such style (it has: {})",
            cfg.path.display(),
            cfg.styles.iter().map(|s| s.name.as_str()).collect::<Vec<_>>().join(", ")
        );
    }
    let names: Vec<&str> = if a.styles.is_empty() {
        cfg.styles.iter().map(|s| s.name.as_str()).collect()
    } else {
        a.styles.iter().map(|s| s.as_str()).collect()
    };
    anyhow::ensure!(
        a.out_dir.is_some() || a.check,
        "nothing to do: give --out-dir DIR (write the CSVs) and/or --check (replay in MuJoCo)"
    );
    if let Some(dir) = &a.out_dir {
        std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create the folder", dir.display()))?;
        for n in &names {
            let p = Pattern::from_config(&cfg, n).expect("checked above");
            let file = dir.join(format!("{n}.csv"));
            let rows = p.write_csv(&file, cfg.rate_hz, cfg.cycles)?;
            let wide = match p.widening() {
                w if w > 0.0 => format!(", each foot {:.1} mm wider for the [limits]", 1e3 * w),
                _ => String::new(),
            };
            println!(
                "{n}: {} ({rows} samples, {} cycles of {:.3} s{wide})",
                file.display(),
                cfg.cycles,
                p.params.period_s
            );
        }
    }
    if a.check {
        anyhow::ensure!(
            a.duration.is_finite() && a.duration > 0.0,
            "--duration: expected seconds > 0, found {}",
            a.duration
        );
        #[cfg(not(feature = "sim"))]
        anyhow::bail!(
            "--check: this synergait was built without MuJoCo (feature `sim`); build it with the default features"
        );
        #[cfg(feature = "sim")]
        check_styles(&cfg, &names, &a)?;
    }
    Ok(())
}

/// `--check`: replay every style in MuJoCo and print a table.
#[cfg(feature = "sim")]
fn check_styles(cfg: &PatternConfig, names: &[&str], a: &PatternArgs) -> anyhow::Result<()> {
    use crate::pattern::check::check;
    {
        let scene = synergait_sim::SceneConfig::load(super::shipped(a.scene.as_ref(), DEFAULT_SCENE))?;
        println!(
            "{:<10} {:>8} {:>10} {:>10} {:>11} {:>9}",
            "style", "time_s", "forward_m", "lateral_m", "heading_deg", "fell_at_s"
        );
        // Progress on a terminal only (stderr), the table on stdout.
        let pb = if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
            indicatif::ProgressBar::new(names.len() as u64)
        } else {
            indicatif::ProgressBar::hidden()
        };
        pb.set_style(
            indicatif::ProgressStyle::with_template(
                "{spinner} replaying {msg} [{bar:20}] {pos}/{len} styles, {elapsed}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        pb.enable_steady_tick(std::time::Duration::from_millis(200));
        for n in names {
            pb.set_message(n.to_string());
            let p = Pattern::from_config(cfg, n).expect("checked above");
            let r = check(&scene, &p, a.duration)?;
            let fell = r.fell_at_s.map_or_else(|| "-".to_string(), |t| format!("{t:.2}"));
            pb.suspend(|| {
                println!(
                    "{:<10} {:>8.2} {:>10.3} {:>10.3} {:>11.1} {:>9}",
                    n, r.time_s, r.forward_m, r.lateral_m, r.heading_deg, fell
                )
            });
            pb.inc(1);
        }
        pb.finish_and_clear();
    }
    Ok(())
}
