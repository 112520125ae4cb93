//! Scenarios and their runner: what one run does to the robots, run in MuJoCo or on a servo bus.
//!
//! - [`Scenario`]: plain data — which control config and model, how many robots, the seed, the
//!   duration, standing only or walking, extra schedule events and (feature `sim`) the
//!   perturbations. [`Scenario::default`] is the one place its defaults live; `synergait sim`
//!   builds one from its flags, `synergait sweep` builds one per trial, tests build them directly.
//! - [`Runner`]: runs a scenario with its outputs (telemetry CSV, live reload, pacing and, in
//!   simulation, the viewer and recorded frames): [`Runner::sim`] in MuJoCo ([`sim`]),
//!   [`Runner::open_bus`] on the robot's servo bus ([`bus`]). Both return a [`Report`].
//! - [`build`]: what both runners set up the same way — the control config, the synergy model
//!   and the generator (with the CPG config's coupling), the `--watch` base.
//! - [`report`]: the [`Report`] (serde-serialisable; the `--json` summary) and its text form.
//! - `sweep` (feature `sim`): the robustness protocol, many scenarios in parallel.
//! - `scene` (feature `sim`): multi-robot scene files — tasks, obstacles, the `[scene]` table —
//!   and what a scene run measures.
//!
//! Errors are [`ScenarioError`]s; a bad scenario value is named by its `synergait sim` flag.
//! Units: seconds, radians, metres, N·s.

pub mod build;
pub mod bus;
#[cfg(feature = "sim")]
pub mod phases;
pub mod replay;
pub mod report;
#[cfg(feature = "sim")]
pub mod scene;
#[cfg(feature = "sim")]
pub mod sim;
#[cfg(feature = "sim")]
pub mod sweep;
#[cfg(feature = "sim")]
pub mod twin;

use std::path::PathBuf;

pub use build::shipped;
pub use bus::{BusSession, BusTarget};
pub use report::Report;
#[cfg(feature = "sim")]
pub use sim::{Perturbations, PushSpec};

use crate::control::behaviour::ScheduleEvent;
use crate::control::command::SharedCommand;
use crate::control::pose::Obstacle;
use crate::control::task::RobotTask;

/// Default run length, simulated seconds (the 60 s straight walk).
pub const DEFAULT_DURATION_S: f64 = 60.0;
/// Most robots in one simulated run (`--robots`): a MuJoCo scene of more OP3s builds for minutes.
pub const MAX_ROBOTS: usize = 64;
/// Default seed (initial oscillator phases, joint noise).
pub const DEFAULT_SEED: u64 = 1;

/// Errors setting up or running a scenario; each names the file, key or flag at fault.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The control config cannot be loaded or does not fit.
    #[error(transparent)]
    Config(Box<crate::control::ControlConfigError>),
    /// The synergy model cannot be loaded.
    #[error(transparent)]
    Model(Box<crate::synergy::model::ModelError>),
    /// The CPG config cannot be loaded.
    #[error(transparent)]
    Cpg(Box<crate::config::cpg::CpgConfigError>),
    /// The generator cannot be built for this model and CPG config.
    #[error("{context}: {message}")]
    Generator {
        /// Which model and config.
        context: String,
        /// What is wrong.
        message: String,
    },
    /// A scenario value is out of range; the text names the flag and the allowed range.
    #[error("{0}")]
    Invalid(String),
    /// The control loop failed to set up or to write telemetry.
    #[error(transparent)]
    Control(Box<crate::control::ControlError>),
    /// The telemetry file cannot be created.
    #[error("{path}: cannot create the telemetry file: {source}")]
    Telemetry {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The `--watch` thread cannot start.
    #[error("starting the config watcher: {0}")]
    Watch(std::io::Error),
    /// The MuJoCo scene cannot be built or perturbed.
    #[cfg(feature = "sim")]
    #[error(transparent)]
    Sim(Box<synergait_sim::SimError>),
    /// An output of the simulation (`--view`, `--record`) cannot be opened or written.
    #[error("{flag}: {message}")]
    Output {
        /// The flag, with its value.
        flag: String,
        /// What went wrong.
        message: String,
    },
    /// The robot config cannot be loaded, or its bus cannot be opened or started; the text
    /// names the robot file, the port or interface, and what failed.
    #[error("{0}")]
    Robot(String),
    /// The requested real-time settings cannot be applied.
    #[error("{0}")]
    RealTime(String),
}

/// `From` for the boxed sources (kept small so `Result<_, ScenarioError>` stays cheap).
macro_rules! boxed_from {
    ($($variant:ident($t:ty)),* $(,)?) => {$(
        impl From<$t> for ScenarioError {
            fn from(e: $t) -> Self {
                ScenarioError::$variant(Box::new(e))
            }
        }
    )*};
}

boxed_from!(
    Config(crate::control::ControlConfigError),
    Model(crate::synergy::model::ModelError),
    Cpg(crate::config::cpg::CpgConfigError),
    Control(crate::control::ControlError),
);
#[cfg(feature = "sim")]
boxed_from!(Sim(synergait_sim::SimError));

/// What one run does to the robots (see the module docs). Plain, validated data: build it, then
/// hand it to a [`Runner`].
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Control config; `None`: the shipped `config/control/default.toml`.
    pub control: Option<PathBuf>,
    /// Synergy model; `None`: the control config's `model`.
    pub model: Option<PathBuf>,
    /// Robots on a 1 m grid (simulation); `None`: the config's scene as it is.
    pub robots: Option<usize>,
    /// A scene file replacing the control config's `scene` (simulation): its robots, their
    /// tasks, its obstacles and its `[scene]` table (see [`scene`]); `None`: the config's.
    pub scene: Option<PathBuf>,
    /// Seed: initial oscillator phases (and, in simulation, the joint noise).
    pub seed: u64,
    /// Run length, s (simulated time; on hardware, wall time). `f64::INFINITY` on hardware:
    /// until stopped.
    pub duration_s: f64,
    /// Hold the standing pose (no gait).
    pub stand: bool,
    /// The model style every robot starts in (`--style`); `None`: the control config's `style`.
    pub style: Option<String>,
    /// Switch the heading hold off (`--no-heading-hold`: `[behaviour.heading] enabled = false`
    /// whatever the config says), e.g. to measure a curved style's own turn.
    pub no_heading_hold: bool,
    /// Events added to the control config's `[[schedule]]` (kept in time order).
    pub schedule: Vec<ScheduleEvent>,
    /// Waypoints (m, world frame) for every robot whose task has no goals of its own
    /// (`--goal`): walked in order, the robot stands at the last one.
    pub goals: Vec<[f64; 2]>,
    /// Each robot's own task (robot order; robots beyond the list have none).
    pub tasks: Vec<RobotTask>,
    /// Obstacles the robots avoid (circles on the floor, world frame).
    pub obstacles: Vec<Obstacle>,
    /// Pushes, floor friction and initial joint offsets (simulation).
    #[cfg(feature = "sim")]
    pub perturbations: Perturbations,
    /// A servo file (one `[servo]` table, e.g. `config/robots/servo-xm430.toml`) put in place of
    /// every simulated robot's servo model (`--servo`); `None`: the robots' own.
    #[cfg(feature = "sim")]
    pub servo: Option<PathBuf>,
}

impl Default for Scenario {
    /// The shipped default: `config/control/default.toml`, its model and scene, seed 1, 60 s,
    /// walking, no extra events, unperturbed.
    fn default() -> Self {
        Scenario {
            control: None,
            model: None,
            robots: None,
            scene: None,
            seed: DEFAULT_SEED,
            duration_s: DEFAULT_DURATION_S,
            stand: false,
            style: None,
            no_heading_hold: false,
            schedule: Vec::new(),
            goals: Vec::new(),
            tasks: Vec::new(),
            obstacles: Vec::new(),
            #[cfg(feature = "sim")]
            perturbations: Perturbations::default(),
            #[cfg(feature = "sim")]
            servo: None,
        }
    }
}

impl Scenario {
    /// Adds a style change at `at_s` (s) to the schedule.
    pub fn style_at(mut self, at_s: f64, style: &str) -> Self {
        self.schedule.push(ScheduleEvent { at_s, style: Some(style.to_string()), ..ScheduleEvent::default() });
        self
    }

    /// Adds a goal (m, world frame) at `at_s` (s): every robot walks there and stands.
    pub fn goal_at(mut self, at_s: f64, x: f64, y: f64) -> Self {
        self.schedule.push(ScheduleEvent { at_s, goal: Some([x, y]), ..ScheduleEvent::default() });
        self
    }

    /// Adds a velocity command at `at_s` (s): forward `vx` m/s, turn `wz` rad/s (+ = left).
    pub fn cmd_at(self, at_s: f64, vx: f64, wz: f64) -> Self {
        self.velocity_at(at_s, vx, 0.0, wz)
    }

    /// Adds a velocity command at `at_s` (s): forward `vx` m/s, sideways `vy` m/s, turn `wz`
    /// rad/s (+ = left).
    pub fn velocity_at(mut self, at_s: f64, vx: f64, vy: f64, wz: f64) -> Self {
        self.schedule.push(ScheduleEvent { at_s, cmd: Some(vec![vx, vy, wz]), ..ScheduleEvent::default() });
        self
    }

    /// Adds a waypoint (m, world frame) for every robot without goals of its own.
    pub fn goal(mut self, x: f64, y: f64) -> Self {
        self.goals.push([x, y]);
        self
    }

    /// Adds an obstacle: a circle of `radius` m at (`x`, `y`) m, world frame.
    pub fn obstacle(mut self, x: f64, y: f64, radius: f64) -> Self {
        self.obstacles.push(Obstacle { x, y, radius });
        self
    }

    /// Each robot's task for a run on `robots` robots: `tasks`, padded, with `goals` given to
    /// every robot that has neither goals nor a robot to follow.
    pub fn robot_tasks(&self, robots: usize) -> Vec<RobotTask> {
        let mut t = self.tasks.clone();
        if t.len() < robots {
            t.resize(robots, RobotTask::default());
        }
        for task in &mut t {
            if task.goals.is_empty() && task.follow.is_none() {
                task.goals.clone_from(&self.goals);
            }
        }
        t
    }

    /// Adds a heading goal (degrees from the start heading, + = left) at `at_s` (s).
    pub fn heading_at(mut self, at_s: f64, heading_deg: f64) -> Self {
        self.schedule.push(ScheduleEvent { at_s, heading_deg: Some(heading_deg), ..ScheduleEvent::default() });
        self
    }

    /// Checks the values that do not need the configs: the duration and the schedule times.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        let d = self.duration_s;
        if d.is_nan() || d < 0.0 {
            return Err(ScenarioError::Invalid(format!("--duration: expected seconds >= 0, found {d}")));
        }
        if let Some(n) = self.robots {
            if !(1..=MAX_ROBOTS).contains(&n) {
                return Err(ScenarioError::Invalid(format!("--robots: expected 1..={MAX_ROBOTS}, found {n}")));
            }
        }
        for g in &self.goals {
            if !g.iter().all(|v| v.is_finite()) {
                return Err(ScenarioError::Invalid(format!("--goal: expected X,Y in metres, found {g:?}")));
            }
        }
        for e in &self.schedule {
            if let Some(g) = e.goal {
                if !g.iter().all(|v| v.is_finite()) {
                    return Err(ScenarioError::Invalid(format!("--goal-at: expected X,Y in metres, found {g:?}")));
                }
            }
        }
        Ok(())
    }

    /// The control config with this scenario's schedule events merged into its `[[schedule]]`
    /// (time order); a heading goal needs the heading dynamics on.
    pub fn control_config(&self) -> Result<crate::control::ControlConfig, ScenarioError> {
        self.merged_config(build::load_control(self.control.as_deref())?)
    }

    /// [`Scenario::control_config`] on the already loaded control config `cfg` (e.g. the one an
    /// MCAP log carries).
    pub fn merged_config(
        &self,
        mut cfg: crate::control::ControlConfig,
    ) -> Result<crate::control::ControlConfig, ScenarioError> {
        if let Some(style) = &self.style {
            let path = self.model.clone().unwrap_or_else(|| cfg.model.clone());
            let model = crate::synergy::model::SynergyModel::load(&path)?;
            build::check_drives_robot(&cfg, &model, &path)?;
            if !model.styles.iter().any(|s| s.name == *style) {
                return Err(ScenarioError::Invalid(format!("--style: {}", build::no_style(&model, &path, style))));
            }
            cfg.style = Some(style.clone());
        }
        if self.no_heading_hold {
            cfg.behaviour.heading.enabled = false;
        }
        cfg.schedule.extend(self.schedule.iter().cloned());
        cfg.schedule.sort_by(|x, y| x.at_s.total_cmp(&y.at_s));
        if self.schedule.iter().any(|e| e.heading_deg.is_some()) && !cfg.behaviour.heading.enabled {
            return Err(ScenarioError::Invalid(format!(
                "--heading-at: {} has `[behaviour.heading] enabled = false`{}; heading goals need the heading dynamics",
                cfg.path.display(),
                if self.no_heading_hold { " (--no-heading-hold)" } else { "" }
            )));
        }
        for e in &self.schedule {
            if let Some(c) = e.cmd.as_deref().and_then(crate::control::command::VelocityCommand::from_slice) {
                cfg.behaviour.command.check("--cmd-at", c).map_err(|(k, why)| {
                    ScenarioError::Invalid(format!("{k}: {why} (limits in {})", cfg.path.display()))
                })?;
            }
        }
        Ok(cfg)
    }
}

/// Runs a [`Scenario`] with its outputs (see the module docs). Built with the scenario, then
/// configured with the builder methods.
pub struct Runner<'s> {
    scenario: &'s Scenario,
    telemetry: Option<PathBuf>,
    live: Option<String>,
    args: Vec<String>,
    watch: bool,
    realtime: bool,
    view: bool,
    record: Option<PathBuf>,
    stop: &'s (dyn Fn() -> bool + Sync),
    command: Option<&'s SharedCommand>,
    status: Option<&'s crate::control::status::LiveStatus>,
    #[cfg(feature = "sim")]
    variation: Option<synergait_sim::perturb::Variation>,
}

impl std::fmt::Debug for Runner<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Runner")
            .field("scenario", self.scenario)
            .field("telemetry", &self.telemetry)
            .field("live", &self.live)
            .field("watch", &self.watch)
            .field("realtime", &self.realtime)
            .field("view", &self.view)
            .field("record", &self.record)
            .finish()
    }
}

fn never() -> bool {
    false
}

impl<'s> Runner<'s> {
    /// A runner for `scenario`: no outputs, lock-step in simulation, never stopped from outside.
    pub fn new(scenario: &'s Scenario) -> Self {
        Runner {
            scenario,
            telemetry: None,
            live: None,
            args: Vec::new(),
            watch: false,
            realtime: false,
            view: false,
            record: None,
            stop: &never,
            command: None,
            status: None,
            #[cfg(feature = "sim")]
            variation: None,
        }
    }

    /// Simulation: every robot varied by `v` (robot `r` with seed `v.seed + r`; see
    /// [`synergait_sim::perturb::Variation`]) before the scenario's perturbations.
    #[cfg(feature = "sim")]
    pub fn variation(mut self, v: Option<synergait_sim::perturb::Variation>) -> Self {
        self.variation = v;
        self
    }

    /// The scenario it runs.
    pub fn scenario(&self) -> &Scenario {
        self.scenario
    }

    /// Per-tick telemetry at `path`: CSV, or an MCAP log when it ends in `.mcap`.
    pub fn telemetry(mut self, path: Option<PathBuf>) -> Self {
        self.telemetry = path;
        self
    }

    /// Stream the telemetry live over the Foxglove WebSocket protocol at `addr` (`HOST:PORT`;
    /// port 0: any free port, printed on stderr).
    pub fn live(mut self, addr: Option<String>) -> Self {
        self.live = addr;
        self
    }

    /// The subcommand and its flags as given (`sim`, `--seed`, `3`, ...): an MCAP log records
    /// them so `synergait replay` can re-run the scenario.
    pub fn log_args(mut self, args: Vec<String>) -> Self {
        self.args = args;
        self
    }

    /// Where the telemetry goes, for [`build::open_telemetry`]; `lossless` for a lock-step run.
    pub(crate) fn telemetry_out(&self, lossless: bool) -> build::TelemetryOut {
        build::TelemetryOut { log: self.telemetry.clone(), live: self.live.clone(), args: self.args.clone(), lossless }
    }

    /// Reload the live gait parameters when the config files change (`--watch`).
    pub fn watch(mut self, on: bool) -> Self {
        self.watch = on;
        self
    }

    /// Pace the simulation to wall-clock time (hardware runs are always paced).
    pub fn realtime(mut self, on: bool) -> Self {
        self.realtime = on;
        self
    }

    /// Show the simulation in MuJoCo's viewer (feature `viewer`), paced to real time.
    pub fn view(mut self, on: bool) -> Self {
        self.view = on;
        self
    }

    /// Record the simulation as PNG frames (and an mp4 with ffmpeg) into `dir`.
    pub fn record(mut self, dir: Option<PathBuf>) -> Self {
        self.record = dir;
        self
    }

    /// Velocity commands (and the end request) from another thread, e.g. the keyboard
    /// (`--teleop`), for every robot.
    pub fn command(mut self, cmd: Option<&'s SharedCommand>) -> Self {
        self.command = cmd;
        self
    }

    /// Publishes the loop's figures into `status` every tick (hardware runs), for a status line.
    pub fn status(mut self, status: Option<&'s crate::control::status::LiveStatus>) -> Self {
        self.status = status;
        self
    }

    /// Polled every tick; true ends the run (e.g. [`firmware_bridge::fault::stop_requested`]
    /// for Ctrl-C once [`firmware_bridge::fault::install_stop_handler`] ran).
    pub fn stop_when(mut self, stop: &'s (dyn Fn() -> bool + Sync)) -> Self {
        self.stop = stop;
        self
    }
}
