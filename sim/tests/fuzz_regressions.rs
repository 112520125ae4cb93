//! Scene and robot-map inputs the parser fuzzing (`controller/tests/fuzz_parsers.rs`) found
//! crashing or accepted although invalid, kept as regressions.

mod common;

use std::path::PathBuf;

use synergait_sim::{RobotConfig, SceneConfig};

/// Writes `text` as `scenes/s.toml` in a temp dir whose `robots/` is the shipped one.
fn scene(text: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    std::os::unix::fs::symlink(common::repo().join("config/robots"), dir.path().join("robots")).unwrap();
    std::fs::create_dir(dir.path().join("scenes")).unwrap();
    let path = dir.path().join("scenes/s.toml");
    std::fs::write(&path, text).unwrap();
    (dir, path)
}

const GRID: &str =
    "physics_dt = 0.002\ncontrol_dt = 0.008\n[grid]\nconfig = \"../robots/op3-sim.toml\"\nspacing = 1.0\n";

#[test]
fn a_grid_of_too_many_robots_is_refused_not_allocated() {
    // count = i64::MAX panicked with "capacity overflow".
    for count in ["9223372036854775807", "65", "0"] {
        let (_d, p) = scene(&format!("{GRID}count = {count}\n"));
        let e = SceneConfig::load(&p).unwrap_err().to_string();
        assert!(e.contains("s.toml") && e.contains("grid.count"), "{count}: {e}");
    }
    let (_d, p) = scene(&format!("{GRID}count = 4\n"));
    assert_eq!(SceneConfig::load(&p).unwrap().robots.len(), 4);
}

#[test]
fn a_box_obstacle_with_four_edge_lengths_is_refused() {
    let base = "[[robot]]\nconfig = \"../robots/op3-sim.toml\"\nx = 0.0\ny = 0.0\n[[obstacle]]\nshape = \"box\"\nx = 1.0\ny = 0.0\n";
    let (_d, p) = scene(&format!("{base}size = [0.3, 0.3, 0.4, 9.0]\n"));
    let e = SceneConfig::load(&p).unwrap_err().to_string();
    assert!(e.contains("s.toml") && e.contains("obstacle[0].size") && e.contains("found 4"), "{e}");
    let (_d, p) = scene(&format!("{base}size = [0.3, 0.3, 0.4]\n"));
    assert_eq!(SceneConfig::load(&p).unwrap().obstacles.len(), 1);
}

#[test]
fn a_missing_robot_map_is_reported_with_the_scene_and_its_key() {
    let (_d, p) = scene("[[robot]]\nconfig = \"../robots/op3-sim.tom\"\nx = 0.0\ny = 0.0\n");
    let e = SceneConfig::load(&p).unwrap_err().to_string();
    assert!(e.contains("s.toml") && e.contains("robot[0].config") && e.contains("op3-sim.tom"), "{e}");
}

#[test]
fn numbers_beyond_1e9_in_a_scene_or_robot_map_name_their_key() {
    let (_d, p) = scene("[[robot]]\nconfig = \"../robots/op3-sim.toml\"\nx = 1e12\ny = 0.0\n");
    let e = SceneConfig::load(&p).unwrap_err().to_string();
    assert!(e.contains("s.toml") && e.contains("robot[0].x"), "{e}");
    let path = common::repo().join("config/robots/op3-sim.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let line = text.lines().find(|l| l.trim_start().starts_with("stand")).expect("a standing angle").to_string();
    let e = RobotConfig::parse(&text.replacen(&line, "stand = -1e300", 1), &path).unwrap_err().to_string();
    assert!(e.contains("op3-sim.toml") && e.contains(".stand") && e.contains("1e300"), "{e}");
}
