//! Scenes with several robots: 16 copies from config/scenes/op3-16.toml stand, are independent,
//! and each is its own ServoBus. Also: torque off, safe state, scan.

mod common;

use firmware_bridge::{JointCommand, JointState, ServoBus};
use synergait_sim::{SceneConfig, World};

#[test]
fn sixteen_robots_stand_and_are_independent() {
    let cfg = SceneConfig::load(common::repo().join("config/scenes/op3-16.toml")).unwrap();
    let mut world = World::new(&cfg).unwrap();
    assert_eq!(world.robot_count(), 16);
    assert!((world.total_mass() - 16.0 * 3.14747).abs() < 0.01, "mass {}", world.total_mass());
    let stand = world.stand_pose(0).unwrap().to_vec();
    let k = world.joint_names(0).unwrap().iter().position(|n| n == "r_sho_pitch").unwrap();
    let mut moved = stand.clone();
    moved[k] += 0.8;
    for _ in 0..125 {
        for r in 0..16 {
            let target = if r == 5 { &moved } else { &stand };
            let cmd: Vec<JointCommand> = target.iter().map(|&p| JointCommand { position: p }).collect();
            world.bus(r).unwrap().write_targets(&cmd).unwrap();
        }
        world.tick();
    }
    let mut s = vec![JointState::default(); stand.len()];
    for r in 0..16 {
        world.bus(r).unwrap().read_states(&mut s).unwrap();
        let expect = if r == 5 { stand[k] + 0.8 } else { stand[k] };
        assert!((s[k].position - expect).abs() < 0.05, "robot {r}: {} vs {expect}", s[k].position);
        let b = world.base_state(r).unwrap();
        assert!(b.tilt() < 10f64.to_radians(), "robot {r} tilted");
        assert!(b.height() > 0.25, "robot {r} height {}", b.height());
    }
    // Robots stand on their grid places (4 x 4, 1 m apart).
    let b = world.base_state(15).unwrap();
    assert!((b.position[0] - 3.0).abs() < 0.05 && (b.position[1] - 3.0).abs() < 0.05, "{:?}", b.position);
}

#[test]
fn torque_off_collapses_and_safe_state_holds() {
    let mut w = World::single(common::own_op3()).unwrap();
    let z0 = w.base_state(0).unwrap().height();
    w.bus(0).unwrap().set_torque(false).unwrap();
    let mut max_w = 0.0f64;
    for _ in 0..250 {
        w.tick();
        // While it falls: the gyro (IMU frame) rotated to world equals the ground-truth angular
        // velocity (IMU at the torso origin).
        let (imu, base) = (w.imu(0).unwrap(), w.base_state(0).unwrap());
        let omega = synergait_sim::sensors::rotate(&imu.quat, &imu.gyro);
        for k in 0..3 {
            assert!((omega[k] - base.angular_velocity[k]).abs() < 1e-6, "{omega:?} vs {:?}", base.angular_velocity);
        }
        max_w = max_w.max(omega.iter().map(|x| x.abs()).fold(0.0, f64::max));
    }
    assert!(max_w > 0.1, "the collapse rotates the torso ({max_w} rad/s)");
    let z_off = w.base_state(0).unwrap().height();
    assert!(z_off < z0 - 0.05, "without torque the robot sinks: {z0} -> {z_off}");

    let mut w = World::single(common::own_op3()).unwrap();
    let n = w.joint_names(0).unwrap().len();
    let mut s = vec![JointState::default(); n];
    w.run_ticks(50);
    w.bus(0).unwrap().read_states(&mut s).unwrap();
    let held: Vec<f64> = s.iter().map(|x| x.position).collect();
    w.bus(0).unwrap().safe_state().unwrap();
    w.run_ticks(125);
    let mut bus = w.bus(0).unwrap();
    bus.read_states(&mut s).unwrap();
    for (i, x) in s.iter().enumerate() {
        assert!((x.position - held[i]).abs() < 0.05, "joint {i} drifted in safe state");
        assert!(x.temperature_c.is_nan() && !x.effort_is_current && x.hardware_error == 0);
    }
    assert_eq!(bus.cycle_time(), std::time::Duration::from_millis(8));
}

#[test]
fn one_joint_torque_off_is_limp_while_the_others_hold() {
    let mut w = World::single(common::own_op3()).unwrap();
    let names = w.joint_names(0).unwrap().to_vec();
    let n = names.len();
    let sho = names.iter().position(|n| n == "r_sho_pitch").unwrap();
    let knee = names.iter().position(|n| n == "r_knee").unwrap();
    let stand = w.stand_pose(0).unwrap().to_vec();
    let mut moved = stand.clone();
    moved[sho] += 0.8;
    let cmd: Vec<JointCommand> = moved.iter().map(|&p| JointCommand { position: p }).collect();
    w.bus(0).unwrap().write_targets(&cmd).unwrap();
    w.run_ticks(125);
    let mut force = vec![0.0; n];
    w.actuator_forces(0, &mut force).unwrap();
    assert!(force[sho].abs() > 0.01, "holding the raised arm takes force: {force:?}");
    // The arm alone goes limp: no actuator force, it swings down under gravity.
    w.set_joint_torque(0, sho, false).unwrap();
    assert_eq!(w.joint_torque(0).unwrap().iter().filter(|&&t| !t).count(), 1);
    assert!(!w.joint_torque(0).unwrap()[sho]);
    let mut s = vec![JointState::default(); n];
    w.bus(0).unwrap().read_states(&mut s).unwrap();
    let (arm0, knee0) = (s[sho].position, s[knee].position);
    w.run_ticks(125);
    w.actuator_forces(0, &mut force).unwrap();
    w.bus(0).unwrap().read_states(&mut s).unwrap();
    println!("r_sho_pitch {arm0:.3} → {:.3} rad, r_knee {knee0:.3} → {:.3} rad", s[sho].position, s[knee].position);
    assert_eq!(force[sho], 0.0, "a limp joint exerts nothing");
    assert_eq!(s[sho].effort, 0.0, "the bus reads no effort on it either");
    // Only gravity moves it now, against the joint's own damping.
    assert!((s[sho].position - arm0).abs() > 0.03, "the arm sank: {arm0} → {}", s[sho].position);
    assert!((s[knee].position - knee0).abs() < 0.02, "the knee held: {knee0} → {}", s[knee].position);
    assert!(force[knee].abs() > 0.01, "the knee still carries the robot");
    assert!(w.base_state(0).unwrap().tilt() < 0.2, "the robot still stands");
    // Torque back on: it pulls the arm back up to its setpoint.
    w.set_joint_torque(0, sho, true).unwrap();
    w.run_ticks(125);
    w.bus(0).unwrap().read_states(&mut s).unwrap();
    assert!((s[sho].position - moved[sho]).abs() < 0.05, "the arm is back: {} vs {}", s[sho].position, moved[sho]);
    assert!(w.set_joint_torque(0, n, false).is_err(), "a joint past the robot's is an error");
    assert!(w.set_joint_torque(1, 0, false).is_err(), "no robot 1");
    // The whole robot's switch sets every joint.
    w.bus(0).unwrap().set_torque(false).unwrap();
    assert!(w.joint_torque(0).unwrap().iter().all(|&t| !t));
}
