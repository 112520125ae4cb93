//! The omnidirectional gait in MuJoCo (`config/models/op3-omni.toml`): velocity commands with a
//! sideways part step sideways in the commanded direction, and a turn command without forward
//! speed turns on the spot, all without a fall; the command line takes `T=VX,VY,WZ` and names
//! bad input, and a model without the sideways styles refuses a sideways command. A command's
//! heading is held (`[behaviour.command.hold]`): sideways stepping keeps the heading it started
//! with, and telemetry records the sideways part.

use std::process::Command;

use synergait_system_tests::{root, BIN};

/// The model with the sideways and on-the-spot styles.
const OMNI: &str = "config/models/op3-omni.toml";

/// Command `(vx, vy, wz)` from 4 s to 14 s: (lateral displacement m, forward m, heading change °).
fn walk(vx: f64, vy: f64, wz: f64) -> (f64, f64, f64) {
    let mut s = synergait_system_tests::scenario(14.0).velocity_at(4.0, vx, vy, wz);
    s.model = Some(root().join(OMNI));
    let r = &synergait_system_tests::simulate(&s).unwrap().robots[0];
    assert!(r.fall_tick.is_none(), "fell with the command ({vx}, {vy}, {wz})");
    (r.odometry.lateral_drift_m, r.odometry.distance_m, r.odometry.heading_change_deg)
}

#[test]
fn sideways_commands_step_left_and_right() {
    // 10 s at 0.05 m/s sideways; a shortened target of 0.035 m/s (measured 0.05 over 30 s).
    let (left, _, hl) = walk(0.0, 0.05, 0.0);
    let (right, _, hr) = walk(0.0, -0.05, 0.0);
    assert!(left > 0.35, "left: {left:.3} m sideways in 10 s");
    assert!(right < -0.35, "right: {right:.3} m sideways in 10 s");
    assert!(hl.abs() < 30.0 && hr.abs() < 30.0, "heading kept: {hl:.0}°, {hr:.0}°");
}

#[test]
fn a_turn_command_without_forward_speed_turns_on_the_spot() {
    // 10 s at 0.6 rad/s (34°/s); a shortened target of 25°/s (measured 37°/s over 30 s), and the
    // torso stays near where it started turning (the 4 s before the command walk forward a little).
    let (lat, fwd, h) = walk(0.0, 0.0, 0.6);
    assert!(h > 250.0, "left: {h:.0}° in 10 s");
    assert!(lat.abs() < 0.15 && fwd.abs() < 0.35, "on the spot: {fwd:.3} m forward, {lat:.3} m sideways");
    let (_, _, h) = walk(0.0, 0.0, -0.6);
    assert!(h < -250.0, "right: {h:.0}° in 10 s");
}

#[test]
fn the_command_line_takes_three_numbers_and_names_bad_ones() {
    let run = |cmd: &str| {
        Command::new(BIN)
            .args(["sim", "--model", OMNI, "--duration", "0.5", "--json", "--cmd-at", cmd])
            .current_dir(root())
            .output()
            .unwrap()
    };
    let ok = run("0.2=0,0.03,0.1");
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    let two = run("0.2=0.1,0.2");
    assert!(two.status.success(), "{}", String::from_utf8_lossy(&two.stderr));
    let fast = run("0.2=0,0.5,0");
    let e = String::from_utf8_lossy(&fast.stderr);
    assert!(!fast.status.success() && e.contains("--cmd-at") && e.contains("max_lateral_mps"), "{e}");
    let four = run("0.2=0,0,0,0");
    let e = String::from_utf8_lossy(&four.stderr);
    assert!(!four.status.success() && e.contains("VX,VY,WZ"), "{e}");
    // The default walking model has no sideways styles: the command is refused, naming the key
    // that names the missing style.
    let plain = Command::new(BIN)
        .args(["sim", "--duration", "0.5", "--json", "--cmd-at", "0.2=0,0.03,0"])
        .current_dir(root())
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&plain.stderr);
    assert!(!plain.status.success() && e.contains("side_left"), "{e}");
}

#[test]
fn a_live_sideways_command_without_sideways_styles_is_dropped_and_counted() {
    // As from the keyboard: the command arrives through a SharedCommand, which is not checked
    // before the run. The default model has no sideways styles: the sideways part is dropped
    // (the robot steps in place) and counted; the omnidirectional model steps sideways.
    let run = |model: Option<&str>| {
        let cmd = synergait::control::command::SharedCommand::new();
        cmd.set(synergait::control::command::VelocityCommand { vx: 0.0, vy: 0.05, wz: 0.0 });
        let mut s = synergait_system_tests::scenario(10.0);
        s.model = model.map(|m| root().join(m));
        let r = synergait::scenario::Runner::new(&s).command(Some(&cmd)).sim().unwrap().summary;
        let r = &r.robots[0];
        assert!(r.fall_tick.is_none(), "{model:?}: fell");
        (r.behaviour.commands_clamped, r.odometry.lateral_drift_m)
    };
    let (clamped, side) = run(None);
    assert!(clamped >= 1, "the dropped sideways part is counted: {clamped}");
    assert!(side.abs() < 0.15, "no sideways walk without the styles: {side:.3} m");
    let (clamped, side) = run(Some(OMNI));
    assert_eq!(clamped, 0);
    assert!(side > 0.15, "the omnidirectional model steps left: {side:.3} m");
}

#[test]
fn sideways_with_the_heading_hold_keeps_the_heading() {
    // 16 s at the full sideways speed each way, on the shipped servo model. Measured with
    // `[behaviour.command.hold] enabled = false`: −12° and +15° (16 s; about ±100° over 30 s on the
    // xm430 model).
    let run = |vy: f64| {
        let mut s = synergait_system_tests::scenario(20.0).velocity_at(4.0, 0.0, vy, 0.0);
        s.model = Some(root().join(OMNI));
        let r = synergait_system_tests::simulate(&s).unwrap().robots.remove(0);
        assert!(r.fall_tick.is_none(), "fell stepping sideways at {vy} m/s");
        (r.odometry.lateral_drift_m, r.odometry.max_heading_change_deg)
    };
    let (left, hl) = run(0.09);
    let (right, hr) = run(-0.09);
    assert!(hl.abs() < 5.0 && hr.abs() < 5.0, "heading held within 5°: {hl:.1}°, {hr:.1}°");
    // Still a sideways walk: 0.09 m/s for 16 s, a shortened 0.06 m/s.
    assert!(left > 0.96 && right < -0.96, "sideways: {left:.2} m, {right:.2} m");
}

#[test]
fn telemetry_records_the_sideways_part_of_a_command() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("run.csv");
    let o = Command::new(BIN)
        .args(["sim", "--model", OMNI, "--duration", "1", "--cmd-at", "0.5=0,-0.03,0.1", "--log"])
        .arg(&log)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&log).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|&h| h == name).unwrap_or_else(|| panic!("no column {name}"));
    let (vx, vy, wz) = (col("cmd_vx"), col("cmd_vy"), col("cmd_wz"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let last = rows.last().unwrap();
    assert_eq!((last[vx], last[vy], last[wz]), ("0.0000", "-0.0300", "0.1000"), "the command after 0.5 s");
    let units = std::fs::read_to_string(dir.path().join("run.csv.units")).unwrap();
    assert!(units.contains("\ncmd_vy,m/s,"), "{units}");
}

#[test]
fn the_menagerie_op3_holds_a_turn_command_on_the_spot_and_a_sideways_heading() {
    // `config/control/menagerie.toml` as shipped (the hold on). 10 s at 0.6 rad/s: a shortened
    // 25°/s (measured 345°; without the hold the styles turn it 318°, so this part checks that
    // the hold keeps the turn at its rate); 10 s at 0.05 m/s sideways: within 10° (without the
    // hold up to 13°).
    let Some(_) = synergait_system_tests::shared(
        "data/robots/robotis_op3/scene_lite.xml",
        "the_menagerie_op3_holds_a_turn_command_on_the_spot_and_a_sideways_heading",
    ) else {
        return;
    };
    let run = |vy: f64, wz: f64| {
        let mut s = synergait_system_tests::scenario(14.0).velocity_at(4.0, 0.0, vy, wz);
        s.control = Some(root().join("config/control/menagerie.toml"));
        s.model = Some(root().join(OMNI));
        let r = synergait_system_tests::simulate(&s).unwrap().robots.remove(0);
        assert!(r.fall_tick.is_none(), "Menagerie OP3 fell with the command (0, {vy}, {wz})");
        (r.odometry.lateral_drift_m, r.odometry.heading_change_deg, r.odometry.max_heading_change_deg)
    };
    let (_, turned, _) = run(0.0, 0.6);
    assert!(turned > 250.0, "on the spot: {turned:.0}° in 10 s");
    let (side, _, held) = run(0.05, 0.0);
    assert!(held.abs() < 10.0, "sideways heading held: up to {held:.1}°");
    assert!(side > 0.35, "sideways: {side:.2} m in 10 s");
}
