//! Running a [`Scenario`] in MuJoCo (feature `sim`): the scene of the control config (or `robots`
//! copies of its first robot on a 1 m grid) at the config's rates, its perturbations, the
//! generator, and the control loop on a [`SimPlant`] whose per-tick hooks push the torsos, sync
//! the viewer and record frames. Lock-step (physics steps per tick from the two rates) and
//! deterministic for a given scenario, as fast as possible or paced (`realtime`, `view`).
//!
//! With a scene file ([`Scenario::scene`], `synergait sim --scene FILE`) the scene replaces the
//! control config's: its placements and obstacles make the world, each robot starts in its
//! task's style, the `[scene]` table's coupling onset and strength apply (a scene with dance
//! couples couples partners only, each way), and a [`super::scene::SceneMonitor`] (a physics
//! hook: poses, contacts) and a [`super::phases::PhaseWatch`] (after every control tick:
//! oscillators, style weights) measure the run ([`Runner::sim_scene`]).

use synergait_sim::perturb::{Push, PushDirection, Pushes, DEFAULT_PUSH_WINDOW_S};
use synergait_sim::{SceneConfig, World};

use std::path::PathBuf;

use super::phases::{DanceState, LockSetup, PhaseWatch, StyleTrack};
use super::scene::{PathSample, Scene, SceneMonitor, SceneResult};
use super::{build, Report, Runner, Scenario, ScenarioError};
use crate::control::{self, ControlConfig, LoopOptions, SimPlant};

/// Allowed floor friction coefficients (`--friction`): from ice to far beyond rubber on concrete;
/// outside it MuJoCo's contact solver becomes unstable.
pub const FRICTION_RANGE: (f64, f64) = (0.01, 10.0);
/// Largest push impulse (`--push-ns`), N·s: it would throw the 3 kg OP3 at 7 m/s.
pub const MAX_PUSH_NS: f64 = 20.0;

/// Default push impulse, N·s.
pub const DEFAULT_PUSH_NS: f64 = 0.5;

/// A torso push on every robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PushSpec {
    /// Start of the push, s of simulated time.
    pub at_s: f64,
    /// Impulse, N·s, delivered as a constant force over `window_s`.
    pub impulse_ns: f64,
    /// Left or right of the robot's heading when the push starts, or a world-frame direction.
    pub direction: PushDirection,
    /// Window over which the impulse is delivered, s.
    pub window_s: f64,
}

impl PushSpec {
    /// A push of `impulse_ns` N·s at `at_s` s toward `direction`, over the default window.
    pub fn new(at_s: f64, impulse_ns: f64, direction: PushDirection) -> Self {
        PushSpec { at_s, impulse_ns, direction, window_s: DEFAULT_PUSH_WINDOW_S }
    }
}

/// What is done to the simulated robots.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Perturbations {
    /// Floor sliding friction coefficient for every floor contact; `None`: the scene's.
    pub friction: Option<f64>,
    /// Random initial joint offsets, uniform in ±this, rad, drawn from the scenario's seed.
    pub joint_noise_rad: f64,
    /// A push on every robot's torso.
    pub push: Option<PushSpec>,
}

/// The scene of `cfg` with its rates, and `robots` copies of its first robot if given.
pub fn world(cfg: &ControlConfig, robots: Option<usize>) -> Result<World, ScenarioError> {
    scene_world(cfg, SceneConfig::load(&cfg.scene)?, robots)
}

/// The world of `scene` at `cfg`'s rates, and `robots` copies of its first robot if given.
pub fn scene_world(cfg: &ControlConfig, scene: SceneConfig, robots: Option<usize>) -> Result<World, ScenarioError> {
    let mut scene = scene;
    if let Some(n) = robots {
        if n == 0 {
            return Err(ScenarioError::Invalid("--robots: expected at least 1, found 0".into()));
        }
        let robot = scene.robots[0].robot.clone();
        scene = SceneConfig { robots: SceneConfig::grid(robot, n, 1.0).robots, ..scene };
    }
    scene.physics_dt = 1.0 / cfg.rates.physics_hz;
    scene.control_dt = cfg.control_dt();
    Ok(World::new(&scene)?)
}

/// `scene` with the servo file `servo` (`--servo`) in place of every robot's servo model, if
/// given; errors name the flag and the file.
fn with_servo(scene: SceneConfig, servo: Option<&std::path::Path>) -> Result<SceneConfig, ScenarioError> {
    match servo {
        Some(p) => {
            scene.with_servo_file(p).map_err(|e| ScenarioError::Invalid(format!("--servo {}: {e}", p.display())))
        }
        None => Ok(scene),
    }
}

/// Applies `s`'s perturbations to a freshly built `world`: floor friction, seeded initial joint
/// offsets (per robot, from the seed), and returns the pushes (one per robot). Bad values are
/// errors naming the flag.
pub fn perturb(s: &Scenario, world: &mut World) -> Result<Pushes, ScenarioError> {
    let p = &s.perturbations;
    if let Some(mu) = p.friction {
        let (lo, hi) = FRICTION_RANGE;
        if !(mu.is_finite() && (lo..=hi).contains(&mu)) {
            return Err(ScenarioError::Invalid(format!(
                "--friction: expected a friction coefficient in [{lo}, {hi}], found {mu:?}"
            )));
        }
        world.set_floor_friction(mu)?;
    }
    let noise = p.joint_noise_rad;
    if !(noise.is_finite() && (0.0..=0.5).contains(&noise)) {
        return Err(ScenarioError::Invalid(format!("--joint-noise: expected radians in [0, 0.5], found {noise}")));
    }
    if noise > 0.0 {
        for r in 0..world.robot_count() {
            let n = world.joint_names(r).map_or(0, |j| j.len());
            let seed = s.seed.wrapping_mul(0x9E37_79B9).wrapping_add(r as u64);
            let off = synergait_sim::perturb::joint_offsets(seed, n, noise).map_err(invalid)?;
            world.offset_initial_pose(r, &off)?;
        }
    }
    let mut pushes = Vec::new();
    if let Some(q) = &p.push {
        let (at, d) = (q.at_s, s.duration_s);
        if !(at.is_finite() && at >= 0.0 && at < d) {
            return Err(ScenarioError::Invalid(format!(
                "--push-at: expected seconds in [0, --duration = {d}), found {at}"
            )));
        }
        if !(q.impulse_ns.is_finite() && (0.0..=MAX_PUSH_NS).contains(&q.impulse_ns)) {
            return Err(ScenarioError::Invalid(format!(
                "--push-ns: expected an impulse in [0, {MAX_PUSH_NS}] N·s, found {:?}",
                q.impulse_ns
            )));
        }
        if !(q.window_s.is_finite() && q.window_s > 0.0) {
            return Err(ScenarioError::Invalid(format!("--push-window: expected seconds > 0, found {}", q.window_s)));
        }
        for r in 0..world.robot_count() {
            pushes.push(Push {
                robot: r,
                at_s: at,
                impulse_ns: q.impulse_ns,
                direction: q.direction,
                window_s: q.window_s,
            });
        }
    }
    Pushes::new(pushes).map_err(invalid)
}

fn invalid(e: impl std::fmt::Display) -> ScenarioError {
    ScenarioError::Invalid(e.to_string())
}

fn output<E: std::fmt::Display>(flag: String) -> impl Fn(E) -> ScenarioError {
    move |e| ScenarioError::Output { flag: flag.clone(), message: e.to_string() }
}

/// `view` without the `viewer` feature: say how to build with it.
#[cfg(not(feature = "viewer"))]
fn check_view() -> Result<(), ScenarioError> {
    Err(ScenarioError::Output {
        flag: "--view".into(),
        message: "this synergait was built without the viewer; build it with `cargo build --release -p synergait --features viewer` (needs a display with OpenGL)".into(),
    })
}

/// `view` with the `viewer` feature: a display is needed (the window opens once the world is
/// built, before the first tick).
#[cfg(feature = "viewer")]
fn check_view() -> Result<(), ScenarioError> {
    if synergait_sim::viewer::display_available() {
        return Ok(());
    }
    Err(ScenarioError::Output {
        flag: "--view".into(),
        message: "no display (DISPLAY and WAYLAND_DISPLAY are unset); run without --view, on a machine with a display and OpenGL, or use --record DIR to render frames offscreen".into(),
    })
}

impl Runner<'_> {
    /// Runs the scenario in MuJoCo (see the module docs) and returns its report; the viewer and
    /// recorder's closing lines are in [`Report::notes`].
    pub fn sim(&self) -> Result<Report, ScenarioError> {
        self.sim_scene().map(|r| r.report)
    }

    /// [`Runner::sim`], and with a scene file its measurements and the robots' paths.
    pub fn sim_scene(&self) -> Result<SceneRun, ScenarioError> {
        let s = self.scenario;
        if self.view {
            check_view()?;
        }
        if let Some(dir) = &self.record {
            synergait_sim::render::check_gl_env().map_err(output(format!("--record {}", dir.display())))?;
        }
        s.validate()?;
        if !s.duration_s.is_finite() {
            return Err(ScenarioError::Invalid(format!("--duration: expected seconds >= 0, found {}", s.duration_s)));
        }
        let mut cfg = s.control_config()?;
        let scene = s.scene.as_deref().map(Scene::load).transpose()?;
        if let Some(p) = scene.as_ref().and_then(|sc| sc.spec.pose) {
            cfg.odometry.source = p;
        }
        if let Some(sc) = &scene {
            sc.spec.navigation.apply(&mut cfg.behaviour.navigation);
        }
        let robots_scene = match &scene {
            Some(sc) => {
                if s.robots.is_some() {
                    return Err(ScenarioError::Invalid(format!(
                        "--robots: the scene {} places its own robots; leave out --robots",
                        sc.path.display()
                    )));
                }
                sc.config.clone()
            }
            None => SceneConfig::load(&cfg.scene)?,
        };
        let mut world = scene_world(&cfg, with_servo(robots_scene, s.servo.as_deref())?, s.robots)?;
        if let Some(v) = &self.variation {
            for r in 0..world.robot_count() {
                let seeded = synergait_sim::perturb::Variation { seed: v.seed.wrapping_add(r as u64), ..*v };
                world.apply_variation(r, &seeded).map_err(invalid)?;
            }
        }
        let pushes = perturb(s, &mut world)?;
        let n = world.robot_count();
        let mut built = build::generator(&cfg, s.model.as_deref(), n)?;
        for w in &built.warnings {
            eprintln!("warning: {w}");
        }
        let period_s = built.generator.limit_cycle().period_s;
        let mut monitor = None;
        let mut watch = None;
        let mut scene_hook = None;
        if let Some(sc) = &scene {
            // The loop starts each robot in its task's style; checked here to name the scene file.
            sc.start_styles(&built.styles(), s.model.as_deref().unwrap_or(&cfg.model))?;
            let cpg = match &cfg.cpg {
                Some(p) => crate::config::cpg::CpgConfig::load(p)?,
                None => crate::config::cpg::CpgConfig::default(),
            };
            let couples = sc.couples();
            if !couples.is_empty() {
                let k = sc.spec.coupling_strength.unwrap_or(cpg.coupling.strength);
                let u = cpg.coupling.unit;
                let edge = |a: usize, b: usize| crate::cpg::coupling::Edge {
                    from_robot: a,
                    from_unit: u,
                    to_robot: b,
                    to_unit: u,
                    strength: k,
                };
                let edges = couples.iter().flat_map(|&(a, b)| [edge(a, b), edge(b, a)]).collect();
                built.generator.network_mut().set_graph(&crate::cpg::CouplingGraph { edges });
            }
            if let Some(k) = sc.spec.coupling_strength {
                built.generator.network_mut().set_coupling_strength(k);
            }
            let mut onset_s = 0.0;
            if let Some(on) = sc.spec.coupling {
                let ramp = on.ramp_s.unwrap_or(0.25 * period_s);
                built.generator.network_mut().set_coupling_onset(on.start_s, ramp);
                onset_s = on.start_s;
            }
            let m = SceneMonitor::new(sc, &world, s.duration_s, cpg.distance.d_ref_m);
            monitor = Some(m.shared());
            let mut w = PhaseWatch::new(n, cpg.coupling.unit);
            if sc.spec.lock_step {
                use crate::config::cpg::Topology;
                w = w.with_lock(LockSetup {
                    reference: match cpg.coupling.topology {
                        Topology::Symmetric | Topology::None => None,
                        Topology::Leader | Topology::Chain => Some(0),
                    },
                    onset_s,
                    lock_rad: sc.spec.lock_rad,
                });
            }
            if let Some(e) = sc.spec.entrance {
                w.dance = Some(DanceState::new(couples, e, n));
            }
            let names = built.styles();
            for (r, t) in sc.tasks.iter().enumerate().take(n) {
                if let Some(name) = &t.near_style {
                    let idx = names.iter().position(|x| x == name).unwrap_or(0);
                    let far_m = t.near_m.unwrap_or(crate::control::task::DEFAULT_NEAR_M)
                        + t.width_m.unwrap_or(crate::control::task::DEFAULT_WIDTH_M);
                    w.styles.push(StyleTrack::new(r, (name.clone(), idx), t.partner, far_m));
                }
            }
            watch = Some(w);
            scene_hook = Some(m);
        }
        let mut plant = SimPlant::new(world).with_hook(Box::new(pushes));
        if let Some(m) = scene_hook.take() {
            plant = plant.with_hook(Box::new(m));
        }
        #[cfg(feature = "viewer")]
        if self.view {
            let v = synergait_sim::viewer::ViewHook::launch(&mut plant.world).map_err(output("--view".into()))?;
            plant = plant.with_hook(Box::new(v));
        }
        if let Some(dir) = &self.record {
            let flag = format!("--record {}", dir.display());
            let r = synergait_sim::render::RecordHook::new(&mut plant.world, dir, synergait_sim::render::RECORD_FPS)
                .map_err(output(flag))?;
            plant = plant.with_hook(Box::new(r));
        }
        let file = |p: &PathBuf| -> Result<Box<dyn std::io::Write + Send>, ScenarioError> {
            build::check_telemetry_path(p, &cfg, s.model.as_deref())?;
            let f = std::fs::File::create(p).map_err(|source| ScenarioError::Telemetry { path: p.clone(), source })?;
            Ok(Box::new(f))
        };
        // CSV (`--log FILE.csv`) is formatted in the loop; an MCAP log and `--live` go through
        // the telemetry thread.
        let csv_path = self.telemetry.as_ref().filter(|p| !build::is_mcap(p));
        let extra: Vec<(&str, &std::path::Path)> = s.scene.iter().map(|p| ("scene", p.as_path())).collect();
        let plan =
            build::stream_plan(&self.telemetry_out(!(self.realtime || self.view)), &cfg, s.model.as_deref(), &extra)?;
        let tel = match csv_path {
            Some(p) => Some(control::telemetry::Telemetry::new(file(p)?)),
            None => None,
        };
        let mut tel = match (tel, plan) {
            (Some(mut t), plan) => {
                if let Some(p) = csv_path {
                    t.set_units_file(control::telemetry::csv::units_path(p));
                }
                Some(match plan {
                    Some(pl) => t.and_stream(pl),
                    None => t,
                })
            }
            (None, Some(pl)) => Some(control::telemetry::Telemetry::streaming(pl)),
            (None, None) => None,
        };
        let styles = built.styles();
        let opts = LoopOptions {
            ticks: (s.duration_s * cfg.rates.control_hz).round() as u64,
            paced: self.realtime || self.view,
            seed: s.seed,
            stand_only: s.stand,
            stop: self.stop,
            styles: &styles,
        };
        // A scene's tasks and obstacles, with the flags' goals and obstacles added.
        let (tasks, obstacles) = match &scene {
            Some(sc) => {
                let with = Scenario { tasks: sc.tasks.clone(), ..s.clone() };
                (with.robot_tasks(n), sc.obstacles().into_iter().chain(s.obstacles.iter().copied()).collect())
            }
            None => (s.robot_tasks(n), s.obstacles.clone()),
        };
        let mut watcher = None;
        if self.watch {
            let base =
                build::watch_base(&cfg, &built.model, &built.generator, plant.world.joint_names(0).unwrap_or(&[]))?;
            let (w, line) = build::file_watcher(base)?;
            eprintln!("{line}");
            watcher = Some(w);
        }
        let law = built.distance;
        let mut l = control::ControlLoop::new(&mut plant, &cfg, &mut built.generator, &opts)?
            .with_tasks(&tasks, &obstacles)?
            .with_distance_law(law);
        if let Some(c) = self.command {
            l = l.with_command(c)?;
        }
        if let Some(st) = self.status {
            l = l.with_status(st);
        }
        if let Some(w) = watcher.as_mut() {
            l = l.with_source(w);
        }
        if let Some(t) = tel.as_mut() {
            l = l.with_telemetry(t)?;
        }
        // MuJoCo's instability warning (it then resets the state) ends the run as a fault.
        let unstable_before = synergait_sim::mujoco_log::instabilities();
        let dt = cfg.control_dt();
        loop {
            let k = l.ticks();
            let stopped = l.step()?.is_some();
            if synergait_sim::mujoco_log::instabilities() > unstable_before {
                let text = synergait_sim::mujoco_log::last_instability();
                l.end_with_fault(control::StopReason::SimulationUnstable(format!(
                    "{text} (MuJoCo reset the simulation's state; the run ended)"
                )));
                break;
            }
            if let (Some(w), Some(m), true) = (watch.as_mut(), monitor.as_ref(), l.ticks() > k) {
                let m = m.borrow();
                w.observe(k as f64 * dt, l.generator(), |r| l.is_running(r), SceneMonitor::positions(&m));
            }
            if stopped {
                break;
            }
        }
        let summary = l.finish()?;
        // The hooks that can fail are the outputs: the recorder, else the viewer.
        let flag = || self.record.as_ref().map_or("--view".into(), |d| format!("--record {}", d.display()));
        if let control::StopReason::PlantFailed(e) = &summary.stop {
            return Err(ScenarioError::Output { flag: flag(), message: e.clone() });
        }
        let mut notes =
            plant.finish_hooks().map_err(|e| ScenarioError::Output { flag: flag(), message: e.to_string() })?;
        if let Some(t) = tel {
            let path = self.telemetry.clone().unwrap_or_default();
            let report = t.finish().map_err(|e| ScenarioError::Telemetry { path, source: e.into() })?;
            notes.extend(report.map(|r| r.line()));
        }
        let mujoco_warnings = plant.world.mujoco_warnings();
        let servo_saturation = Some(saturation_json(&plant.world, 0));
        let sole_clearance = Some(sole_clearance_json(&plant.world, 0));
        let mut out = SceneRun {
            report: Report {
                summary,
                bus: None,
                notes,
                machine: None,
                mujoco_warnings,
                servo_saturation,
                sole_clearance,
            },
            scene: None,
            paths: Vec::new(),
            goals: Vec::new(),
            obstacles: Vec::new(),
        };
        if let (Some(sc), Some(m)) = (&scene, monitor) {
            let m = m.borrow();
            let falls = out.report.summary.robots.iter().filter(|r| r.fall_tick.is_some()).count();
            let w = watch.unwrap_or_else(|| PhaseWatch::new(0, 0));
            out.scene = Some(SceneResult::new(&sc.spec, &m, &w, period_s, falls));
            out.paths = m.paths.clone();
            out.goals = sc.tasks.iter().map(|t| t.goals.clone()).collect();
            out.obstacles = sc.config.obstacles.clone();
        }
        Ok(out)
    }
}

/// The joint groups of `servo_saturation`, by the project's joint names.
pub const SATURATION_GROUPS: [&str; 5] = ["knees", "hips", "ankles", "arms", "head"];

/// The group of a project joint name: `knee`, `hip`, `ank`, `head` in the name, else arms.
fn joint_group(name: &str) -> usize {
    ["knee", "hip", "ank", "head"].iter().position(|k| name.contains(k)).map_or(3, |i| if i == 3 { 4 } else { i })
}

/// Robot `r`'s servo saturation as JSON: `model` (`flat`/`xm430`) and per group
/// ([`SATURATION_GROUPS`]) the share of control ticks in which the group's servos were
/// saturated, averaged over its joints (`null`: no joint in the group, or no tick).
pub fn saturation_json(world: &World, r: usize) -> serde_json::Value {
    let mut m = serde_json::Map::new();
    let model = match world.servo_model(r) {
        Ok(synergait_sim::servo::ServoModel::Xm430(_)) => "xm430",
        _ => "flat",
    };
    m.insert("model".into(), model.into());
    let (Ok((sat, ticks)), Some(names)) = (world.servo_saturation(r), world.joint_names(r)) else {
        return m.into();
    };
    let mut sum = [0.0; 5];
    let mut n = [0usize; 5];
    for (name, &k) in names.iter().zip(sat) {
        let g = joint_group(name);
        sum[g] += k as f64;
        n[g] += 1;
    }
    for (g, key) in SATURATION_GROUPS.iter().enumerate() {
        let v = (n[g] > 0 && ticks > 0).then(|| sum[g] / (n[g] as f64 * ticks as f64));
        m.insert((*key).into(), v.into());
    }
    m.into()
}

/// Robot `r`'s sole clearance as JSON (see [`synergait_sim::soles`]): `min_m`, the smallest
/// distance between its two feet's collision geoms at the end of a control tick (m, negative:
/// overlapping; `null`: not measured), and `touching_share`, the share of control ticks in which
/// they touched or overlapped.
pub fn sole_clearance_json(world: &World, r: usize) -> serde_json::Value {
    match world.sole_clearance(r) {
        Ok(c) if c.ticks > 0 => serde_json::json!({ "min_m": c.min_m, "touching_share": c.touching_share() }),
        _ => serde_json::json!({ "min_m": null, "touching_share": null }),
    }
}

/// What [`Runner::sim_scene`] returns: the report and, with a scene file, its measurements
/// and what `--plot` draws of it.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneRun {
    /// The run's report.
    pub report: Report,
    /// The scene's measurements (`None` without a scene file).
    pub scene: Option<SceneResult>,
    /// Every robot's path, world frame (empty without a scene file).
    pub paths: Vec<Vec<PathSample>>,
    /// Every robot's goals, m, world frame.
    pub goals: Vec<Vec<[f64; 2]>>,
    /// The scene's obstacles.
    pub obstacles: Vec<synergait_sim::ObstacleConfig>,
}
