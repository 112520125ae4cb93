//! The hardware-in-the-loop twin (`synergait emulate --physics`, `synergait::scenario::twin`):
//! the emulated servos and OpenCR backed by the MuJoCo OP3. Through the binary: a scan, goals
//! written with `synergait bus`, a toppling push reported as a fall, and `synergait run` walking
//! the simulated robot with real timing (compared with `synergait sim`). In-process, lock-step
//! (`Twin::step`) over the real pty: the library's Dynamixel backend drives every joint, torque
//! off makes the robot limp, and the OpenCR's decoded gyro and accelerometer turn with the
//! torso.

use std::process::Command;
use std::time::Duration;

use firmware_bridge::dynamixel::control_table::addr;
use firmware_bridge::dynamixel::DynamixelBus;
use firmware_bridge::opencr::{self, CycleBlock};
use firmware_bridge::sensors::{rotate, BoardReading};
use firmware_bridge::tools;
use firmware_bridge::{JointCommand, JointState, RobotConfig, ServoBus};
use synergait::control::StopReason;
use synergait::scenario::sim::PushSpec;
use synergait::scenario::twin::{SafeKind, Twin, TwinOptions};
use synergait_sim::perturb::PushDirection;
use synergait_system_tests as common;

use common::BIN;

const ROBOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/robots/op3-dynamixel.toml");

fn bus(port: &str, args: &[&str]) -> String {
    let out = Command::new(BIN).arg("bus").args(args).args(["--port", port]).output().unwrap();
    let (so, se) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "bus {args:?}: {so}\n{se}");
    so.trim().to_string()
}

fn read(port: &str, id: u8, address: u16) -> i64 {
    bus(port, &["read", &id.to_string(), &address.to_string()]).parse().unwrap()
}

/// Switch the servos' supply on through the OpenCR (register 24 = 1), as the host must.
fn power_on(port: &str) {
    bus(port, &["write", "200", "24", "1", "--len", "1"]);
}

fn json(text: &str) -> serde_json::Value {
    let line = text.lines().rev().find(|l| l.starts_with('{')).unwrap_or_else(|| panic!("no JSON in\n{text}"));
    serde_json::from_str(line).unwrap()
}

/// The OP3 robot file with a generous reply margin (the twin is another process on a shared
/// machine; see control_run.rs).
fn robot_file() -> tempfile::NamedTempFile {
    let text = std::fs::read_to_string(ROBOT).unwrap();
    let text = text
        .replace("reply_margin_s = 0.002", "reply_margin_s = 0.05")
        .replace("silent_cycles = 3", "silent_cycles = 10");
    let mut f = tempfile::NamedTempFile::new().unwrap();
    std::io::Write::write_all(&mut f, text.as_bytes()).unwrap();
    f
}

#[test]
fn scan_finds_the_twenty_servos_once_the_opencr_powers_them() {
    let _turn = common::real_time_turn();
    let mut twin = common::twin(&["--duration", "30"]);
    let port = twin.port.clone();
    let scan = |extra: &[&str]| -> Vec<u64> {
        let args = [&["scan", "--json"], extra].concat();
        let v: serde_json::Value = serde_json::from_str(&bus(&port, &args)).unwrap();
        v.as_array()
            .unwrap()
            .iter()
            .inspect(|d| assert_eq!(d["model"], 1020, "{d}"))
            .map(|d| d["id"].as_u64().unwrap())
            .collect()
    };
    assert!(scan(&["--no-power-on", "--expect", "any"]).is_empty(), "unpowered servos answer nothing");
    assert_eq!(read(&port, 200, 0), i64::from(opencr::MODEL_NUMBER), "the OpenCR answers at once");
    assert_eq!(read(&port, 200, opencr::addr::DXL_POWER), 0, "servo power is off at boot");
    // `bus scan` switches servo power on through the OpenCR first (register 24).
    assert_eq!(scan(&[]), (1..=20).collect::<Vec<u64>>());
    assert_eq!(read(&port, 200, opencr::addr::DXL_POWER), 1);
    let text = bus(&port, &["scan"]);
    assert!(text.contains("OpenCR at ID 200 (model 29696") && text.contains("servo power on, 12.0 V"), "{text}");
    assert!(text.contains("0.00, +9.81] m/s² (torso frame)"), "held upright, at rest: {text}");
    let text = twin.finish();
    assert!(text.contains("ticks 0"), "no torque, no physics:\n{text}");
}

#[test]
fn a_goal_written_with_bus_write_moves_the_simulated_joint() {
    let _turn = common::real_time_turn();
    let mut twin = common::twin(&["--json", "--duration", "60"]);
    let port = twin.port.clone();
    power_on(&port);
    bus(&port, &["torque", "on"]);
    std::thread::sleep(Duration::from_millis(300));
    // head_pan (ID 19): turning the head does not upset the robot (it starts in the config's
    // [sit] pose, as the real one does).
    let knee0 = read(&port, 13, addr::PRESENT_POSITION);
    let p0 = read(&port, 19, addr::PRESENT_POSITION);
    let goal = p0 + 300;
    bus(&port, &["write", "19", "116", &goal.to_string()]);
    std::thread::sleep(Duration::from_millis(1000));
    let p1 = read(&port, 19, addr::PRESENT_POSITION);
    let v1 = read(&port, 19, addr::PRESENT_VELOCITY);
    println!("head_pan: present {p0} → goal {goal} → present {p1} ticks, velocity {v1} units");
    assert!((p1 - goal).abs() <= 15, "present {p1} follows the goal {goal} (from {p0})");
    assert!(v1.abs() <= 5, "settled: {v1}");
    // The rest of the robot held its pose: the knee (ID 13) is where it started.
    let ticks = firmware_bridge::dynamixel::control_table::ticks_to_rad;
    let (k0, k1) = (ticks(knee0 as i32), ticks(read(&port, 13, addr::PRESENT_POSITION) as i32));
    assert!(k0 < -0.5, "r_knee starts bent: {k0} rad");
    assert!((k1 - k0).abs() < 0.05, "r_knee {k1} rad, started at {k0} rad");
    let v = json(&twin.finish());
    assert!(v["ticks"].as_u64().unwrap() > 100, "{v}");
    assert_eq!(v["falls"], 0, "{v}");
    assert!(v["loop"]["overruns"].is_u64(), "{v}");
}

/// A twin of the shipped config, its servos powered through the pty (lock-step from here on).
/// Lock-step twin ticks (one physics step each) in `seconds` of simulated time.
fn steps(twin: &Twin, seconds: f64) -> usize {
    (seconds / twin.world().control_dt()).round() as usize
}

fn powered_twin(push: Option<PushSpec>) -> (Twin, firmware_bridge::dynamixel::fast_sync_read::Link) {
    let twin = Twin::new(TwinOptions { push, ..TwinOptions::default() }).unwrap();
    let mut link = tools::open_raw(&twin.port().display().to_string(), 2_000_000).unwrap();
    assert_eq!(tools::write_register(&mut link, opencr::ID, opencr::addr::DXL_POWER, &[1]).unwrap(), 0);
    (twin, link)
}

/// A powered twin whose servos were all switched on, then stepped `seconds` (standing).
fn standing_twin(seconds: f64) -> (Twin, firmware_bridge::dynamixel::fast_sync_read::Link) {
    let (mut twin, mut link) = powered_twin(None);
    tools::torque_all(&mut link, true).unwrap();
    twin.settle();
    for _ in 0..steps(&twin, seconds) {
        twin.step().unwrap();
    }
    (twin, link)
}

fn board(link: &mut firmware_bridge::dynamixel::fast_sync_read::Link) -> (CycleBlock, BoardReading) {
    let (bytes, err) = tools::read_register(link, opencr::ID, opencr::CYCLE_READ_ADDR, opencr::CYCLE_READ_LEN).unwrap();
    assert_eq!(err, 0);
    let raw = CycleBlock::parse(&bytes).unwrap();
    (raw, raw.decode())
}

#[test]
fn the_dynamixel_backend_drives_every_simulated_joint() {
    let (mut twin, link) = powered_twin(None);
    drop(link);
    let mut cfg = RobotConfig::load(ROBOT).unwrap();
    cfg.bus.reply_margin_s = 0.05;
    cfg.faults.silent_cycles = 10;
    let names: Vec<String> = cfg.joint.iter().map(|j| j.name.clone()).collect();
    let mut dxl = DynamixelBus::open_port(cfg, &twin.port().display().to_string()).unwrap();
    dxl.start().unwrap();
    let mut out = vec![JointState::default(); names.len()];
    dxl.read_states(&mut out).unwrap();
    // The present pose read over the bus is the simulated standing pose.
    let sim_names = twin.world().joint_names(0).unwrap().to_vec();
    for (i, n) in names.iter().enumerate() {
        let k = sim_names.iter().position(|s| s == n).unwrap();
        let sim = twin.joint_states()[k].position;
        assert!((out[i].position - sim).abs() < 0.003, "{n}: bus {} vs sim {sim}", out[i].position);
    }
    // Arms and head to new angles (the legs hold), through the start-up ramp (2 s).
    let moves = [("r_sho_pitch", 0.4), ("l_sho_pitch", -0.4), ("r_el", 0.5), ("head_pan", -0.5), ("head_tilt", 0.2)];
    let start: Vec<f64> = out.iter().map(|s| s.position).collect();
    let mut targets: Vec<JointCommand> = start.iter().map(|&q| JointCommand { position: q }).collect();
    for (n, q) in moves {
        targets[names.iter().position(|x| x == n).unwrap()].position = q;
    }
    for _ in 0..steps(&twin, 3.2) {
        dxl.write_targets(&targets).unwrap();
        twin.step().unwrap();
        dxl.read_states(&mut out).unwrap();
    }
    for (n, q) in moves {
        let i = names.iter().position(|x| x == n).unwrap();
        let k = sim_names.iter().position(|s| s == n).unwrap();
        let sim = twin.joint_states()[k].position;
        assert!((sim - q).abs() < 0.03, "{n}: simulated {sim} rad, goal {q}");
        assert!((out[i].position - sim).abs() < 0.003, "{n}: present {} vs simulated {sim}", out[i].position);
    }
    let r = twin.report(StopReason::Duration);
    assert_eq!(r.summary.ticks, steps(&twin, 3.2) as u64);
    assert_eq!(r.summary.robots[0].fall_tick, None, "the robot stood: {}", r.summary);
}

#[test]
fn torque_off_makes_the_robot_limp() {
    let (mut twin, mut link) = standing_twin(1.0);
    assert!(twin.running());
    let h0 = twin.world().base_state(0).unwrap().height();
    let knee = twin.world().joint_names(0).unwrap().iter().position(|n| n == "r_knee").unwrap();
    let k0 = twin.joint_states()[knee].position;
    tools::torque_all(&mut link, false).unwrap();
    twin.settle();
    for _ in 0..steps(&twin, 2.0) {
        twin.step().unwrap();
    }
    let h1 = twin.world().base_state(0).unwrap().height();
    let k1 = twin.joint_states()[knee].position;
    let r = twin.report(StopReason::Duration);
    println!(
        "torque off: torso {h0:.3} → {h1:.3} m, r_knee {k0:.3} → {k1:.3} rad, fall tick {:?}",
        r.summary.robots[0].fall_tick
    );
    assert!(h1 < h0 - 0.05, "the torso sank: {h0} → {h1}");
    assert!((k1 - k0).abs() > 0.2, "the knee gave way: {k0} → {k1}");
}

#[test]
fn the_opencr_reports_gravity_and_pitches_forward_with_the_torso() {
    // A strong push forward (+X, the robot's heading at the start) topples the stiff robot onto
    // its face.
    let push = PushSpec { at_s: 0.5, impulse_ns: 3.0, direction: PushDirection::World([1.0, 0.0]), window_s: 0.1 };
    let (mut twin, mut link) = powered_twin(Some(push));
    // Standing, held before the physics starts: 1 g up, no rotation, the supply voltage.
    let (raw, b) = board(&mut link);
    println!("upright: raw {raw:?}, decoded {b:?}");
    assert!((b.accel[2] - opencr::G).abs() < 0.3 && b.accel[0].abs() < 0.3 && b.accel[1].abs() < 0.3, "{b:?}");
    assert!(b.gyro.iter().all(|g| g.abs() < 0.01), "{b:?}");
    assert!((b.voltage_v - 12.0).abs() < 1e-9);
    tools::torque_all(&mut link, true).unwrap();
    twin.settle();
    let mut max_pitch_rate = 0.0f64;
    for _ in 0..steps(&twin, 3.0) {
        twin.step().unwrap();
        let (_, b) = board(&mut link);
        max_pitch_rate = max_pitch_rate.max(b.gyro[1]);
    }
    let base = twin.world().base_state(0).unwrap();
    let nose = rotate(&base.quat, &[1.0, 0.0, 0.0]);
    let (raw, b) = board(&mut link);
    let pitch = (-b.accel[0]).atan2(b.accel[2]);
    println!("after the push: torso X axis {nose:?}; raw {raw:?}; decoded {b:?}; pitch {pitch:.3} rad; peak pitch rate {max_pitch_rate:.2} rad/s");
    assert!(nose[2] < -0.7, "ground truth: the torso pitched forward, nose down: {nose:?}");
    assert!(pitch > 0.8, "the decoded accelerometer pitches forward too: {pitch} rad ({b:?})");
    assert!(raw.accel[0] > 10000, "board frame: X points backward, so up along it reads +: {raw:?}");
    assert!(max_pitch_rate > 1.0, "pitching forward is +Y rotation in the torso frame: {max_pitch_rate} rad/s");
    let g = b.accel.iter().map(|a| a * a).sum::<f64>().sqrt();
    assert!((g - opencr::G).abs() < 0.5, "at rest on the floor: |a| = {g} m/s²");
    let r = twin.report(StopReason::Duration);
    assert!(r.summary.robots[0].fall_tick.is_some(), "the topple is a fall: {}", r.summary);
}

#[test]
fn a_push_that_topples_it_is_reported_as_a_fall() {
    let _turn = common::real_time_turn();
    let mut twin =
        common::twin(&["--json", "--duration", "6", "--push-at", "1", "--push-ns", "3", "--push-dir", "1,0"]);
    let port = twin.port.clone();
    power_on(&port);
    bus(&port, &["torque", "on"]);
    let v = json(&twin.wait());
    println!("pushed: falls {} at {} s, max tilt {} rad", v["falls"], v["fall_time_s"], v["max_tilt_rad"]);
    assert_eq!(v["falls"], 1, "{v}");
    assert_eq!(v["robots_fallen"], 1, "{v}");
    let t = v["fall_time_s"].as_f64().unwrap();
    assert!(t > 1.0 && t < 3.0, "the fall follows the push at 1 s: {t}");
    assert_eq!(v["ended_by"], "duration", "{v}");
}

#[test]
fn run_walks_the_simulated_op3_about_as_far_as_sim() {
    let _turn = common::real_time_turn();
    let mut twin = common::twin(&["--json"]);
    let port = twin.port.clone();
    // `run` switches servo power on through the OpenCR itself (the robot file's [opencr]).
    let robot = robot_file();
    let out = Command::new(BIN)
        .args(["run", "--port", &port, "--duration", "10", "--yes", "--robot"])
        .arg(robot.path())
        .output()
        .unwrap();
    let (so, se) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{so}\n{se}");
    let v = json(&twin.finish());
    let sim = common::simulate(&common::scenario(10.0)).unwrap();
    let d_sim = sim.robots[0].odometry.distance_m;
    let d_twin = v["distance_m"].as_f64().unwrap();
    println!("10 s: twin {d_twin:.3} m (falls {}, overruns {}), sim {d_sim:.3} m", v["falls"], v["loop"]["overruns"]);
    assert_eq!(v["falls"], 0, "{v}");
    assert!(d_sim > 0.2, "sim walks: {d_sim}");
    assert!((d_twin - d_sim).abs() < 0.35 * d_sim, "twin {d_twin} m vs sim {d_sim} m");
}

#[test]
fn after_sit_then_torque_off_every_servo_is_off_and_every_simulated_joint_limp() {
    let _turn = common::real_time_turn();
    let mut twin = common::twin(&["--json"]);
    let port = twin.port.clone();
    let robot = robot_file();
    let out = Command::new(BIN)
        .args(["run", "--port", &port, "--duration", "4", "--yes", "--json", "--robot"])
        .arg(robot.path())
        .output()
        .unwrap();
    let (so, se) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{so}\n{se}");
    let run = json(&so);
    assert_eq!(run["sequence"]["final_state"], "sit_then_torque_off", "{run}");
    // A bystander watched the machine beside the loop: stalls over half the 8 ms period, and
    // each listed overrun says whether one of them explains it.
    let stalls = &run["loop"]["machine_stalls"];
    assert_eq!(stalls["threshold_ms"], 4.0, "{run}");
    assert!(stalls["count"].is_u64() && stalls["longest_ms"].as_f64().is_some_and(|x| x >= 0.0), "{stalls}");
    for o in run["loop"]["first_overruns"].as_array().unwrap() {
        assert!(o["machine_stall"].is_boolean(), "{o}");
    }
    assert!(se.contains("machine: ") && se.contains("stalls of more than 4.0 ms beside the loop"), "{se}");
    assert!(run["sequence"]["sat_s"].is_f64(), "it sat down: {run}");
    // Read back over the bus: every servo's Torque Enable is 0.
    let te = common::torque_enable(&port, robot.path());
    assert_eq!(te.len(), 20);
    assert!(te.iter().all(|&(_, t)| t == 0), "{te:?}");
    // Let the limp robot settle a little, then the twin's own view: no actuator force anywhere.
    std::thread::sleep(Duration::from_millis(300));
    let v = json(&twin.finish());
    let t = &v["twin"];
    println!("after the run: {} limp joints; twin {}", t["limp_joints"], t["joints"]);
    assert_eq!(t["limp_joints"], 20, "{t}");
    for j in t["joints"].as_array().unwrap() {
        assert_eq!(j["torque_enable"], false, "{j}");
        assert_eq!(j["actuator_force_nm"], 0.0, "{j}");
    }
    assert_eq!(t["safe_state"]["kind"], "torque_off", "{t}");
    // Limp, the sitting robot may slump past the fall tilt: only after the torque went off.
    let off = t["safe_state"]["tick"].as_u64().unwrap();
    assert!(v["fall_time_s"].as_f64().is_none_or(|f| f >= off as f64 * 0.002 - 1e-9), "{v}");
}

#[test]
fn one_servo_torque_off_leaves_only_its_joint_limp() {
    let (mut twin, mut link) = standing_twin(1.0);
    let names = twin.world().joint_names(0).unwrap().to_vec();
    let k = names.iter().position(|n| n == "r_sho_pitch").unwrap();
    let knee = names.iter().position(|n| n == "r_knee").unwrap();
    let id = twin.twin_report().joints[k].id;
    assert_eq!(twin.twin_report().limp_joints, 0, "all hold");
    let (q0, knee0) = (twin.joint_states()[k].position, twin.joint_states()[knee].position);
    assert_eq!(tools::write_register(&mut link, id, addr::TORQUE_ENABLE, &[0]).unwrap(), 0);
    twin.settle();
    for _ in 0..steps(&twin, 1.0) {
        twin.step().unwrap();
    }
    let r = twin.twin_report();
    let (q1, knee1) = (twin.joint_states()[k].position, twin.joint_states()[knee].position);
    println!("servo {id} (r_sho_pitch) off: {q0:.3} → {q1:.3} rad; r_knee {knee0:.3} → {knee1:.3} rad; {r:?}");
    assert_eq!(r.limp_joints, 1, "{r:?}");
    assert!(!r.joints[k].torque_enable && r.joints[k].actuator_force_nm == 0.0, "{:?}", r.joints[k]);
    let sim_torque = twin.world().joint_torque(0).unwrap();
    assert!(!sim_torque[k] && sim_torque.iter().filter(|&&t| t).count() == 19, "{sim_torque:?}");
    assert!(r.joints[knee].actuator_force_nm.abs() > 0.01, "the knee still carries the robot: {:?}", r.joints[knee]);
    assert!((knee1 - knee0).abs() < 0.02, "the rest holds: r_knee {knee0} → {knee1}");
    // Over the bus: the limp servo draws no current.
    let (cur, err) = tools::read_register(&mut link, id, addr::PRESENT_CURRENT, 2).unwrap();
    assert_eq!((err, i16::from_le_bytes([cur[0], cur[1]])), (0, 0));
    // Torque back on: the joint holds again.
    assert_eq!(tools::write_register(&mut link, id, addr::TORQUE_ENABLE, &[1]).unwrap(), 0);
    twin.settle();
    for _ in 0..steps(&twin, 0.4) {
        twin.step().unwrap();
    }
    assert_eq!(twin.twin_report().limp_joints, 0);
    assert!(twin.world().joint_torque(0).unwrap().iter().all(|&t| t));
}

/// Every servo's Present Position read over the bus, ticks (bus order of the twin's report).
fn present_ticks(link: &mut firmware_bridge::dynamixel::fast_sync_read::Link, ids: &[u8]) -> Vec<i32> {
    ids.iter()
        .map(|&id| {
            let (p, err) = tools::read_register(link, id, addr::PRESENT_POSITION, 4).unwrap();
            assert_eq!(err, 0, "servo {id}");
            i32::from_le_bytes([p[0], p[1], p[2], p[3]])
        })
        .collect()
}

/// A host that holds and then switches torque off between two of the twin's samples (a run that
/// ends at once after a fall, on a loaded machine) is seen holding first, not just limp.
#[test]
fn a_hold_then_torque_off_between_two_samples_is_seen_as_the_hold() {
    let (mut twin, mut link) = standing_twin(0.5);
    let ids: Vec<u8> = twin.twin_report().joints.iter().map(|j| j.id).collect();
    // Goals 40 ticks (3.5 degrees) past where each servo is: the servos move, no safe state.
    for (&id, p) in ids.iter().zip(present_ticks(&mut link, &ids)) {
        assert_eq!(tools::write_register(&mut link, id, addr::GOAL_POSITION, &(p + 40).to_le_bytes()).unwrap(), 0);
    }
    twin.settle();
    for _ in 0..steps(&twin, 0.2) {
        twin.step().unwrap();
    }
    assert_eq!(twin.twin_report().safe_state, None, "following new goals is not a safe state");
    // The hold (goals at the positions just read), then torque off, with no twin step between.
    for (&id, p) in ids.iter().zip(present_ticks(&mut link, &ids)) {
        assert_eq!(tools::write_register(&mut link, id, addr::GOAL_POSITION, &p.to_le_bytes()).unwrap(), 0);
    }
    tools::torque_all(&mut link, false).unwrap();
    twin.settle();
    let tick = twin.world().ticks();
    for _ in 0..steps(&twin, 0.1) {
        twin.step().unwrap();
    }
    let r = twin.twin_report();
    let seen = r.safe_state.unwrap_or_else(|| panic!("a safe state: {r:?}"));
    assert_eq!(seen.kind, SafeKind::Hold, "{r:?}");
    assert!(seen.tick <= tick + 1, "seen at the first step after the writes ({tick}): {seen:?}");
    assert_eq!(r.limp_joints, 20, "and torque off after it: {r:?}");
}

/// The shipped control config with `changes` (text replacements), its relative paths made
/// absolute, in a temporary file.
fn control_with(changes: &[(&str, &str)]) -> tempfile::NamedTempFile {
    let dir = common::root().join("config/control");
    let mut text = std::fs::read_to_string(dir.join("default.toml")).unwrap();
    text = text.replace("\"../", &format!("\"{}/../", dir.display()));
    for (from, to) in changes {
        assert!(text.contains(from), "{from}");
        text = text.replace(from, to);
    }
    let mut f = tempfile::NamedTempFile::with_suffix(".toml").unwrap();
    std::io::Write::write_all(&mut f, text.as_bytes()).unwrap();
    f
}

/// A push topples the twin while `run` walks it: the host sees the fall in the OpenCR's IMU,
/// read over the bus, and commands `safety.on_fall`; the twin measures, in control periods,
/// from the tick its ground truth meets the same fall criterion (tilt above
/// `safety.max_tilt_rad` for `safety.fall_ticks` ticks) to the tick the servos' goals and
/// Torque Enable show the safe state.
fn fall_through_the_twin(on_fall: &str) -> (serde_json::Value, serde_json::Value, Vec<(u8, u8)>) {
    let cfg = control_with(&[("on_fall = \"hold\"", &format!("on_fall = \"{on_fall}\""))]);
    let cfgp = cfg.path().to_str().unwrap();
    let args =
        ["--json", "--duration", "30", "--config", cfgp, "--push-at", "6", "--push-ns", "3", "--push-dir", "1,0"];
    let mut twin = common::twin(&args);
    let port = twin.port.clone();
    let robot = robot_file();
    let out = Command::new(BIN)
        .args(["run", "--port", &port, "--duration", "20", "--yes", "--json", "--config", cfgp, "--robot"])
        .arg(robot.path())
        .output()
        .unwrap();
    let (so, se) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert_eq!(out.status.code(), Some(4), "exit status 4, the robot fell:\n{so}\n{se}");
    assert!(se.contains("fall: safe state entered at once"), "{se}");
    let te = common::torque_enable(&port, robot.path());
    let v = json(&twin.finish());
    (json(&so), v, te)
}

fn check_fall(run: &serde_json::Value, twin: &serde_json::Value, on_fall: &str) {
    let t = &twin["twin"];
    println!(
        "on_fall {on_fall}: host fall at {} s (imu {}, max tilt {}); twin fall criterion at tick {}, safe state {}          → {} control periods after it; twin falls {} at {} s",
        run["fall_time_s"], run["imu"], run["max_tilt_rad"], t["fall_criterion_tick"], t["safe_state"],
        t["safe_state_after_fall_periods"], twin["falls"], twin["fall_time_s"]
    );
    assert_eq!(run["falls"], 1, "{run}");
    assert_eq!(run["imu"], "opencr", "the host's tilt came from the OpenCR over the bus: {run}");
    assert_eq!(run["ended_by"], "all robots safe", "{run}");
    assert!(run["sequence"]["stop_sequence"].as_str().unwrap().starts_with("fall at"), "{run}");
    assert!(run["sequence"]["sat_s"].is_null(), "no sit after a fall: {run}");
    assert!(run["sequence"]["confirmed_s"].as_f64().unwrap() < 6.0, "it walked before the push: {run}");
    assert_eq!(twin["falls"], 1, "the twin's ground truth fell too: {twin}");
    assert_eq!(t["safe_state"]["kind"], on_fall, "{t}");
    // `d` periods: the safe state reached the servos within `d` control periods of the fall
    // becoming readable on the bus (see `TwinReport::safe_state_after_fall_periods`). The host
    // commands it in the tick its own criterion is met; the rest is the phase of the host's
    // 8 ms loop against the fall, the bus transfer and the twin's 2 ms exchange.
    // The figure is a latency of two paced processes on a shared machine: it is measured and
    // printed (the README has it), and only bounded here loosely (a quarter second), so a loaded
    // test machine does not fail it; that the host acts in the very tick is asserted above.
    let after = t["safe_state_after_fall_periods"].as_f64().unwrap();
    assert!(after <= 30.0, "the safe state reached the servos {after} control periods after the fall criterion: {t}");
}

#[test]
fn a_fall_while_walking_ends_in_torque_off_at_once() {
    let _turn = common::real_time_turn();
    let (run, twin, te) = fall_through_the_twin("torque_off");
    check_fall(&run, &twin, "torque_off");
    assert!(te.iter().all(|&(_, t)| t == 0), "safety.on_fall = torque_off, read back: {te:?}");
    assert_eq!(twin["twin"]["limp_joints"], 20, "{}", twin["twin"]);
}

#[test]
fn a_fall_while_walking_ends_in_hold_at_once() {
    let _turn = common::real_time_turn();
    let (run, twin, te) = fall_through_the_twin("hold");
    check_fall(&run, &twin, "hold");
    // The hold lasts while the program runs; at its exit the robot file's shutdown switches
    // torque off (`faults.shutdown` agrees with `safety.shutdown`).
    assert!(te.iter().all(|&(_, t)| t == 0), "{te:?}");
}
