//! Joint-name map and config errors name the missing item and the config file.

mod common;

use std::path::PathBuf;

use synergait_sim::{RobotConfig, SceneConfig, SimError, World};

/// Writes a variant of config/robots/op3-sim.toml (MJCF path made absolute) into a temp dir.
fn variant(file: &str, edit: impl Fn(String) -> String) -> (tempfile::TempDir, PathBuf) {
    let repo = common::repo();
    let text = std::fs::read_to_string(repo.join("config/robots/op3-sim.toml")).unwrap();
    let mjcf = std::fs::canonicalize(repo.join("config/robots/op3.xml")).unwrap();
    let text = text.replace("mjcf = \"op3.xml\"", &format!("mjcf = {:?}", mjcf.display().to_string()));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(file);
    std::fs::write(&path, edit(text)).unwrap();
    (dir, path)
}

#[test]
fn missing_joint_names_joint_and_file() {
    let (_d, path) = variant("bad-joint.toml", |t| t.replace("mjcf = \"l_knee\"", "mjcf = \"l_knee_typo\""));
    let robot = RobotConfig::load(&path).unwrap();
    let err = World::single(robot).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, SimError::MissingJoint { .. }), "{err:?}");
    assert!(msg.contains("l_knee_typo"), "{msg}");
    assert!(msg.contains("bad-joint.toml"), "{msg}");
    assert!(msg.contains("op3.xml"), "{msg}");
}

#[test]
fn missing_actuator_names_actuator_and_file() {
    let (_d, path) = variant("bad-act.toml", |t| t.replace("actuator = \"r_el_act\"", "actuator = \"r_elbow_act\""));
    let err = World::single(RobotConfig::load(&path).unwrap()).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, SimError::MissingActuator { .. }), "{err:?}");
    assert!(msg.contains("r_elbow_act") && msg.contains("bad-act.toml") && msg.contains("r_el"), "{msg}");
}

#[test]
fn actuator_of_other_joint_is_rejected() {
    let (_d, path) = variant("swap.toml", |t| t.replace("actuator = \"r_el_act\"", "actuator = \"l_el_act\""));
    let err = World::single(RobotConfig::load(&path).unwrap()).unwrap_err();
    assert!(matches!(err, SimError::BadActuator { .. }), "{err:?}");
    assert!(err.to_string().contains("swap.toml"), "{err}");
}

#[test]
fn missing_sensor_and_foot_body_are_named() {
    let (_d, path) = variant("bad-imu.toml", |t| t.replace("gyro_sensor = \"imu_gyro\"", "gyro_sensor = \"gyro0\""));
    let err = World::single(RobotConfig::load(&path).unwrap()).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("gyro0") && msg.contains("imu.gyro_sensor") && msg.contains("bad-imu.toml"), "{msg}");

    let (_d, path) = variant("bad-foot.toml", |t| t.replace("left = [\"l_ank_roll_link\"]", "left = [\"l_foot\"]"));
    let msg = World::single(RobotConfig::load(&path).unwrap()).unwrap_err().to_string();
    assert!(msg.contains("l_foot") && msg.contains("feet.left") && msg.contains("bad-foot.toml"), "{msg}");
}

#[test]
fn bad_fields_are_named() {
    let (_d, path) = variant("bad-sign.toml", |t| t.replacen("stand = 0.0", "stand = 0.0\nsign = 2.0", 1));
    let msg = RobotConfig::load(&path).unwrap_err().to_string();
    assert!(msg.contains("joint[0].sign") && msg.contains("bad-sign.toml"), "{msg}");

    let (_d, path) = variant("unknown-key.toml", |t| t.replace("[servo]", "[servo]\nkpp = 3.0"));
    let msg = RobotConfig::load(&path).unwrap_err().to_string();
    assert!(msg.contains("kpp") && msg.contains("unknown-key.toml"), "{msg}");

    let (_d, path) = variant("no-mjcf.toml", |t| {
        let start = t.find("mjcf = \"/").unwrap();
        let end = start + t[start..].find('\n').unwrap();
        format!("{}mjcf = \"nowhere.xml\"{}", &t[..start], &t[end..])
    });
    let msg = RobotConfig::load(&path).unwrap_err().to_string();
    assert!(msg.contains("nowhere.xml") && msg.contains("`mjcf`"), "{msg}");

    let msg = RobotConfig::load("/nonexistent/robot.toml").unwrap_err().to_string();
    assert!(msg.contains("/nonexistent/robot.toml"), "{msg}");
}

#[test]
fn bad_rates_are_rejected() {
    let mut cfg = SceneConfig::single(common::own_op3());
    cfg.control_dt = 0.007;
    let err = World::new(&cfg).unwrap_err();
    assert!(matches!(err, SimError::Rates(_)), "{err:?}");
    cfg.control_dt = 0.008;
    cfg.physics_dt = 0.0;
    assert!(World::new(&cfg).is_err());
}

#[test]
fn bus_rejects_bad_input_without_panicking() {
    use firmware_bridge::{JointCommand, JointState, ServoBus};
    let mut world = World::single(common::own_op3()).unwrap();
    let mut h = world.bus(0).unwrap();
    assert!(h.write_targets(&[JointCommand { position: 0.0 }]).is_err());
    let mut cmd = vec![JointCommand::default(); 20];
    cmd[3].position = f64::NAN;
    let msg = h.write_targets(&cmd).unwrap_err().to_string();
    assert!(msg.contains("l_sho_roll"), "{msg}");
    let mut short = vec![JointState::default(); 3];
    assert!(h.read_states(&mut short).is_err());
    assert!(matches!(world.bus(1), Err(SimError::NoSuchRobot { index: 1, count: 1 })));
    // Rejected input changed nothing: the robot still holds its standing pose.
    world.tick();
    let mut s = vec![JointState::default(); 20];
    world.bus(0).unwrap().read_states(&mut s).unwrap();
    let stand = world.stand_pose(0).unwrap();
    assert!(s.iter().zip(stand).all(|(x, &q)| (x.position - q).abs() < 0.05), "{s:?}");
}

/// A scene needs a robot; in a scene of two, robot indices stop at 1.
#[test]
fn scene_needs_a_robot_and_bus_needs_an_existing_one() {
    let mut two = World::new(&SceneConfig::grid(common::own_op3(), 2, 1.0)).unwrap();
    assert_eq!(two.robot_count(), 2);
    assert!(two.bus(1).is_ok());
    let Err(err) = two.bus(2) else { panic!("robot 2 of 2 has a bus") };
    assert!(matches!(err, SimError::NoSuchRobot { index: 2, count: 2 }), "{err:?}");
    assert!(err.to_string().contains("no robot 2") && err.to_string().contains("has 2"), "{err}");
    let err = World::new(&SceneConfig::grid(common::own_op3(), 0, 1.0)).unwrap_err();
    assert!(matches!(err, SimError::Scene(_)), "{err:?}");
}

#[test]
fn broken_mjcf_and_missing_root_body_are_load_errors() {
    let dir = tempfile::tempdir().unwrap();
    let xml = dir.path().join("broken.xml");
    std::fs::write(&xml, "<mujoco><worldbody><body name=\"a\"><geom size=\"0.1\"/></worldbody>").unwrap();
    let (_d, path) = variant("broken-mjcf.toml", |t| {
        let start = t.find("mjcf = \"/").unwrap();
        let end = start + t[start..].find('\n').unwrap();
        format!("{}mjcf = {:?}{}", &t[..start], xml.display().to_string(), &t[end..])
    });
    let err = World::single(RobotConfig::load(&path).unwrap()).unwrap_err();
    assert!(matches!(err, SimError::Load { .. }), "{err:?}");
    assert!(err.to_string().contains("broken-mjcf.toml"), "{err}");

    let (_d, path) = variant("bad-root.toml", |t| t.replace("root_body = \"body_link\"", "root_body = \"torso_link\""));
    let err = World::single(RobotConfig::load(&path).unwrap()).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("bad-root.toml") && msg.contains("torso_link"), "{msg}");
}

/// A scene file in a temp dir placing the shipped project OP3 with the servo file `servo` (its
/// text, written next to the scene as `servo.toml`); `robot_edit` edits the robot config.
fn scene_with_servo(servo: &str, robot_edit: impl Fn(String) -> String) -> (tempfile::TempDir, PathBuf) {
    let (dir, robot) = variant("robot.toml", robot_edit);
    std::fs::write(dir.path().join("servo.toml"), servo).unwrap();
    let scene = dir.path().join("scene.toml");
    std::fs::write(&scene, format!("[[robot]]\nconfig = {:?}\nservo = \"servo.toml\"\n", robot.display().to_string()))
        .unwrap();
    (dir, scene)
}

#[test]
fn a_scene_puts_the_shipped_xm430_servo_file_in_place_of_the_robots_own() {
    let repo = common::repo();
    let scene = SceneConfig::load(repo.join("config/scenes/op3-xm430.toml")).unwrap();
    let own = common::own_op3();
    let placed = &scene.robots[0].robot;
    assert_eq!(own.servo.model, synergait_sim::servo::ServoModel::Flat, "the robot config's own servo");
    let file = synergait_sim::ServoConfig::load(repo.join("config/robots/servo-xm430.toml")).unwrap();
    assert!(matches!(file.model, synergait_sim::servo::ServoModel::Xm430(_)), "{file:?}");
    assert_eq!(placed.servo, file);
    assert_eq!((&placed.joints, &placed.mjcf), (&own.joints, &own.mjcf), "only the servo changes");
    // The same file from a scene in another folder (paths relative to the scene file).
    let text = std::fs::read_to_string(repo.join("config/robots/servo-xm430.toml")).unwrap();
    let (_d, p) = scene_with_servo(&text, |t| t);
    assert_eq!(SceneConfig::load(&p).unwrap().robots[0].robot.servo, file);
}

#[test]
fn a_scenes_servo_file_errors_name_the_entry_the_file_and_the_key() {
    for (servo, want) in [
        ("[servo]\nmodel = \"xm430\"\nkp = 20.0\n", "servo.kp"),
        ("[servo]\nmodel = \"stepper\"\n", "stepper"),
        ("[servo]\nmodel = \"xm430\"\nlatency_ticks = 65\n", "servo.latency_ticks"),
        ("model = \"xm430\"\n", "servo"),
    ] {
        let (_d, p) = scene_with_servo(servo, |t| t);
        let e = SceneConfig::load(&p).unwrap_err().to_string();
        assert!(e.contains("robot[0].servo") && e.contains("servo.toml") && e.contains(want), "{servo}: {e}");
    }
    // A flat servo file for a robot (on xm430 servos itself) whose knee sets an xm430 P gain.
    let knee = "actuator = \"r_knee_act\"";
    let (_d, p) = scene_with_servo("[servo]\nmodel = \"flat\"\n", |t| {
        t.replacen("\nmodel = \"flat\"", "\nmodel = \"xm430\"", 1)
            .replacen("\nkp = 21.1", "\n", 1)
            .replacen("\ntorque_limit = 4.1", "\n", 1)
            .replace(knee, &format!("{knee}\nposition_p_gain = 1600"))
    });
    let e = SceneConfig::load(&p).unwrap_err().to_string();
    assert!(e.contains("robot[0].servo") && e.contains("'r_knee'") && e.contains("position_p_gain"), "{e}");
    // A missing file.
    let (_d, p) = scene_with_servo("", |t| t);
    std::fs::remove_file(p.with_file_name("servo.toml")).unwrap();
    let e = SceneConfig::load(&p).unwrap_err().to_string();
    assert!(e.contains("robot[0].servo") && e.contains("cannot read") && e.contains("servo.toml"), "{e}");
}
