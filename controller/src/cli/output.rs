//! What `sim` and `run` write at the end of a run: the summary file beside the telemetry CSV,
//! the exit status (a safe state not confirmed; for `run` also a fall, a bus fault, an
//! interruption), and writes to stdout and stderr that never panic (a closed stdout or a
//! hung-up terminal makes `print!` panic; these report the failure instead).

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;

use crate::control::StopReason;
use crate::scenario::Report;

/// Exit status of a run whose commanded safe state the plant did not confirm (the robot may not
/// be in the state the config asks for).
pub const EXIT_SAFE_STATE_FAILED: u8 = 3;
/// Exit status of a run in which a robot fell: on hardware the robot is in `safety.on_fall`; in
/// `sim`, any robot of the scene fell.
pub const EXIT_FELL: u8 = 4;
/// Exit status of a run that ended in a bus fault (the robot is in its safe state).
pub const EXIT_BUS_FAULT: u8 = 5;
/// Exit status of a run whose oscillators diverged (the robots are in their safe state).
pub const EXIT_OSCILLATOR_FAULT: u8 = 7;
/// Exit status of a simulation that became unstable (MuJoCo's "Nan, Inf or huge value" warning
/// and its state reset).
pub const EXIT_SIM_UNSTABLE: u8 = 8;
/// Exit status of a run stopped by a signal (SIGINT, SIGTERM, SIGHUP, SIGQUIT, SIGTSTP) or a
/// closed stdout, after its stop sequence.
pub const EXIT_INTERRUPTED: u8 = 130;

/// `text` to stdout (flushed), without panicking; false if stdout is closed or failing.
pub fn out(text: &str) -> bool {
    let mut o = std::io::stdout().lock();
    o.write_all(text.as_bytes()).and_then(|()| o.flush()).is_ok()
}

/// `line` and a newline to stderr, without panicking (a failing stderr is ignored: there is
/// nowhere left to report it).
pub fn err_line(line: &str) {
    let mut e = std::io::stderr().lock();
    let _ = writeln!(e, "{line}");
}

/// The error and its causes as one line, `outer: cause: cause`. A cause whose text the line
/// already holds is left out: many errors name their source in their own message (`file: cannot
/// read: No such file…`), and printing the chain as well would say it twice.
pub fn error_chain(e: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if text.is_empty() || line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line
}

/// An error that ends the program with its own exit status.
#[derive(Debug, thiserror::Error)]
#[error("{message}")]
pub struct Exit {
    /// The process exit status.
    pub code: u8,
    /// What to print.
    pub message: String,
}

/// The summary file next to a telemetry CSV: `out.csv` → `out.summary.txt`.
pub fn summary_path(log: &Path) -> PathBuf {
    log.with_extension("summary.txt")
}

/// Writes the loop summary next to the telemetry CSV `log`.
pub fn write_summary_file(log: &Path, r: &Report) -> anyhow::Result<PathBuf> {
    let p = summary_path(log);
    crate::files::write_atomic(&p, r.to_string().as_bytes())
        .with_context(|| format!("{}: cannot write the summary", p.display()))?;
    Ok(p)
}

/// Writes the summary next to the telemetry CSV `log` and says where both are (on stdout; on
/// stderr if stdout is closed).
pub fn write_summary(log: &Path, r: &Report) -> anyhow::Result<()> {
    let p = write_summary_file(log, r)?;
    let text = format!("telemetry {}\nsummary {}\n", log.display(), p.display());
    if !out(&text) {
        err_line(text.trim_end());
    }
    Ok(())
}

/// An [`Exit`] with [`EXIT_SAFE_STATE_FAILED`] if a commanded safe state was not confirmed.
pub fn check_safe_state(r: &Report) -> anyhow::Result<()> {
    let f = &r.summary.safe_state_failures;
    if f.is_empty() {
        return Ok(());
    }
    let what: Vec<String> =
        f.iter().map(|s| format!("robot {} ({} at tick {}): {}", s.robot, s.reason.name(), s.tick, s.error)).collect();
    Err(Exit {
        code: EXIT_SAFE_STATE_FAILED,
        message: format!("the safe state was not confirmed: {}; check the robot", what.join("; ")),
    }
    .into())
}

/// The exit status of a fault of the run, if it ended in one: the oscillators diverged
/// ([`EXIT_OSCILLATOR_FAULT`]), the simulation became unstable ([`EXIT_SIM_UNSTABLE`]), a bus or
/// plant fault ([`EXIT_BUS_FAULT`]).
fn fault_exit(r: &Report) -> anyhow::Result<()> {
    let s = &r.summary;
    let code = match &s.stop {
        StopReason::OscillatorsDiverged(_) => EXIT_OSCILLATOR_FAULT,
        StopReason::SimulationUnstable(_) => EXIT_SIM_UNSTABLE,
        stop if stop.is_fault() => EXIT_BUS_FAULT,
        _ => return Ok(()),
    };
    let done = match s.is_hardware() {
        true => s.stop_sequence(),
        false => format!("fault at tick {}", s.fault_tick.map_or_else(|| "?".to_string(), |k| k.to_string())),
    };
    Err(Exit { code, message: format!("{}; {done}", s.stop) }.into())
}

/// The exit status of a `synergait sim` by how it ended: a safe state not confirmed
/// ([`EXIT_SAFE_STATE_FAILED`]), a fault of the run (see [`run_exit`]'s codes), a robot whose
/// oscillators diverged while the others ran on ([`EXIT_OSCILLATOR_FAULT`]), a robot that fell
/// ([`EXIT_FELL`]; the summary and `--json` are printed first), else success.
pub fn sim_exit(r: &Report) -> anyhow::Result<()> {
    check_safe_state(r)?;
    fault_exit(r)?;
    let robots = &r.summary.robots;
    let diverged: Vec<String> = robots
        .iter()
        .enumerate()
        .filter_map(|(i, x)| x.diverged.map(|d| format!("robot {i} at tick {}", d.tick)))
        .collect();
    if !diverged.is_empty() {
        let message = format!(
            "oscillators diverged: {} of {} robots ({}); each was held in its safe state and the others ran on",
            diverged.len(),
            robots.len(),
            diverged.join(", ")
        );
        return Err(Exit { code: EXIT_OSCILLATOR_FAULT, message }.into());
    }
    let fell = robots.iter().filter(|x| x.fall_tick.is_some()).count();
    if fell > 0 {
        let message = format!("{fell} of {} robots fell (the summary says when)", robots.len());
        return Err(Exit { code: EXIT_FELL, message }.into());
    }
    Ok(())
}

/// The exit status of a `synergait run` by how it ended, in this order: a safe state not
/// confirmed ([`EXIT_SAFE_STATE_FAILED`]), the oscillators diverging
/// ([`EXIT_OSCILLATOR_FAULT`]), a bus fault ([`EXIT_BUS_FAULT`]), a fall
/// ([`EXIT_FELL`]), a failed telemetry write (1), a stop signal or closed stdout
/// ([`EXIT_INTERRUPTED`]; `signal` names it), else success (the duration ran out, the Mode
/// button).
pub fn run_exit(r: &Report, signal: Option<&str>) -> anyhow::Result<()> {
    check_safe_state(r)?;
    let s = &r.summary;
    let done = s.stop_sequence();
    let exit = |code, message| Err(Exit { code, message }.into());
    fault_exit(r)?;
    if s.fell() {
        return exit(EXIT_FELL, format!("the robot fell; {done}"));
    }
    match &s.stop {
        StopReason::TelemetryFailed(e) => exit(1, format!("the telemetry failed ({e}); {done}")),
        StopReason::StopRequested => {
            let by = match signal {
                Some("SIGPIPE") => "stdout was closed".to_string(),
                Some(sig) => format!("{sig} arrived"),
                None => "a stop was requested".to_string(),
            };
            exit(EXIT_INTERRUPTED, format!("interrupted: {by}; {done}"))
        }
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::config::FinalState;
    use crate::control::sequence::{Phase, SequenceReport};
    use crate::control::{HardwareSummary, ImuSource, RobotSummary, RunSummary, SafeStateFailure};

    fn report(stop: StopReason, fell: bool, failed: bool) -> Report {
        let sequence = SequenceReport {
            stood_up_tick: Some(250),
            confirmed: None,
            stop_tick: Some(300),
            stop_gain: 0.0,
            sat_tick: Some(700),
            low_battery: None,
            last_phase: Phase::Done,
        };
        let robot = RobotSummary { fall_tick: fell.then_some(280), ..RobotSummary::new() };
        let failure = SafeStateFailure {
            robot: 0,
            tick: 700,
            reason: crate::control::safety::SafeReason::Shutdown,
            error: "no answer".into(),
        };
        let summary = RunSummary {
            ticks: 700,
            dt_s: 0.008,
            time_s: 5.6,
            wall_time_s: 5.6,
            stop,
            fault_tick: None,
            safe_state_tick: None,
            cpg: Default::default(),
            safe_state_failures: if failed { vec![failure] } else { Vec::new() },
            robots: vec![robot],
            paced: true,
            timing: Default::default(),
            imu: ImuSource::OpenCr,
            hardware: Some(HardwareSummary {
                sequence,
                final_state: FinalState::SitThenTorqueOff,
                dry_run: false,
                joints: Vec::new(),
            }),
        };
        Report::of(summary)
    }

    fn code(r: &Report, signal: Option<&str>) -> (u8, String) {
        match run_exit(r, signal) {
            Ok(()) => (0, String::new()),
            Err(e) => {
                let x = e.downcast_ref::<Exit>().expect("an Exit");
                (x.code, x.message.clone())
            }
        }
    }

    #[test]
    fn each_way_a_run_ends_has_its_exit_status() {
        assert_eq!(code(&report(StopReason::Duration, false, false), None).0, 0);
        assert_eq!(code(&report(StopReason::ModeButton, false, false), None).0, 0);
        let (c, m) = code(&report(StopReason::StopRequested, false, false), Some("SIGHUP"));
        assert_eq!(c, EXIT_INTERRUPTED);
        assert!(m.contains("SIGHUP arrived") && m.contains("sat at 5.60 s"), "{m}");
        let (c, m) = code(&report(StopReason::StopRequested, false, false), Some("SIGPIPE"));
        assert!(c == EXIT_INTERRUPTED && m.contains("stdout was closed"), "{m}");
        let (c, m) = code(&report(StopReason::AllRobotsSafe, true, false), None);
        assert!(c == EXIT_FELL && m.contains("fell") && m.contains("no sit"), "{m}");
        assert_eq!(code(&report(StopReason::BusFault("servo 9".into()), false, false), None).0, EXIT_BUS_FAULT);
        assert_eq!(code(&report(StopReason::TelemetryFailed("disk full".into()), false, false), None).0, 1);
        let (c, m) = code(&report(StopReason::OscillatorsDiverged("robot 0 oscillator 1".into()), false, false), None);
        assert!(c == EXIT_OSCILLATOR_FAULT && m.contains("oscillators diverged: robot 0"), "{m}");
        let mut unstable = report(StopReason::SimulationUnstable("QACC".into()), false, false);
        unstable.summary.hardware = None;
        unstable.summary.fault_tick = Some(12);
        let x = sim_exit(&unstable).unwrap_err();
        let x = x.downcast_ref::<Exit>().expect("an Exit");
        assert!(x.code == EXIT_SIM_UNSTABLE && x.message.contains("tick 12"), "{}", x.message);
        let x = sim_exit(&report(StopReason::AllRobotsSafe, true, false)).unwrap_err();
        let x = x.downcast_ref::<Exit>().expect("an Exit");
        assert!(x.code == EXIT_FELL && x.message.contains("fell"), "a fall in sim: {}", x.message);
        // One robot of two diverged and the other ran to the end (and fell): still status 7.
        let mut one = report(StopReason::Duration, false, false);
        one.summary.hardware = None;
        let fault = crate::cpg::network::Fault {
            robot: 1,
            unit: 0,
            time_s: 0.02,
            non_finite: false,
            radius: 50.0,
            bound: 20.0,
        };
        let fell = RobotSummary { fall_tick: Some(400), ..RobotSummary::new() };
        let diverged = RobotSummary { diverged: Some(crate::control::Divergence { tick: 3, fault }), ..fell };
        one.summary.robots = vec![fell, RobotSummary { fall_tick: None, ..diverged }];
        let x = sim_exit(&one).unwrap_err();
        let x = x.downcast_ref::<Exit>().expect("an Exit");
        assert!(
            x.code == EXIT_OSCILLATOR_FAULT && x.message.contains("1 of 2 robots (robot 1 at tick 3)"),
            "{}",
            x.message
        );
        // A safe state not confirmed outranks everything.
        let (c, m) = code(&report(StopReason::BusFault("x".into()), true, true), None);
        assert!(c == EXIT_SAFE_STATE_FAILED && m.contains("no answer"), "{m}");
    }
}

#[cfg(test)]
mod chain_tests {
    use super::error_chain;

    #[derive(Debug, thiserror::Error)]
    #[error("a.bvh: cannot read: {source}")]
    struct Names {
        #[source]
        source: std::io::Error,
    }

    #[derive(Debug, thiserror::Error)]
    #[error("a.bvh: cannot read")]
    struct Silent {
        #[source]
        source: std::io::Error,
    }

    fn missing() -> std::io::Error {
        std::io::Error::new(std::io::ErrorKind::NotFound, "No such file or directory")
    }

    #[test]
    fn a_cause_is_printed_once() {
        let e = anyhow::Error::new(Names { source: missing() });
        assert_eq!(error_chain(&e), "a.bvh: cannot read: No such file or directory");
        let e = anyhow::Error::new(Silent { source: missing() });
        assert_eq!(error_chain(&e), "a.bvh: cannot read: No such file or directory");
        let e = anyhow::Error::new(Names { source: missing() }).context("learning style a");
        assert_eq!(error_chain(&e), "learning style a: a.bvh: cannot read: No such file or directory");
    }
}
