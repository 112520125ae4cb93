//! Nothing lost: an output path that is one of a run's inputs is refused before anything is
//! written, whatever the subcommand.

use std::process::Command;

use synergait_system_tests::{root, BIN};

#[test]
fn a_telemetry_log_over_the_model_or_the_config_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("m.toml");
    std::fs::copy(root().join("config/models/op3-walk.toml"), &model).unwrap();
    let before = std::fs::read(&model).unwrap();
    let out = Command::new(BIN)
        .args(["sim", "--duration", "0.5", "--model"])
        .arg(&model)
        .arg("--log")
        .arg(&model)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("--log") && err.contains("the synergy model") && err.contains("refusing"), "{err}");
    assert_eq!(std::fs::read(&model).unwrap(), before, "the model was changed");

    let cfg = dir.path().join("c.toml");
    let text = std::fs::read_to_string(root().join("config/control/default.toml")).unwrap();
    // The copy's relative paths must resolve from the temporary directory.
    let shipped = root().join("config/control");
    let text = text.replace("\"../", &format!("\"{}/../", shipped.display()));
    std::fs::write(&cfg, &text).unwrap();
    std::fs::create_dir(dir.path().join("sub")).unwrap();
    let out = Command::new(BIN)
        .args(["sim", "--duration", "0.5", "--config"])
        .arg(&cfg)
        .arg("--log")
        .arg(dir.path().join("sub/../c.toml"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("the control config") && err.contains("refusing"), "{err}");
    assert_eq!(std::fs::read_to_string(&cfg).unwrap(), text, "the config was changed");
}

#[test]
fn retarget_over_its_own_clip_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let bvh = dir.path().join("clip.bvh");
    std::fs::write(&bvh, "HIERARCHY\n").unwrap();
    let out = Command::new(BIN)
        .args(["retarget", "--config"])
        .arg(root().join("config/retarget/op3.toml"))
        .arg("--bvh")
        .arg(&bvh)
        .arg("-o")
        .arg(&bvh)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("the clip (--bvh)") && err.contains("refusing"), "{err}");
    assert_eq!(std::fs::read_to_string(&bvh).unwrap(), "HIERARCHY\n");
}

#[test]
fn a_scene_of_ten_thousand_robots_is_refused_at_once() {
    let out = Command::new(BIN).args(["sim", "--robots", "10000", "--duration", "1"]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("--robots: expected 1..=64, found 10000"), "{err}");
}

#[test]
fn a_friction_or_a_push_no_floor_or_robot_has_is_refused() {
    for (args, want) in [
        (&["--friction", "1e300"][..], "--friction: expected a friction coefficient in [0.01, 10], found 1e300"),
        (
            &["--push-at", "0.1", "--push-ns", "1e9"][..],
            "--push-ns: expected an impulse in [0, 20] N·s, found 1000000000",
        ),
    ] {
        let out = Command::new(BIN).args(["sim", "--duration", "0.5"]).args(args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?}");
        assert!(err.contains(want), "{err}");
    }
}
