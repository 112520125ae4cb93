//! `synergait sweep` on short runs (table, totals, JSON), the perturbation flags of
//! `synergait sim`, and clear errors for bad flag values.

use synergait::scenario::sweep::{sweep, PushDir, RandomRanges, SweepSettings};
use synergait::scenario::{Perturbations, PushSpec, Scenario};
use synergait_system_tests::{simulate, Bin, BIN};

fn bin() -> Bin {
    BIN
}

fn run(args: &[&str]) -> (bool, String, String) {
    let o = std::process::Command::new(bin()).args(args).output().unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn sweep_prints_the_table_and_the_totals() {
    let (ok, out, err) = run(&["sweep", "--trials", "2", "--push-trials", "2", "--duration", "2", "--push-at", "1"]);
    assert!(ok, "{err}");
    let lines: Vec<&str> = out.lines().collect();
    assert!(
        lines[0].split_whitespace().eq([
            "kind",
            "seed",
            "friction",
            "noise_rad",
            "push",
            "survived",
            "distance_m",
            "speed_mps",
            "drift_m",
            "turn_deg",
            "fall_s"
        ]),
        "{out}"
    );
    let rows: Vec<Vec<&str>> = lines[1..5].iter().map(|l| l.split_whitespace().collect()).collect();
    assert_eq!(
        rows.iter().map(|r| (r[0], r[1])).collect::<Vec<_>>(),
        [("walk", "1"), ("walk", "2"), ("push", "1001"), ("push", "1002")],
        "{out}"
    );
    for r in &rows[..2] {
        let mu: f64 = r[2].parse().unwrap();
        assert!((0.6..=1.2).contains(&mu), "friction {mu}: {out}");
        assert_eq!(r[3], "0.050");
    }
    assert_eq!((rows[2][4], rows[3][4]), ("left", "right"), "alternating push sides: {out}");
    assert!(out.contains("walked 2/2 (2 s without a fall)"), "{out}");
    assert!(out.contains("pushes survived 2/2 (0.5 N·s at 1 s)"), "{out}");
}

#[test]
fn sweep_json_has_every_trial_and_the_totals() {
    let (ok, out, err) =
        run(&["sweep", "--trials", "2", "--push-trials", "0", "--duration", "2", "--json", "--threads", "2"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("{e}: {out}"));
    assert_eq!(v["walk_trials"], 2);
    assert_eq!(v["walked"], 2);
    assert_eq!(v["push_trials"], 0);
    let t = v["trials"].as_array().unwrap();
    assert_eq!(t.len(), 2);
    for k in ["kind", "seed", "friction", "survived", "distance_m", "mean_speed_mps", "lateral_drift_m", "fall_time_s"]
    {
        assert!(t[0].get(k).is_some(), "{k} missing: {}", t[0]);
    }
    assert_ne!(t[0]["friction"], t[1]["friction"], "each seed draws its own friction");
}

#[test]
fn sweep_is_deterministic_and_threads_do_not_change_it() {
    let a = SweepSettings {
        trials: 2,
        push_trials: 1,
        duration: 1.5,
        push_at: Some(0.5),
        threads: Some(1),
        ..SweepSettings::default()
    };
    let one = sweep(&a).unwrap();
    let two = sweep(&SweepSettings { threads: Some(2), ..a }).unwrap();
    assert_eq!(one, two);
}

#[test]
fn a_big_push_knocks_the_robot_over_and_the_sweep_counts_it() {
    // 6 N·s is about 2 m/s of sideways velocity for a 3.15 kg robot: it falls.
    let a = SweepSettings {
        trials: 0,
        push_trials: 1,
        duration: 3.0,
        push_at: Some(0.5),
        push_ns: 6.0,
        ..SweepSettings::default()
    };
    let r = sweep(&a).unwrap();
    assert_eq!((r.pushes_survived, r.push_trials), (0, 1), "{r}");
    let t = &r.trials[0];
    assert!(t.fall_time_s.is_some_and(|f| f > 0.5 && f < 3.0), "{r}");
    assert!(t.lateral_drift_m > 0.05, "pushed left (+Y): {r}");
}

#[test]
fn sim_flags_apply_the_perturbations() {
    // Joint noise changes the run; the same seed repeats it exactly.
    let base = synergait_system_tests::scenario(1.0);
    let plain = simulate(&base).unwrap();
    let noisy = simulate(&Scenario {
        perturbations: Perturbations { joint_noise_rad: 0.05, ..Perturbations::default() },
        ..base.clone()
    })
    .unwrap();
    let again = simulate(&Scenario {
        perturbations: Perturbations { joint_noise_rad: 0.05, ..Perturbations::default() },
        ..base.clone()
    })
    .unwrap();
    // (Debug text: the NaN radius of a straight run compares unequal to itself.)
    let dbg = |s: &synergait::control::RunSummary| format!("{:?}", s.robots[0].odometry);
    assert_ne!(dbg(&plain), dbg(&noisy));
    assert_eq!(dbg(&noisy), dbg(&again));
    // A push at 0.2 s (still standing: the feet hold, the torso sways sideways by millimetres and
    // springs back; the direction is checked in sim/tests/perturb.rs and the big-push test).
    let pushed = simulate(&Scenario {
        perturbations: Perturbations {
            push: Some(PushSpec::new(0.2, 0.5, "right".parse().unwrap())),
            ..Perturbations::default()
        },
        ..base.clone()
    })
    .unwrap();
    let (dy0, dy) = (plain.robots[0].odometry.max_lateral_m, pushed.robots[0].odometry.max_lateral_m);
    assert!(dy > 0.003 && dy > 10.0 * dy0, "pushed: max sideways {dy} m (unpushed {dy0} m)");
}

#[test]
fn bad_flag_values_are_clear_errors() {
    for (args, want) in [
        (
            &["sim", "--duration", "2", "--friction=0"][..],
            "--friction: expected a friction coefficient in [0.01, 10], found 0.0",
        ),
        (&["sim", "--duration", "2", "--joint-noise", "2"][..], "--joint-noise: expected radians in [0, 0.5], found 2"),
        (
            &["sim", "--duration", "2", "--push-at", "5"][..],
            "--push-at: expected seconds in [0, --duration = 2), found 5",
        ),
        (
            &["sim", "--duration", "2", "--push-at", "1", "--push-window", "0"][..],
            "--push-window: expected seconds > 0",
        ),
        (&["sim", "--push-dir", "up"][..], "invalid value 'up' for '--push-dir <DIR>'"),
        (&["sweep", "--duration", "0"][..], "--duration: expected seconds > 0, found 0"),
        (
            &["sweep", "--friction-min", "1.0", "--friction-max", "0.8"][..],
            "--friction-max: expected a coefficient >= --friction-min (1), found 0.8",
        ),
        (&["sweep", "--trials", "0", "--push-trials", "0"][..], "expected at least one trial"),
        (&["sweep", "--threads", "0"][..], "--threads: expected at least 1, found 0"),
        (
            &["sweep", "--push-dir", "up"][..],
            "push direction 'up': expected sideways, left, right, forward, backward or any",
        ),
        (&["sweep", "--ranges", "x.toml"][..], "the following required arguments were not provided:\n  --randomize"),
        (
            &["sweep", "--duration", "4", "--push-at", "9"][..],
            "--push-at: expected seconds in [0, --duration = 4), found 9",
        ),
    ] {
        let (ok, _, err) = run(args);
        assert!(!ok, "{args:?} should fail");
        assert!(err.contains(want), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

#[test]
fn a_randomized_sweep_records_its_draws_within_the_ranges_and_repeats() {
    let a = SweepSettings {
        trials: 2,
        push_trials: 2,
        duration: 1.0,
        push_at: Some(0.5),
        push_dir: PushDir::Any,
        randomize: Some(RandomRanges::default()),
        threads: Some(2),
        ..SweepSettings::default()
    };
    let r = sweep(&a).unwrap();
    assert_eq!(r, sweep(&a).unwrap(), "deterministic from the seeds");
    assert_eq!(r.randomize, Some(RandomRanges::default()));
    for t in &r.trials {
        let v = t.variation.unwrap_or_else(|| panic!("no variation: {r}"));
        assert!((0.7..=1.3).contains(&v.kp_scale) && (0.7..=1.3).contains(&v.damping_scale), "{v:?}");
        assert!((0.7..=1.3).contains(&v.armature_scale) && v.link_mass_spread == 0.1, "{v:?}");
        assert!((0.0..=0.3).contains(&v.payload_kg) && v.com_offset_m.iter().all(|c| c.abs() <= 0.01), "{v:?}");
        assert!(v.latency_ticks.is_some_and(|l| (1..=3).contains(&l)), "{v:?}");
        assert!(v.supply_voltage.is_some_and(|u| (10.5..=12.5).contains(&u)), "{v:?}");
        let imu = v.imu.unwrap();
        assert!(imu.gyro_bias_rad_s.iter().all(|b| b.abs() <= 0.02) && imu.gyro_noise_rad_s == 0.01, "{imu:?}");
        assert!(t.friction.is_some_and(|f| (0.4..=1.2).contains(&f)), "{t:?}");
    }
    let (a0, a1) = (r.trials[0].variation.unwrap(), r.trials[1].variation.unwrap());
    assert_ne!(a0.kp_scale, a1.kp_scale, "each trial draws its own");
    let dirs: Vec<f64> = r.trials[2..].iter().map(|t| t.push_dir_deg.unwrap()).collect();
    assert!(dirs.iter().all(|d| (-180.0..180.0).contains(d)) && dirs[0] != dirs[1], "{dirs:?}");
    assert!(r.trials[2..].iter().all(|t| t.push == Some("any")));
}

#[test]
fn a_backward_push_throws_the_robot_back_and_a_forward_one_ahead() {
    let run = |d: PushDir| {
        let a = SweepSettings {
            trials: 0,
            push_trials: 1,
            duration: 1.5,
            push_at: Some(0.5),
            push_ns: 6.0,
            push_dir: d,
            ..SweepSettings::default()
        };
        sweep(&a).unwrap()
    };
    let (back, ahead) = (run(PushDir::Backward), run(PushDir::Forward));
    assert_eq!((back.trials[0].push, back.trials[0].push_dir_deg), (Some("backward"), Some(180.0)));
    assert!(back.trials[0].distance_m < -0.05, "{back}");
    assert!(ahead.trials[0].distance_m > 0.05, "{ahead}");
    assert!(back.trials[0].lateral_drift_m.abs() < 0.05, "straight back: {back}");
}

#[test]
fn the_randomized_table_shows_the_draws_and_a_ranges_file_sets_them() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("ranges.toml");
    std::fs::write(&f, "[randomize]\nkp = 0.0\nlatency_ticks = [2, 2]\nsupply_voltage = [12.0, 12.0]\n").unwrap();
    let f = f.to_str().unwrap();
    let args = ["sweep", "--randomize", "--ranges", f, "--trials", "1", "--push-trials", "1", "--push-dir", "backward"];
    let (ok, out, err) = run(&[&args[..], &["--duration", "1", "--push-at", "0.5"]].concat());
    assert!(ok, "{err}");
    let lines: Vec<Vec<&str>> = out.lines().map(|l| l.split_whitespace().collect()).collect();
    assert_eq!(&lines[0][11..], ["kp", "damp", "arm", "load", "com_mm", "lat", "volt"], "{out}");
    assert_eq!((lines[1][11], lines[1][16], lines[1][17]), ("1.00", "2", "12.00"), "{out}");
    assert_eq!((lines[2][0], lines[2][4]), ("push", "backward"), "{out}");
    std::fs::write(dir.path().join("bad.toml"), "[randomize]\nkp = 2.0\n").unwrap();
    let bad = dir.path().join("bad.toml");
    let (ok, _, err) = run(&["sweep", "--randomize", "--ranges", bad.to_str().unwrap(), "--duration", "1"]);
    assert!(!ok && err.contains("bad.toml: randomize.kp: expected a fraction in [0, 0.9), found 2"), "{err}");
    std::fs::write(dir.path().join("typo.toml"), "[randomize]\nkpp = 0.1\n").unwrap();
    let typo = dir.path().join("typo.toml");
    let (ok, _, err) = run(&["sweep", "--randomize", "--ranges", typo.to_str().unwrap(), "--duration", "1"]);
    assert!(!ok && err.contains("typo.toml") && err.contains("kpp"), "{err}");
}

#[test]
fn sim_randomize_reruns_the_sweep_trial_of_its_seed() {
    // Walk trials 3 and 4 of a randomised sweep, and `sim --randomize` with their seeds and the
    // sweep's joint offsets: the same draw, the same walk to the bit.
    let sweep = ["sweep", "--randomize", "--trials", "2", "--seed", "3", "--push-trials", "0", "--duration", "3"];
    let (ok, out, err) = run(&[&sweep[..], &["--json"]].concat());
    assert!(ok, "{err}");
    let trials = serde_json::from_str::<serde_json::Value>(&out).unwrap()["trials"].as_array().unwrap().clone();
    assert_eq!(trials.len(), 2);
    for t in &trials {
        let seed = t["seed"].as_u64().unwrap().to_string();
        let args = ["sim", "--randomize", "--seed", &seed, "--joint-noise", "0.05", "--duration", "3", "--json"];
        let o = std::process::Command::new(bin()).args(args).output().unwrap();
        let sim: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(sim["variation"], t["variation"], "seed {seed}: the sweep's draw");
        assert_eq!(sim["distance_m"], t["distance_m"], "seed {seed}: the sweep's walk");
        assert_eq!(sim["randomize"]["kp"], 0.3, "seed {seed}: the default ranges are recorded");
    }
    assert_ne!(trials[0]["variation"], trials[1]["variation"], "each seed draws its own");
    // The text summary names the draw; friction is part of the draw, so --friction is refused.
    let (_, out, _) = run(&["sim", "--randomize", "--seed", "3", "--duration", "1"]);
    assert!(out.contains("variation (sweep --randomize, seed 3): kp ×"), "{out}");
    let (ok, _, err) = run(&["sim", "--randomize", "--friction", "0.8", "--duration", "1"]);
    assert!(!ok && err.contains("--randomize") && err.contains("--friction"), "{err}");
    let (ok, _, err) = run(&["sim", "--ranges", "x.toml", "--duration", "1"]);
    assert!(!ok && err.contains("--randomize"), "{err}");
}

#[test]
fn sweep_and_sim_run_the_xm430_scene_and_sim_reruns_its_randomised_trial() {
    // The shipped xm430 scene puts the realistic servo model under the default control config:
    // the sweep's trial and `sim --randomize` with its seed walk the same to the bit, and not as
    // the flat servos of the config's own scene do.
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/scenes/op3-xm430.toml");
    let trial = |extra: &[&str]| {
        let sweep = ["sweep", "--randomize", "--trials", "1", "--seed", "5", "--push-trials", "0", "--duration", "4"];
        let (ok, out, err) = run(&[&sweep[..], extra, &["--json"]].concat());
        assert!(ok, "{err}");
        serde_json::from_str::<serde_json::Value>(&out).unwrap()["trials"][0].clone()
    };
    let (xm430, flat) = (trial(&["--scene", scene]), trial(&[]));
    assert_eq!(xm430["variation"], flat["variation"], "the scene does not change the draw");
    assert_ne!(xm430["distance_m"], flat["distance_m"], "but the servos: {xm430} / {flat}");
    let args =
        ["sim", "--randomize", "--seed", "5", "--joint-noise", "0.05", "--duration", "4", "--json", "--scene", scene];
    let o = std::process::Command::new(bin()).args(args).output().unwrap();
    let sim: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(sim["variation"], xm430["variation"], "the sweep's draw: {sim}");
    assert_eq!(sim["distance_m"], xm430["distance_m"], "the sweep's walk: {sim}");
    assert_eq!(sim["servo_saturation"]["model"], "xm430", "{sim}");
    let (ok, _, err) =
        run(&["sweep", "--scene", "no-such-scene.toml", "--trials", "1", "--push-trials", "0", "--duration", "1"]);
    assert!(!ok && err.contains("no-such-scene.toml"), "{err}");
}

#[test]
fn the_servo_flag_puts_the_xm430_model_on_any_scene() {
    // `--servo FILE` swaps every robot's servo model, on the config's own scene as the shipped
    // xm430 scene does (the same walk to the bit), and on a multi-robot scene.
    let servo = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/robots/servo-xm430.toml");
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/scenes/op3-xm430.toml");
    let sim = |extra: &[&str]| {
        let (ok, out, err) = run(&[&["sim", "--duration", "4", "--json"][..], extra].concat());
        assert!(ok, "{extra:?}: {err}");
        serde_json::from_str::<serde_json::Value>(&out).unwrap()
    };
    let (flag, shipped, flat) = (sim(&["--servo", servo]), sim(&["--scene", scene]), sim(&[]));
    assert_eq!(flag["distance_m"], shipped["distance_m"], "{flag} / {shipped}");
    assert_eq!(flag["servo_saturation"]["model"], "xm430");
    assert_ne!(flag["distance_m"], flat["distance_m"]);
    let follow = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/scenes/follow.toml");
    let on_scene = sim(&["--scene", follow, "--servo", servo]);
    assert_eq!(on_scene["robots"].as_array().map(Vec::len), Some(2), "{on_scene}");
    assert_eq!(on_scene["servo_saturation"]["model"], "xm430", "{on_scene}");
    // The sweep takes it too, for every trial.
    let sweep = |extra: &[&str]| {
        let args = ["sweep", "--trials", "1", "--push-trials", "0", "--duration", "3", "--json"];
        let (ok, out, err) = run(&[&args[..], extra].concat());
        assert!(ok, "{err}");
        serde_json::from_str::<serde_json::Value>(&out).unwrap()["trials"][0]["distance_m"].clone()
    };
    assert_eq!(sweep(&["--servo", servo]), sweep(&["--scene", scene]));
    // A missing or broken servo file names the flag and the file.
    let (ok, _, err) = run(&["sim", "--duration", "1", "--servo", "no-such-servo.toml"]);
    assert!(!ok && err.contains("--servo") && err.contains("no-such-servo.toml"), "{err}");
    let robot = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/robots/op3-sim.toml");
    let (ok, _, err) = run(&["sim", "--duration", "1", "--servo", robot]);
    assert!(!ok && err.contains("--servo") && err.contains("op3-sim.toml"), "{err}");
}
