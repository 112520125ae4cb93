//! `synergait sim`: the control loop against the MuJoCo harness, lock-step (physics steps per
//! tick from the two rates), deterministic for a given seed, as fast as possible or paced to
//! real time (`--realtime`). The default config runs the OP3 model with the shipped gait.

use std::path::{Path, PathBuf};

use anyhow::Context;
use synergait_sim::perturb::{Push, PushDirection, Pushes};
use synergait_sim::{SceneConfig, World};

use crate::config::cpg::CpgConfig;
use crate::control::{self, ControlConfig, LoopOptions, SimPlant};
use crate::generator::Generator;
use crate::synergy::model::SynergyModel;

/// Arguments of `synergait sim` (command line and library: tests build it with
/// `SimArgs { duration: 2.0, ..SimArgs::default() }`).
#[derive(Debug, Clone, clap::Args)]
#[command(after_help = "Examples:\n  synergait sim\n  synergait sim --duration 30 --robots 4 --log out.csv\n  synergait sim --realtime --stand\n  synergait sim --realtime --watch --duration 600   # edit the configs while it runs\n  synergait sim --realtime --view   # build with `--features viewer`\n\nWatch (--watch): the control config and its CPG config are polled every 0.25 s; live keys are\njoints[i].scale/offset, startup.gait_fade_s, oscillator.alpha and oscillator.omega0_rad_s.<style>,\nblended in over startup.gait_fade_s (>= 0.5 s). An edit to another key or an invalid value is\nrejected with the file and key on stderr; the run goes on with the last good config.\n\nView (--view): MuJoCo's native viewer; needs a build with `cargo build --release -p synergait\n--features viewer` and a display with OpenGL.")]
pub struct SimArgs {
    /// Control config [default: config/control/default.toml].
    #[arg(long, value_name = "TOML")]
    pub config: Option<PathBuf>,
    /// Synergy model (overrides the config's `model`).
    #[arg(long, value_name = "MODEL")]
    pub model: Option<PathBuf>,
    /// Simulated seconds (60 s: the straight-walk check of issue #6).
    #[arg(long, default_value_t = 60.0, value_name = "SECONDS")]
    pub duration: f64,
    /// Robots (on a 1 m grid; default: the config's scene).
    #[arg(long, value_name = "N")]
    pub robots: Option<usize>,
    /// Seed (initial oscillator phases).
    #[arg(long, default_value_t = 1, value_name = "K")]
    pub seed: u64,
    /// Pace the loop to wall-clock time.
    #[arg(long)]
    pub realtime: bool,
    /// Hold the standing pose (no gait).
    #[arg(long)]
    pub stand: bool,
    /// Per-tick telemetry CSV.
    #[arg(long, value_name = "CSV")]
    pub log: Option<PathBuf>,
    /// Reload the live gait parameters when the config files change (see below).
    #[arg(long)]
    pub watch: bool,
    /// Show the run in MuJoCo's viewer (cargo feature `viewer`; needs a display).
    #[arg(long)]
    pub view: bool,
    /// Print the summary as one JSON object (robot 0's walk at the top level, every robot in
    /// `robots`, loop timing in `loop`) instead of text.
    #[arg(long)]
    pub json: bool,
    /// Draw speed, torso tilt and the gait diagram (foot contacts over time) of robot 0 as SVG.
    #[arg(long, value_name = "SVG")]
    pub plot: Option<PathBuf>,
    /// Push every robot's torso sideways at this simulated time, s (see --push-ns, --push-dir).
    #[arg(long, value_name = "SECONDS")]
    pub push_at: Option<f64>,
    /// Push impulse, N·s, delivered as a constant force over --push-window.
    #[arg(long, default_value_t = 0.5, value_name = "NS")]
    pub push_ns: f64,
    /// Push direction: left or right of the robot's heading when the push starts, or a
    /// world-frame direction x,y (e.g. 0,1 = +Y).
    #[arg(long, default_value = "left", value_name = "DIR", value_parser = parse_push_dir, allow_hyphen_values = true)]
    pub push_dir: PushDirection,
    /// Push window, s (the impulse over this time as a constant force).
    #[arg(long, default_value_t = synergait_sim::perturb::DEFAULT_PUSH_WINDOW_S, value_name = "SECONDS")]
    pub push_window: f64,
    /// Floor sliding friction coefficient (default: the scene's, 1.0); applies to every floor
    /// contact, also below the feet's own 1.0.
    #[arg(long, value_name = "MU")]
    pub friction: Option<f64>,
    /// Random initial joint offsets, uniform in ±RAD per joint, drawn from --seed.
    #[arg(long, default_value_t = 0.0, value_name = "RAD")]
    pub joint_noise: f64,
}

fn parse_push_dir(s: &str) -> Result<PushDirection, String> {
    s.parse::<PushDirection>().map_err(|e| e.to_string())
}

impl Default for SimArgs {
    /// The command line's defaults (`synergait sim` with no arguments).
    fn default() -> Self {
        Self { config: None, model: None, duration: 60.0, robots: None, seed: 1, realtime: false, stand: false, log: None, watch: false, view: false, json: false, plot: None, push_at: None, push_ns: 0.5, push_dir: PushDirection::Left, push_window: synergait_sim::perturb::DEFAULT_PUSH_WINDOW_S, friction: None, joint_noise: 0.0 }
    }
}

/// The control config at `path`, or the shipped default (found from the working directory or
/// the workspace this binary was built in).
pub fn load_control(path: Option<&Path>) -> anyhow::Result<ControlConfig> {
    let p = match path {
        Some(p) => p.to_path_buf(),
        None => {
            let local = PathBuf::from(control::config::DEFAULT_PATH);
            if local.exists() {
                local
            } else {
                PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..").join(control::config::DEFAULT_PATH)
            }
        }
    };
    Ok(ControlConfig::load(&p)?)
}

/// The model and CPG config of `cfg` (model overridden by `model`), and the generator for
/// `robots` uncoupled robots started in the configured style.
pub fn build_generator(cfg: &ControlConfig, model: Option<&Path>, robots: usize) -> anyhow::Result<(SynergyModel, Generator)> {
    let mpath = model.unwrap_or(&cfg.model);
    let model = SynergyModel::load(mpath)?;
    let cpg = match &cfg.cpg {
        Some(p) => CpgConfig::load(p)?,
        None => CpgConfig::default(),
    };
    let mut g = Generator::with_robots(&model, &cpg, robots, &crate::cpg::CouplingGraph::none())
        .with_context(|| format!("building the generator for {}", mpath.display()))?;
    let style = match &cfg.style {
        Some(s) => g.style_index(s).with_context(|| {
            format!("{}: `style`: the model {} has no style '{s}'", cfg.path.display(), mpath.display())
        })?,
        None => 0,
    };
    for r in 0..robots {
        g.start_in_style(r, style)?;
    }
    Ok((model, g))
}

/// The scene of `cfg` with its rates, and `robots` copies of its first robot if given.
pub fn build_world(cfg: &ControlConfig, robots: Option<usize>) -> anyhow::Result<World> {
    let mut scene = SceneConfig::load(&cfg.scene)?;
    if let Some(n) = robots {
        anyhow::ensure!(n >= 1, "--robots: expected at least 1, found 0");
        let robot = scene.robots[0].robot.clone();
        scene = SceneConfig { robots: SceneConfig::grid(robot, n, 1.0).robots, ..scene };
    }
    scene.physics_dt = 1.0 / cfg.rates.physics_hz;
    scene.control_dt = cfg.control_dt();
    Ok(World::new(&scene)?)
}

/// What `--watch` checks reloads against: the configs as loaded and the loop's joints.
pub fn watch_base(cfg: &ControlConfig, model: &SynergyModel, g: &Generator, joints: &[String]) -> anyhow::Result<control::watch::WatchBase> {
    let cpg = match &cfg.cpg {
        Some(p) => CpgConfig::load(p)?,
        None => CpgConfig::default(),
    };
    let style = match &cfg.style {
        Some(s) => s.clone(),
        None => model.styles.first().map(|s| s.name.clone()).unwrap_or_default(),
    };
    Ok(control::watch::WatchBase { control: cfg.clone(), cpg, joints: joints.to_vec(), channels: g.channels().to_vec(), style })
}

/// `--view` without the `viewer` feature: say how to build with it.
#[cfg(not(feature = "viewer"))]
fn check_view() -> anyhow::Result<()> {
    anyhow::bail!("--view: this synergait was built without the viewer; build it with `cargo build --release -p synergait --features viewer` (needs a display with OpenGL)")
}

/// `--view` with the `viewer` feature: a display is needed.
#[cfg(feature = "viewer")]
fn check_view() -> anyhow::Result<()> {
    let has = |v: &str| std::env::var_os(v).is_some_and(|x| !x.is_empty());
    anyhow::ensure!(has("DISPLAY") || has("WAYLAND_DISPLAY"), "--view: no display (DISPLAY and WAYLAND_DISPLAY are unset); run without --view or on a machine with a display and OpenGL");
    anyhow::bail!("--view: the viewer handle is not reachable from the controller yet (synergait-sim does not expose a viewer launcher); use `cargo run -p synergait-sim --features viewer --example view`")
}

/// Run a simulation (`--watch` and `--view` included); returns the summary.
pub fn simulate(a: &SimArgs) -> anyhow::Result<control::RunSummary> {
    if a.view {
        check_view()?;
    }
    anyhow::ensure!(a.duration.is_finite() && a.duration >= 0.0, "--duration: expected seconds >= 0, found {}", a.duration);
    let cfg = load_control(a.config.as_deref())?;
    let mut world = build_world(&cfg, a.robots)?;
    let pushes = perturb_world(a, &mut world)?;
    let n = world.robot_count();
    let (model, mut g) = build_generator(&cfg, a.model.as_deref(), n)?;
    let mut plant = SimPlant { world };
    let mut tel = match &a.log {
        Some(p) => Some(control::telemetry::Telemetry::create(p).with_context(|| format!("{}: cannot create the telemetry file", p.display()))?),
        None => None,
    };
    firmware_bridge::fault::install_stop_handler();
    let styles: Vec<String> = model.styles.iter().map(|s| s.name.clone()).collect();
    let opts = LoopOptions {
        ticks: (a.duration * cfg.rates.control_hz).round() as u64,
        paced: a.realtime,
        seed: a.seed,
        stand_only: a.stand,
        stop: &firmware_bridge::fault::stop_requested,
        styles: &styles,
    };
    if a.watch {
        let base = watch_base(&cfg, &model, &g, plant.world.joint_names(0).unwrap_or(&[]))?;
        let mut w = control::watch::FileWatcher::spawn(base).context("starting the config watcher")?;
        eprintln!("watch: {} (+ its cpg config), checked every {} s", cfg.path.display(), control::watch::CHECK_PERIOD_S);
        let mut plant = control::perturb::PushPlant { plant: &mut plant, pushes };
        return Ok(control::run_watched(&mut plant, &cfg, &mut g, &opts, tel.as_mut(), &mut w)?);
    }
    let mut plant = control::perturb::PushPlant { plant: &mut plant, pushes };
    Ok(control::run(&mut plant, &cfg, &mut g, &opts, tel.as_mut())?)
}

/// Applies `a`'s perturbations to a freshly built `world`: floor friction (`--friction`),
/// seeded initial joint offsets (`--joint-noise`, from `--seed`, per robot), and returns the
/// pushes (`--push-at`, one per robot). Bad values are errors naming the flag.
pub fn perturb_world(a: &SimArgs, world: &mut World) -> anyhow::Result<Pushes> {
    if let Some(mu) = a.friction {
        anyhow::ensure!(mu.is_finite() && mu > 0.0, "--friction: expected a friction coefficient > 0, found {mu}");
        world.set_floor_friction(mu)?;
    }
    let noise = a.joint_noise;
    anyhow::ensure!(noise.is_finite() && (0.0..=0.5).contains(&noise), "--joint-noise: expected radians in [0, 0.5], found {noise}");
    if noise > 0.0 {
        for r in 0..world.robot_count() {
            let n = world.joint_names(r).map_or(0, |j| j.len());
            let seed = a.seed.wrapping_mul(0x9E37_79B9).wrapping_add(r as u64);
            let off = synergait_sim::perturb::joint_offsets(seed, n, noise)?;
            world.offset_initial_pose(r, &off)?;
        }
    }
    let mut pushes = Vec::new();
    if let Some(at) = a.push_at {
        anyhow::ensure!(at.is_finite() && at >= 0.0 && at < a.duration, "--push-at: expected seconds in [0, --duration = {}), found {at}", a.duration);
        anyhow::ensure!(a.push_ns.is_finite() && a.push_ns >= 0.0, "--push-ns: expected an impulse in N·s >= 0, found {}", a.push_ns);
        anyhow::ensure!(a.push_window.is_finite() && a.push_window > 0.0, "--push-window: expected seconds > 0, found {}", a.push_window);
        for r in 0..world.robot_count() {
            pushes.push(Push { robot: r, at_s: at, impulse_ns: a.push_ns, direction: a.push_dir, window_s: a.push_window });
        }
    }
    Ok(Pushes::new(pushes)?)
}

/// The summary file next to a telemetry CSV: `out.csv` → `out.summary.txt`.
pub fn summary_path(log: &Path) -> PathBuf {
    log.with_extension("summary.txt")
}

/// Write the end-of-run summary next to the telemetry CSV `log` and say where both are.
pub fn write_summary(log: &Path, s: &control::RunSummary) -> anyhow::Result<()> {
    let p = summary_path(log);
    std::fs::write(&p, s.to_string()).with_context(|| format!("{}: cannot write the summary", p.display()))?;
    println!("telemetry {}", log.display());
    println!("summary {}", p.display());
    Ok(())
}

/// Run `synergait sim`.
pub fn run(a: SimArgs) -> anyhow::Result<()> {
    let s = simulate(&a)?;
    if a.json {
        if let Some(p) = &a.log {
            let sp = summary_path(p);
            std::fs::write(&sp, s.to_string()).with_context(|| format!("{}: cannot write the summary", sp.display()))?;
        }
        println!("{}", summary_json(&s));
        return Ok(());
    }
    print!("{s}");
    print_walk(&s);
    if let Some(p) = &a.log {
        write_summary(p, &s)?;
    }
    Ok(())
}

/// One robot's walk as JSON: the odometry keys (`distance_m`, `mean_speed_mps`,
/// `lateral_drift_m`, `heading_change_deg`, …, NaN as `null`), `falls` (0 or 1: a fallen robot
/// stops), `fall_time_s` (`null` if none), tilt and height.
pub fn robot_json(r: &control::run_loop::RobotSummary, dt_s: f64) -> serde_json::Value {
    let mut v = serde_json::to_value(r.odometry).unwrap_or_default();
    if let Some(m) = v.as_object_mut() {
        m.insert("falls".into(), u8::from(r.fall_tick.is_some()).into());
        m.insert("fall_time_s".into(), r.fall_tick.map(|k| k as f64 * dt_s).into());
        m.insert("max_tilt_rad".into(), r.max_tilt_rad.into());
        m.insert("final_height_m".into(), r.final_height_m.into());
        m.insert("clamped".into(), r.clamped.into());
        m.insert("rate_limited".into(), r.rate_limited.into());
    }
    v
}

/// The run summary as one JSON object: robot 0's walk keys at the top level (see
/// [`robot_json`]; `duration_s` is the simulated time run), `robots` (every robot, same keys),
/// `robots_fallen`, `ticks`, `ended_by`, `real_time_factor`, and `loop` (period/jitter/work
/// statistics in ms, overruns, skipped).
pub fn summary_json(s: &control::RunSummary) -> serde_json::Value {
    let robots: Vec<serde_json::Value> = s.robots.iter().map(|r| robot_json(r, s.dt_s)).collect();
    let mut top = robots.first().cloned().unwrap_or_else(|| serde_json::json!({}));
    let t = &s.timing;
    if let Some(m) = top.as_object_mut() {
        m.insert("duration_s".into(), s.sim_time_s.into());
        m.insert("ticks".into(), s.ticks.into());
        m.insert("ended_by".into(), s.ended_by.clone().into());
        m.insert("robots_fallen".into(), s.robots.iter().filter(|r| r.fall_tick.is_some()).count().into());
        m.insert("real_time_factor".into(), s.real_time_factor().into());
        m.insert("wall_time_s".into(), s.wall_time_s.into());
        m.insert(
            "loop".into(),
            serde_json::json!({
                "paced": s.paced,
                "period_ms_p50": t.period_p50_s * 1e3,
                "period_ms_p99": t.period_p99_s * 1e3,
                "period_ms_max": t.period_max_s * 1e3,
                "jitter_ms_p99": t.jitter_p99_s * 1e3,
                "jitter_ms_max": t.jitter_max_s * 1e3,
                "work_ms_p50": t.work_p50_s * 1e3,
                "work_ms_max": t.work_max_s * 1e3,
                "overruns": t.overruns,
                "skipped": t.skipped,
                "fault_tick": s.fault_tick,
            }),
        );
        m.insert("robots".into(), robots.into());
    }
    top
}

/// The human-readable walk lines at the end of `synergait sim`: per robot distance, mean speed,
/// drift, heading change, falls.
fn print_walk(s: &control::RunSummary) {
    for (i, r) in s.robots.iter().enumerate() {
        let o = &r.odometry;
        let fall = r.fall_tick.map_or_else(|| "no fall".to_string(), |k| format!("FELL at {:.2} s", k as f64 * s.dt_s));
        println!(
            "walk robot {i}: {:.2} m forward in {:.1} s, mean speed {:.3} m/s (from {:.1} s), lateral drift {:+.3} m ({:.1} %), heading change {:+.1} deg, {fall}",
            o.distance_m,
            s.sim_time_s,
            o.mean_speed_mps,
            o.duration_s - o.speed_window_s,
            o.lateral_drift_m,
            100.0 * o.drift_ratio,
            o.heading_change_deg
        );
    }
}
