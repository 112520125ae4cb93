//! The walking targets on short runs (the full 60 s / 20-seed sweep is `synergait sweep`, see the
//! README): the shipped walking gait, learned from the pattern demonstrations and run by the CPG,
//! walks straight, turns by morphing toward the curved styles, changes speed by morphing, and the
//! same controller walks the Menagerie OP3. The shipped model is reproduced by its recipe.

use std::path::Path;

use synergait::control::RunSummary;
use synergait::scenario::{Perturbations, PushSpec, Scenario};
use synergait_system_tests::{root, simulate, BIN};

/// `config/control/<name>` with `extra` appended (and `edits` applied), paths made absolute,
/// in a temp file.
fn config(name: &str, edits: &[(&str, &str)], extra: &str) -> tempfile::NamedTempFile {
    let dir = root().join("config/control");
    let mut text = std::fs::read_to_string(dir.join(name)).unwrap();
    for (from, to) in edits {
        assert!(text.contains(from), "{from}");
        text = text.replace(from, to);
    }
    text = text.replace("\"../", &format!("\"{}/../", dir.display()));
    text.push_str(extra);
    let mut f = tempfile::Builder::new().suffix(".toml").tempfile().unwrap();
    std::io::Write::write_all(&mut f, text.as_bytes()).unwrap();
    f
}

fn run(cfg: &Path, duration: f64, seed: u64) -> RunSummary {
    simulate(&Scenario { control: Some(cfg.to_path_buf()), duration_s: duration, seed, ..Scenario::default() }).unwrap()
}

fn shared_available(test: &str) -> bool {
    synergait_system_tests::shared("data/robots/robotis_op3/scene_lite.xml", test).is_some()
}

/// Straight-walk targets: no fall, mean speed >= 0.15 m/s, lateral drift < 10 % of distance.
fn assert_walks_straight(s: &RunSummary, what: &str) {
    let r = &s.robots[0];
    let o = &r.odometry;
    assert!(r.fall_tick.is_none(), "{what}: fell\n{s}");
    assert!(o.mean_speed_mps >= 0.15, "{what}: mean speed {:.3} m/s\n{s}", o.mean_speed_mps);
    assert!(
        o.lateral_drift_m.abs() < 0.1 * o.distance_m,
        "{what}: drift {:.3} m over {:.3} m\n{s}",
        o.lateral_drift_m,
        o.distance_m
    );
}

#[test]
fn the_project_op3_walks_straight() {
    let cfg = config("default.toml", &[], "");
    for seed in 1..=3 {
        let s = run(cfg.path(), 20.0, seed);
        assert_walks_straight(&s, &format!("seed {seed}"));
        assert!(s.robots[0].odometry.distance_m > 2.5, "{s}");
    }
}

#[test]
fn the_project_op3_walks_straight_and_turns_on_the_realistic_servo_model() {
    // The shipped xm430 scene (config/scenes/op3-xm430.toml) under the shipped control config.
    let scene = root().join("config/scenes/op3-xm430.toml");
    let sim = |cfg: &Path, duration: f64, seed: u64| {
        let s = Scenario {
            control: Some(cfg.to_path_buf()),
            scene: Some(scene.clone()),
            duration_s: duration,
            seed,
            ..Scenario::default()
        };
        simulate(&s).unwrap()
    };
    let cfg = config("default.toml", &[], "");
    for seed in 1..=2 {
        let s = sim(cfg.path(), 20.0, seed);
        assert_walks_straight(&s, &format!("xm430, seed {seed}"));
        // The xm430 servos walk it further than the flat ones (3.30 m against 2.89 m in 20 s).
        assert!(s.robots[0].odometry.distance_m > 3.1, "xm430, seed {seed}: {s}");
    }
    let cfg = config(
        "default.toml",
        &[("[behaviour.heading]\nenabled = true", "[behaviour.heading]\nenabled = false")],
        "\n[[schedule]]\nat_s = 4.0\nstyle = \"left\"\n",
    );
    let s = sim(cfg.path(), 24.0, 1);
    assert!(s.robots[0].fall_tick.is_none() && s.robots[0].odometry.heading_change_deg >= 90.0, "xm430 turn: {s}");
}

#[test]
fn the_menagerie_op3_walks_straight_with_the_same_controller() {
    if !shared_available("the_menagerie_op3_walks_straight_with_the_same_controller") {
        return;
    }
    let cfg = config("menagerie.toml", &[], "");
    for seed in 1..=3 {
        assert_walks_straight(&run(cfg.path(), 20.0, seed), &format!("Menagerie seed {seed}"));
    }
}

#[test]
fn walks_under_random_friction_and_joint_offsets() {
    let cfg = config("default.toml", &[], "");
    for (seed, mu) in [(11, 0.6), (12, 0.9), (13, 1.2)] {
        let s = simulate(&Scenario {
            control: Some(cfg.path().to_path_buf()),
            duration_s: 20.0,
            seed,
            perturbations: Perturbations { friction: Some(mu), joint_noise_rad: 0.05, push: None },
            ..Scenario::default()
        })
        .unwrap();
        assert_walks_straight(&s, &format!("seed {seed}, friction {mu}"));
    }
}

#[test]
fn heading_hold_keeps_the_walk_straight_where_open_loop_drifts() {
    // Floor friction override (the floor's contact parameters win): the open-loop gait yaws.
    let on = config("default.toml", &[], "");
    let off =
        config("default.toml", &[("[behaviour.heading]\nenabled = true", "[behaviour.heading]\nenabled = false")], "");
    let args = |c: &Path| Scenario {
        control: Some(c.to_path_buf()),
        duration_s: 40.0,
        seed: 5,
        perturbations: Perturbations { friction: Some(1.0), ..Perturbations::default() },
        ..Scenario::default()
    };
    let (a, b) = (simulate(&args(on.path())).unwrap(), simulate(&args(off.path())).unwrap());
    let (ha, hb) = (a.robots[0].odometry.heading_change_deg.abs(), b.robots[0].odometry.heading_change_deg.abs());
    assert!(ha < 5.0, "heading hold: {ha:.1} deg\n{a}");
    assert!(hb > 2.0 * ha, "open loop drifts more: {hb:.1} vs {ha:.1} deg");
}

#[test]
fn a_sideways_push_mid_walk_is_survived() {
    let cfg = config("default.toml", &[], "");
    for (at, dir) in [(10.0, "left"), (10.15, "right"), (10.3, "left")] {
        let s = simulate(&Scenario {
            control: Some(cfg.path().to_path_buf()),
            duration_s: 14.0,
            perturbations: Perturbations {
                push: Some(PushSpec::new(at, 0.5, dir.parse().unwrap())),
                ..Perturbations::default()
            },
            ..Scenario::default()
        })
        .unwrap();
        assert!(s.robots[0].fall_tick.is_none(), "push at {at} s to the {dir}: fell\n{s}");
    }
}

#[test]
fn morphing_to_the_curved_style_turns_more_than_ninety_degrees_in_twenty_seconds() {
    // Heading dynamics off: the schedule alone morphs to the left-turning style at 4 s.
    let cfg = config(
        "default.toml",
        &[("[behaviour.heading]\nenabled = true", "[behaviour.heading]\nenabled = false")],
        "\n[[schedule]]\nat_s = 4.0\nstyle = \"left\"\n",
    );
    let s = run(cfg.path(), 24.0, 1);
    let o = &s.robots[0].odometry;
    assert!(s.robots[0].fall_tick.is_none(), "{s}");
    assert!(o.heading_change_deg >= 90.0, "{s}");
    assert!(o.turning_radius_m.is_finite() && o.turning_radius_m < 1.0, "turning radius {:.3} m", o.turning_radius_m);
    let cfg = config(
        "default.toml",
        &[("[behaviour.heading]\nenabled = true", "[behaviour.heading]\nenabled = false")],
        "\n[[schedule]]\nat_s = 4.0\nstyle = \"right\"\n",
    );
    let s = run(cfg.path(), 24.0, 1);
    assert!(s.robots[0].fall_tick.is_none() && s.robots[0].odometry.heading_change_deg <= -90.0, "{s}");
}

#[test]
fn the_heading_dynamics_turns_to_a_goal_and_holds_it() {
    let cfg = config("default.toml", &[], "\n[[schedule]]\nat_s = 5.0\nheading_deg = 90.0\n");
    let s = run(cfg.path(), 20.0, 2);
    let o = &s.robots[0].odometry;
    assert!(s.robots[0].fall_tick.is_none(), "{s}");
    assert!((o.heading_change_deg - 90.0).abs() < 10.0, "{s}");
}

#[test]
fn slow_and_fast_morphs_change_speed_without_a_fall() {
    let speed = |style: &str| {
        let cfg = config("default.toml", &[], &format!("\n[[schedule]]\nat_s = 3.0\nstyle = \"{style}\"\n"));
        let s = run(cfg.path(), 16.0, 1);
        assert!(s.robots[0].fall_tick.is_none(), "{style}: {s}");
        s.robots[0].odometry.mean_speed_mps
    };
    let (slow, fast) = (speed("slow"), speed("fast"));
    assert!(fast > 1.5 * slow, "fast {fast:.3} m/s vs slow {slow:.3} m/s");
    // Back and forth during one walk.
    let cfg = config("default.toml", &[], "\n[[schedule]]\nat_s = 6.0\nstyle = \"fast\"\n[[schedule]]\nat_s = 10.0\nstyle = \"slow\"\n[[schedule]]\nat_s = 14.0\nstyle = \"fast\"\n");
    let s = run(cfg.path(), 20.0, 3);
    assert!(s.robots[0].fall_tick.is_none(), "{s}");
}

#[test]
fn schedule_errors_name_the_key() {
    let cfg = config("default.toml", &[], "\n[[schedule]]\nat_s = 3.0\nstyle = \"moonwalk\"\n");
    let e = simulate(&Scenario { control: Some(cfg.path().to_path_buf()), duration_s: 0.1, ..Scenario::default() })
        .unwrap_err()
        .to_string();
    assert!(e.contains("schedule[0].style") && e.contains("moonwalk"), "{e}");
    let cfg =
        config("default.toml", &[("gain = 0.5               # fraction", "gain = 2.5               # fraction")], "");
    let e = synergait::control::ControlConfig::load(cfg.path()).unwrap_err().to_string();
    assert!(e.contains("feedback.phase_reset.gain"), "{e}");
}

#[test]
fn phase_resetting_entrains_the_oscillators_without_breaking_the_walk() {
    let on = config("default.toml", &[("[feedback.phase_reset]   # oscillator phase pulled to the calibrated touch-down phase at each touch-down\nenabled = false", "[feedback.phase_reset]\nenabled = true")], "");
    let s = run(on.path(), 20.0, 1);
    assert_walks_straight(&s, "phase reset on");
    // Calibration 3 s after the fade (4 s), then one reset per touch-down: ~2 per 0.6 s cycle.
    let n = s.robots[0].phase_resets;
    assert!((30..=60).contains(&n), "{n} resets in 13 s\n{s}");
    let off = run(&root().join("config/control/default.toml"), 20.0, 1);
    assert_eq!(off.robots[0].phase_resets, 0);
}

#[test]
fn the_menagerie_op3_turns_on_the_spot_without_falling() {
    if !shared_available("the_menagerie_op3_turns_on_the_spot_without_falling") {
        return;
    }
    let cfg = config(
        "menagerie.toml",
        &[("[behaviour.heading]\nenabled = true", "[behaviour.heading]\nenabled = false")],
        "\n[[schedule]]\nat_s = 4.0\nstyle = \"left\"\n",
    );
    for seed in 1..=3 {
        let s = run(cfg.path(), 24.0, seed);
        assert!(s.robots[0].fall_tick.is_none() && s.robots[0].odometry.heading_change_deg >= 90.0, "seed {seed}\n{s}");
    }
}

#[test]
fn cli_steers_with_heading_and_style_goals() {
    let bin = BIN;
    let out = std::process::Command::new(bin)
        .args(["sim", "--duration", "14", "--heading-at", "4=-45", "--style-at", "9=fast", "--json"])
        .current_dir(root())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let h = j["heading_change_deg"].as_f64().unwrap();
    assert!((h + 45.0).abs() < 10.0 && j["falls"] == 0, "{j}");
    for (flag, value, expect) in [
        ("--style-at", "3=moonwalk", "moonwalk"),
        ("--heading-at", "x=10", "not a time"),
        ("--style-at", "5", "SECONDS=VALUE"),
    ] {
        let out = std::process::Command::new(bin)
            .args(["sim", "--duration", "1", flag, value])
            .current_dir(root())
            .output()
            .unwrap();
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && e.contains(expect), "{flag} {value}: {e}");
    }
}

/// The project OP3's soles collide with each other (config/robots/op3.xml), as the real feet do:
/// the curved styles, learned from a pattern that widens the stance for toed-in feet, turn
/// without one foot touching the other, and on the realistic servo model too.
#[test]
fn the_curved_styles_turn_with_colliding_soles_without_the_feet_touching() {
    for (style, scene) in [("left", None), ("right", None), ("left", Some("config/scenes/op3-xm430.toml"))] {
        let mut args =
            vec!["sim", "--duration", "16", "--style-at", if style == "left" { "4=left" } else { "4=right" }];
        args.extend(["--no-heading-hold", "--json"]);
        if let Some(s) = scene {
            args.extend(["--scene", s]);
        }
        let out = std::process::Command::new(BIN).args(&args).current_dir(root()).output().unwrap();
        assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
        let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let (h, soles) = (j["heading_change_deg"].as_f64().unwrap(), &j["sole_clearance"]);
        println!("{style} {scene:?}: {h:.0} deg, soles {soles}");
        assert!(j["falls"] == 0 && h.abs() > 600.0 && h.signum() == if style == "left" { 1.0 } else { -1.0 }, "{j}");
        assert_eq!(soles["touching_share"].as_f64(), Some(0.0), "{args:?}: {soles}");
        assert!(soles["min_m"].as_f64().unwrap() > 0.002, "{args:?}: {soles}");
    }
}

/// The fast gait (`config/models/op3-fast.toml`, from `config/gaits/op3-fast.toml`) on the
/// realistic servo model: a quarter metre per second with the knees at the servos' limit on few
/// ticks (measured over 60 s: 0.270 m/s, knees 1.8 %), and its curved style still turns with the
/// feet apart.
#[test]
fn the_fast_gait_walks_a_quarter_metre_a_second_on_the_realistic_servo_model() {
    let sim = |extra: &[&str]| {
        let mut args =
            vec!["sim", "--model", "config/models/op3-fast.toml", "--scene", "config/scenes/op3-xm430.toml", "--json"];
        args.extend(extra);
        let out = std::process::Command::new(BIN).args(&args).current_dir(root()).output().unwrap();
        assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()
    };
    let j = sim(&["--duration", "20"]);
    let (v, knees) = (j["mean_speed_mps"].as_f64().unwrap(), j["servo_saturation"]["knees"].as_f64().unwrap());
    println!("fast gait, 20 s: {v:.3} m/s, knees {:.1} %", 100.0 * knees);
    assert!(j["falls"] == 0 && v >= 0.25 && knees < 0.05, "{j}");
    let j = sim(&["--duration", "12", "--style-at", "4=left", "--no-heading-hold"]);
    let h = j["heading_change_deg"].as_f64().unwrap();
    assert!(j["falls"] == 0 && h > 300.0, "{j}");
    assert_eq!(j["sole_clearance"]["touching_share"].as_f64(), Some(0.0), "{}", j["sole_clearance"]);
}
