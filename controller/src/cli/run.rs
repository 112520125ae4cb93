//! `synergait run`: the control loop on the robot's servo bus (or the emulated chain's pty),
//! paced by wall-clock deadlines — parse the flags into a [`Scenario`] and a [`BusTarget`], open
//! the bus with [`Runner::open_bus`] (config checks, the present pose against `[sit]` and
//! `[stand]`, torque on holding it), run the start and stop sequence around the gait
//! ([`crate::control::sequence`]), print the summary and exit with the status of how it ended.
//! Output never panics: a closed stdout is a stop request, and the summary then goes only to
//! the `--log` summary file.

use std::io::{BufRead, IsTerminal};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};

use firmware_bridge::fault;

use super::output::{self, err_line};
use crate::control;
use crate::scenario::{self, BusTarget, Runner, Scenario};

const AFTER_HELP: &str = "\
Start: the present pose must be within startup.max_start_error_rad of [sit] or [stand] (else the
run is refused naming the joints; --force overrides). The robot stands up on a minimum-jerk move
(startup.ramp_s, at least 2 s), then waits for Enter, the OpenCR's Start button, or --yes before
the gait fades in (startup.gait_fade_s). The Mode button stops the run.

Stop: the end of --duration, Ctrl-C, SIGTERM, SIGHUP, SIGQUIT, Ctrl-Z (SIGTSTP), a closed stdout
or the Mode button fade the gait out, then safety.shutdown: sit_then_torque_off (sit down on a
minimum-jerk move over startup.sit_s, then torque off), hold, or torque_off. A fall or a bus fault
goes straight to safety.on_fall / safety.on_bus_fault instead (moving then is unsafe).
safety.shutdown decides; the robot config's faults.shutdown (can.shutdown) must agree with it.

--dry-run: torque stays off (Dynamixel); the loop runs on the present positions and reports per
joint how often the targets would be clamped or speed-limited and the step from the present pose
to the first target.

Exit status:
    0    completed: the duration ran out, or the Mode button
    1    error (bad config or flag, refused start, bus not found, telemetry failed)
    2    bad command line
    3    a commanded safe state was not confirmed by the bus: check the robot
    4    the robot fell (it is in safety.on_fall)
    5    bus fault (the robot is in its safe state)
    7    the oscillators diverged (the robot is in its safe state, safety.on_bus_fault)
    130  interrupted: a stop signal or a closed stdout, after the stop sequence

Examples:
  synergait run --port /dev/ttyUSB0 --duration 20
  synergait emulate &   # prints PORT /dev/pts/N
  synergait run --port /dev/pts/N --duration 5 --yes --force --log run.csv
  synergait run --port /dev/pts/N --dry-run --duration 5
  synergait run --port /dev/ttyUSB0 --watch   # live gait edits, see `synergait sim --help`
  synergait run --port /dev/ttyUSB0 --teleop  # drive it from the keyboard";

/// Real-time settings of a paced process (`run`, `emulate`), each with a clear message if the
/// system does not permit it.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct RtArgs {
    /// SCHED_FIFO priority 1..=99 for the paced thread.
    #[arg(long, value_name = "PRIO")]
    pub rt_priority: Option<i32>,
    /// Lock the process memory (mlockall).
    #[arg(long)]
    pub mlock: bool,
    /// Pin the process to this CPU.
    #[arg(long, value_name = "CPU")]
    pub cpu: Option<usize>,
}

impl RtArgs {
    /// The request these flags make.
    pub fn request(&self) -> control::rt::RtRequest {
        control::rt::RtRequest { priority: self.rt_priority, lock_memory: self.mlock, cpu: self.cpu }
    }
}

/// Arguments of `synergait run`.
#[derive(Debug, Clone, clap::Args)]
#[command(after_help = AFTER_HELP)]
pub struct RunArgs {
    /// Control config [default: config/control/default.toml].
    #[arg(long, value_name = "TOML")]
    pub config: Option<PathBuf>,
    /// Robot config (joint map, bus and fault settings; overrides the config's `robot`).
    #[arg(long, value_name = "TOML")]
    pub robot: Option<PathBuf>,
    /// Serial port [default: the robot config's bus.port].
    #[arg(long, value_name = "PORT")]
    pub port: Option<String>,
    /// Synergy model (overrides the config's `model`).
    #[arg(long, value_name = "MODEL")]
    pub model: Option<PathBuf>,
    /// Start in this model style (overrides the config's `style`; an unknown name is refused
    /// with the model's styles), e.g. `--style slow`.
    #[arg(long, value_name = "NAME")]
    pub style: Option<String>,
    /// Seconds from the start (stand-up and waiting included) until the stop sequence begins
    /// (default: until stopped).
    #[arg(long, value_name = "SECONDS")]
    pub duration: Option<f64>,
    /// Seed (initial oscillator phase).
    #[arg(long, default_value_t = scenario::DEFAULT_SEED, value_name = "K")]
    pub seed: u64,
    /// Stand up and hold the standing pose (no gait, no confirmation).
    #[arg(long)]
    pub stand: bool,
    /// Walk as soon as the robot stands: no Enter or Start button needed.
    #[arg(long)]
    pub yes: bool,
    /// Start even when the present pose is far from [sit] and [stand].
    #[arg(long)]
    pub force: bool,
    /// Torque stays off: run the loop on the present positions, send nothing, report the limits.
    #[arg(long)]
    pub dry_run: bool,
    /// Per-tick telemetry (its summary goes beside it): CSV (units in FILE.csv.units), or an
    /// MCAP log when FILE ends in `.mcap` (Foxglove/PlotJuggler channels and the run's inputs).
    #[arg(long, value_name = "FILE")]
    pub log: Option<PathBuf>,
    /// Stream the telemetry live over the Foxglove WebSocket protocol (ws://ADDR; default
    /// 127.0.0.1:8765, port 0 picks a free port; the bound address is printed on stderr).
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = crate::control::telemetry::stream::DEFAULT_LIVE)]
    pub live: Option<String>,
    /// Print the summary as one JSON object (`run_time_s`, `imu`, `sequence`, `joints`, `bus`, …).
    #[arg(long)]
    pub json: bool,
    /// Real-time settings of the loop.
    #[command(flatten)]
    pub rt: RtArgs,
    /// Control rate, Hz (overrides the config's `rates.control_hz`).
    #[arg(long, value_name = "HZ")]
    pub rate: Option<f64>,
    /// Reload the live gait parameters when the config files change (as `synergait sim --watch`).
    #[arg(long)]
    pub watch: bool,
    /// Drive the robot from the keyboard once it walks (needs a terminal): ↑/W ↓/S forward
    /// speed, ←/A →/D turn, space stop (stand), Q ends the run (the stop sequence); Enter still
    /// confirms the start. Limits in `[behaviour.command]`.
    #[arg(long)]
    pub teleop: bool,
}

/// Enter presses on the terminal so far (the start confirmation).
static ENTER_PRESSES: AtomicU64 = AtomicU64::new(0);

fn enter_presses() -> u64 {
    ENTER_PRESSES.load(Ordering::SeqCst)
}

/// Counts the lines typed on stdin (a terminal) in a thread of its own, until stdin ends.
fn count_enter_presses() {
    let spawned = std::thread::Builder::new().name("stdin-enter".into()).spawn(|| {
        let mut line = String::new();
        let stdin = std::io::stdin();
        while matches!(stdin.lock().read_line(&mut line), Ok(n) if n > 0) {
            ENTER_PRESSES.fetch_add(1, Ordering::SeqCst);
            line.clear();
        }
    });
    if let Err(e) = spawned {
        err_line(&format!("warning: cannot read Enter from the terminal ({e}); use the Start button or --yes"));
    }
}

fn press_enter() {
    ENTER_PRESSES.fetch_add(1, Ordering::SeqCst);
}

/// Run `synergait run`.
pub fn run(a: RunArgs) -> anyhow::Result<()> {
    if a.teleop {
        super::teleop::check_terminal()?;
    }
    let s = Scenario {
        control: a.config.clone(),
        model: a.model.clone(),
        seed: a.seed,
        duration_s: a.duration.unwrap_or(f64::INFINITY),
        stand: a.stand,
        style: a.style.clone(),
        ..Scenario::default()
    };
    let terminal = std::io::stdin().is_terminal();
    let target = BusTarget {
        robot: a.robot.clone(),
        port: a.port.clone(),
        rate_hz: a.rate,
        rt: a.rt.request(),
        force: a.force,
        yes: a.yes,
        terminal,
        dry_run: a.dry_run,
    };
    fault::install_stop_handler();
    fault::stop_on_terminal_stop();
    if let Err(e) = fault::stop_when_stdout_closes() {
        err_line(&format!("warning: cannot watch stdout ({e}): a closed stdout will not stop the run"));
    }
    let stop = fault::stop_requested;
    let cmd = control::command::SharedCommand::new();
    let live = control::status::LiveStatus::new();
    let runner = Runner::new(&s)
        .telemetry(a.log.clone())
        .live(a.live.clone())
        .log_args(std::env::args().skip_while(|x| x != "run").collect())
        .watch(a.watch)
        .stop_when(&stop)
        .command(a.teleop.then_some(&cmd))
        .status(Some(&live));
    let session = runner.open_bus(&target)?;
    for line in session.messages() {
        err_line(line);
    }
    let waits = terminal && !a.yes && !a.dry_run && !a.stand;
    if waits && !a.teleop {
        count_enter_presses();
    }
    let enter: &(dyn Fn() -> u64 + Sync) = &enter_presses;
    // The status line once a second on stderr (redrawn in place on a terminal).
    let tty = std::io::stderr().is_terminal();
    let styles = session.styles();
    let r =
        super::status::with_status_line(&live, &styles, tty, || run_session(&a, &s, session, waits, enter, &cmd, tty))?;
    for line in &r.notes {
        err_line(line);
    }
    let printed = match a.json {
        true => output::out(&format!("{}\n", json_with_overruns(&r))),
        false => output::out(&r.to_string()),
    };
    if let Some(p) = &a.log {
        // The robot is in its final state already: a summary file that cannot be written is
        // reported, and the exit status still says how the run ended.
        match output::write_summary_file(p, &r) {
            Ok(file) => {
                let text = format!("telemetry {}\nsummary {}\n", p.display(), file.display());
                if !printed || !output::out(&text) {
                    err_line(text.trim_end());
                }
            }
            Err(e) => err_line(&format!("warning: {e:#}")),
        }
    }
    if !printed {
        let where_ =
            if a.log.is_some() { "it is in the summary file above" } else { "pass --log to keep it in a file" };
        err_line(&format!("note: stdout is closed, so the summary was not printed; {where_}"));
    }
    let sig = fault::stop_signal().map(fault::signal_name);
    output::run_exit(&r, sig)
}

/// Runs the opened `session` (with the keyboard for `--teleop`), its messages beside the status
/// line.
fn run_session(
    a: &RunArgs,
    s: &Scenario,
    session: scenario::BusSession<'_>,
    waits: bool,
    enter: &(dyn Fn() -> u64 + Sync),
    cmd: &control::command::SharedCommand,
    tty: bool,
) -> anyhow::Result<crate::scenario::Report> {
    let r = if a.teleop {
        let limits = s.control_config()?;
        let c = &limits.behaviour.command;
        let on_enter: &(dyn Fn() + Sync) = &press_enter;
        let k = super::teleop::Keyboard {
            max_forward: c.max_forward_mps,
            max_lateral: c.max_lateral_mps,
            max_turn: c.max_turn_rad_s,
            on_enter: Some(on_enter),
        };
        // Lines printed in raw mode need a carriage return.
        super::teleop::with_keyboard(cmd, k, || {
            session.run(waits.then_some(enter), |l| super::status::line_beside_status(tty, &format!("{l}\r")))
        })??
    } else {
        session.run(waits.then_some(enter), |l| super::status::line_beside_status(tty, l))?
    };
    Ok(r)
}

/// The report's JSON with `loop.first_overruns` (which ticks overran, and by how much).
fn json_with_overruns(r: &crate::scenario::Report) -> serde_json::Value {
    let mut v = r.to_json();
    if let Some(l) = v.get_mut("loop").and_then(serde_json::Value::as_object_mut) {
        l.insert("first_overruns".into(), r.summary.timing.first_overruns_json(r.machine.as_ref()));
        if let Some(m) = &r.machine {
            l.insert("machine_stalls".into(), m.to_json());
        }
    }
    v
}
