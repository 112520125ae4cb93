//! Walk metrics in `synergait sim` output: `--json` is one object with the walk keys, the text
//! summary shows the walk, `--help` the flags (the odometry itself is tested in
//! `controller/tests/sim_walk_metrics.rs`).

use synergait_system_tests::{Bin, BIN};

fn bin() -> Bin {
    BIN
}

#[test]
fn sim_json_is_one_object_with_the_walk_keys() {
    let out = std::process::Command::new(bin()).args(["sim", "--duration", "2", "--json"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    let v: serde_json::Value =
        serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("not one JSON object ({e}): {text}"));
    for k in [
        "distance_m",
        "mean_speed_mps",
        "lateral_drift_m",
        "heading_change_deg",
        "falls",
        "duration_s",
        "robots",
        "loop",
    ] {
        assert!(v.get(k).is_some(), "key {k} missing: {v}");
    }
    assert_eq!(v["duration_s"].as_f64(), Some(2.0));
    assert_eq!(v["falls"].as_u64(), Some(0));
    assert_eq!(v["robots"].as_array().map(|a| a.len()), Some(1));
    assert_eq!(v["robots"][0]["samples"].as_u64(), Some(250));
    assert!(v["distance_m"].as_f64().is_some_and(|d| d.abs() < 1.0), "{v}");
    assert!(v["loop"]["work_ms_p50"].as_f64().is_some(), "{v}");
}

#[test]
fn sim_text_summary_shows_the_walk() {
    let out = std::process::Command::new(bin()).args(["sim", "--duration", "1", "--robots", "2"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    for i in 0..2 {
        let line = text
            .lines()
            .find(|l| l.starts_with(&format!("walk robot {i}:")))
            .unwrap_or_else(|| panic!("no walk line: {text}"));
        for w in ["m forward", "mean speed", "lateral drift", "heading change", "no fall"] {
            assert!(line.contains(w), "{w} missing: {line}");
        }
        assert!(text.contains(&format!("robot {i} distance_m ")), "{text}");
    }
}

#[test]
fn sim_help_shows_the_new_flags_and_the_60_s_default() {
    let out = std::process::Command::new(bin()).args(["sim", "--help"]).output().unwrap();
    let help = String::from_utf8(out.stdout).unwrap();
    assert!(help.contains("--json"), "{help}");
    assert!(help.contains("[default: 60 (the straight-walk check)"), "{help}");
}
