//! `synergait emulate` and `synergait bus …` end to end: the binary serves an emulated chain on a
//! pty, and the bus commands talk to it through the real serial path.

use std::process::Command;

use synergait_system_tests as common;

use common::{emulate, BIN};

fn bus(port: &str, args: &[&str]) -> (bool, String, String) {
    let out = Command::new(BIN).arg("bus").args(args).args(["--port", port]).output().unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn scan_json_lists_twenty_servos() {
    let emu = emulate(&[]);
    let (ok, out, err) = bus(&emu.port, &["scan", "--json"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let arr = v.as_array().unwrap();
    assert_eq!(arr.len(), 20);
    for (i, d) in arr.iter().enumerate() {
        assert_eq!(d["id"], i as u64 + 1);
        assert_eq!(d["model"], 1020);
        assert!(d["firmware"].is_u64());
    }
}

#[test]
fn read_write_torque_and_pose() {
    let emu = emulate(&[]);
    let (ok, out, err) = bus(&emu.port, &["read", "3", "0"]);
    assert!(ok, "{err}");
    assert_eq!(out.trim(), "1020");
    let (ok, _, err) = bus(&emu.port, &["write", "3", "65", "1"]);
    assert!(ok, "{err}");
    assert_eq!(bus(&emu.port, &["read", "3", "65"]).1.trim(), "1");
    // EEPROM write with torque on is refused with the servo's access error.
    assert!(bus(&emu.port, &["torque", "on"]).0);
    assert_eq!(bus(&emu.port, &["read", "3", "64"]).1.trim(), "1");
    let (ok, _, err) = bus(&emu.port, &["write", "3", "11", "4"]);
    assert!(!ok);
    assert!(err.contains("access error"), "{err}");
    assert!(bus(&emu.port, &["torque", "off"]).0);
    assert_eq!(bus(&emu.port, &["read", "3", "64"]).1.trim(), "0");
    let robot = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/robots/op3-dynamixel.toml");
    let (ok, out, err) = bus(&emu.port, &["pose", "--json", "--robot", robot]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let arr = v.as_array().unwrap();
    assert_eq!(arr.len(), 20);
    assert_eq!(arr[6]["name"], "r_hip_yaw");
    assert_eq!(arr[6]["position_rad"], 0.0);
}

#[test]
fn missing_port_is_a_clear_error() {
    let (ok, _, err) = bus("/dev/does-not-exist", &["scan"]);
    assert!(!ok);
    assert!(err.contains("/dev/does-not-exist"), "{err}");
    // The error first, the ports as a hint after it; no port was opened, so no safe state.
    let line = err.lines().find(|l| l.starts_with("error:")).unwrap_or_else(|| panic!("{err}"));
    assert!(line.starts_with("error: cannot open /dev/does-not-exist"), "{err}");
    assert!(!err.contains("safe state"), "{err}");
    assert!(err.contains("serial ports"), "{err}");
}

fn robot_file() -> String {
    common::root().join("config/robots/op3-dynamixel.toml").display().to_string()
}

#[test]
fn scan_retries_lost_replies_reports_them_and_fails_when_servos_are_missing() {
    let emu = emulate(&["--drop", "0.5", "--corrupt", "0.1", "--no-opencr", "--seed", "3"]);
    let r = robot_file();
    let (ok, out, err) = bus(&emu.port, &["scan", "--robot", &r]);
    assert!(ok, "every servo found by the retried pings: {out}\n{err}");
    let rows = out.lines().filter(|l| l.split_whitespace().nth(1) == Some("1020")).count();
    assert_eq!(rows, 20, "{out}");
    let line = out.lines().find(|l| l.starts_with("replies: ")).unwrap_or_else(|| panic!("{out}"));
    let missed: u32 = line.split_whitespace().nth(1).unwrap().parse().unwrap();
    assert!(missed > 0 && line.contains("corrupt") && line.contains("found by a retried ping"), "{line}");
    // One more ID expected than the chain has: listed, then a failure naming it.
    let (ok, out, err) = bus(&emu.port, &["scan", "--expect", "1-21", "--json"]);
    assert!(!ok, "{out}");
    assert_eq!(serde_json::from_str::<serde_json::Value>(out.trim()).unwrap().as_array().unwrap().len(), 20);
    assert!(err.contains("expected servos 1-21 (--expect), missing 21") && err.contains("replies: "), "{err}");
    // A servo the robot config does not have is a mismatch too.
    let (ok, _, err) = bus(&emu.port, &["scan", "--expect", "1-19"]);
    assert!(!ok && err.contains("unexpected 20"), "{err}");
    let (ok, out, err) = bus(&emu.port, &["scan", "--expect", "any"]);
    assert!(ok, "{out}\n{err}");
    let (ok, _, err) = bus(&emu.port, &["scan", "--expect", "1-x"]);
    assert!(!ok && err.contains("--expect") && err.contains("1,3,5-7"), "{err}");
}

#[test]
fn a_control_rate_the_bus_watchdog_would_trip_on_is_refused_before_the_bus_opens() {
    let out = Command::new(BIN)
        .current_dir(common::root())
        .args(["run", "--port", "/dev/does-not-exist", "--rate", "15", "--yes", "--duration", "1"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("bus.bus_watchdog_s")
            && err.contains("15.00 Hz")
            && err.contains("Bus Watchdog of 0.1 s")
            && err.contains("at least 20.00 Hz"),
        "{err}"
    );
    assert!(!err.contains("cannot open"), "refused before the port: {err}");
}

#[test]
fn budget_table_covers_one_to_four_mbps() {
    let out = Command::new(BIN).args(["bus", "budget"]).output().unwrap();
    let s = String::from_utf8_lossy(&out.stdout);
    for r in ["1 Mbps", "2 Mbps", "3 Mbps", "4 Mbps"] {
        assert!(s.contains(r), "{s}");
    }
}

/// The OP3 config with a generous reply margin: the emulator is another process on a shared
/// 2-core machine, so its replies can be late by more than the 2 ms a real bus gets.
fn robot() -> tempfile::NamedTempFile {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../config/robots/op3-dynamixel.toml")).unwrap();
    let text = text
        .replace("reply_margin_s = 0.002", "reply_margin_s = 0.05")
        .replace("silent_cycles = 3", "silent_cycles = 10");
    assert!(text.contains("reply_margin_s = 0.05"));
    let mut f = tempfile::NamedTempFile::new().unwrap();
    std::io::Write::write_all(&mut f, text.as_bytes()).unwrap();
    f
}

#[test]
fn run_holds_then_shuts_down_with_torque_off() {
    let emu = emulate(&[]);
    let robot = robot();
    let out = Command::new(BIN)
        .args(["bus", "run", "--duration", "0.3", "--port", &emu.port, "--robot"])
        .arg(robot.path())
        .output()
        .unwrap();
    let (so, se) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{so}\n{se}");
    assert!(se.contains("running: 20 servos"), "{se}");
    assert!(so.contains("ended_by time limit") && so.contains("fast_sync_read true"), "{so}");
    let cycles: u64 = so.split_whitespace().nth(1).unwrap().parse().unwrap();
    assert!(cycles > 0);
    // The configured shutdown (torque_off) ran.
    assert_eq!(bus(&emu.port, &["read", "1", "64"]).1.trim(), "0");
}

#[test]
fn ctrl_c_runs_the_configured_shutdown() {
    let emu = emulate(&[]);
    let robot = robot();
    let (child, _stderr) =
        common::spawn_until_running(&["bus", "run", "--port", &emu.port, "--robot"], &[robot.path().as_os_str()]);
    // (No second client on the pty while `bus run` owns it: replies would be stolen.)
    let ok = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(ok.success());
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("ended_by Ctrl-C"));
    assert_eq!(bus_torque(&emu.port), "0");
}

fn bus_torque(port: &str) -> String {
    bus(port, &["read", "20", "64"]).1.trim().to_string()
}

#[test]
fn run_reports_a_servo_fault_and_fails() {
    // Servo 9 overloads 0.3 s into the emulation: the OP3 policy is torque_off.
    let emu = emulate(&["--hw-error", "9@0.3:overload"]);
    let robot = robot();
    let out = Command::new(BIN)
        .args(["bus", "run", "--duration", "5", "--port", &emu.port, "--robot"])
        .arg(robot.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let se = String::from_utf8_lossy(&out.stderr);
    assert!(se.contains("servo 9") && se.contains("overload"), "{se}");
    assert_eq!(bus(&emu.port, &["read", "1", "64"]).1.trim(), "0");
}

/// `synergait run` with its stdin on a pseudo-terminal and no `--yes`: it stands up, then waits
/// (no walking phase) until Enter is typed on that terminal, then walks.
#[test]
fn run_on_a_terminal_waits_for_enter_before_the_gait() {
    use std::io::{BufRead, BufReader, Write};
    use std::time::{Duration, Instant};
    let _turn = common::real_time_turn();
    let emu = emulate(&[]);
    let robot = robot();
    common::pose_emulated(&emu.port, robot.path(), &common::shipped_control().sit);
    let cfg = common::fast_control();
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("run.csv");
    let (master, slave, tty) = firmware_bridge::emulator::pty::terminal_pair().unwrap();
    let mut child = Command::new(BIN)
        .args(["run", "--port", &emu.port, "--duration", "7", "--json", "--config"])
        .arg(cfg.path())
        .arg("--log")
        .arg(&log)
        .arg("--robot")
        .arg(robot.path())
        .stdin(std::process::Stdio::from(slave))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let err = child.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(err).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let mut seen = Vec::new();
    let until = |rx: &std::sync::mpsc::Receiver<String>, seen: &mut Vec<String>, marker: &str, within: Duration| {
        let end = Instant::now() + within;
        while let Ok(l) = rx.recv_timeout(end.saturating_duration_since(Instant::now())) {
            seen.push(l.clone());
            if l.contains(marker) {
                return true;
            }
        }
        false
    };
    let waiting = "standing: press Enter (or the Start button) to walk";
    assert!(
        until(&rx, &mut seen, waiting, Duration::from_secs(20)),
        "no wait for Enter on {}:\n{seen:#?}",
        tty.display()
    );
    assert!(seen.iter().any(|l| l.contains("then wait for Enter or the Start button")), "{seen:#?}");
    // It waits: nothing about walking for 1.5 s.
    assert!(!until(&rx, &mut seen, "walking", Duration::from_millis(1500)), "walked without Enter:\n{seen:#?}");
    let mut term = std::fs::File::from(master);
    term.write_all(b"\n").unwrap();
    assert!(until(&rx, &mut seen, "walking (started by enter)", Duration::from_secs(2)), "{seen:#?}");
    let out = child.wait_with_output().unwrap();
    reader.join().unwrap();
    drop(term);
    let so = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{so}\n{seen:#?}");
    let v: serde_json::Value = serde_json::from_str(so.lines().find(|l| l.starts_with('{')).unwrap()).unwrap();
    let q = &v["sequence"];
    let (stood, confirmed) = (q["stood_up_s"].as_f64().unwrap(), q["confirmed_s"].as_f64().unwrap());
    println!("stood up at {stood:.3} s, Enter confirmed at {confirmed:.3} s: {q}");
    assert_eq!(q["confirmed_by"], "enter", "{q}");
    assert!(confirmed - stood >= 1.4, "it waited at least the 1.5 s before Enter: {q}");
    // Telemetry: ready (standing) until the confirmation, no walking before it, walking after.
    let text = std::fs::read_to_string(&log).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let (t_col, mode_col) = (0, header.iter().position(|h| *h == "mode").unwrap());
    assert_eq!(header[t_col], "t");
    let rows: Vec<(f64, String)> = lines
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            (c[t_col].parse().unwrap(), c[mode_col].to_string())
        })
        .collect();
    let first_walk = rows.iter().find(|r| r.1 == "walk").map(|r| r.0).expect("walking rows");
    assert!(first_walk >= confirmed - 1e-9, "walk at {first_walk} s, confirmed at {confirmed} s");
    let ready = rows.iter().filter(|r| r.1 == "ready").count() as f64 * 0.008;
    assert!(ready >= 1.4, "ready (waiting) for {ready} s");
    assert!(rows.iter().filter(|r| r.0 < confirmed - 1e-9).all(|r| r.1 != "walk"), "no walking before Enter");
}

// The CAN path of `synergait run` (`--robot config/robots/mit-can-example.toml`) through its
// transport seam (`Runner::open_bus_with`, `robot::open_can_on`): the MIT-mode backend on the
// in-memory bus of emulated actuators. The real SocketCAN socket needs a CAN or vcan interface:
// `firmware-bridge/tests/can_mit.rs` says NOT RUN where there is none, as here.

mod can {
    use std::path::PathBuf;
    use std::sync::{Arc, Mutex};
    use std::time::Instant;

    use firmware_bridge::can::config::CanRobotConfig;
    use firmware_bridge::can::mit;
    use firmware_bridge::can::transport::{CanTransport, EmulatedActuator, Frame, MemoryBus};
    use firmware_bridge::robot::{self, OpenError, OpenedBus, RobotBackendConfig};
    use synergait::scenario::{BusTarget, Runner, Scenario};
    use synergait_system_tests as common;

    const ROBOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/robots/mit-can-example.toml");

    /// The in-memory bus, shared with the test after the run has taken the bus.
    #[derive(Clone)]
    struct Shared(Arc<Mutex<MemoryBus>>);

    impl CanTransport for Shared {
        fn send(&mut self, frame: &Frame) -> std::io::Result<()> {
            self.0.lock().unwrap().send(frame)
        }
        fn recv(&mut self, deadline: Instant) -> std::io::Result<Option<Frame>> {
            self.0.lock().unwrap().recv(deadline)
        }
    }

    /// Emulated actuators of the example robot with the joints at `joints` (rad, joint frame,
    /// actuator order), one control period of motion per command.
    fn actuators(joints: &[f64]) -> Shared {
        let c = CanRobotConfig::load(ROBOT).unwrap();
        let acts = c
            .actuator
            .iter()
            .enumerate()
            .map(|(i, a)| EmulatedActuator::new(a.id, c.ranges(i), a.direction * joints[i] + a.zero_offset))
            .collect();
        Shared(Arc::new(Mutex::new(MemoryBus::new(acts, 0.008))))
    }

    /// The shipped control config for the example robot's six joints (its `[[joints]]` reduced to
    /// them; short fade and sit), paths absolute, in a temporary file.
    fn control() -> tempfile::NamedTempFile {
        let dir = common::root().join("config/control");
        let text = std::fs::read_to_string(dir.join("default.toml")).unwrap();
        let mut t: toml::Table = toml::from_str(&text).unwrap();
        let names = RobotBackendConfig::load(ROBOT).unwrap().joint_names();
        let joints = t["joints"].as_array().unwrap().clone();
        let kept: Vec<toml::Value> =
            joints.into_iter().filter(|j| names.iter().any(|n| j["robot"].as_str() == Some(n))).collect();
        assert_eq!(kept.len(), 6);
        t.insert("joints".into(), kept.into());
        for key in ["model", "cpg", "scene"] {
            let rel = t[key].as_str().unwrap().to_string();
            t.insert(key.into(), dir.join(rel).display().to_string().into());
        }
        t.insert("robot".into(), ROBOT.into());
        // Six actuators, no OP3 legs: no leg odometry.
        t["odometry"].as_table_mut().unwrap().insert("source".into(), "ground_truth".into());
        let startup = t["startup"].as_table_mut().unwrap();
        startup.insert("gait_fade_s".into(), 0.5.into());
        startup.insert("sit_s".into(), 2.0.into());
        let mut f = tempfile::NamedTempFile::with_suffix(".toml").unwrap();
        std::io::Write::write_all(&mut f, toml::to_string(&t).unwrap().as_bytes()).unwrap();
        f
    }

    fn pose(table: &str) -> Vec<f64> {
        let c = common::shipped_control();
        let map = if table == "sit" { &c.sit } else { &c.stand };
        RobotBackendConfig::load(ROBOT).unwrap().joint_names().iter().map(|n| map[n]).collect()
    }

    fn target(cfg: &tempfile::NamedTempFile) -> (Scenario, BusTarget) {
        let s =
            Scenario { control: Some(cfg.path().to_path_buf()), duration_s: 2.5, stand: true, ..Scenario::default() };
        let t = BusTarget { robot: Some(PathBuf::from(ROBOT)), port: Some("memory0".into()), ..BusTarget::default() };
        (s, t)
    }

    fn opener(bus: &Shared) -> impl FnMut(RobotBackendConfig, &str) -> Result<OpenedBus, OpenError> + '_ {
        move |r, port| match r {
            RobotBackendConfig::Can(c) => robot::open_can_on(c, bus.clone(), port),
            RobotBackendConfig::Dynamixel(_) => panic!("the CAN robot file loads as CAN"),
        }
    }

    fn motor_mode(bus: &Shared) -> Vec<bool> {
        bus.0.lock().unwrap().actuators.iter().map(|a| a.enabled).collect()
    }

    #[test]
    fn a_can_robot_far_from_sit_and_stand_is_refused_and_leaves_motor_mode() {
        let cfg = control();
        let (s, t) = target(&cfg);
        let mut far = pose("sit");
        far[1] = -0.1; // r_knee almost straight: far from both
        let bus = actuators(&far);
        let e = Runner::new(&s).open_bus_with(&t, &mut opener(&bus)).unwrap_err().to_string();
        assert!(e.contains("refusing to start") && e.contains("startup.max_start_error_rad"), "{e}");
        assert!(e.contains("r_knee") && e.contains("[sit]") && e.contains("[stand]") && e.contains("--force"), "{e}");
        // It was started to read the pose (holding it), and the refusal's drop ran can.shutdown.
        let m = bus.0.lock().unwrap();
        assert_eq!(m.sent.iter().filter(|f| f.data == mit::ENTER_MOTOR_MODE).count(), 6);
        assert_eq!(m.sent.iter().filter(|f| f.data == mit::EXIT_MOTOR_MODE).count(), 6);
        assert!(m.actuators.iter().all(|a| !a.enabled));
        // With --force it starts (a warning names the joint).
        drop(m);
        let bus = actuators(&far);
        let forced = BusTarget { force: true, ..t };
        let runner = Runner::new(&s);
        let session = runner.open_bus_with(&forced, &mut opener(&bus)).unwrap();
        assert!(session.messages().iter().any(|l| l.starts_with("warning: --force") && l.contains("r_knee")));
        assert!(motor_mode(&bus).iter().all(|&m| m));
    }

    #[test]
    fn a_dry_run_on_a_can_robot_is_refused_before_the_bus_is_touched() {
        let cfg = control();
        let (s, t) = target(&cfg);
        let bus = actuators(&pose("sit"));
        let dry = BusTarget { dry_run: true, ..t };
        let mut called = false;
        let mut open = |r: RobotBackendConfig, p: &str| {
            called = true;
            opener(&bus)(r, p)
        };
        let e = Runner::new(&s).open_bus_with(&dry, &mut open).unwrap_err().to_string();
        assert!(e.contains("--dry-run") && e.contains("mit-can-example.toml") && e.contains("Dynamixel"), "{e}");
        assert!(!called, "nothing was opened");
        assert!(bus.0.lock().unwrap().sent.is_empty(), "no frame was sent");
    }

    #[test]
    fn a_can_robot_in_its_sit_pose_stands_up_holds_and_sits_down() {
        let _turn = common::real_time_turn();
        let cfg = control();
        let (s, t) = target(&cfg);
        let bus = actuators(&pose("sit"));
        let runner = Runner::new(&s);
        let session = runner.open_bus_with(&t, &mut opener(&bus)).unwrap();
        let m = session.messages().join("\n");
        assert!(m.contains("start: the present pose is near [sit]"), "{m}");
        assert!(m.contains("6 MIT-mode CAN actuators on memory0"), "{m}");
        let mut lines = Vec::new();
        let r = session.run(None, |l: &str| lines.push(l.to_string())).unwrap();
        let v = r.to_json();
        println!("{v}\n{lines:#?}");
        assert_eq!(v["ended_by"], "duration", "{v}");
        let q = &v["sequence"];
        assert!(q["stood_up_s"].as_f64().unwrap() >= 2.0, "a minimum-jerk stand-up of at least 2 s: {q}");
        assert!(q["sat_s"].is_f64(), "it sat down at the end: {q}");
        assert!(v["safe_state_failures"].as_array().unwrap().is_empty(), "{v}");
        // It ended in [sit] and, the session dropped, out of motor mode (can.shutdown = torque_off).
        let c = CanRobotConfig::load(ROBOT).unwrap();
        let m = bus.0.lock().unwrap();
        for ((a, cfg), q) in m.actuators.iter().zip(&c.actuator).zip(pose("sit")) {
            let joint = cfg.direction * (a.p - cfg.zero_offset);
            assert!((joint - q).abs() < 0.05, "{}: {joint} rad, sit {q}", cfg.name);
            assert!(!a.enabled, "{} left motor mode", cfg.name);
        }
    }
}
