//! `synergait emulate`: a chain of emulated XM430-W350 servos on a pseudo-terminal, for trying
//! the bus tools and the Dynamixel backend without hardware. The logic lives in
//! `firmware_bridge::emulator`. With `--physics` (feature `sim`) the chain and the OpenCR are
//! backed by the MuJoCo OP3, paced to real time: [`crate::scenario::twin`].

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context;
use firmware_bridge::emulator::spec;
use firmware_bridge::emulator::{ChainOptions, ScheduledFault, TimeMode};

/// Arguments of `synergait emulate`.
#[derive(Debug, clap::Args)]
#[command(after_help = "Prints `PORT /dev/pts/N` as its first line; open that port with any Protocol 2.0 client.\n\
Examples:\n  synergait emulate --ids 1-20\n  synergait emulate --ids 1-20 --drop 0.01 --hw-error 5@10:overload --silent 9@20\n  synergait emulate --physics --json --duration 70   # the MuJoCo OP3 behind the bus\n\n\
Physics (--physics): the servos and the OpenCR (ID 200) of the control config's robot file, backed by the\n\
MuJoCo OP3 of its scene and paced to real time. The servos are unpowered until the host writes 1 to the\n\
OpenCR's register 24; the robot stands (or sits, with a [sit] pose in the control config) and is held until\n\
the host turns torque on. At the end (--duration, Ctrl-C, SIGTERM) it prints the ground truth: the summary\n\
of `synergait sim` (with --json, the same JSON), and what only the twin sees (JSON key `twin`): each servo's\n\
Torque Enable and actuator force (a servo with torque off is limp in the simulation, the others hold), the\n\
tick of the ground-truth fall criterion and since when the servos have been in a safe state (hold or torque off).\n\n\
If the simulation becomes unstable (MuJoCo's \"Nan, Inf or huge value\" warning), the twin stops the physics in that\n\
step, puts the servos in the control config's safety.on_bus_fault state (hold: goals at the last present positions;\n\
torque_off), keeps them there, prints the summary and exits with status 8.")]
pub struct EmulateArgs {
    /// Servo IDs, e.g. `1-20` or `1,3,5-7`.
    #[arg(long, default_value = "1-20", value_name = "LIST")]
    pub ids: String,
    /// Share of replies dropped (0..1).
    #[arg(long, default_value_t = 0.0, value_name = "SHARE")]
    pub drop: f64,
    /// Share of replies with a corrupted byte (0..1).
    #[arg(long, default_value_t = 0.0, value_name = "SHARE")]
    pub corrupt: f64,
    /// A servo that stops answering: ID@SECONDS (repeatable).
    #[arg(long, value_name = "ID@T")]
    pub silent: Vec<String>,
    /// A hardware error on one servo at a time: ID@SECONDS[:overload|overheating|voltage|encoder|shock]
    /// (torque off until reboot, like a real servo; repeatable).
    #[arg(long, value_name = "ID@T[:KIND]")]
    pub hw_error: Vec<String>,
    /// The whole chain disconnects at this time, seconds.
    #[arg(long, value_name = "SECONDS")]
    pub disconnect_at: Option<f64>,
    /// Seed for dropped/corrupted replies.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Do not answer Fast Sync Read (exercises the clients' Sync Read fallback).
    #[arg(long)]
    pub no_fast_sync_read: bool,
    /// No emulated OpenCR at ID 200: the servos are powered from the start (default: the OP3's
    /// board, servo power off until the host writes 1 to its register 24).
    #[arg(long)]
    pub no_opencr: bool,
    /// Delay every reply by this many milliseconds (a slow responder or USB latency).
    #[arg(long, value_name = "MS", default_value_t = 0.0)]
    pub reply_delay: f64,
    /// Deterministic clock: advance this many seconds per goal Sync Write instead of real time.
    #[arg(long, value_name = "SECONDS")]
    pub step_per_sync_write: Option<f64>,
    /// Exit after this many seconds (default: run until Ctrl-C).
    #[arg(long, value_name = "SECONDS")]
    pub duration: Option<f64>,
    /// Back the servos and the OpenCR with the MuJoCo OP3, paced to real time (see below).
    #[arg(long, conflicts_with_all = ["ids", "step_per_sync_write"])]
    pub physics: bool,
    /// --physics: MuJoCo scene with one robot [default: the control config's scene].
    #[arg(long, value_name = "TOML", requires = "physics")]
    pub scene: Option<PathBuf>,
    /// --physics: control config (robot file, scene, fall tilt, start pose)
    /// [default: config/control/default.toml].
    #[arg(long, value_name = "TOML", requires = "physics")]
    pub config: Option<PathBuf>,
    /// --physics: Dynamixel robot file (IDs, directions, zero offsets) [default: the control
    /// config's robot].
    #[arg(long, value_name = "TOML", requires = "physics")]
    pub robot: Option<PathBuf>,
    /// --physics: print the ground-truth summary as the JSON of `synergait sim --json`.
    #[arg(long, requires = "physics")]
    pub json: bool,
    /// --physics: push the torso at this time, s since the physics started.
    #[arg(long, value_name = "SECONDS", requires = "physics")]
    pub push_at: Option<f64>,
    /// --physics: push impulse, N·s [default: 0.5].
    #[arg(long, value_name = "NS", requires = "push_at")]
    pub push_ns: Option<f64>,
    /// --physics: push direction: left or right of the robot's heading, or a world-frame x,y
    /// (e.g. 1,0 = +X, forward at the start) [default: left].
    #[arg(long, value_name = "DIR", requires = "push_at", allow_hyphen_values = true)]
    pub push_dir: Option<String>,
    /// --physics: push window, s (the impulse as a constant force over it) [default: 0.1].
    #[arg(long, value_name = "SECONDS", requires = "push_at")]
    pub push_window: Option<f64>,
    /// Real-time settings of the emulator (its pty server and, with --physics, the paced
    /// simulation), as for `run`.
    #[command(flatten)]
    pub rt: super::run::RtArgs,
}

/// Applies the real-time flags before any thread starts (threads inherit the policy), each
/// report line to stderr.
fn real_time(args: &EmulateArgs) -> anyhow::Result<()> {
    let req = args.rt.request();
    for line in crate::control::rt::apply(&req).map_err(anyhow::Error::msg)? {
        eprintln!("emulator: {line}");
    }
    Ok(())
}

/// Run `synergait emulate`.
pub fn run(args: EmulateArgs) -> anyhow::Result<()> {
    let ids = spec::parse_ids(&args.ids)?;
    let mut faults: Vec<ScheduledFault> = Vec::new();
    for s in &args.silent {
        faults.push(spec::parse_silent(s)?);
    }
    for s in &args.hw_error {
        faults.push(spec::parse_hw_error(s)?);
    }
    if let Some(t) = args.disconnect_at {
        faults.push(ScheduledFault::Disconnect { at_s: t.max(0.0) });
    }
    let opts = ChainOptions {
        ids,
        drop_rate: spec::parse_share("--drop", args.drop)?,
        corrupt_rate: spec::parse_share("--corrupt", args.corrupt)?,
        seed: args.seed,
        faults,
        fast_sync_read: !args.no_fast_sync_read,
        opencr: !args.no_opencr,
        reply_delay_s: spec::parse_reply_delay_ms(args.reply_delay)?,
        time: match args.step_per_sync_write {
            Some(dt) if dt > 0.0 => TimeMode::PerSyncWrite(dt),
            _ => TimeMode::Wall,
        },
        ..ChainOptions::default()
    };
    real_time(&args)?;
    if args.physics {
        return physics(&args, opts);
    }
    firmware_bridge::fault::install_stop_handler();
    let duration = args.duration.filter(|d| *d >= 0.0).map(Duration::from_secs_f64);
    let mut stdout = std::io::stdout();
    let stats = spec::run(opts, duration, &mut stdout, &firmware_bridge::fault::stop_requested)
        .context("running the emulated servo chain")?;
    eprintln!(
        "emulator: {} packets, {} bad CRC, {} replies ({} dropped, {} corrupted), {} goal sync writes",
        stats.packets, stats.bad_crc, stats.replies, stats.dropped, stats.corrupted, stats.sync_writes
    );
    Ok(())
}

/// `--physics` without the `sim` feature: say how to get it.
#[cfg(not(feature = "sim"))]
fn physics(_args: &EmulateArgs, _chain: ChainOptions) -> anyhow::Result<()> {
    anyhow::bail!("--physics: this synergait was built without MuJoCo; build it with the default features (`sim`)")
}

/// `--physics`: the twin of [`crate::scenario::twin`] with the chain options (faults) of the
/// other flags; prints `PORT`, runs until --duration or a stop signal, prints the ground truth.
#[cfg(feature = "sim")]
fn physics(args: &EmulateArgs, chain: ChainOptions) -> anyhow::Result<()> {
    use std::io::Write;

    use crate::scenario::sim::{PushSpec, DEFAULT_PUSH_NS};
    use crate::scenario::twin::{Twin, TwinOptions};

    let push = match args.push_at {
        None => None,
        Some(at_s) => {
            let dir = args.push_dir.as_deref().unwrap_or("left");
            let direction = dir.parse().map_err(|e| anyhow::anyhow!("--push-dir {dir}: {e}"))?;
            Some(PushSpec {
                at_s,
                impulse_ns: args.push_ns.unwrap_or(DEFAULT_PUSH_NS),
                direction,
                window_s: args.push_window.unwrap_or(synergait_sim::perturb::DEFAULT_PUSH_WINDOW_S),
            })
        }
    };
    let opts = TwinOptions {
        control: args.config.clone(),
        scene: args.scene.clone(),
        robot: args.robot.clone(),
        chain,
        push,
        loop_priority: args.rt.request().priority,
    };
    firmware_bridge::fault::install_stop_handler();
    let mut twin = Twin::new(opts)?;
    let mut stdout = std::io::stdout();
    writeln!(stdout, "PORT {}", twin.port().display())?;
    stdout.flush()?;
    let r = twin.run(args.duration, &firmware_bridge::fault::stop_requested)?;
    let stats = twin.chain_stats();
    eprintln!(
        "emulator: {} packets, {} bad CRC, {} replies ({} dropped, {} corrupted), {} goal sync writes",
        stats.packets, stats.bad_crc, stats.replies, stats.dropped, stats.corrupted, stats.sync_writes
    );
    for line in &r.notes {
        eprintln!("{line}");
    }
    let seen = twin.twin_report();
    if args.json {
        let mut v = r.to_json();
        if let Some(l) = v.get_mut("loop").and_then(serde_json::Value::as_object_mut) {
            l.insert("first_overruns".into(), r.summary.timing.first_overruns_json(r.machine.as_ref()));
            if let Some(m) = &r.machine {
                l.insert("machine_stalls".into(), m.to_json());
            }
        }
        if let Some(m) = v.as_object_mut() {
            m.insert("twin".into(), serde_json::to_value(&seen)?);
        }
        println!("{v}");
    } else {
        print!("{}", r.summary);
        for line in r.walk_lines() {
            println!("{line}");
        }
        for line in twin_lines(&seen) {
            println!("{line}");
        }
    }
    if let (crate::control::StopReason::SimulationUnstable(_), Some(u)) = (&r.summary.stop, &seen.sim_unstable) {
        let message = format!("{} (physics tick {}, {:.3} s)", r.summary.stop, u.tick, u.time_s);
        return Err(super::output::Exit { code: super::output::EXIT_SIM_UNSTABLE, message }.into());
    }
    Ok(())
}

/// The twin's own findings as text: the servos' torque and the safe state after a fall.
#[cfg(feature = "sim")]
fn twin_lines(t: &crate::scenario::twin::TwinReport) -> Vec<String> {
    let mut lines =
        vec![format!("twin: {} of {} joints limp (torque off, no actuator force)", t.limp_joints, t.joints.len())];
    let safe = match t.safe_state {
        Some(s) => format!("{:?} since physics tick {}", s.kind, s.tick),
        None => "none".into(),
    };
    let after = match (t.safe_state_after_fall_s, t.safe_state_after_fall_periods) {
        (Some(d), Some(n)) => format!(", {:.1} ms ({n:.2} control periods) after the fall criterion", d * 1e3),
        _ => String::new(),
    };
    lines.push(format!(
        "twin: fall criterion met at tick {}; safe state at the servos: {safe}{after}",
        t.fall_criterion_tick.map_or_else(|| "none".to_string(), |k| k.to_string())
    ));
    if let Some(u) = &t.sim_unstable {
        lines.push(format!(
            "twin: SIMULATION UNSTABLE at physics tick {} ({:.3} s): physics stopped, servos in {:?}",
            u.tick, u.time_s, u.safe_state
        ));
    }
    lines
}
