//! Running a [`Scenario`] on a real servo bus (or the emulator's pty), paced by wall-clock
//! deadlines, with the hardware start and stop sequence ([`crate::control::sequence`]).
//!
//! [`Runner::open_bus`] checks the configs, reads the present pose and opens the bus:
//!
//! 1. The final state has one key, the control config's `safety.shutdown`; the robot config's
//!    exit state (`faults.shutdown`, `can.shutdown`, which the bus runs when the program exits)
//!    must agree with it, else the run is refused naming both. `startup.ramp_s` (the stand-up)
//!    and, for `sit_then_torque_off`, `startup.sit_s` must be at least
//!    [`control::config::MIN_MOVE_S`], and `[sit]` must be given, inside `[limits]`.
//! 2. The present pose: on a Dynamixel bus it is read before anything is powered (the bus is
//!    opened, not started: torque stays off); on a CAN bus, whose actuators report only in motor
//!    mode, right after the start (holding the present pose: nothing moves). A pose further than
//!    `startup.max_start_error_rad` from both `[sit]` and `[stand]` refuses the start (naming the
//!    joints and distances) unless [`BusTarget::force`].
//! 3. The start must be confirmable: `--yes`, Enter on a terminal, or a sensor board with a
//!    Start button; else the run is refused before the torque goes on.
//! 4. The bus is started the way the robot config names it (Dynamixel or CAN,
//!    [`firmware_bridge::robot::open`]: torque on holding the present pose) — or, for a dry run
//!    (Dynamixel only), left unstarted: the loop reads the present positions and sends nothing.
//!
//! [`BusSession::run`] then runs the loop: stand up (minimum-jerk), wait for the confirmation,
//! the gait; on the end of `--duration`, a stop request, the Mode button: fade out, sit, the
//! final state; on a fall or a bus fault: the safe state at once. Operator messages come from a
//! separate thread fed through a bounded channel, so the loop never blocks on the terminal.

use std::path::PathBuf;
use std::sync::mpsc::{Receiver, TryRecvError};
use std::time::Duration;

use firmware_bridge::config::{RobotConfig, SafeState};
use firmware_bridge::dynamixel::DynamixelBus;
use firmware_bridge::robot::{self, RobotBackendConfig};
use firmware_bridge::{JointState, ServoBus};

use super::build::{self, Built};
use super::{Report, Runner, ScenarioError};
use crate::control::clock::TimingStats;
use crate::control::config::MIN_MOVE_S;
use crate::control::motion::{nearest_pose, PoseDistance};
use crate::control::sequence::{Confirmation, LoopEvent, Sequence, SequenceConfig, StartGate};
use crate::control::stall_watch::{MachineStalls, StallWatch};
use crate::control::{self, BusPlant, ControlConfig, ControlConfigError, ControlLoop, LoopOptions, SafePolicy};

/// Where and how to run on hardware.
#[derive(Debug, Clone, Default)]
pub struct BusTarget {
    /// Robot config (joint map, bus and fault settings); `None`: the control config's `robot`.
    pub robot: Option<PathBuf>,
    /// Serial port (Dynamixel) or CAN interface; `None`: the robot config's.
    pub port: Option<String>,
    /// Control rate, Hz; `None`: the control config's `rates.control_hz`.
    pub rate_hz: Option<f64>,
    /// SCHED_FIFO priority, memory locking and CPU pinning for the loop.
    pub rt: control::rt::RtRequest,
    /// Start even when the present pose is far from `[sit]` and `[stand]` (`--force`).
    pub force: bool,
    /// Walk as soon as the robot stands, without waiting for Enter or the Start button (`--yes`).
    pub yes: bool,
    /// Enter on the operator's terminal can confirm the start (stdin is a terminal).
    pub terminal: bool,
    /// Torque stays off: the loop runs on the present positions and sends nothing (`--dry-run`).
    pub dry_run: bool,
}

/// An opened bus with everything the run needs; [`BusSession::run`] runs the loop.
pub struct BusSession<'r> {
    runner: &'r Runner<'r>,
    file_cfg: ControlConfig,
    cfg: ControlConfig,
    built: Built,
    plant: BusPlant<Box<dyn ServoBus + Send>>,
    telemetry: Option<control::telemetry::Telemetry>,
    rt: control::rt::RtRequest,
    ticks: u64,
    seq: SequenceConfig,
    terminal: bool,
    messages: Vec<String>,
}

impl std::fmt::Debug for BusSession<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BusSession").field("ticks", &self.ticks).field("messages", &self.messages).finish()
    }
}

/// The control config's `[limits]` may narrow the robot file's joint limits, never widen them,
/// and its `[stand]` pose lies inside them (Dynamixel robot files hold the robot's limits).
fn check_robot_limits(cfg: &ControlConfig, robot: &RobotBackendConfig) -> Result<(), ScenarioError> {
    if let RobotBackendConfig::Dynamixel(r) = robot {
        r.check_limits(&cfg.path, "limits", &cfg.limits).map_err(robot_err)?;
        r.check_pose(&cfg.path, "stand", &cfg.stand).map_err(robot_err)?;
    }
    Ok(())
}

fn robot_err(e: impl std::fmt::Display) -> ScenarioError {
    ScenarioError::Robot(e.to_string())
}

fn key_err(cfg: &ControlConfig, key: &str, reason: String) -> ScenarioError {
    ScenarioError::from(ControlConfigError::Key { path: cfg.path.clone(), key: key.into(), reason })
}

/// The control config's hardware keys: the move durations and the sit pose.
fn check_hardware_config(cfg: &ControlConfig) -> Result<(), ScenarioError> {
    let s = &cfg.startup;
    if s.ramp_s < MIN_MOVE_S {
        let why = format!("{} s: on hardware the stand-up is a minimum-jerk move of at least {MIN_MOVE_S} s", s.ramp_s);
        return Err(key_err(cfg, "startup.ramp_s", why));
    }
    if cfg.safety.shutdown.sits() {
        if cfg.sit.is_empty() {
            let why = "missing: `safety.shutdown = sit_then_torque_off` sits the robot down at the end of a run; \
                       add a [sit] pose (every joint of [stand]) or choose `hold` / `torque_off`";
            return Err(key_err(cfg, "sit", why.into()));
        }
        if let Some(e) = cfg.sit_outside_limits() {
            return Err(e.into());
        }
        if s.sit_s < MIN_MOVE_S {
            let why = format!("{} s: the sit-down is a minimum-jerk move of at least {MIN_MOVE_S} s", s.sit_s);
            return Err(key_err(cfg, "startup.sit_s", why));
        }
    }
    Ok(())
}

/// `safety.shutdown` decides the final state; the robot config's exit state must agree with it
/// (the bus runs it when it is dropped, after the loop's final state).
fn check_exit_state(cfg: &ControlConfig, robot: &RobotBackendConfig) -> Result<(), ScenarioError> {
    let (key, have) = match robot {
        RobotBackendConfig::Dynamixel(c) => ("faults.shutdown", c.faults.shutdown),
        RobotBackendConfig::Can(c) => ("can.shutdown", c.can.shutdown),
    };
    let policy = cfg.safety.shutdown.policy();
    let want = match policy {
        SafePolicy::Hold => SafeState::Hold,
        SafePolicy::TorqueOff => SafeState::TorqueOff,
    };
    let name = policy.name();
    if have == want {
        return Ok(());
    }
    Err(ScenarioError::Robot(format!(
        "{}: `safety.shutdown = \"{}\"` ends a run with {name}, but the robot config {} has `{key} = \"{}\"`, \
         which its bus runs when the program exits: `safety.shutdown` decides the final state, so set \
         `{key} = \"{name}\"` (or change `safety.shutdown`)",
        cfg.path.display(),
        cfg.safety.shutdown.name(),
        robot.source().display(),
        if have == SafeState::Hold { "hold" } else { "torque_off" },
    )))
}

/// A pose of the config (`[stand]`, `[sit]`) in bus order.
fn pose_vec(cfg: &ControlConfig, table: &str, names: &[String]) -> Result<Vec<f64>, ScenarioError> {
    let map = if table == "sit" { &cfg.sit } else { &cfg.stand };
    names
        .iter()
        .map(|n| {
            map.get(n)
                .copied()
                .ok_or_else(|| key_err(cfg, &format!("{table}.{n}"), format!("bus joint '{n}' has no entry")))
        })
        .collect()
}

/// Is the present pose near `[sit]` or `[stand]`? The line to print, or the refusal (not with
/// `--force`, nor for a dry run, which only reports it).
fn check_start_pose(
    cfg: &ControlConfig,
    names: &[String],
    present: &[f64],
    t: &BusTarget,
) -> Result<String, ScenarioError> {
    let tol = cfg.startup.max_start_error_rad;
    let mut poses = vec![PoseDistance::of("stand", names, present, &pose_vec(cfg, "stand", names)?, tol)];
    if !cfg.sit.is_empty() {
        poses.insert(0, PoseDistance::of("sit", names, present, &pose_vec(cfg, "sit", names)?, tol));
    }
    match nearest_pose(poses) {
        Ok(p) => Ok(format!(
            "start: the present pose is near [{}] (largest difference {:.2} rad at {})",
            p.pose, p.max_rad, p.max_joint
        )),
        Err(far) => {
            let what: Vec<String> = far.iter().map(ToString::to_string).collect();
            let text = format!(
                "the present pose is further than `startup.max_start_error_rad` = {tol} rad ({}) from every start pose: {}",
                cfg.path.display(),
                what.join("; ")
            );
            if t.dry_run {
                Ok(format!("warning: dry run: {text}; a run would refuse to start (unless --force)"))
            } else if t.force {
                Ok(format!("warning: --force: {text}; standing up from here anyway"))
            } else {
                Err(ScenarioError::Invalid(format!(
                    "refusing to start: {text}. Put the robot into its sitting or standing pose, or pass --force"
                )))
            }
        }
    }
}

/// A Dynamixel bus opened but not started (servo power on through the OpenCR, torque stays off)
/// and its present joint states (and board); a chain that does not answer Fast Sync Read is read
/// with Sync Read.
fn open_idle(cfg: &RobotConfig, port: &str) -> Result<(DynamixelBus, Vec<JointState>), ScenarioError> {
    let mut last = String::new();
    for fast in [cfg.bus.fast_sync_read, false] {
        let mut c = cfg.clone();
        c.bus.fast_sync_read = fast;
        let fail = |e: firmware_bridge::BusError| robot_err(format!("{}: opening {port}: {e}", cfg.source.display()));
        let mut bus = DynamixelBus::open_port(c, port).map_err(fail)?;
        // Servo power on (through the OpenCR, if any), torque untouched: off.
        bus.power_servos().map_err(fail)?;
        bus.check_servos().map_err(fail)?;
        let mut st = vec![JointState::default(); cfg.joint.len()];
        for _ in 0..3 {
            bus.read_states(&mut st).map_err(fail)?;
            if st.iter().all(|s| s.age_s.is_finite()) {
                return Ok((bus, st));
            }
        }
        let i = st.iter().position(|s| !s.age_s.is_finite()).unwrap_or(0);
        last = format!("servo {} ({}) did not answer reading the present pose", cfg.joint[i].id, cfg.joint[i].name);
    }
    Err(robot_err(format!("{}: {last} on {port}", cfg.source.display())))
}

/// The bus, opened for the run: started (or, dry run, idle), with the messages of what was
/// found and whether it has a sensor board.
struct Opened {
    bus: Box<dyn ServoBus + Send>,
    board: bool,
    messages: Vec<String>,
}

/// Opens and starts the bus a robot config describes on a port or interface: what
/// [`Runner::open_bus`] does with [`robot::open`], and the seam [`Runner::open_bus_with`] takes
/// another in through (e.g. a CAN bus on an in-memory transport).
pub type BusOpener<'o> = dyn FnMut(RobotBackendConfig, &str) -> Result<robot::OpenedBus, robot::OpenError> + 'o;

/// Opens the bus of `robot` on `port` with the start-pose and confirmation checks (see the
/// module docs, steps 2–4), starting it with `opener`; `names` are its joints; `stand_only`
/// (`--stand`) needs no confirmation.
fn open_robot(
    robot: RobotBackendConfig,
    port: &str,
    t: &BusTarget,
    cfg: &ControlConfig,
    names: &[String],
    stand_only: bool,
    opener: &mut BusOpener<'_>,
) -> Result<Opened, ScenarioError> {
    let hz = cfg.rates.control_hz;
    let mut messages = Vec::new();
    let mut board = false;
    let can = matches!(robot, RobotBackendConfig::Can(_));
    if let RobotBackendConfig::Dynamixel(c) = &robot {
        let (bus, st) = open_idle(c, port)?;
        let present: Vec<f64> = st.iter().map(|s| s.position).collect();
        messages.push(check_start_pose(cfg, names, &present, t)?);
        board = bus.board().is_some();
        if t.dry_run {
            messages.extend(bus.open_report().warnings.iter().map(|w| format!("warning: {w}")));
            messages.push(format!(
                "running: dry run on {} Dynamixel servos on {port}, {hz:.1} Hz: torque stays off, nothing is sent; Ctrl-C to stop",
                names.len()
            ));
            return Ok(Opened { bus: Box::new(bus), board, messages });
        }
    } else if t.dry_run {
        return Err(ScenarioError::Invalid(format!(
            "--dry-run: {} is a MIT-mode CAN robot, whose actuators report their pose only in motor mode (torque on); \
             a dry run needs a Dynamixel bus",
            robot.source().display()
        )));
    }
    if !(t.yes || t.terminal || board || stand_only) {
        return Err(no_confirmation());
    }
    let mut opened = opener(robot, port).map_err(robot_err)?;
    if can {
        // Started, holding the present pose: nothing has moved yet. A refusal drops the bus,
        // which runs its shutdown (`can.shutdown`), so the actuators leave motor mode again.
        let mut st = vec![JointState::default(); names.len()];
        opened.bus.read_states(&mut st).map_err(robot_err)?;
        let present: Vec<f64> = st.iter().map(|s| s.position).collect();
        messages.push(check_start_pose(cfg, names, &present, t)?);
    }
    messages.extend(opened.warnings.iter().map(|w| format!("warning: {w}")));
    board |= opened.bus.board().is_some();
    messages.push(format!("running: {}, {hz:.1} Hz; Ctrl-C to stop", opened.description));
    Ok(Opened { bus: opened.bus, board, messages })
}

fn no_confirmation() -> ScenarioError {
    ScenarioError::Invalid(
        "nothing can confirm the start: stdin is not a terminal (no Enter) and the bus has no sensor board with \
         a Start button; pass --yes to walk as soon as the robot stands"
            .into(),
    )
}

/// What the stop does, in words, for the start-up message.
fn stop_plan(cfg: &ControlConfig) -> String {
    let fade = cfg.startup.gait_fade_s;
    let last = match cfg.safety.shutdown {
        control::FinalState::SitThenTorqueOff => {
            format!("sit down ([sit], {:.1} s, minimum-jerk) and torque off", cfg.startup.sit_s)
        }
        control::FinalState::Hold => "hold the standing pose with torque on".into(),
        control::FinalState::TorqueOff => "torque off where it stands".into(),
    };
    format!(
        "stop: the end of --duration, Ctrl-C, SIGTERM, SIGHUP, SIGQUIT, a closed stdout or the Mode button fade the gait out \
         (up to {fade:.1} s), then {last} (safety.shutdown = {}); a fall or a bus fault skips this: the safe state at once \
         (safety.on_fall = {:?}, safety.on_bus_fault = {:?}), since moving then is unsafe",
        cfg.safety.shutdown.name(),
        cfg.safety.on_fall,
        cfg.safety.on_bus_fault
    )
}

impl Runner<'_> {
    /// Checks the configs and the present pose and opens the bus of `target` for this scenario
    /// (see the module docs); the loop has not run yet. The robot holds its present pose with
    /// torque on — or, for a dry run, its torque stays off.
    pub fn open_bus(&self, target: &BusTarget) -> Result<BusSession<'_>, ScenarioError> {
        self.open_bus_with(target, &mut |r, port| robot::open(r, Some(port)))
    }

    /// [`Runner::open_bus`], the bus started by `opener` instead of [`robot::open`] (with the
    /// robot config and the port or interface): the same checks in the same order — on a CAN
    /// robot the present pose is read from the bus `opener` returns, and a dry run is refused
    /// before it is called. A Dynamixel robot's present pose is still read from the serial port
    /// before `opener` starts it.
    pub fn open_bus_with(
        &self,
        target: &BusTarget,
        opener: &mut BusOpener<'_>,
    ) -> Result<BusSession<'_>, ScenarioError> {
        let s = self.scenario;
        s.validate()?;
        let file_cfg = s.control_config()?;
        let mut cfg = file_cfg.clone();
        if let Some(hz) = target.rate_hz {
            if !(hz.is_finite() && hz > 0.0) {
                return Err(ScenarioError::Invalid(format!("--rate: expected a positive rate in Hz, found {hz}")));
            }
            // The physics rate is a sim-only setting; keep it a whole multiple of the control rate.
            cfg.rates.control_hz = hz;
            cfg.rates.physics_hz = hz;
            cfg.validate()?;
        }
        check_hardware_config(&cfg)?;
        let rpath = target.robot.clone().unwrap_or_else(|| cfg.robot.clone());
        let mut robot = RobotBackendConfig::load(&rpath).map_err(robot_err)?;
        robot.set_control_period_s(cfg.control_dt()).map_err(robot_err)?;
        check_exit_state(&cfg, &robot)?;
        check_robot_limits(&cfg, &robot)?;
        let port = target.port.clone().unwrap_or_else(|| robot.port().to_string());
        let ticks =
            if s.duration_s.is_finite() { (s.duration_s * cfg.rates.control_hz).round() as u64 } else { u64::MAX };
        control::rt::validate(&target.rt).map_err(ScenarioError::RealTime)?;
        let built = build::generator(&cfg, s.model.as_deref(), 1)?;
        // The telemetry file before the bus: a bad path fails before the robot is powered.
        let telemetry =
            build::open_telemetry(&self.telemetry_out(false), &cfg, s.model.as_deref(), &[("robot_config", &rpath)])?;
        let names = robot.joint_names();
        let mut messages: Vec<String> = built.warnings.iter().map(|w| format!("warning: {w}")).collect();
        let seq = sequence_config(&cfg, target, s.stand, &robot);
        let o = open_robot(robot, &port, target, &cfg, &names, s.stand, opener)?;
        messages.extend(o.messages);
        messages.push(fall_line(&cfg, o.board));
        messages.push(start_line(&cfg, &seq, target.terminal, o.board));
        messages.push(stop_plan(&cfg));
        let dt = cfg.control_dt();
        let plant = if target.dry_run { BusPlant::dry_run(o.bus, dt) } else { BusPlant::new(o.bus, dt) };
        let (rt, terminal) = (target.rt, target.terminal);
        Ok(BusSession { runner: self, file_cfg, cfg, built, plant, telemetry, rt, ticks, seq, terminal, messages })
    }
}

fn sequence_config(cfg: &ControlConfig, t: &BusTarget, stand_only: bool, robot: &RobotBackendConfig) -> SequenceConfig {
    let gate = match (t.dry_run, t.yes) {
        (true, _) => StartGate::Auto(Confirmation::DryRun),
        (false, true) => StartGate::Auto(Confirmation::Yes),
        (false, false) => StartGate::Wait,
    };
    // The robot file's battery warning level (the OP3's OpenCR).
    let low = match robot {
        RobotBackendConfig::Dynamixel(c) if c.opencr.present => Some((c.opencr.low_voltage_v, c.opencr.low_voltage_s)),
        _ => None,
    };
    SequenceConfig {
        stand_s: cfg.startup.ramp_s,
        sit_s: cfg.startup.sit_s,
        fade_s: cfg.startup.gait_fade_s,
        final_state: cfg.safety.shutdown,
        gate,
        stand_only,
        low_voltage_v: low.map(|l| l.0),
        low_voltage_s: low.map_or(0.0, |l| l.1),
        dry_run: t.dry_run,
    }
}

fn fall_line(cfg: &ControlConfig, board: bool) -> String {
    match (board, cfg.feedback.fall.enabled) {
        (true, true) => format!(
            "fall detection: on (IMU: the bus's sensor board through the host's attitude filter; tilt > {:.2} rad for {} ticks → {:?}); \
             bus faults → safe state ({:?})",
            cfg.safety.max_tilt_rad, cfg.safety.fall_ticks, cfg.safety.on_fall, cfg.safety.on_bus_fault
        ),
        (true, false) => format!(
            "fall detection: off (`feedback.fall.enabled = false`; the sensor board's IMU feeds heading hold and posture feedback); \
             bus faults → safe state ({:?})",
            cfg.safety.on_bus_fault
        ),
        (false, _) => format!(
            "fall detection: off (the servo bus has no sensor board, so no IMU: no heading hold or posture feedback either); \
             bus faults → safe state ({:?})",
            cfg.safety.on_bus_fault
        ),
    }
}

fn start_line(cfg: &ControlConfig, seq: &SequenceConfig, terminal: bool, board: bool) -> String {
    let fade = format!("the gait fades in over {:.1} s", cfg.startup.gait_fade_s);
    let how = match (seq.stand_only, seq.gate) {
        (true, _) => "then hold it until stopped (--stand)".to_string(),
        (false, StartGate::Auto(Confirmation::DryRun)) => format!("then {fade} (dry run: no confirmation needed)"),
        (false, StartGate::Auto(_)) => format!("then {fade} at once (--yes)"),
        (false, StartGate::Wait) => {
            let by = match (terminal, board) {
                (true, true) => "Enter or the Start button",
                (true, false) => "Enter",
                _ => "the Start button",
            };
            format!("then wait for {by} before {fade}")
        }
    };
    format!("start: stand up to [stand] (minimum-jerk, at least {:.1} s), {how}", cfg.startup.ramp_s)
}

/// What the operator's console prints for `e`.
fn event_line(e: LoopEvent, cfg: &ControlConfig, terminal: bool) -> String {
    match e {
        LoopEvent::Standing { waiting: true } => {
            let by = if terminal { "press Enter (or the Start button)" } else { "press the Start button" };
            format!("standing: {by} to walk; Ctrl-C or the Mode button sits it down and stops")
        }
        LoopEvent::Standing { waiting: false } => "standing".into(),
        LoopEvent::Walking(c) => format!("walking (started by {})", c.name()),
        LoopEvent::Stopping(why) => {
            format!("stopping ({why}): fading the gait out, then {}", cfg.safety.shutdown.name())
        }
        LoopEvent::Sitting => "sitting down".into(),
        LoopEvent::LowBattery(v) => {
            format!("warning: the supply is at {v:.2} V, below the robot's warning level: stop soon")
        }
        LoopEvent::SafeState(r) => format!("{}: safe state entered at once (no sit: moving is unsafe now)", r.name()),
    }
}

/// The operator's console: prints the loop's events until the loop drops its sender. Polls, so
/// the loop's `try_send` never takes a lock.
fn console(rx: Receiver<LoopEvent>, cfg: &ControlConfig, terminal: bool, on_line: &mut dyn FnMut(&str)) {
    loop {
        match rx.try_recv() {
            Ok(e) => on_line(&event_line(e, cfg, terminal)),
            Err(TryRecvError::Empty) => std::thread::sleep(Duration::from_millis(20)),
            Err(TryRecvError::Disconnected) => return,
        }
    }
}

impl BusSession<'_> {
    /// What opening the bus found (warnings, servos, rate, the start pose, the start and stop
    /// plan), to show the user.
    pub fn messages(&self) -> &[String] {
        &self.messages
    }

    /// The model's style names (the index of [`control::status::StatusSnapshot::style`]).
    pub fn styles(&self) -> Vec<String> {
        self.built.styles()
    }

    /// Applies the real-time settings (each report line to `on_line`), then runs the loop with
    /// the start/stop sequence to the end and returns the report with the bus counters. `enter`
    /// counts the Enter presses on the operator's terminal (see [`BusTarget::terminal`]); the
    /// operator's messages go to `on_line` from a separate thread.
    pub fn run(
        mut self,
        enter: Option<&(dyn Fn() -> u64 + Sync)>,
        mut on_line: impl FnMut(&str) + Send,
    ) -> Result<Report, ScenarioError> {
        for line in control::rt::apply(&self.rt).map_err(ScenarioError::RealTime)? {
            on_line(&line);
        }
        let mut watcher = match self.runner.watch {
            true => {
                let names = self.plant.bus.joint_names().to_vec();
                let base = build::watch_base(&self.file_cfg, &self.built.model, &self.built.generator, &names)?;
                let (w, line) = build::file_watcher(base)?;
                on_line(&line);
                Some(w)
            }
            false => None,
        };
        let (tx, rx) = std::sync::mpsc::sync_channel::<LoopEvent>(64);
        let seq = Sequence::new(self.seq, enter).with_events(tx);
        let (cfg, terminal) = (self.cfg.clone(), self.terminal);
        // Beside the loop, with its priority: stalls of the machine, told from the loop's own
        // overruns (half a period late counts).
        let watch = StallWatch::start(Duration::from_secs_f64(self.cfg.control_dt() / 2.0), self.rt.priority).ok();
        let summary = std::thread::scope(|sc| {
            sc.spawn(|| console(rx, &cfg, terminal, &mut on_line));
            self.run_loop(seq, watcher.as_mut())
        })?;
        let machine = watch.map(StallWatch::finish);
        let mut notes = Vec::new();
        if let Some(t) = self.telemetry.take() {
            let path = self.runner.telemetry.clone().unwrap_or_default();
            let report = t.finish().map_err(|e| ScenarioError::Telemetry { path, source: e.into() })?;
            notes.extend(report.map(|r| r.line()));
        }
        if let Some(m) = &machine {
            notes.push(machine_note(m, &summary.timing));
        }
        Ok(Report {
            summary,
            bus: Some(self.plant.bus.health()),
            notes,
            machine,
            mujoco_warnings: 0,
            servo_saturation: None,
            sole_clearance: None,
        })
    }

    /// The loop itself (the sequence's sender is dropped with it, which ends the console).
    fn run_loop(
        &mut self,
        seq: Sequence<'_>,
        watcher: Option<&mut control::watch::FileWatcher>,
    ) -> Result<control::RunSummary, ScenarioError> {
        let r = self.runner;
        let styles = self.built.styles();
        let opts = LoopOptions {
            ticks: self.ticks,
            paced: true,
            seed: r.scenario.seed,
            stand_only: r.scenario.stand,
            stop: r.stop,
            styles: &styles,
        };
        let g = &mut self.built.generator;
        let mut l = ControlLoop::new(&mut self.plant, &self.cfg, g, &opts)?.with_sequence(seq);
        if let Some(c) = r.command {
            l = l.with_command(c)?;
        }
        if let Some(st) = r.status {
            l = l.with_status(st);
        }
        if let Some(t) = self.telemetry.as_mut() {
            l = l.with_telemetry(t)?;
        }
        if let Some(w) = watcher {
            l = l.with_source(w);
        }
        l.run_to_end()?;
        Ok(l.finish()?)
    }
}

/// One line on the machine's stalls and how many of the first overruns they explain.
pub fn machine_note(m: &MachineStalls, timing: &TimingStats) -> String {
    let explained = timing.started.map(|t| m.explains(t, timing)).unwrap_or_default();
    let steal = m.steal_s.map_or_else(|| "steal time unknown".to_string(), |s| format!("steal time {:.2} s", s));
    format!(
        "machine: {} stalls of more than {:.1} ms beside the loop (longest {:.1} ms), {steal}; {} of the first {} overruns fell in one",
        m.count,
        m.threshold_s * 1e3,
        m.longest_s * 1e3,
        explained.iter().filter(|&&e| e).count(),
        explained.len()
    )
}
