//! A fault confined to where it happened: one robot of two whose oscillators diverge is held
//! in its safe state while the other walks on (the run still exits with status 7), and a
//! hardware-in-the-loop twin whose simulation goes unstable puts its servos in the configured
//! safe state in that same physics step, keeps them there and exits with status 8.

use std::io::BufRead;
use std::process::{Command, Stdio};

use firmware_bridge::dynamixel::control_table::addr;
use firmware_bridge::opencr;
use firmware_bridge::tools;
use synergait::cli::output::{sim_exit, Exit, EXIT_OSCILLATOR_FAULT};
use synergait::control::{LoopOptions, SafePolicy, SimPlant, StopReason};
use synergait::scenario::build::{generator, load_control, Built};
use synergait::scenario::sim::world as build_world;
use synergait::scenario::twin::{Twin, TwinOptions};
use synergait::scenario::Report;
use synergait_system_tests::{self as common, unstable_control, BIN};

#[test]
fn one_robot_of_two_diverging_is_held_while_the_other_walks_on() {
    let cfg = load_control(None).unwrap();
    let world = build_world(&cfg, Some(2)).unwrap();
    let Built { model, generator: mut g, .. } = generator(&cfg, None, 2).unwrap();
    // Robot 1's frequency input far beyond what the RK4 sub-step can follow (ω₀·h = 8): its
    // oscillators grow each sub-step; robot 0 is the coupling's leader and does not see it.
    g.set_omega0(1, Some(2000.0));
    let mut plant = SimPlant::new(world);
    let h1_start = plant.world.base_state(1).unwrap().height();
    let styles: Vec<String> = model.styles.iter().map(|s| s.name.clone()).collect();
    let ticks = (8.0 * cfg.rates.control_hz) as u64;
    let opts = LoopOptions { ticks, paced: false, seed: 1, stand_only: false, stop: &|| false, styles: &styles };
    let s = synergait::control::run(&mut plant, &cfg, &mut g, &opts, None).unwrap();
    let h1_end = plant.world.base_state(1).unwrap().height();
    println!("{s}\nrobot 1 height {h1_start:.3} → {h1_end:.3} m");
    assert_eq!(s.stop, StopReason::Duration, "the run goes on to its end");
    assert_eq!(s.ticks, ticks);
    let d = s.robots[1].diverged.expect("robot 1's divergence is recorded");
    assert_eq!(d.fault.robot, 1);
    assert!((1..10).contains(&d.tick), "caught within a few ticks: {}", d.tick);
    assert_eq!(s.fault_tick, Some(d.tick));
    assert_eq!(s.safe_state_tick, None, "robot 0 was still running at the end");
    assert!(s.cpg.oscillator_resets >= 1);
    // Robot 0 walked the whole run; robot 1 was held standing where it diverged.
    let r0 = &s.robots[0];
    assert!(r0.diverged.is_none() && r0.fall_tick.is_none(), "{r0:?}");
    assert!(r0.odometry.distance_m > 0.5, "robot 0 walked: {} m", r0.odometry.distance_m);
    assert!(s.robots[1].fall_tick.is_none());
    assert!(h1_end > 0.9 * h1_start, "robot 1 stands, held: {h1_start} → {h1_end} m");

    // Reported per robot, and the exit status says that a robot diverged.
    let report = Report::of(s);
    let j = report.to_json();
    assert_eq!(j["robots_diverged"], 1, "{j}");
    assert!(j["robots"][0]["oscillators_diverged"].is_null(), "{j}");
    let rd = &j["robots"][1]["oscillators_diverged"];
    assert_eq!(rd["tick"].as_u64(), Some(d.tick), "{j}");
    assert!(rd["what"].as_str().unwrap().contains("robot 1 oscillator"), "{rd}");
    let lines = report.walk_lines().join("\n");
    assert!(lines.contains("oscillators DIVERGED at"), "{lines}");
    let e = sim_exit(&report).unwrap_err();
    let x = e.downcast_ref::<Exit>().expect("an Exit");
    assert_eq!(x.code, EXIT_OSCILLATOR_FAULT, "{}", x.message);
    assert!(x.message.contains("1 of 2 robots (robot 1 at tick"), "{}", x.message);
}

#[test]
fn the_last_robot_running_diverging_still_ends_the_run_as_a_fault() {
    let cfg = load_control(None).unwrap();
    let world = build_world(&cfg, Some(2)).unwrap();
    let Built { model, generator: mut g, .. } = generator(&cfg, None, 2).unwrap();
    g.set_omega0(0, Some(2000.0));
    g.set_omega0(1, Some(2000.0));
    let mut plant = SimPlant::new(world);
    let styles: Vec<String> = model.styles.iter().map(|s| s.name.clone()).collect();
    let opts = LoopOptions { ticks: 500, paced: false, seed: 1, stand_only: false, stop: &|| false, styles: &styles };
    let s = synergait::control::run(&mut plant, &cfg, &mut g, &opts, None).unwrap();
    let StopReason::OscillatorsDiverged(why) = &s.stop else { panic!("ended by {}", s.stop) };
    assert!(why.contains("diverged"), "{why}");
    let k = s.fault_tick.expect("the fault's tick");
    assert!(k < 10, "{k}");
    assert_eq!(s.safe_state_tick, Some(k));
    assert_eq!(s.ticks, k + 1, "the run ends in the tick of the fault");
}

#[test]
fn an_unstable_twin_holds_its_servos_in_the_same_physics_step_and_keeps_them_held() {
    let dir = tempfile::tempdir().unwrap();
    let control = unstable_control(dir.path(), "hold");
    let mut twin = Twin::new(TwinOptions { control: Some(control), ..TwinOptions::default() }).unwrap();
    let mut link = tools::open_raw(&twin.port().display().to_string(), 2_000_000).unwrap();
    assert_eq!(tools::write_register(&mut link, opencr::ID, opencr::addr::DXL_POWER, &[1]).unwrap(), 0);
    tools::torque_all(&mut link, true).unwrap();
    twin.settle();
    let mut steps = 0;
    while twin.unstable().is_none() && steps < 500 {
        twin.step().unwrap();
        steps += 1;
    }
    let u = twin.unstable().expect("MuJoCo's instability is caught").clone();
    println!("unstable after {steps} twin steps: {u:?}");
    assert!(u.warning.contains("Nan, Inf or huge value"), "{}", u.warning);
    assert_eq!(u.safe_state, SafePolicy::Hold);
    assert_eq!(u.tick, twin.world().ticks(), "the physics stopped in the step that warned");
    assert!((u.time_s - u.tick as f64 * twin.world().control_dt()).abs() < 1e-12 && u.tick > 0, "{u:?}");
    let r = twin.twin_report();
    let seen = r.safe_state.expect("the servos are in a safe state");
    assert_eq!(seen.tick, u.tick, "in the same physics step: {seen:?}");
    // Every servo keeps its torque, its goal the present position published before the warning.
    let held = |twin: &Twin| {
        let chain = twin.chain();
        r.joints
            .iter()
            .map(|j| {
                let s = chain.servo(j.id).unwrap();
                (j.id, s.torque_on(), s.get(addr::GOAL_POSITION, 4), s.get(addr::PRESENT_POSITION, 4))
            })
            .collect::<Vec<_>>()
    };
    for (id, torque, goal, present) in held(&twin) {
        assert!(torque && goal == present, "servo {id}: torque {torque}, goal {goal}, present {present}");
    }
    // The host's goals no longer move anything: the physics stays stopped and the hold stays.
    let t = twin.world().time();
    let id = r.joints[0].id;
    let present = held(&twin)[0].3 as i32;
    assert_eq!(tools::write_register(&mut link, id, addr::GOAL_POSITION, &(present + 300).to_le_bytes()).unwrap(), 0);
    twin.settle();
    for _ in 0..5 {
        twin.step().unwrap();
    }
    assert_eq!(twin.world().time(), t, "no physics after the instability");
    let (_, torque, goal, _) = held(&twin)[0];
    assert!(torque && goal == i64::from(present), "servo {id} is held at {present}: goal {goal}");
    let report = twin.report(StopReason::SimulationUnstable(u.warning.clone()));
    assert_eq!(report.summary.fault_tick, Some(u.tick));
    assert_eq!(report.summary.safe_state_tick, Some(u.tick));
}

#[test]
fn emulate_physics_exits_8_with_torque_off_when_its_simulation_goes_unstable() {
    let _turn = common::real_time_turn();
    let dir = tempfile::tempdir().unwrap();
    let control = unstable_control(dir.path(), "torque_off");
    let mut child = Command::new(BIN)
        .args(["emulate", "--physics", "--json", "--duration", "20", "--config"])
        .arg(&control)
        .current_dir(dir.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdout = std::io::BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    stdout.read_line(&mut line).unwrap();
    let port = line.trim().strip_prefix("PORT ").unwrap_or_else(|| panic!("first line {line:?}")).to_string();
    let bus = |args: &[&str]| Command::new(BIN).arg("bus").args(args).args(["--port", &port]).output().unwrap();
    assert!(bus(&["write", "200", "24", "1", "--len", "1"]).status.success(), "servo power on");
    // Torque on starts the physics; the twin ends by itself (well before --duration).
    let _ = bus(&["torque", "on"]);
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut stdout, &mut rest).unwrap();
    let mut se = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut se).unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(8), "stdout {rest}\nstderr {se}");
    assert!(se.contains("simulation unstable"), "{se}");
    let j: serde_json::Value = serde_json::from_str(rest.lines().rev().find(|l| l.starts_with('{')).unwrap()).unwrap();
    assert_eq!(j["stop"]["kind"], "simulation_unstable", "{j}");
    let u = &j["twin"]["sim_unstable"];
    assert_eq!(u["safe_state"], "torque_off", "{j}");
    assert!(u["warning"].as_str().unwrap().contains("Nan, Inf or huge value"), "{u}");
    let k = u["tick"].as_u64().unwrap();
    assert_eq!(j["loop"]["fault_tick"].as_u64(), Some(k), "{j}");
    assert_eq!(j["twin"]["safe_state"]["tick"].as_u64(), Some(k), "{j}");
    assert_eq!(j["twin"]["safe_state"]["kind"], "torque_off", "{j}");
    let joints = j["twin"]["joints"].as_array().unwrap();
    assert_eq!(joints.len(), 20);
    assert!(joints.iter().all(|x| x["torque_enable"] == false), "{j}");
    assert!(j["wall_time_s"].as_f64().unwrap() < 10.0, "it ended at the instability: {j}");
}
