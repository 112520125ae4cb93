//! The control loop closed in MuJoCo: standing and stepping stay upright, same seed → identical
//! telemetry, fall detection → safe state, several robots, config errors name the key.

use synergait::control::ControlConfig;
use synergait::scenario::{Runner, Scenario};
use synergait_system_tests::{root, simulate};

fn args(duration: f64) -> Scenario {
    synergait_system_tests::scenario(duration)
}

/// The default config with `from` replaced by `to`, paths made absolute, in a temp file.
fn config_with(from: &str, to: &str) -> tempfile::NamedTempFile {
    let text = std::fs::read_to_string(root().join("config/control/default.toml")).unwrap();
    assert!(text.contains(from), "{from}");
    let dir = root().join("config/control");
    let text = text.replace(from, to).replace("\"../", &format!("\"{}/../", dir.display()));
    let mut f = tempfile::Builder::new().suffix(".toml").tempfile().unwrap();
    std::io::Write::write_all(&mut f, text.as_bytes()).unwrap();
    f
}

#[test]
fn stands_still_for_ten_seconds_upright() {
    let s = simulate(&Scenario { stand: true, ..args(10.0) }).unwrap();
    assert_eq!(s.ticks, 1250, "{s}");
    assert_eq!(s.ended_by(), "duration");
    let r = s.robots[0];
    assert_eq!(r.fall_tick, None, "{s}");
    assert!(r.max_tilt_rad < 0.15, "torso tilt {} rad\n{s}", r.max_tilt_rad);
    assert!(r.final_height_m > 0.22, "base height {} m\n{s}", r.final_height_m);
}

#[test]
fn default_gait_runs_ten_seconds_without_a_fall() {
    let s = simulate(&args(10.0)).unwrap();
    assert_eq!(s.ticks, 1250);
    let r = s.robots[0];
    assert_eq!(r.fall_tick, None, "{s}");
    assert!(r.max_tilt_rad < 0.3, "{s}");
    assert!(r.final_height_m > 0.2, "{s}");
}

fn telemetry(seed: u64) -> String {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("t.csv");
    let s = Runner::new(&Scenario { seed, ..args(4.0) }).telemetry(Some(log.clone())).sim().unwrap().summary;
    assert_eq!(s.ticks, 500);
    std::fs::read_to_string(log).unwrap()
}

#[test]
fn same_seed_gives_identical_telemetry() {
    let a = telemetry(7);
    let b = telemetry(7);
    assert_eq!(a.lines().count(), 501, "header + one row per tick");
    assert!(a == b, "telemetry differs between two runs with the same seed");
    let c = telemetry(8);
    assert_ne!(a, c, "a different seed changes the initial phase");
    // The rows carry the oscillators, targets, measured joints, IMU, contacts and base pose.
    let header: Vec<&str> = a.lines().next().unwrap().split(',').collect();
    for col in ["t", "mode", "osc0_y", "beta_straight", "target_r_knee", "q_r_knee", "imu_qw", "contact_l", "base_z"] {
        assert!(header.contains(&col), "{col} missing from {header:?}");
    }
    let last: Vec<&str> = a.lines().last().unwrap().split(',').collect();
    assert_eq!(last.len(), header.len());
    assert_eq!(last[header.iter().position(|h| *h == "mode").unwrap()], "run");
}

#[test]
fn start_up_ramp_goes_from_the_measured_pose_to_the_stand_pose() {
    let a = telemetry(1);
    let header: Vec<&str> = a.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<f64>> =
        a.lines().skip(1).map(|l| l.split(',').map(|x| x.parse::<f64>().unwrap_or(f64::NAN)).collect()).collect();
    let (tk, qk) = (col("target_r_knee"), col("q_r_knee"));
    assert!((rows[0][tk] - rows[0][qk]).abs() < 1e-6, "first target = measured pose");
    assert_eq!(a.lines().nth(1).unwrap().split(',').nth(3), Some("ramp"));
    // Ramp (2 s) ends at the stand pose, before the gait fades in.
    assert!((rows[250][tk] - (-0.6)).abs() < 1e-6, "{}", rows[250][tk]);
    // Targets never move faster than the configured velocity limit (per 8 ms tick).
    let vmax = ControlConfig::load(root().join("config/control/default.toml")).unwrap().safety.max_velocity_rad_s;
    for w in rows.windows(2) {
        assert!((w[1][tk] - w[0][tk]).abs() <= vmax * 0.008 + 1e-9);
    }
}

#[test]
fn a_fall_puts_the_robot_in_its_safe_state() {
    // A tilt limit the standing robot already exceeds: detected after fall_ticks ticks.
    let cfg = config_with("max_tilt_rad = 0.6 ", "max_tilt_rad = 0.001 ");
    let s = simulate(&Scenario { control: Some(cfg.path().to_path_buf()), ..args(2.0) }).unwrap();
    let k = s.robots[0].fall_tick.expect("fall detected");
    assert!((2..50).contains(&k), "fall_ticks = 3 readings above the limit: {s}");
    assert_eq!(s.ended_by(), "all robots safe");
    assert_eq!(s.ticks, k + 1, "the safe state is entered in the detecting tick");
}

#[test]
fn several_robots_share_the_loop() {
    let s = simulate(&Scenario { robots: Some(2), stand: true, ..args(1.0) }).unwrap();
    assert_eq!(s.robots.len(), 2);
    assert!(s.robots.iter().all(|r| r.fall_tick.is_none() && r.max_tilt_rad < 0.15), "{s}");
}

#[test]
fn config_errors_name_the_file_and_key() {
    let f = config_with("physics_hz = 500.0", "physics_hz = 300.0");
    let e = ControlConfig::load(f.path()).unwrap_err().to_string();
    assert!(e.contains("rates.physics_hz") && e.contains(&f.path().display().to_string()), "{e}");
    let f = config_with("r_knee = [-2.199114857512855, 0.3141592653589793]", "");
    let e = ControlConfig::load(f.path()).unwrap_err().to_string();
    assert!(e.contains("limits.r_knee"), "{e}");
    let f = config_with("channel = \"r_knee\"", "channel = \"r_kne\"");
    let e = simulate(&Scenario { control: Some(f.path().to_path_buf()), ..args(0.1) }).unwrap_err().to_string();
    assert!(e.contains("joints[6].channel") && e.contains("r_kne"), "{e}");
    let f = config_with("on_fall = \"hold\"", "on_fall = \"explode\"");
    assert!(ControlConfig::load(f.path()).is_err());
}

#[test]
fn realtime_run_is_paced_and_lock_step_is_not() {
    let s = Runner::new(&Scenario { stand: true, ..args(0.4) }).realtime(true).sim().unwrap().summary;
    assert_eq!(s.ticks, 50);
    // Paced: the wall clock cannot run ahead of the deadlines (49 periods after the first tick).
    assert!(s.wall_time_s >= 49.0 * 0.008, "{s}");
    assert_eq!(s.timing.ticks, 49, "one period per tick after the first: {s}");
    assert!(s.paced && !simulate(&args(0.1)).unwrap().paced);
}

#[test]
fn a_closed_stdout_ends_sim_and_sweep_quietly() {
    // `synergait sim --json | head -c 0`: the reader is gone before the summary is printed.
    for args in [
        &["sim", "--duration", "0.5", "--json"][..],
        &["sim", "--duration", "0.5"][..],
        &["sweep", "--trials", "1", "--push-trials", "0", "--duration", "0.5", "--json"][..],
    ] {
        let mut child = std::process::Command::new(synergait_system_tests::BIN)
            .args(args)
            .current_dir(root())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}
