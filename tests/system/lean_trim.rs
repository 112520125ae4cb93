//! The lean trim (`[feedback.lean]`, on in the shipped configs): randomised robots whose weak
//! servos let them lean back while standing fall as the gait fades in without it, and walk with
//! it; the nominal robot's lean is within the tolerance, so its walk is the same to the bit.

use std::process::Command;

use synergait_system_tests::{root, BIN};

/// `synergait sim --json` with `args`, from the checkout: the JSON.
fn sim(args: &[&str]) -> serde_json::Value {
    let o = Command::new(BIN).arg("sim").args(args).arg("--json").current_dir(root()).output().unwrap();
    assert!(matches!(o.status.code(), Some(0 | 4)), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// The shipped control config with the lean trim off, beside it (its relative paths resolve).
fn without_trim() -> tempfile::NamedTempFile {
    let dir = root().join("config/control");
    let text = std::fs::read_to_string(dir.join("default.toml")).unwrap();
    let at = text.find("[feedback.lean]").expect("default.toml has [feedback.lean]");
    let on = at + text[at..].find("enabled = true").expect("[feedback.lean] is on");
    let text = format!("{}enabled = false{}", &text[..on], &text[on + "enabled = true".len()..]);
    let mut f = tempfile::Builder::new().prefix(".lean-off-").suffix(".toml").tempfile_in(&dir).unwrap();
    std::io::Write::write_all(&mut f, text.as_bytes()).unwrap();
    f
}

#[test]
fn weak_servo_robots_that_lean_back_walk_with_the_trim_and_fall_without() {
    // `sweep --randomize` walk trials 15 and 61 (servo kp 0.73× and 0.70×; measured: they fall at
    // 4.8 and 4.9 s without the trim, and walk 30 s with it).
    let off = without_trim();
    for seed in ["15", "61"] {
        let args = ["--randomize", "--seed", seed, "--joint-noise", "0.05", "--duration", "8"];
        let with = sim(&args);
        assert_eq!(with["falls"], 0, "seed {seed} with the trim: {}", with["fall_time_s"]);
        let trim = with["lean_trim"]["trim_rad"].as_f64().unwrap();
        let lean = with["lean_trim"]["lean_rad"].as_f64().unwrap();
        assert!(
            lean > 0.07 && trim > 0.0 && (lean - trim - 0.03).abs() < 1e-9,
            "seed {seed}: lean {lean}, trim {trim}"
        );
        let without = sim(&[&args[..], &["--config", off.path().to_str().unwrap()]].concat());
        assert_eq!(without["falls"], 1, "seed {seed} without the trim walked");
        assert!(without["lean_trim"]["lean_rad"].is_null(), "off: nothing measured");
    }
}

#[test]
fn the_nominal_robot_is_not_trimmed_and_walks_as_without_it() {
    let off = without_trim();
    let with = sim(&["--duration", "10"]);
    let without = sim(&["--duration", "10", "--config", off.path().to_str().unwrap()]);
    let lean = with["lean_trim"]["lean_rad"].as_f64().unwrap();
    assert!(lean > 0.0 && lean < 0.07, "the nominal lean {lean} rad is within the tolerance");
    assert_eq!(with["lean_trim"]["trim_rad"], 0.0);
    assert_eq!(with["distance_m"], without["distance_m"], "the same walk");
}
