//! The pose estimate from the robot's own sensors (joints, IMU, foot contacts or the lower foot
//! by kinematics: `controller/src/control/dead_reckoning.rs`) against MuJoCo's ground truth,
//! 20 s walks on both OP3 models, straight and turning, from several start poses.

use std::path::Path;

use synergait::control::RunSummary;
use synergait::scenario::Scenario;
use synergait_system_tests::{root, shared, simulate};

/// `config/control/<name>` with the `[odometry]` key `stance` set to `stance` and `source` to
/// `source`, its paths made absolute, in a temp file.
fn config(name: &str, stance: &str, source: &str) -> tempfile::NamedTempFile {
    let dir = root().join("config/control");
    let text = std::fs::read_to_string(dir.join(name)).unwrap();
    for key in ["\nstance = \"auto\"", "\nsource = \"estimate\""] {
        assert!(text.contains(key), "{name} has no `{key}` in [odometry]");
    }
    let text = text
        .replace("\nstance = \"auto\"", &format!("\nstance = \"{stance}\""))
        .replace("\nsource = \"estimate\"", &format!("\nsource = \"{source}\""))
        .replace("\"../", &format!("\"{}/../", dir.display()));
    let mut f = tempfile::Builder::new().suffix(".toml").tempfile().unwrap();
    std::io::Write::write_all(&mut f, text.as_bytes()).unwrap();
    f
}

fn run(cfg: &Path, s: Scenario) -> RunSummary {
    simulate(&Scenario { control: Some(cfg.to_path_buf()), ..s }).unwrap()
}

/// Every robot walked (no fall, at least 2 m of path) and its estimate ended within 2 % of the
/// path and 0.1 m at worst, heading within 1°, from the stance source `stance`.
fn assert_tracks(s: &RunSummary, stance: &str, what: &str) {
    for (i, r) in s.robots.iter().enumerate() {
        let (e, o) = (&r.estimate, &r.odometry);
        let why = format!("{what}, robot {i}: {e:?}\n{s}");
        assert!(r.fall_tick.is_none() && o.path_length_m > 2.0, "{why}");
        assert_eq!((e.source, e.stance), ("estimate", stance), "{why}");
        assert!(e.samples == s.ticks && e.stance_changes > 30, "{why}");
        assert!(e.end_error_pct_of_distance < 2.0 && e.max_error_m < 0.1, "{why}");
        assert!(e.heading_error_deg.abs() < 1.0 && e.max_heading_error_deg < 1.0, "{why}");
        // The estimate's own walk agrees with the ground truth's within the error.
        assert!((e.distance_m - o.distance_m).abs() <= e.end_error_m + 1e-9, "{why}");
        assert!((e.heading_change_deg - o.heading_change_deg).abs() < 1.0, "{why}");
    }
}

#[test]
fn the_estimate_follows_the_project_op3_straight_and_turning() {
    for stance in ["contacts", "kinematics"] {
        let cfg = config("default.toml", stance, "estimate");
        let straight = run(cfg.path(), Scenario { duration_s: 20.0, ..Scenario::default() });
        assert_tracks(&straight, stance, &format!("straight, stance from {stance}"));
        let turn = run(cfg.path(), Scenario { duration_s: 20.0, ..Scenario::default() }.heading_at(5.0, 90.0));
        assert_tracks(&turn, stance, &format!("turn, stance from {stance}"));
        assert!(turn.robots[0].odometry.heading_change_deg > 60.0, "{turn}");
    }
}

#[test]
fn the_estimate_starts_at_each_robots_place_in_the_scene() {
    // Four robots on the 1 m grid: each estimate starts at its own scene placement.
    let cfg = config("default.toml", "contacts", "estimate");
    let s = run(cfg.path(), Scenario { duration_s: 20.0, robots: Some(4), ..Scenario::default() });
    assert_tracks(&s, "contacts", "4 robots");
    let starts: Vec<[f64; 2]> = s.robots.iter().map(|r| r.odometry.start_xy_m).collect();
    assert!(starts.windows(2).all(|w| (w[0][0] - w[1][0]).hypot(w[0][1] - w[1][1]) > 0.5), "{starts:?}");
}

#[test]
fn the_estimate_follows_the_menagerie_op3() {
    if shared("data/robots/robotis_op3/scene_lite.xml", "the_estimate_follows_the_menagerie_op3").is_none() {
        return;
    }
    for stance in ["contacts", "kinematics"] {
        let cfg = config("menagerie.toml", stance, "estimate");
        let s = run(cfg.path(), Scenario { duration_s: 20.0, ..Scenario::default() });
        assert_tracks(&s, stance, &format!("Menagerie, stance from {stance}"));
    }
}

#[test]
fn ground_truth_as_the_source_is_reported_and_still_measured() {
    let cfg = config("default.toml", "auto", "ground_truth");
    let s = run(cfg.path(), Scenario { duration_s: 8.0, ..Scenario::default() });
    let e = &s.robots[0].estimate;
    assert_eq!((e.source, e.stance), ("ground_truth", "contacts"), "{s}");
    assert!(e.end_error_m < 0.05 && e.samples == s.ticks, "{e:?}");
}
