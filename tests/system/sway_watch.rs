//! The sway watch (`[feedback.sway]`, on in the shipped control config): randomised robots on
//! the xm430 servo model with stiff, lightly damped servos tip back beyond the bound as the gait
//! fades in and fall seconds later without it; with it the gyro balance comes on and they walk.
//! The nominal robots stay within the bounds, so their walks are the same to the bit.

use std::path::{Path, PathBuf};
use std::process::Command;

use synergait_system_tests::{root, BIN};

/// The shipped control config.
fn shipped() -> PathBuf {
    root().join("config/control/default.toml")
}

/// The shipped scene of the project OP3 on the xm430 servo model.
fn xm430_scene() -> String {
    root().join("config/scenes/op3-xm430.toml").display().to_string()
}

/// The control config `control` with the sway watch off, beside it (its relative paths resolve).
fn without_watch(control: &Path) -> tempfile::NamedTempFile {
    let text = std::fs::read_to_string(control).unwrap();
    let at = text.find("[feedback.sway]").expect("the control config has [feedback.sway]");
    let on = at + text[at..].find("enabled = true").expect("[feedback.sway] is on");
    let text = format!("{}enabled = false{}", &text[..on], &text[on + "enabled = true".len()..]);
    let dir = control.parent().unwrap();
    let mut f = tempfile::Builder::new().prefix(".sway-off-").suffix(".toml").tempfile_in(dir).unwrap();
    std::io::Write::write_all(&mut f, text.as_bytes()).unwrap();
    f
}

/// `synergait sim --json` on the control config `control` with `args`, from the checkout: the
/// JSON.
fn sim(control: &Path, args: &[&str]) -> serde_json::Value {
    let o = Command::new(BIN)
        .arg("sim")
        .arg("--config")
        .arg(control)
        .args(args)
        .arg("--json")
        .current_dir(root())
        .output()
        .unwrap();
    assert!(matches!(o.status.code(), Some(0 | 4)), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn stiff_lightly_damped_xm430_robots_walk_with_the_watch_and_fall_without() {
    // `sweep --randomize` walk trials 33 and 87 on the xm430 model (damping 0.72× and 0.74×,
    // 2 and 3 ticks of latency; 87 also kp 0.91× and a 0.23 kg payload; measured: they fall at
    // 7.4 and 4.5 s without the watch and walk 30 s with it; it trips on the backward pitch at
    // 3.3 and 3.6 s).
    let (control, scene) = (shipped(), xm430_scene());
    let off = without_watch(&control);
    for seed in ["33", "87"] {
        let args = ["--randomize", "--seed", seed, "--joint-noise", "0.05", "--duration", "10", "--scene", &scene];
        let with = sim(&control, &args);
        assert_eq!(with["falls"], 0, "seed {seed} with the watch: {}", with["fall_time_s"]);
        let at = with["sway_watch"]["tripped_s"].as_f64().expect("the watch tripped");
        assert!(at > 2.0 && at < 4.0, "seed {seed}: tripped at {at} s (the gait starts at 2 s)");
        let back = -with["sway_watch"]["excess_rad"][0].as_f64().unwrap();
        assert!(back > 0.08, "seed {seed}: tipped back {back} rad");
        let without = sim(off.path(), &args);
        assert_eq!(without["falls"], 1, "seed {seed} without the watch walked");
        assert!(without["sway_watch"]["tripped_s"].is_null(), "off: it does not trip");
    }
}

#[test]
fn the_nominal_robots_do_not_trip_it_and_walk_as_without_it() {
    let (control, scene) = (shipped(), xm430_scene());
    let off = without_watch(&control);
    let mut distances = Vec::new();
    for args in [&["--duration", "10"][..], &["--duration", "10", "--scene", &scene]] {
        let with = sim(&control, args);
        let without = sim(off.path(), args);
        assert!(with["sway_watch"]["tripped_s"].is_null(), "{args:?}: {}", with["sway_watch"]);
        assert_eq!(with["falls"], 0);
        assert_eq!(with["distance_m"], without["distance_m"], "{args:?}: the same walk");
        distances.push(with["distance_m"].as_f64().unwrap());
    }
    assert_ne!(distances[0], distances[1], "the xm430 scene runs the other servo model");
}
