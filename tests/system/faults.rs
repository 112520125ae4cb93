//! Faults of the run that used to pass silently: oscillators diverging at run time, a live edit
//! the oscillators' RK4 step cannot follow, and MuJoCo's own instability warning. Each ends the
//! run (or refuses the edit) with the reason named, the robots in their safe state and a
//! non-zero exit status.

use std::path::{Path, PathBuf};
use std::process::Command;

use synergait::control::watch::{ConfigSource, FilePoller, WatchError, WatchEvent};
use synergait::control::{LoopOptions, SimPlant, StopReason};
use synergait::scenario::build::{generator, load_control, watch_base, Built};
use synergait::scenario::sim::world as build_world;
use synergait_system_tests::{root, unstable_control, BIN};

/// The default control config copied into `dir` with its paths absolute and `cpg` pointing at a
/// copy of the default CPG config with `cpg_edit` applied (from, to). Returns (control, cpg).
fn configs(dir: &Path, cpg_edit: (&str, &str)) -> (PathBuf, PathBuf) {
    let cdir = root().join("config/control");
    let cpg = dir.join("cpg.toml");
    let text = std::fs::read_to_string(root().join("config/gaits/default-cpg.toml")).unwrap();
    assert!(text.contains(cpg_edit.0), "{} in the default CPG config", cpg_edit.0);
    std::fs::write(&cpg, text.replace(cpg_edit.0, cpg_edit.1)).unwrap();
    let text = std::fs::read_to_string(cdir.join("default.toml")).unwrap();
    let text = text
        .replace("cpg = \"../gaits/default-cpg.toml\"", &format!("cpg = \"{}\"", cpg.display()))
        .replace("\"../", &format!("\"{}/../", cdir.display()));
    let control = dir.join("control.toml");
    std::fs::write(&control, text).unwrap();
    (control, cpg)
}

#[test]
fn diverging_oscillators_end_the_run_as_a_fault_with_the_robot_safe() {
    let cfg = load_control(None).unwrap();
    let world = build_world(&cfg, None).unwrap();
    let Built { model, generator: mut g, .. } = generator(&cfg, None, 1).unwrap();
    // The frequency input (eq. 17) driven far beyond what the 4 ms RK4 sub-step can follow:
    // ω₀·h = 8, beyond RK4's stability limit of about 2.8, so the oscillators grow each sub-step.
    let w = 2000.0;
    g.set_omega0(0, Some(w));
    let mut plant = SimPlant::new(world);
    let styles: Vec<String> = model.styles.iter().map(|s| s.name.clone()).collect();
    let opts = LoopOptions { ticks: 500, paced: false, seed: 1, stand_only: false, stop: &|| false, styles: &styles };
    let s = synergait::control::run(&mut plant, &cfg, &mut g, &opts, None).unwrap();
    let StopReason::OscillatorsDiverged(why) = &s.stop else { panic!("ended by {}", s.stop) };
    assert!(why.contains("robot 0") && why.contains("diverged"), "{why}");
    let k = s.fault_tick.expect("the fault's tick");
    assert!((1..10).contains(&k), "caught within a few ticks: {k}");
    assert_eq!(s.safe_state_tick, Some(k), "safe state in the tick of the fault");
    assert!(s.cpg.oscillator_resets >= 1, "{:?}", s.cpg);
    assert_eq!(s.ticks, k + 1);
    let text = s.to_string();
    assert!(
        text.contains(&format!("fault_tick {k}")) && text.contains("cpg oscillator_resets 1 output_holds 0"),
        "{text}"
    );
    // The same generator without the input walks: no fault.
    let world = build_world(&cfg, None).unwrap();
    let Built { generator: mut g, .. } = generator(&cfg, None, 1).unwrap();
    let mut plant = SimPlant::new(world);
    let s = synergait::control::run(&mut plant, &cfg, &mut g, &opts, None).unwrap();
    assert_eq!(s.stop, StopReason::Duration);
    assert_eq!((s.fault_tick, s.cpg.oscillator_resets), (None, 0));
}

#[test]
fn a_live_alpha_edit_the_step_cannot_follow_is_refused_with_the_build_message() {
    let dir = tempfile::tempdir().unwrap();
    // A 10 ms sub-step: fine for α = 40 1/s, too long for α = 100 1/s.
    let (control, cpg) = configs(dir.path(), ("max_step_s = 0.004", "max_step_s = 0.01"));
    let cfg = load_control(Some(&control)).unwrap();
    let world = build_world(&cfg, None).unwrap();
    let Built { model, generator: g, .. } = generator(&cfg, None, 1).expect("α = 40 passes the step check");
    let base = watch_base(&cfg, &model, &g, world.joint_names(0).unwrap()).unwrap();
    let mut poller = FilePoller::new(base);
    let text = std::fs::read_to_string(&cpg).unwrap().replace("alpha = 40.0", "alpha = 100.0");
    std::fs::write(&cpg, &text).unwrap();
    let f = std::fs::File::options().write(true).open(&cpg).unwrap();
    f.set_modified(std::time::SystemTime::now() + std::time::Duration::from_secs(10)).unwrap();
    assert!(poller.poll(31).is_none(), "the edit is refused");
    let Some(WatchEvent::Rejected { error: WatchError::Oscillator { path, message }, .. }) = poller.events.last()
    else {
        panic!("{:?}", poller.events)
    };
    assert_eq!(path, &cpg);
    // The same message as building a generator from the edited config.
    let built = generator(&load_control(Some(&control)).unwrap(), None, 1).map(|_| ()).unwrap_err().to_string();
    assert!(message.contains("oscillator.max_step_s = 0.01 s is too long"), "{message}");
    assert!(built.contains(message.as_str()), "build: {built}\nwatch: {message}");
}

#[test]
fn mujoco_instability_ends_sim_as_a_fault_with_its_own_exit_status() {
    let dir = tempfile::tempdir().unwrap();
    let control = unstable_control(dir.path(), "hold");
    let out = Command::new(BIN)
        .args(["sim", "--duration", "2", "--json", "--config"])
        .arg(&control)
        .current_dir(dir.path())
        .output()
        .unwrap();
    let (so, se) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert_eq!(out.status.code(), Some(8), "stdout {so}\nstderr {se}");
    assert!(se.contains("Nan, Inf or huge value"), "MuJoCo's warning is printed: {se}");
    assert!(se.contains("error: simulation unstable"), "{se}");
    let j: serde_json::Value = serde_json::from_str(so.trim()).unwrap_or_else(|e| panic!("{e}: {so}"));
    assert_eq!(j["stop"]["kind"], "simulation_unstable", "{j}");
    assert!(j["ended_by"].as_str().unwrap().contains("QACC") || j["ended_by"].as_str().unwrap().contains("huge value"));
    let k = j["loop"]["fault_tick"].as_u64().expect("fault_tick");
    assert_eq!(j["loop"]["safe_state_tick"].as_u64(), Some(k));
    assert_eq!(j["ticks"].as_u64(), Some(k + 1), "the run ends in the tick of the warning");
    assert!(j["mujoco_warnings"].as_u64().unwrap() >= 1);
    // The shipped scene under the same flags runs to its end.
    let ok = Command::new(BIN).args(["sim", "--duration", "0.2", "--json"]).current_dir(root()).output().unwrap();
    assert_eq!(ok.status.code(), Some(0), "{}", String::from_utf8_lossy(&ok.stderr));
}

#[test]
fn a_fall_that_leaves_every_robot_safe_names_its_safe_state_tick() {
    use synergait::scenario::sim::PushSpec;
    let mut s = synergait_system_tests::scenario(4.0);
    s.perturbations.push = Some(PushSpec::new(2.5, 12.0, synergait_sim::perturb::PushDirection::Left));
    let r = synergait_system_tests::simulate(&s).unwrap();
    let fall = r.robots[0].fall_tick.expect("a 12 N·s push topples the robot");
    assert_eq!(r.stop, StopReason::AllRobotsSafe);
    assert_eq!(r.safe_state_tick, Some(fall), "{r}");
    assert!(r.to_string().contains(&format!("safe_state_tick {fall}")));
    assert_eq!(r.fault_tick, None);
}
