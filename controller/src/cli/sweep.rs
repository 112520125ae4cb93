//! `synergait sweep`: the robustness protocol in MuJoCo ([`crate::scenario::sweep`]): parse the
//! flags, run the trials, print the table or `--json`.

use std::io::IsTerminal;
use std::path::PathBuf;

use indicatif::{ProgressBar, ProgressStyle};

use crate::scenario::sweep::{sweep_with_progress, PushDir, RandomRanges, SweepSettings};

/// Arguments of `synergait sweep`.
#[derive(Debug, Clone, clap::Args)]
#[command(
    after_help = "Examples:\n  synergait sweep\n  synergait sweep --trials 4 --push-trials 2 --duration 10 --json\n  synergait sweep --randomize --trials 100 --push-trials 0 --duration 30\n  synergait sweep --trials 0 --push-trials 10 --push-ns 1.5 --push-dir backward --duration 20\n  synergait sweep --scene config/scenes/op3-xm430.toml   # on the realistic servo model\n  synergait sweep --servo config/robots/servo-xm430.toml   # the same, on the config's own scene\n\nThe walking targets: >= 19 of 20 walk trials walk 60 s; >= 80 % of the push trials survive."
)]
pub struct SweepArgs {
    /// Control config [default: config/control/default.toml].
    #[arg(long, value_name = "TOML")]
    pub config: Option<PathBuf>,
    /// Synergy model (overrides the config's `model`).
    #[arg(long, value_name = "MODEL")]
    pub model: Option<PathBuf>,
    /// Scene file replacing the control config's `scene` in every trial, e.g.
    /// config/scenes/op3-xm430.toml (the realistic XM430 servo model).
    #[arg(long, value_name = "TOML")]
    pub scene: Option<PathBuf>,
    /// Servo file put in place of every robot's servo model in every trial, e.g.
    /// config/robots/servo-xm430.toml (the realistic XM430 servo model) on any scene.
    #[arg(long, value_name = "TOML")]
    pub servo: Option<PathBuf>,
    /// Walk trials (random friction and joint offsets).
    #[arg(long, default_value_t = SweepSettings::default().trials, value_name = "N")]
    pub trials: usize,
    /// Push trials (sideways push mid-walk, alternating left/right).
    #[arg(long, default_value_t = SweepSettings::default().push_trials, value_name = "M")]
    pub push_trials: usize,
    /// Simulated seconds per trial.
    #[arg(long, default_value_t = SweepSettings::default().duration, value_name = "SECONDS")]
    pub duration: f64,
    /// First seed (walk trials use seed.., push trials seed+1000..).
    #[arg(long, default_value_t = SweepSettings::default().seed, value_name = "K")]
    pub seed: u64,
    /// Lowest floor friction coefficient of the walk trials.
    #[arg(long, default_value_t = SweepSettings::default().friction_min, value_name = "MU")]
    pub friction_min: f64,
    /// Highest floor friction coefficient of the walk trials.
    #[arg(long, default_value_t = SweepSettings::default().friction_max, value_name = "MU")]
    pub friction_max: f64,
    /// Initial joint offsets of the walk trials, uniform in ±RAD.
    #[arg(long, default_value_t = SweepSettings::default().joint_noise, value_name = "RAD")]
    pub joint_noise: f64,
    /// Push impulse, N·s.
    #[arg(long, default_value_t = SweepSettings::default().push_ns, value_name = "NS")]
    pub push_ns: f64,
    /// Push time, s [default: half the duration].
    #[arg(long, value_name = "SECONDS")]
    pub push_at: Option<f64>,
    /// Worker threads [default: the machine's].
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// Push direction of the push trials, from the robot's heading: sideways (left and right
    /// alternately), left, right, forward, backward, or any (a random angle per trial, recorded).
    #[arg(long, default_value = "sideways", value_name = "DIR")]
    pub push_dir: PushDir,
    /// Draw a sim-to-real variation per trial (servo kp, damping and armature ±30 %, link masses
    /// ±10 %, torso payload 0–0.3 kg, CoM offset ±1 cm, floor friction 0.4–1.2 replacing
    /// --friction-min/max, latency 1–3 ticks, supply voltage 10.5–12.5 V, IMU noise and bias).
    #[arg(long)]
    pub randomize: bool,
    /// The ranges of --randomize from this TOML file's [randomize] table (keys: kp, damping,
    /// armature, link_mass, payload_kg, com_offset_m, friction, latency_ticks, supply_voltage,
    /// gyro_noise_rad_s, gyro_bias_rad_s, accel_noise_m_s2, accel_bias_m_s2, tilt_bias_rad).
    #[arg(long, value_name = "TOML", requires = "randomize")]
    pub ranges: Option<PathBuf>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

impl SweepArgs {
    /// The settings: the flags, and with `--randomize` the ranges (`--ranges` file or defaults).
    pub fn settings(&self) -> anyhow::Result<SweepSettings> {
        let mut s = SweepSettings::from(self);
        if self.randomize {
            s.randomize = Some(match &self.ranges {
                Some(p) => RandomRanges::load(p)?,
                None => RandomRanges::default(),
            });
        }
        Ok(s)
    }
}

impl From<&SweepArgs> for SweepSettings {
    /// The flags (without the `--ranges` file: see [`SweepArgs::settings`]).
    fn from(a: &SweepArgs) -> Self {
        SweepSettings {
            config: a.config.clone(),
            model: a.model.clone(),
            scene: a.scene.clone(),
            servo: a.servo.clone(),
            trials: a.trials,
            push_trials: a.push_trials,
            duration: a.duration,
            seed: a.seed,
            friction_min: a.friction_min,
            friction_max: a.friction_max,
            joint_noise: a.joint_noise,
            push_ns: a.push_ns,
            push_at: a.push_at,
            threads: a.threads,
            push_dir: a.push_dir,
            randomize: a.randomize.then(RandomRanges::default),
        }
    }
}

/// Run `synergait sweep` (Ctrl-C stops it between trials with an error).
pub fn run(a: SweepArgs) -> anyhow::Result<()> {
    firmware_bridge::fault::install_stop_handler();
    // A progress bar on a terminal only (stderr); none with --json.
    let pb = if a.json || !std::io::stderr().is_terminal() {
        ProgressBar::hidden()
    } else {
        ProgressBar::new((a.trials + a.push_trials) as u64)
    };
    pb.set_style(
        ProgressStyle::with_template("{spinner} sweep [{bar:30}] {pos}/{len} trials, {elapsed} (about {eta} left)")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb.enable_steady_tick(std::time::Duration::from_millis(200));
    let settings = a.settings()?;
    let r = sweep_with_progress(&settings, &|n, _| pb.set_position(n as u64));
    pb.finish_and_clear();
    let r = r?;
    if a.json {
        super::output::out(&format!("{}\n", serde_json::to_string(&r)?));
    } else {
        super::output::out(&r.to_string());
    }
    Ok(())
}
