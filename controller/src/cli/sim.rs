//! `synergait sim`: the control loop against the MuJoCo harness — parse the flags into a
//! [`Scenario`], run it with [`Runner::sim`], print the summary (text or `--json`), write the
//! telemetry's summary file and the `--plot`. Lock-step (physics steps per tick from the two
//! rates), deterministic for a given seed, as fast as possible or paced to real time
//! (`--realtime`). The default config runs the OP3 model with the shipped gait.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use anyhow::Context;
use synergait_sim::perturb::{PushDirection, Variation};

use crate::control::command::SharedCommand;
use crate::scenario::scene::Scene;
use crate::scenario::sim::SceneRun;
use crate::scenario::sweep::RandomRanges;
use crate::scenario::{self, Perturbations, PushSpec, Report, Runner, Scenario};

/// Arguments of `synergait sim`; [`Scenario::from`] turns them into the scenario they run.
#[derive(Debug, Clone, clap::Args)]
#[command(
    after_help = "Examples:\n  synergait sim\n  synergait sim --duration 30 --robots 4 --log out.csv\n  synergait sim --realtime --stand\n  synergait sim --realtime --watch --duration 600   # edit the configs while it runs\n  synergait sim --realtime --view   # build with `--features viewer`\n  synergait sim --duration 10 --robots 4 --record out/frames   # PNG frames (+ sim.mp4 with ffmpeg)\n  synergait sim --scene config/scenes/crowd.toml --json --plot crowd.svg   # a multi-robot scene\n  synergait sim --scene config/scenes/op3-xm430.toml   # on the realistic XM430 servo model\n  synergait sim --scene config/scenes/meet.toml --servo config/robots/servo-xm430.toml   # any scene on it\n  synergait sim --duration 40 --goal 3,2   # walk to (3, 2) m and stand there\n  synergait sim --duration 40 --goal 3,0 --obstacle 1.5,0,0.2   # around an obstacle\n  synergait sim --duration 20 --cmd-at 4=0.1,0.3 --cmd-at 12=0,0   # velocity commands, then stand\n  synergait sim --duration 20 --cmd-at 4=0,0.05,0   # step sideways to the left\n  synergait sim --realtime --teleop --duration 600   # drive it from the keyboard\n\nWatch (--watch): the control config and its CPG config are polled every 0.25 s; live keys are\njoints[i].scale/offset, startup.gait_fade_s, oscillator.alpha, oscillator.omega0_rad_s.<style> and\ncoupling.strength (blended in over startup.gait_fade_s, >= 0.5 s), and safety.max_velocity_rad_s,\nsafety.max_tilt_rad and the values of limits.<joint> (at the next tick; a tightened joint limit\nmoves in at the speed limit). An edit to another key or an invalid value is\nrejected with the file and key on stderr; the run goes on with the last good config.\n\nView (--view): MuJoCo's native viewer, synced every control tick and paced to real time; needs a\nbuild with `cargo build --release -p synergait --features viewer` and a display (DISPLAY or\nWAYLAND_DISPLAY) with OpenGL. Closing the window ends the run.\n\nRecord (--record DIR): DIR/frame_00000.png, ... rendered offscreen through EGL (libEGL.so.1 and a\nGPU driver or Mesa's software device: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri);\nMUJOCO_GL=osmesa/glfw is refused (unset it or set MUJOCO_GL=egl). With ffmpeg: DIR/sim.mp4.\n\nExit status: 0 the run completed, 1 an error, 2 a bad command line, 3 a safe state not confirmed,\n4 a robot fell (the summary or --json is printed first), 5 a fault, 7 oscillators diverged,\n8 the simulation became unstable."
)]
pub struct SimArgs {
    /// Control config [default: config/control/default.toml].
    #[arg(long, value_name = "TOML")]
    pub config: Option<PathBuf>,
    /// Synergy model (overrides the config's `model`).
    #[arg(long, value_name = "MODEL")]
    pub model: Option<PathBuf>,
    /// Start in this model style (overrides the config's `style`; an unknown name is refused
    /// with the model's styles), e.g. `--style slow`.
    #[arg(long, value_name = "NAME")]
    pub style: Option<String>,
    /// Switch the heading hold off (`[behaviour.heading] enabled = false`), e.g. to see a
    /// curved style's own turn: `--style-at 4=left --no-heading-hold`.
    #[arg(long)]
    pub no_heading_hold: bool,
    /// Simulated seconds [default: 60 (the straight-walk check), or the scene file's
    /// `[scene] duration_s`].
    #[arg(long, value_name = "SECONDS")]
    pub duration: Option<f64>,
    /// Robots (on a 1 m grid; default: the config's scene).
    #[arg(long, value_name = "N")]
    pub robots: Option<usize>,
    /// A multi-robot scene file (config/scenes/*.toml) replacing the control config's `scene`:
    /// its robots, their tasks, its obstacles, its `[scene]` table (duration, coupling onset,
    /// what it measures). Adds the scene's figures to the summary (`scene` in --json); --plot
    /// then draws the robots' paths from above.
    #[arg(long, value_name = "TOML")]
    pub scene: Option<PathBuf>,
    /// Servo file put in place of every robot's servo model (the config's scene or --scene's),
    /// e.g. config/robots/servo-xm430.toml: the realistic XM430 servo model on any scene.
    #[arg(long, value_name = "TOML")]
    pub servo: Option<PathBuf>,
    /// Seed (initial oscillator phases).
    #[arg(long, default_value_t = scenario::DEFAULT_SEED, value_name = "K")]
    pub seed: u64,
    /// Pace the loop to wall-clock time.
    #[arg(long)]
    pub realtime: bool,
    /// Hold the standing pose (no gait).
    #[arg(long)]
    pub stand: bool,
    /// Per-tick telemetry: CSV (units in FILE.csv.units), or an MCAP log when FILE ends in
    /// `.mcap` (Foxglove/PlotJuggler channels; carries the run's inputs for `synergait replay`).
    #[arg(long, value_name = "FILE")]
    pub log: Option<PathBuf>,
    /// Stream the telemetry live over the Foxglove WebSocket protocol (open Foxglove, connect to
    /// ws://ADDR); ADDR defaults to 127.0.0.1:8765, port 0 picks a free port. The bound address
    /// is printed on stderr.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = crate::control::telemetry::stream::DEFAULT_LIVE)]
    pub live: Option<String>,
    /// Reload the live gait parameters when the config files change (see below).
    #[arg(long)]
    pub watch: bool,
    /// Show the run in MuJoCo's viewer (cargo feature `viewer`; needs a display). Paced to
    /// real time; closing the window ends the run.
    #[arg(long)]
    pub view: bool,
    /// Record the run as PNG frames rendered offscreen (640x480, 25 per simulated second) into
    /// DIR, plus DIR/sim.mp4 if ffmpeg is on the PATH. Needs EGL (see below).
    #[arg(long, value_name = "DIR")]
    pub record: Option<PathBuf>,
    /// Print the summary as one JSON object (robot 0's walk at the top level, every robot in
    /// `robots`, loop timing in `loop`) instead of text.
    #[arg(long)]
    pub json: bool,
    /// Draw the walk as SVG: every robot's path from above; robot 0's heading against its goal,
    /// style weights with the schedule events, torso pitch and roll, duty factor per gait cycle,
    /// and a detail window of joint targets against measured angles and the foot contacts.
    #[arg(long, value_name = "SVG")]
    pub plot: Option<PathBuf>,
    /// Push every robot's torso sideways at this simulated time, s (see --push-ns, --push-dir).
    #[arg(long, value_name = "SECONDS")]
    pub push_at: Option<f64>,
    /// Push impulse, N·s, delivered as a constant force over --push-window.
    #[arg(long, default_value_t = scenario::sim::DEFAULT_PUSH_NS, value_name = "NS")]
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
    /// Draw the sim-to-real variation of `sweep --randomize` from --seed: the draw of the sweep
    /// trial with that seed (servo kp, damping and armature, link masses, torso payload and CoM
    /// offset, floor friction, latency, supply voltage, IMU noise and bias), printed in the
    /// summary (`variation` in --json). A randomised walk trial K is rerun by `--randomize --seed
    /// K --joint-noise 0.05 --duration 30` (with the sweep's `--scene`, if it had one), e.g. with
    /// `--log` to look at it. In a scene of several robots every robot gets the same draw.
    #[arg(long, conflicts_with = "friction")]
    pub randomize: bool,
    /// The ranges of --randomize from this TOML file's [randomize] table (as `sweep --ranges`).
    #[arg(long, value_name = "TOML", requires = "randomize")]
    pub ranges: Option<PathBuf>,
    /// Morph to a model style at a time: `SECONDS=STYLE` (repeatable; added to the config's
    /// `[[schedule]]`), e.g. `--style-at 20=fast`.
    #[arg(long = "style-at", value_name = "SECONDS=STYLE", value_parser = parse_style_at)]
    pub style_at: Vec<(f64, String)>,
    /// New heading goal at a time: `SECONDS=DEGREES` relative to the start heading, + = left
    /// (repeatable; needs `[behaviour.heading] enabled = true`, as shipped), e.g. `--heading-at 10=90`.
    #[arg(long = "heading-at", value_name = "SECONDS=DEG", value_parser = parse_heading_at, allow_hyphen_values = true)]
    pub heading_at: Vec<(f64, f64)>,
    /// Walk to a goal `X,Y` (m, world frame) and stand there; repeated: waypoints in order.
    /// For every robot of the run (see `[behaviour.navigation]`), e.g. `--goal 3,2`.
    #[arg(long = "goal", value_name = "X,Y", value_parser = parse_xy, allow_hyphen_values = true)]
    pub goal: Vec<[f64; 2]>,
    /// A circular obstacle `X,Y,R` (m, world frame) the robots avoid (sensed by position only;
    /// it is not a body in the simulation); repeatable.
    #[arg(long = "obstacle", value_name = "X,Y,R", value_parser = parse_obstacle, allow_hyphen_values = true)]
    pub obstacle: Vec<[f64; 3]>,
    /// A velocity command at a time: `SECONDS=VX,VY,WZ` (forward m/s, sideways m/s and turn
    /// rad/s, both positive to the left) or `SECONDS=VX,WZ` (no sideways part); repeatable; limits
    /// in `[behaviour.command]`; e.g. `--cmd-at 5=0.1,0.5`, `--cmd-at 4=0,0.05,0`; `0,0` stands.
    #[arg(long = "cmd-at", value_name = "SECONDS=VX[,VY],WZ", value_parser = parse_cmd_at, allow_hyphen_values = true)]
    pub cmd_at: Vec<(f64, [f64; 3])>,
    /// Drive every robot from the keyboard (needs a terminal; paced to real time): ↑/W ↓/S
    /// forward speed, ←/A →/D turn, Z/X sideways, space stop, Q end.
    #[arg(long)]
    pub teleop: bool,
}

fn parse_at(s: &str) -> Result<(f64, &str), String> {
    let (t, v) = s.split_once('=').ok_or_else(|| format!("expected SECONDS=VALUE, found '{s}'"))?;
    let t: f64 = t.trim().parse().map_err(|_| format!("'{t}' is not a time in seconds"))?;
    if !(t.is_finite() && t >= 0.0) {
        return Err(format!("expected a time >= 0 s, found {t}"));
    }
    Ok((t, v.trim()))
}

fn parse_style_at(s: &str) -> Result<(f64, String), String> {
    let (t, v) = parse_at(s)?;
    if v.is_empty() {
        return Err("expected a style name after '='".into());
    }
    Ok((t, v.to_string()))
}

fn parse_heading_at(s: &str) -> Result<(f64, f64), String> {
    let (t, v) = parse_at(s)?;
    let d: f64 = v.parse().map_err(|_| format!("'{v}' is not an angle in degrees"))?;
    if !d.is_finite() {
        return Err(format!("expected a finite angle, found {d}"));
    }
    Ok((t, d))
}

/// `N` comma-separated finite numbers.
fn parse_numbers<const N: usize>(s: &str, what: &str) -> Result<[f64; N], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != N {
        return Err(format!("expected {what}, found '{s}'"));
    }
    let mut out = [0.0f64; N];
    for (o, p) in out.iter_mut().zip(&parts) {
        *o = p.parse().map_err(|_| format!("'{p}' is not a number (expected {what})"))?;
        if !o.is_finite() {
            return Err(format!("expected finite numbers ({what}), found '{s}'"));
        }
    }
    Ok(out)
}

fn parse_xy(s: &str) -> Result<[f64; 2], String> {
    parse_numbers(s, "X,Y in metres")
}

fn parse_obstacle(s: &str) -> Result<[f64; 3], String> {
    let o = parse_numbers(s, "X,Y,R in metres")?;
    if o[2] <= 0.0 {
        return Err(format!("expected a radius > 0 m, found {}", o[2]));
    }
    Ok(o)
}

fn parse_cmd_at(s: &str) -> Result<(f64, [f64; 3]), String> {
    let (t, v) = parse_at(s)?;
    let what = "VX,WZ (forward m/s, turn rad/s) or VX,VY,WZ (forward m/s, sideways m/s + = left, turn rad/s)";
    if v.split(',').count() == 2 {
        let [vx, wz] = parse_numbers(v, what)?;
        return Ok((t, [vx, 0.0, wz]));
    }
    Ok((t, parse_numbers(v, what)?))
}

fn parse_push_dir(s: &str) -> Result<PushDirection, String> {
    s.parse::<PushDirection>().map_err(|e| e.to_string())
}

impl From<&SimArgs> for Scenario {
    /// The scenario the flags describe (`--style-at` events before `--heading-at` ones; the
    /// runner merges them into the config's schedule in time order).
    fn from(a: &SimArgs) -> Self {
        let mut s = Scenario {
            control: a.config.clone(),
            model: a.model.clone(),
            robots: a.robots,
            scene: a.scene.clone(),
            servo: a.servo.clone(),
            seed: a.seed,
            duration_s: a.duration.unwrap_or(scenario::DEFAULT_DURATION_S),
            stand: a.stand,
            style: a.style.clone(),
            no_heading_hold: a.no_heading_hold,
            schedule: Vec::new(),
            goals: a.goal.clone(),
            tasks: Vec::new(),
            obstacles: Vec::new(),
            perturbations: Perturbations {
                friction: a.friction,
                joint_noise_rad: a.joint_noise,
                push: a.push_at.map(|at_s| PushSpec {
                    at_s,
                    impulse_ns: a.push_ns,
                    direction: a.push_dir,
                    window_s: a.push_window,
                }),
            },
        };
        for (t, style) in &a.style_at {
            s = s.style_at(*t, style);
        }
        for &(t, d) in &a.heading_at {
            s = s.heading_at(t, d);
        }
        for &(t, [vx, vy, wz]) in &a.cmd_at {
            s = s.velocity_at(t, vx, vy, wz);
        }
        for &[x, y, r] in &a.obstacle {
            s = s.obstacle(x, y, r);
        }
        s
    }
}

/// With `--randomize`: the ranges (`--ranges` or the defaults), and the variation and floor
/// friction drawn from `--seed`, as `sweep --randomize` draws them for its trial with that seed.
fn randomized(a: &SimArgs) -> anyhow::Result<Option<(RandomRanges, Variation, f64)>> {
    if !a.randomize {
        return Ok(None);
    }
    let ranges = match &a.ranges {
        Some(p) => RandomRanges::load(p)?,
        None => RandomRanges::default(),
    };
    let (v, friction) = ranges.draw(a.seed);
    Ok(Some((ranges, v, friction)))
}

/// A `--randomize` draw into the `--json` object: `randomize` (the ranges) and `variation`.
fn add_draw(j: &mut serde_json::Value, random: &Option<(RandomRanges, Variation, f64)>) -> anyhow::Result<()> {
    if let (Some(m), Some((ranges, v, _))) = (j.as_object_mut(), random) {
        m.insert("randomize".into(), serde_json::to_value(ranges)?);
        m.insert("variation".into(), serde_json::to_value(v)?);
    }
    Ok(())
}

/// The summary line of a `--randomize` draw.
fn variation_line(seed: u64, v: &Variation, friction: f64) -> String {
    let opt = |x: Option<f64>, unit: &str| x.map_or_else(|| "the config's".to_string(), |x| format!("{x:.2} {unit}"));
    format!(
        "variation (sweep --randomize, seed {seed}): kp ×{:.2}, damping ×{:.2}, armature ×{:.2}, link masses ±{:.0} %, \
         payload {:.3} kg, CoM offset ({:+.1}, {:+.1}) mm, friction {friction:.2}, latency {}, supply {}, IMU {}\n",
        v.kp_scale,
        v.damping_scale,
        v.armature_scale,
        100.0 * v.link_mass_spread,
        v.payload_kg,
        1e3 * v.com_offset_m[0],
        1e3 * v.com_offset_m[1],
        v.latency_ticks.map_or_else(|| "the config's".to_string(), |l| format!("{l} ticks")),
        opt(v.supply_voltage, "V"),
        if v.imu.is_some() { "noise and bias" } else { "exact" },
    )
}

/// Runs the scenario of `a` with its outputs (telemetry to `log`, which may differ from
/// `a.log` for `--plot`), every robot varied by `random` (the variation and floor friction of
/// `--randomize`, see [`randomized`]).
fn simulate(a: &SimArgs, log: Option<PathBuf>, random: Option<(Variation, f64)>) -> anyhow::Result<Report> {
    Ok(simulate_scene(a, log, random)?.report)
}

/// [`simulate`] with the scene's measurements (a scene file's `[scene] duration_s` applies
/// without `--duration`).
fn simulate_scene(a: &SimArgs, log: Option<PathBuf>, random: Option<(Variation, f64)>) -> anyhow::Result<SceneRun> {
    let mut s = Scenario::from(a);
    if let Some((_, friction)) = random {
        s.perturbations.friction = Some(friction);
    }
    if let (Some(p), None) = (&a.scene, a.duration) {
        if let Some(d) = Scene::load(p)?.spec.duration_s {
            s.duration_s = d;
        }
    }
    firmware_bridge::fault::install_stop_handler();
    let stop = firmware_bridge::fault::stop_requested;
    let cmd = SharedCommand::new();
    // --realtime on a terminal: a progress bar over the simulated time (stderr), read from the
    // loop's published status.
    let live = crate::control::status::LiveStatus::new();
    let progress = a.realtime && !a.teleop && std::io::stderr().is_terminal();
    let run = || {
        let runner = Runner::new(&s)
            .variation(random.map(|d| d.0))
            .telemetry(log)
            .live(a.live.clone())
            .log_args(std::env::args().skip_while(|x| x != "sim").collect())
            .watch(a.watch)
            .realtime(a.realtime || a.teleop)
            .view(a.view)
            .record(a.record.clone())
            .stop_when(&stop)
            .command(a.teleop.then_some(&cmd))
            .status(progress.then_some(&live));
        if progress {
            with_progress(&live, s.duration_s, || runner.sim_scene())
        } else {
            runner.sim_scene()
        }
    };
    let r = if a.teleop {
        super::teleop::check_terminal()?;
        let cfg = s.control_config()?;
        let c = &cfg.behaviour.command;
        let k = super::teleop::Keyboard {
            max_forward: c.max_forward_mps,
            max_lateral: c.max_lateral_mps,
            max_turn: c.max_turn_rad_s,
            on_enter: None,
        };
        super::teleop::with_keyboard(&cmd, k, run)??
    } else {
        run()?
    };
    for line in &r.report.notes {
        eprintln!("{line}");
    }
    Ok(r)
}

/// Runs `f` while a progress bar on stderr shows the simulated time `live` publishes against
/// `duration_s`.
fn with_progress<R>(live: &crate::control::status::LiveStatus, duration_s: f64, f: impl FnOnce() -> R) -> R {
    let pb = indicatif::ProgressBar::new((duration_s * 10.0).round().max(1.0) as u64);
    pb.set_style(
        indicatif::ProgressStyle::with_template("{spinner} simulating [{bar:30}] {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let done = std::sync::atomic::AtomicBool::new(false);
    std::thread::scope(|sc| {
        sc.spawn(|| {
            while !done.load(std::sync::atomic::Ordering::Relaxed) {
                if let Some(st) = live.read() {
                    pb.set_position((st.t_s * 10.0).round() as u64);
                    pb.set_message(format!("{:.1} / {duration_s:.0} s", st.t_s));
                }
                std::thread::sleep(std::time::Duration::from_millis(200));
            }
            pb.finish_and_clear();
        });
        let r = f();
        done.store(true, std::sync::atomic::Ordering::Relaxed);
        r
    })
}

/// `synergait sim --scene FILE`: the run, the scene's figures, the path plot.
fn run_scene(a: &SimArgs) -> anyhow::Result<()> {
    let random = randomized(a)?;
    let run = simulate_scene(a, a.log.clone(), random.as_ref().map(|&(_, v, f)| (v, f)))?;
    let r = &run.report;
    if let Some(svg) = &a.plot {
        let title = format!(
            "synergait sim: {}, {:.0} s",
            run.scene.as_ref().map_or("scene", |s| s.name.as_str()),
            r.summary.time_s
        );
        let plot = crate::plot::paths::PathPlot {
            paths: &run.paths,
            goals: &run.goals,
            obstacles: &run.obstacles,
            arrow_every_s: crate::plot::paths::DEFAULT_ARROW_EVERY_S,
        };
        crate::plot::paths::draw_paths(svg, &title, &plot).with_context(|| format!("--plot {}", svg.display()))?;
        eprintln!("plot {}", svg.display());
    }
    let scene = run.scene.as_ref().map(|s| serde_json::to_value(s).unwrap_or_default());
    if a.json {
        if let Some(p) = &a.log {
            super::output::write_summary_file(p, r)?;
        }
        let mut j = r.to_json_with_scene(scene);
        add_draw(&mut j, &random)?;
        super::output::out(&format!("{j}\n"));
        return super::output::sim_exit(r);
    }
    // A closed stdout (`| head`) ends the printing quietly; the exit status stays the run's.
    let mut text = r.to_string();
    if let Some((_, v, friction)) = &random {
        text.push_str(&variation_line(a.seed, v, *friction));
    }
    for line in r.walk_lines().into_iter().chain(run.scene.iter().flat_map(|s| s.lines())) {
        text.push_str(&line);
        text.push('\n');
    }
    super::output::out(&text);
    if let Some(p) = &a.log {
        super::output::write_summary(p, r)?;
    }
    super::output::sim_exit(r)
}

/// Run `synergait sim`.
pub fn run(a: SimArgs) -> anyhow::Result<()> {
    if let (Some(_), Some(log)) = (&a.plot, &a.log) {
        if crate::scenario::build::is_mcap(log) && a.scene.is_none() {
            anyhow::bail!(
                "--plot draws from a CSV log; with --log {} open the MCAP in Foxglove or PlotJuggler, or use --log FILE.csv",
                log.display()
            );
        }
    }
    if a.scene.is_some() {
        return run_scene(&a);
    }
    // --plot reads the telemetry: without --log it goes to a temporary file, removed after.
    let temp = match (&a.plot, &a.log) {
        (Some(_), None) => Some(std::env::temp_dir().join(format!("synergait-plot-{}.csv", std::process::id()))),
        _ => None,
    };
    let random = randomized(&a)?;
    let r = simulate(&a, a.log.clone().or_else(|| temp.clone()), random.as_ref().map(|&(_, v, f)| (v, f)));
    let drawn = match (&r, &a.plot, a.log.as_ref().or(temp.as_ref())) {
        (Ok(_), Some(svg), Some(csv)) => Some(plot_walk(&a, csv, svg)),
        _ => None,
    };
    if let Some(t) = &temp {
        let _ = std::fs::remove_file(t);
        let _ = std::fs::remove_file(crate::control::telemetry::csv::units_path(t));
    }
    let r = r?;
    if let Some(d) = drawn {
        d?;
    }
    if a.json {
        if let Some(p) = &a.log {
            super::output::write_summary_file(p, &r)?;
        }
        let mut j = r.to_json();
        add_draw(&mut j, &random)?;
        super::output::out(&format!("{j}\n"));
        return super::output::sim_exit(&r);
    }
    let mut text = r.to_string();
    if let Some((_, v, friction)) = &random {
        text.push_str(&variation_line(a.seed, v, *friction));
    }
    for line in r.walk_lines() {
        text.push_str(&line);
        text.push('\n');
    }
    super::output::out(&text);
    if let Some(p) = &a.log {
        super::output::write_summary(p, &r)?;
    }
    super::output::sim_exit(&r)
}

/// Draws the walk figure (every robot's path; robot 0's heading, style weights, torso pitch and
/// roll, gait cycles, joint tracking and foot contacts) from the telemetry `csv` into `svg`,
/// with the schedule events and goals of `a`.
pub fn plot_walk(a: &SimArgs, csv: &Path, svg: &Path) -> anyhow::Result<()> {
    use crate::plot::walk::{draw_walk, PlotEvent, WalkPlot};
    let robots = crate::plot::gait::GaitTrace::read_robots(csv)?;
    let cfg = Scenario::from(a).control_config()?;
    let mut events = Vec::new();
    if !a.goal.is_empty() {
        let label = a.goal.iter().map(|g| format!("({:.1}, {:.1})", g[0], g[1])).collect::<Vec<_>>().join(" ");
        events.push(PlotEvent {
            at_s: 0.0,
            label: format!("goal {label}"),
            heading_rad: None,
            goals: Some(a.goal.clone()),
        });
    }
    for ev in &cfg.schedule {
        let mut parts = Vec::new();
        if let Some(s) = &ev.style {
            parts.push(format!("style {s}"));
        }
        if let Some(h) = ev.heading_deg {
            parts.push(format!("heading {h:+.0}°"));
        }
        if let Some(g) = ev.goal {
            parts.push(format!("goal ({:.1}, {:.1})", g[0], g[1]));
        }
        if let Some(c) = ev.cmd.as_deref().and_then(crate::control::command::VelocityCommand::from_slice) {
            if c.vy == 0.0 {
                parts.push(format!("cmd {:.2} m/s, {:+.2} rad/s", c.vx, c.wz));
            } else {
                parts.push(format!("cmd {:.2} m/s, {:+.2} m/s sideways, {:+.2} rad/s", c.vx, c.vy, c.wz));
            }
        }
        events.push(PlotEvent {
            at_s: ev.at_s,
            label: parts.join(", "),
            heading_rad: ev.heading_deg.map(f64::to_radians),
            goals: ev.goal.map(|g| vec![g]),
        });
    }
    events.sort_by(|x, y| x.at_s.total_cmp(&y.at_s));
    let obstacles: Vec<synergait_sim::ObstacleConfig> = a
        .obstacle
        .iter()
        .map(|&[x, y, radius]| synergait_sim::ObstacleConfig {
            shape: synergait_sim::ObstacleShape::Cylinder { radius, height: 0.5 },
            x,
            y,
            yaw: 0.0,
        })
        .collect();
    let t_end = robots[0].t.last().copied().unwrap_or(0.0);
    let title = match robots.len() {
        1 => format!("synergait sim: {t_end:.0} s"),
        n => format!("synergait sim: {n} robots, {t_end:.0} s (time panels: robot 0)"),
    };
    let plot = WalkPlot {
        robots: &robots,
        events: &events,
        obstacles: &obstacles,
        arrive_m: cfg.behaviour.navigation.arrive_m,
    };
    draw_walk(svg, &title, &plot).with_context(|| format!("--plot {}", svg.display()))?;
    eprintln!("plot {}", svg.display());
    Ok(())
}
