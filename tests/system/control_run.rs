//! `synergait run` against the emulated Dynamixel chain with its OpenCR (`synergait emulate` on a
//! pty, or the library's emulator in this process where a test presses buttons or tips the
//! board): the start checks (present pose, confirmation, one shutdown key), the stand-up, the
//! stop sequence on every way out (the end of `--duration`, SIGINT, SIGTERM, SIGHUP, SIGQUIT, a
//! closed stdout, the Mode button) ending with the torque off on every servo, the safe state at
//! once on a fall or a bus fault, the exit codes, `--dry-run`; and the hardware tick's
//! allocation-free path through every phase.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, ChildStderr, Command, Output, Stdio};

use synergait_system_tests as common;

use common::{emulate, BIN};

/// The OP3 robot config with a generous reply margin (the emulator is another process on a
/// shared machine; see cli_bus.rs).
fn robot() -> tempfile::NamedTempFile {
    robot_with(&[])
}

fn robot_with(edits: &[(&str, &str)]) -> tempfile::NamedTempFile {
    let mut text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../config/robots/op3-dynamixel.toml")).unwrap();
    text = text
        .replace("reply_margin_s = 0.002", "reply_margin_s = 0.05")
        .replace("silent_cycles = 3 ", "silent_cycles = 10 ");
    for (a, b) in edits {
        assert!(text.contains(a), "{a}");
        text = text.replace(a, b);
    }
    let mut f = tempfile::NamedTempFile::new().unwrap();
    std::io::Write::write_all(&mut f, text.as_bytes()).unwrap();
    f
}

fn run(port: &str, robot: &tempfile::NamedTempFile, extra: &[&str]) -> (Output, String, String) {
    let out = Command::new(BIN)
        .args(["run", "--port", port, "--robot"])
        .arg(robot.path())
        .args(extra)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let (so, se) =
        (String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned());
    (out, so, se)
}

fn value<'a>(stdout: &'a str, key: &str) -> &'a str {
    stdout
        .lines()
        .find_map(|l| l.strip_prefix(key).and_then(|r| r.strip_prefix(' ')))
        .unwrap_or_else(|| panic!("no `{key}` in\n{stdout}"))
}

/// Every servo's Torque Enable is 0.
fn assert_torque_off(port: &str, robot: &tempfile::NamedTempFile) {
    let t = common::torque_enable(port, robot.path());
    assert_eq!(t.len(), 20);
    assert!(t.iter().all(|&(_, v)| v == 0), "Torque Enable after the run: {t:?}");
}

/// Telemetry: (header, rows).
fn csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(str::to_string).collect();
    (header, lines.map(|l| l.split(',').map(str::to_string).collect()).collect())
}

fn col(header: &[String], name: &str) -> usize {
    header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no column {name}"))
}

/// The run ended in `[sit]`: the last rows are the sit phase and their targets the sit pose.
fn assert_sat(log: &Path) {
    let (h, rows) = csv(log);
    let last = rows.last().unwrap();
    assert_eq!(last[col(&h, "mode")], "sit");
    let sit = common::shipped_control().sit;
    for (j, q) in &sit {
        let t: f64 = last[col(&h, &format!("target_{j}"))].parse().unwrap();
        assert!((t - q).abs() < 1e-3, "{j}: last target {t}, sit {q}");
    }
}

/// Spawns `synergait run ARGS` (stdin closed, output piped) and reads its stderr until a line
/// containing `marker`; returns the child, its stderr reader and the lines read.
fn spawn_until(
    args: &[&str],
    robot: &tempfile::NamedTempFile,
    marker: &str,
) -> (Child, BufReader<ChildStderr>, String) {
    let mut child = Command::new(BIN)
        .arg("run")
        .args(args)
        .arg("--robot")
        .arg(robot.path())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut seen = String::new();
    let mut line = String::new();
    while !line.contains(marker) {
        line.clear();
        assert!(err.read_line(&mut line).unwrap() > 0, "ended before `{marker}`:\n{seen}");
        seen.push_str(&line);
    }
    (child, err, seen)
}

fn finish(
    child: Child,
    mut err: BufReader<ChildStderr>,
    mut seen: String,
) -> (std::process::ExitStatus, String, String) {
    std::io::Read::read_to_string(&mut err, &mut seen).unwrap();
    let out = child.wait_with_output().unwrap();
    (out.status, String::from_utf8_lossy(&out.stdout).into_owned(), seen)
}

fn kill(child: &Child, sig: &str) {
    assert!(Command::new("kill").args([&format!("-{sig}"), &child.id().to_string()]).status().unwrap().success());
}

#[test]
fn stands_up_walks_and_sits_down_then_torque_off() {
    let emu = emulate(&[]);
    let robot = robot();
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("run.csv");
    // The emulated servos start at 0 rad, far from [sit] and [stand]: --force.
    let (out, so, se) =
        run(&emu.port, &robot, &["--duration", "2.4", "--yes", "--force", "--log", log.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{so}\n{se}");
    assert!(se.contains("running: 20 Dynamixel servos and the OpenCR"), "{se}");
    assert!(se.contains("warning: --force") && se.contains("fall detection: on"), "{se}");
    assert_eq!(value(&so, "ended_by"), "duration");
    assert_eq!(value(&so, "imu"), "opencr");
    assert_eq!(value(&so, "stood_up_s"), "2.000");
    assert_eq!(value(&so, "confirmed_s"), "2.000 by yes");
    assert_eq!(value(&so, "stop_s"), "2.400");
    assert_eq!(value(&so, "fault_tick"), "none");
    assert!(value(&so, "bus_mode").starts_with("TorqueOff"), "{so}");
    assert!(so.contains("run_time_s") && !so.contains("sim_time_s") && !so.contains("NaN"), "{so}");
    assert!(!so.contains("distance_m") && !so.contains("final_height_m"), "no ground truth on hardware:\n{so}");
    assert_torque_off(&emu.port, &robot);
    // Telemetry: the stand-up starts at the measured pose and reaches [stand] after 2 s
    // (minimum-jerk), the gait runs, the run ends in [sit].
    let (h, rows) = csv(&log);
    let ticks: usize = value(&so, "ticks").parse().unwrap();
    assert_eq!(rows.len(), ticks);
    let f = |r: usize, c: usize| rows[r][c].parse::<f64>().unwrap();
    let (t, q, m) = (col(&h, "target_r_sho_roll"), col(&h, "q_r_sho_roll"), col(&h, "mode"));
    assert_eq!(rows[0][m], "stand_up");
    assert!((f(0, t) - f(0, q)).abs() < 1e-3, "first target = present pose: {} vs {}", f(0, t), f(0, q));
    assert!((f(0, t) - (-1.2)).abs() > 0.5, "the emulated servos start away from the stand pose");
    let mid = f(125, t);
    assert!((mid - (-0.6)).abs() < 0.05, "half-way at half time (minimum-jerk): {mid}");
    assert!((f(250, t) - (-1.2)).abs() < 1e-6, "stand pose after the stand-up: {}", f(250, t));
    assert_eq!(rows[250][m], "walk");
    assert!(rows.iter().any(|r| r[m] == "fade_out"));
    assert_sat(&log);
    // The emulated servos follow; the hardware columns are filled.
    assert!((f(249, q) - (-1.2)).abs() < 0.1, "measured {}", f(249, q));
    assert!(f(100, col(&h, "temp_r_knee")).is_finite());
    assert_eq!(rows[100][col(&h, "hwerr_r_knee")], "0");
    assert!((f(100, col(&h, "voltage_v")) - 12.0).abs() < 0.05);
    assert!((f(100, col(&h, "accel_z")) - 9.8).abs() < 0.1);
}

#[test]
fn servo_fault_mid_run_enters_the_safe_state_in_the_same_cycle() {
    // Servo 9 overloads 1 s into the emulation (OP3 policy: torque off).
    let emu = emulate(&["--hw-error", "9@1.0:overload"]);
    let robot = robot();
    let (out, so, se) = run(&emu.port, &robot, &["--duration", "10", "--yes", "--force"]);
    assert_eq!(out.status.code(), Some(5), "bus fault exit status\n{so}\n{se}");
    assert!(se.contains("servo 9") && se.contains("overload"), "{se}");
    let k: u64 = value(&so, "fault_tick").parse().unwrap();
    assert!(k > 0 && k < 1250, "{so}");
    assert_eq!(value(&so, "safe_state_tick"), k.to_string(), "safe state within the failing cycle");
    assert_eq!(value(&so, "ticks"), (k + 1).to_string());
    assert!(value(&so, "ended_by").starts_with("bus fault"), "{so}");
    assert!(value(&so, "stop_sequence").starts_with("bus fault at"), "no sit after a bus fault: {so}");
    assert!(value(&so, "bus_mode").starts_with("TorqueOff"), "{so}");
    assert_torque_off(&emu.port, &robot);
}

#[test]
fn bus_lost_mid_run_ends_in_the_failing_cycle() {
    let emu = emulate(&["--disconnect-at", "1.0"]);
    let robot = robot();
    let (out, so, se) = run(&emu.port, &robot, &["--duration", "10", "--yes", "--force"]);
    assert_eq!(out.status.code(), Some(5), "{so}\n{se}");
    let k: u64 = value(&so, "fault_tick").parse().unwrap();
    assert_eq!(value(&so, "safe_state_tick"), k.to_string());
    assert_eq!(value(&so, "ticks"), (k + 1).to_string());
    // The message names the port in use, not the robot config's default.
    let ended = value(&so, "ended_by");
    assert!(ended.contains(&emu.port) && !ended.contains("/dev/ttyUSB0"), "{ended}");
}

#[test]
fn ctrl_c_while_waiting_for_the_start_sits_down() {
    // Near [sit]: no --force. No --yes and stdin is no terminal: the Start button confirms.
    let emu = emulate(&[]);
    let robot = robot();
    let cfg = common::fast_control();
    common::pose_emulated(&emu.port, robot.path(), &common::shipped_control().sit);
    let cfgp = cfg.path().to_str().unwrap();
    let (child, err, seen) =
        spawn_until(&["--port", &emu.port, "--config", cfgp], &robot, "standing: press the Start button");
    assert!(seen.contains("start: the present pose is near [sit]"), "{seen}");
    std::thread::sleep(std::time::Duration::from_millis(500));
    kill(&child, "INT");
    let (status, so, se) = finish(child, err, seen);
    assert_eq!(status.code(), Some(130), "{so}\n{se}");
    assert_eq!(value(&so, "ended_by"), "stop requested");
    assert_eq!(value(&so, "confirmed_s"), "none");
    assert_ne!(value(&so, "sat_s"), "none");
    assert!(se.contains("stopped: interrupted: SIGINT arrived"), "{se}");
    assert_torque_off(&emu.port, &robot);
}

/// A run walking from [sit] with `--yes`, stopped by `sig` once walking: the gait fades out,
/// the robot sits, the torque goes off on every servo, exit status 130.
fn a_signal_while_walking_sits_down(sig: &str) {
    let emu = emulate(&[]);
    let robot = robot();
    let cfg = common::fast_control();
    common::pose_emulated(&emu.port, robot.path(), &common::shipped_control().sit);
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("run.csv");
    let args = ["--port", &emu.port, "--config", cfg.path().to_str().unwrap(), "--yes", "--log", log.to_str().unwrap()];
    let (child, err, seen) = spawn_until(&args, &robot, "walking (started by yes)");
    std::thread::sleep(std::time::Duration::from_millis(300));
    kill(&child, sig);
    let (status, so, se) = finish(child, err, seen);
    assert_eq!(status.code(), Some(130), "{sig}\n{so}\n{se}");
    assert!(se.contains(&format!("SIG{sig} arrived")) && se.contains("sitting down"), "{se}");
    assert!(!se.contains("panicked"), "{se}");
    assert_eq!(value(&so, "ended_by"), "stop requested");
    assert!(
        value(&so, "stop_sequence").contains("gait faded out") && value(&so, "stop_sequence").contains("sat at"),
        "{so}"
    );
    assert_sat(&log);
    assert_torque_off(&emu.port, &robot);
}

#[test]
fn sighup_while_walking_sits_down_and_torques_off() {
    a_signal_while_walking_sits_down("HUP");
}

#[test]
fn sigquit_while_walking_sits_down_and_torques_off() {
    a_signal_while_walking_sits_down("QUIT");
}

#[test]
fn sigterm_while_walking_sits_down_and_torques_off() {
    a_signal_while_walking_sits_down("TERM");
}

#[test]
fn ctrl_z_while_walking_sits_down_instead_of_suspending() {
    a_signal_while_walking_sits_down("TSTP");
}

#[test]
fn a_closed_stdout_sits_down_and_torques_off_without_panicking() {
    let emu = emulate(&[]);
    let robot = robot();
    let cfg = common::fast_control();
    common::pose_emulated(&emu.port, robot.path(), &common::shipped_control().sit);
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("run.csv");
    let args = ["--port", &emu.port, "--config", cfg.path().to_str().unwrap(), "--yes", "--log", log.to_str().unwrap()];
    let (mut child, err, seen) = spawn_until(&args, &robot, "walking (started by yes)");
    drop(child.stdout.take());
    let (status, _, se) = finish(child, err, seen);
    assert_eq!(status.code(), Some(130), "{se}");
    assert!(se.contains("interrupted: stdout was closed") && se.contains("sitting down"), "{se}");
    assert!(se.contains("stdout is closed, so the summary was not printed"), "{se}");
    assert!(!se.contains("panicked"), "{se}");
    let summary = std::fs::read_to_string(dir.path().join("run.summary.txt")).unwrap();
    assert_eq!(value(&summary, "ended_by"), "stop requested");
    assert_ne!(value(&summary, "sat_s"), "none");
    assert_sat(&log);
    assert_torque_off(&emu.port, &robot);
}

#[test]
fn dry_run_leaves_the_torque_off_and_reports_the_limits() {
    let emu = emulate(&[]);
    let robot = robot();
    let (out, so, se) = run(&emu.port, &robot, &["--dry-run", "--duration", "3"]);
    assert_eq!(out.status.code(), Some(0), "{so}\n{se}");
    assert!(se.contains("running: dry run on 20 Dynamixel servos") && se.contains("further than"), "{se}");
    assert_eq!(value(&so, "dry_run"), "true (torque stayed off; nothing was sent)");
    assert_eq!(value(&so, "confirmed_s"), "2.000 by dry_run");
    let shoulder = value(&so, "dry_run joint r_sho_roll");
    assert!(shoulder.contains("first_step_rad 0.0000") && shoulder.ends_with("from_stand_rad 1.2000"), "{shoulder}");
    assert!(value(&so, "dry_run largest_first_step_rad").starts_with("0.0000"), "{so}");
    assert_torque_off(&emu.port, &robot);
    // Nothing moved: servo 3 (r_sho_roll) is still at the centre tick.
    let p = Command::new(BIN).args(["bus", "read", "3", "132", "--port", &emu.port]).output().unwrap();
    let ticks: i64 = String::from_utf8_lossy(&p.stdout).trim().parse().unwrap();
    assert!((ticks - 2048).abs() <= 1, "present position {ticks}");
}

#[test]
fn a_start_far_from_both_poses_is_refused_with_the_joints() {
    let emu = emulate(&[]);
    let robot = robot();
    let (out, so, se) = run(&emu.port, &robot, &["--yes", "--duration", "5"]);
    assert_eq!(out.status.code(), Some(1), "{so}\n{se}");
    assert!(se.contains("refusing to start") && se.contains("startup.max_start_error_rad"), "{se}");
    assert!(se.contains("[stand]: r_sho_roll 1.20 rad") && se.contains("[sit]:") && se.contains("--force"), "{se}");
    assert!(!se.contains("running:"), "{se}");
    assert_torque_off(&emu.port, &robot);
}

#[test]
fn a_start_nothing_can_confirm_is_refused() {
    let emu = emulate(&["--no-opencr"]);
    let robot = robot_with(&[("present = true", "present = false")]);
    common::pose_emulated(&emu.port, robot.path(), &common::shipped_control().sit);
    let (out, so, se) = run(&emu.port, &robot, &["--duration", "5"]);
    assert_eq!(out.status.code(), Some(1), "{so}\n{se}");
    assert!(se.contains("nothing can confirm the start") && se.contains("--yes"), "{se}");
    assert_torque_off(&emu.port, &robot);
}

#[test]
fn a_robot_exit_state_that_disagrees_with_safety_shutdown_is_refused() {
    let robot = robot_with(&[("shutdown = \"torque_off\"", "shutdown = \"hold\"")]);
    let (out, so, se) = run("/dev/null", &robot, &["--yes"]);
    assert_eq!(out.status.code(), Some(1), "{so}\n{se}");
    assert!(
        se.contains("safety.shutdown = \"sit_then_torque_off\"") && se.contains("faults.shutdown = \"hold\""),
        "{se}"
    );
}

/// An in-process emulated OP3 (its OpenCR included) whose servos start in `[sit]`.
fn emulator_in_sit(robot: &tempfile::NamedTempFile) -> firmware_bridge::emulator::Emulator {
    let ticks = common::initial_ticks(robot.path(), &common::shipped_control().sit);
    let opts = firmware_bridge::emulator::ChainOptions { initial_ticks: ticks, ..Default::default() };
    firmware_bridge::emulator::Emulator::spawn(opts).unwrap()
}

#[test]
fn the_start_button_starts_the_gait_and_the_mode_button_stops_it() {
    let robot = robot();
    let cfg = common::fast_control();
    let emu = emulator_in_sit(&robot);
    let port = emu.path().to_str().unwrap().to_string();
    let (child, err, mut seen) =
        spawn_until(&["--port", &port, "--config", cfg.path().to_str().unwrap()], &robot, "press the Start button");
    let press = |b: firmware_bridge::sensors::Buttons| emu.chain().opencr_mut().unwrap().set_buttons(b);
    let held = std::time::Duration::from_millis(200);
    press(firmware_bridge::sensors::Buttons { start: true, ..Default::default() });
    std::thread::sleep(held);
    press(Default::default());
    let mut err = err;
    let mut line = String::new();
    while !line.contains("walking") {
        line.clear();
        assert!(err.read_line(&mut line).unwrap() > 0, "{seen}");
        seen.push_str(&line);
    }
    assert!(line.contains("started by start_button"), "{line}");
    press(firmware_bridge::sensors::Buttons { mode: true, ..Default::default() });
    std::thread::sleep(held);
    press(Default::default());
    let (status, so, se) = finish(child, err, seen);
    assert_eq!(status.code(), Some(0), "{so}\n{se}");
    assert_eq!(value(&so, "ended_by"), "mode button");
    assert!(value(&so, "confirmed_s").ends_with("by start_button"), "{so}");
    assert!(se.contains("stopping (mode button)"), "{se}");
    assert_ne!(value(&so, "sat_s"), "none");
    let c = emu.chain();
    assert!((1..=20).all(|id| !c.servo(id).unwrap().torque_on()), "torque off on every servo");
}

#[test]
fn a_fall_goes_straight_to_the_safe_state_and_exits_4() {
    let robot = robot();
    let cfg = common::fast_control();
    let emu = emulator_in_sit(&robot);
    let port = emu.path().to_str().unwrap().to_string();
    let args = ["--port", port.as_str(), "--config", cfg.path().to_str().unwrap(), "--yes"];
    let (child, err, seen) = spawn_until(&args, &robot, "walking (started by yes)");
    // The robot lies on its front: gravity's reaction along the torso's −X.
    let lying =
        firmware_bridge::sensors::BoardReading { accel: [-9.81, 0.0, 0.0], voltage_v: 12.0, ..Default::default() };
    emu.chain().opencr_mut().unwrap().set_reading(&lying);
    let (status, so, se) = finish(child, err, seen);
    assert_eq!(status.code(), Some(4), "{so}\n{se}");
    assert_eq!(value(&so, "ended_by"), "all robots safe");
    assert_ne!(value(&so, "robot 0 fall_tick").split(' ').next(), Some("none"), "{so}");
    assert!(value(&so, "stop_sequence").starts_with("fall at"), "{so}");
    assert_eq!(value(&so, "sat_s"), "none", "no sit after a fall");
    assert!(se.contains("fall: safe state entered at once") && se.contains("the robot fell"), "{se}");
    // safety.on_fall = hold, then the exit: the robot file's shutdown (torque off).
    assert!(value(&so, "bus_mode").starts_with("Holding"), "{so}");
    let c = emu.chain();
    assert!((1..=20).all(|id| !c.servo(id).unwrap().torque_on()));
}

/// Allocations of a lock-step hardware run through every phase (stand-up, walk, fade-out, sit)
/// of `ticks` ticks of duration.
fn hardware_allocations(ticks: u64) -> (usize, synergait::control::RunSummary) {
    use synergait::control::sequence::{Confirmation, Sequence, SequenceConfig, StartGate};
    use synergait::control::telemetry::Telemetry;
    use synergait::control::{BusPlant, ControlLoop, LoopOptions};
    let cfg = common::shipped_control();
    let mut built = synergait::scenario::build::generator(&cfg, None, 1).unwrap();
    let styles = built.styles();
    let mut plant = common::LockStep(BusPlant::new(common::FakeBus::new(&cfg.sit), cfg.control_dt()));
    let mut tel = Telemetry::new(Box::new(std::io::sink()));
    let never = || false;
    let opts = LoopOptions { ticks, paced: false, seed: 3, stand_only: false, stop: &never, styles: &styles };
    let seq = SequenceConfig {
        stand_s: 0.1,
        sit_s: 0.1,
        fade_s: 0.1,
        final_state: cfg.safety.shutdown,
        gate: StartGate::Auto(Confirmation::Yes),
        stand_only: false,
        low_voltage_v: Some(11.0),
        low_voltage_s: 0.1,
        dry_run: false,
    };
    let (tx, _rx) = std::sync::mpsc::sync_channel(64);
    let live = synergait::control::status::LiveStatus::new();
    let before = common::allocations_so_far();
    let mut l = ControlLoop::new(&mut plant, &cfg, &mut built.generator, &opts).unwrap();
    l = l.with_sequence(Sequence::new(seq, None).with_events(tx)).with_telemetry(&mut tel).unwrap();
    // The status line's figures are published every tick too.
    l = l.with_status(&live);
    l.run_to_end().unwrap();
    let s = l.finish().unwrap();
    let n = common::allocations_so_far() - before;
    let last = live.read().expect("the loop published its status");
    assert!(last.phase.is_some() && last.t_s > 0.0 && last.tilt_rad.is_some(), "{last:?}");
    (n, s)
}

#[test]
fn the_hardware_tick_does_not_allocate_in_any_phase() {
    // The stand-up from [sit] takes 0.67 s (83 ticks: a peak speed of half the velocity limit).
    let (short, s) = hardware_allocations(150);
    let (long, l) = hardware_allocations(500);
    for x in [&s, &l] {
        let q = x.hardware.as_ref().unwrap().sequence;
        assert!(q.stood_up_tick.is_some() && q.sat_tick.is_some(), "every phase ran: {q:?}");
    }
    assert!(l.ticks > s.ticks + 300);
    assert_eq!(short, long, "allocations grow with the number of ticks: {short} for 150, {long} for 500");
}
