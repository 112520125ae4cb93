//! `synergait sweep` on short runs (table, totals, JSON), the perturbation flags of
//! `synergait sim`, and clear errors for bad flag values.

use synergait::scenario::sweep::{sweep, SweepSettings};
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
