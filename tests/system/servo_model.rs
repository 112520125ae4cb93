//! The realistic servo model (XM430-W350: P loop → PWM → torque–speed curve at the supply
//! voltage, the servo file `config/robots/servo-xm430.toml`) against the flat one (the sim robot
//! configs' own), the sim-to-real variation of a robot, and the servo
//! saturation share that `synergait sim --json` reports.

use firmware_bridge::{JointCommand, JointState, ServoBus};
use synergait_sim::perturb::{ImuNoise, Variation};
use synergait_sim::servo::{MotorParams, ServoModel};
use synergait_sim::{RobotConfig, SceneConfig, World};
use synergait_system_tests::{allocations_so_far, root, BIN};

/// The shipped servo file of the xm430 model, `config/robots/servo-xm430.toml` (one `[servo]`
/// table).
fn xm430_block() -> String {
    std::fs::read_to_string(root().join("config/robots/servo-xm430.toml")).unwrap()
}

/// The project OP3 on the xm430 model, as the shipped scene `config/scenes/op3-xm430.toml`
/// places it (the servo file in place of the robot config's flat `[servo]`).
fn own_op3() -> RobotConfig {
    let scene = SceneConfig::load(root().join("config/scenes/op3-xm430.toml")).expect("the xm430 scene loads");
    scene.robots.into_iter().next().unwrap().robot
}

/// The shipped robot config with its `[servo]` table replaced by `servo` (written next to the
/// MJCF, so its relative path resolves).
fn with_servo(servo: &str) -> (tempfile::TempDir, std::path::PathBuf) {
    let text = std::fs::read_to_string(root().join("config/robots/op3-sim.toml")).unwrap();
    let start = text.find("\n[servo]").unwrap();
    let end = start + text[start..].find("[[joint]]").unwrap();
    let mjcf = root().join("config/robots/op3.xml");
    let edited = format!("{}\n{servo}\n{}", &text[..start], &text[end..])
        .replace("mjcf = \"op3.xml\"", &format!("mjcf = {:?}", mjcf.display().to_string()));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("robot.toml");
    std::fs::write(&path, edited).unwrap();
    (dir, path)
}

fn joint(w: &World, name: &str) -> usize {
    w.joint_names(0).unwrap().iter().position(|n| n == name).unwrap()
}

/// Drives `joint` from the standing pose to +`step` rad and returns its peak speed, rad/s, over
/// 0.4 s.
fn peak_speed(w: &mut World, name: &str, step: f64) -> f64 {
    let k = joint(w, name);
    let mut cmd: Vec<JointCommand> = w.stand_pose(0).unwrap().iter().map(|&p| JointCommand { position: p }).collect();
    cmd[k].position += step;
    let mut s = vec![JointState::default(); cmd.len()];
    let mut peak: f64 = 0.0;
    for _ in 0..50 {
        w.bus(0).unwrap().write_targets(&cmd).unwrap();
        w.tick();
        w.bus(0).unwrap().read_states(&mut s).unwrap();
        peak = peak.max(s[k].velocity.abs());
    }
    peak
}

#[test]
fn the_xm430_servo_file_gives_the_gains_from_the_firmware_units() {
    let cfg = own_op3();
    let ServoModel::Xm430(m) = cfg.servo.model else { panic!("servo-xm430.toml: expected model = \"xm430\"") };
    assert_eq!((m.supply_voltage, m.position_p_gain), (11.1, 800.0));
    let w = World::single(cfg).unwrap();
    let k = joint(&w, "r_knee");
    let [kp, kv, tl] = w.servo_gains(0).unwrap()[k];
    // 3.8 N·m × (800 / 128) × (4096 / 2π) / 885 = 17.5 N·m/rad; 3.8 / 4.503 = 0.84 N·m·s/rad.
    assert!((kp - 17.50).abs() < 0.01, "kp {kp}");
    assert!((kv - 0.844).abs() < 0.001, "kv {kv}");
    assert_eq!(tl, 5.8);
    assert_eq!(w.joint_dynamics(0, k), Some([0.0, 0.045, 0.03]));
}

#[test]
fn the_flat_model_stays_the_default_and_keeps_its_gains() {
    let cfg = RobotConfig::load(root().join("config/robots/op3-sim.toml")).unwrap();
    assert_eq!(cfg.servo.model, ServoModel::Flat);
    let w = World::single(cfg).unwrap();
    assert_eq!(w.servo_model(0).unwrap(), ServoModel::Flat);
    let k = joint(&w, "r_knee");
    let [kp, _, tl] = w.servo_gains(0).unwrap()[k];
    assert_eq!((kp, tl), (21.1, 4.1));
    // The MJCF's joint damping, armature and friction stay with the flat model.
    assert_eq!(w.joint_dynamics(0, k), Some([1.084, 0.045, 0.03]));
}

#[test]
fn a_big_step_runs_at_the_torque_speed_curve_and_faster_on_a_higher_voltage() {
    // The shoulder pitch carries a light arm: a 1.5 rad step saturates the PWM (error > 0.217
    // rad) and the joint runs near the no-load speed of its supply voltage, not above it.
    let at = |v: f64| {
        let mut w = World::single(own_op3()).unwrap();
        w.apply_variation(0, &Variation { supply_voltage: Some(v), ..Variation::default() }).unwrap();
        let peak = peak_speed(&mut w, "r_sho_pitch", 1.5);
        let (sat, ticks) = w.servo_saturation(0).unwrap();
        let k = joint(&w, "r_sho_pitch");
        (peak, sat[k], ticks)
    };
    let m = MotorParams::xm430_w350();
    let (v_lo, v_hi) = (10.5, 12.5);
    let (p_lo, sat_lo, ticks) = at(v_lo);
    let (p_hi, _, _) = at(v_hi);
    let free = |v: f64| MotorParams { supply_voltage: v, ..m }.no_load_speed_now();
    assert!(p_lo <= free(v_lo) * 1.02 && p_lo > 0.7 * free(v_lo), "10.5 V: peak {p_lo} rad/s, no-load {}", free(v_lo));
    assert!(p_hi <= free(v_hi) * 1.02 && p_hi > 0.7 * free(v_hi), "12.5 V: peak {p_hi} rad/s, no-load {}", free(v_hi));
    assert!(p_hi > p_lo * 1.1, "higher voltage, faster: {p_lo} → {p_hi} rad/s");
    assert_eq!(ticks, 50);
    assert!((5..50).contains(&sat_lo), "the step saturates the PWM for part of the move: {sat_lo} of {ticks} ticks");
}

#[test]
fn the_flat_model_is_capped_by_its_damping_and_the_xm430_by_its_curve() {
    // The flat model's torque limit over the MJCF's joint damping caps a free joint at
    // 4.1 / 1.084 = 3.8 rad/s (below its 4.8 rad/s setpoint limit); the xm430 at 11.1 V runs up
    // to its 4.5 rad/s no-load speed.
    let (_d, p) = with_servo("[servo]\nmodel = \"flat\"\nkp = 21.1\ntorque_limit = 4.1\nvelocity_limit = 4.8\n");
    let mut flat = World::single(RobotConfig::load(&p).unwrap()).unwrap();
    let mut real = World::single(own_op3()).unwrap();
    let (pf, pr) = (peak_speed(&mut flat, "r_sho_pitch", 1.5), peak_speed(&mut real, "r_sho_pitch", 1.5));
    assert!(pf < 4.1 / 1.084 * 1.02, "flat peak {pf}");
    assert!(pr < 4.503 * 1.02 && pr > pf, "xm430 {pr} rad/s against flat {pf} rad/s");
}

#[test]
fn a_variation_changes_gains_masses_latency_and_the_imu_and_is_deterministic() {
    let base = World::single(own_op3()).unwrap();
    let m0 = base.robot_mass(0).unwrap();
    let knee = joint(&base, "r_knee");
    let kp0 = base.servo_gains(0).unwrap()[knee][0];
    let arm0 = base.joint_dynamics(0, knee).unwrap()[1];
    let v = Variation {
        seed: 3,
        kp_scale: 1.2,
        damping_scale: 0.8,
        armature_scale: 1.3,
        link_mass_spread: 0.1,
        payload_kg: 0.3,
        com_offset_m: [0.01, -0.01],
        latency_ticks: Some(3),
        supply_voltage: Some(11.1),
        imu: Some(ImuNoise { seed: 1, gyro_bias_rad_s: [0.05, 0.0, 0.0], ..ImuNoise::default() }),
    };
    let mut w = World::single(own_op3()).unwrap();
    w.apply_variation(0, &v).unwrap();
    let kp = w.servo_gains(0).unwrap()[knee][0];
    assert!((kp / kp0 - 1.2).abs() < 1e-9, "kp {kp0} → {kp}");
    let arm = w.joint_dynamics(0, knee).unwrap()[1];
    assert!((arm / arm0 - 1.3).abs() < 1e-9, "armature {arm0} → {arm}");
    let m1 = w.robot_mass(0).unwrap();
    // Payload 0.3 kg plus ±10 % per link: within 0.3 ± 0.1 · m0 of the nominal mass.
    assert!((m1 - m0 - 0.3).abs() < 0.1 * m0 && m1 != m0 + 0.3, "mass {m0} → {m1}");
    let mut again = World::single(own_op3()).unwrap();
    again.apply_variation(0, &v).unwrap();
    assert_eq!(again.robot_mass(0).unwrap(), m1, "same seed, same masses");
    // The gyro reads its bias while standing still.
    let g = w.imu(0).unwrap().gyro[0] - base.imu(0).unwrap().gyro[0];
    assert!((g - 0.05).abs() < 1e-9, "gyro bias {g}");
    // Latency 3: a target acts in the 4th tick.
    let k = joint(&w, "r_el");
    let mut cmd: Vec<JointCommand> = w.stand_pose(0).unwrap().iter().map(|&p| JointCommand { position: p }).collect();
    let mut s = vec![JointState::default(); cmd.len()];
    w.bus(0).unwrap().read_states(&mut s).unwrap();
    let q0 = s[k].position;
    cmd[k].position += 0.3;
    w.bus(0).unwrap().write_targets(&cmd).unwrap();
    w.run_ticks(3);
    w.bus(0).unwrap().read_states(&mut s).unwrap();
    assert!((s[k].position - q0).abs() < 0.005, "not yet moving after 3 ticks: {}", s[k].position - q0);
    w.run_ticks(3);
    w.bus(0).unwrap().read_states(&mut s).unwrap();
    assert!(s[k].position - q0 > 0.01, "moving after 6 ticks: {}", s[k].position - q0);
}

#[test]
fn bad_variations_and_servo_keys_are_clear_errors() {
    let mut w = World::single(own_op3()).unwrap();
    let e = w.apply_variation(0, &Variation { kp_scale: 0.0, ..Variation::default() }).unwrap_err();
    assert_eq!(e.to_string(), "servo kp factor: expected a factor > 0, found 0");
    let e = w.apply_variation(1, &Variation::default()).unwrap_err();
    assert_eq!(e.to_string(), "no robot 1: the scene has 1");
    for (servo, want) in [
        ("[servo]\nmodel = \"xm430\"\nkp = 20.0\n", "servo.kp"),
        ("[servo]\nmodel = \"stepper\"\n", "stepper"),
        ("[servo]\nmodel = \"flat\"\nstall_torque = 3.8\n", "servo.stall_torque"),
        ("[servo]\nmodel = \"xm430\"\nsupply_voltage = -1.0\n", "servo.supply_voltage"),
        ("[servo]\nmodel = \"xm430\"\ndamping = -0.1\n", "servo.damping"),
    ] {
        let (_d, p) = with_servo(servo);
        let e = RobotConfig::load(&p).unwrap_err().to_string();
        assert!(e.contains(want) && e.contains("robot.toml"), "{servo}: {e}");
    }
}

#[test]
fn ticks_with_the_xm430_model_and_imu_noise_do_not_allocate() {
    let mut w = World::single(own_op3()).unwrap();
    let v = Variation {
        imu: Some(ImuNoise { seed: 2, gyro_noise_rad_s: 0.01, accel_noise_m_s2: 0.05, ..ImuNoise::default() }),
        latency_ticks: Some(2),
        ..Variation::default()
    };
    w.apply_variation(0, &v).unwrap();
    let cmd: Vec<JointCommand> =
        w.stand_pose(0).unwrap().iter().map(|&p| JointCommand { position: p + 0.05 }).collect();
    let mut s = vec![JointState::default(); cmd.len()];
    w.tick();
    let before = allocations_so_far();
    for _ in 0..100 {
        w.bus(0).unwrap().write_targets(&cmd).unwrap();
        w.tick();
        w.bus(0).unwrap().read_states(&mut s).unwrap();
        let _ = w.imu(0).unwrap();
    }
    assert_eq!(allocations_so_far() - before, 0);
}

#[test]
fn sim_json_reports_the_servo_saturation_per_joint_group() {
    let o = std::process::Command::new(BIN).args(["sim", "--duration", "8", "--json"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let s = &v["servo_saturation"];
    assert_eq!(s["model"], "flat", "the shipped default: {s}");
    assert_eq!(v["falls"], 0);
    for g in ["knees", "hips", "ankles", "arms", "head"] {
        let x = s[g].as_f64().unwrap_or_else(|| panic!("{g}: {s}"));
        assert!((0.0..=1.0).contains(&x), "{g} {x}");
    }
    // The knees work hardest: their setpoints hit the 4.8 rad/s limit in every step, more often
    // than the hips'.
    let (k, h) = (s["knees"].as_f64().unwrap(), s["hips"].as_f64().unwrap());
    assert!(k > 0.05 && k > h, "knees {k}, hips {h}");
    let text = std::process::Command::new(BIN).args(["sim", "--duration", "2"]).output().unwrap();
    let out = String::from_utf8_lossy(&text.stdout);
    assert!(out.contains("servo_saturation (flat, share of ticks) ankles "), "{out}");
    // The feet's clearance: standing apart on the straight walk, never touching.
    let c = &v["sole_clearance"];
    let (d, t) = (c["min_m"].as_f64().unwrap(), c["touching_share"].as_f64().unwrap());
    assert!(d > 0.0 && d < 0.03 && t == 0.0, "{c}");
    assert!(out.contains("sole_clearance min "), "{out}");
}

#[test]
fn a_joint_with_its_own_p_gain_gets_its_own_gain_and_the_variation_scales_it() {
    let (_d, p) = with_servo(&xm430_block());
    let text = std::fs::read_to_string(&p).unwrap();
    let knee = "actuator = \"r_knee_act\"";
    std::fs::write(&p, text.replace(knee, &format!("{knee}\nposition_p_gain = 1600"))).unwrap();
    let robot = RobotConfig::load(&p).unwrap();
    let mut w = World::single(robot).unwrap();
    let (k, h) = (joint(&w, "r_knee"), joint(&w, "r_hip_pitch"));
    let g = w.servo_gains(0).unwrap().to_vec();
    // P 1600 doubles the 17.5 N·m/rad of P 800; the back-EMF slope and torque limit stay.
    assert!((g[k][0] - 35.0).abs() < 0.02 && (g[h][0] - 17.5).abs() < 0.01, "{g:?}");
    assert_eq!((g[k][1], g[k][2]), (g[h][1], g[h][2]));
    w.apply_variation(0, &Variation { kp_scale: 0.5, ..Variation::default() }).unwrap();
    let g = w.servo_gains(0).unwrap();
    assert!((g[k][0] - 17.5).abs() < 0.01 && (g[h][0] - 8.75).abs() < 0.01, "{g:?}");
    // The flat model has no P gain register.
    let (_d, p) = with_servo("[servo]\nmodel = \"flat\"\n");
    let text = std::fs::read_to_string(&p).unwrap();
    std::fs::write(&p, text.replace(knee, &format!("{knee}\nposition_p_gain = 1600"))).unwrap();
    let e = RobotConfig::load(&p).unwrap_err().to_string();
    assert!(e.contains("joint[12].position_p_gain") && e.contains("flat"), "{e}");
}
