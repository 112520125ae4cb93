//! Push recovery on short runs (the full suite is `scripts/push-suite.py`, see the README): the
//! recommended feedback set (step adjustment, gyro balance, stability stop; opt-in in both
//! control configs) survives pushes the open-loop gait falls over, forward at 1.5 N·s and backward
//! at 1.0 N·s, on both OP3 models; the stop
//! pauses and resumes the gait after a sideways push and never fires on an unpushed walk.

use synergait::control::RunSummary;
use synergait::scenario::{Perturbations, PushSpec, Scenario};
use synergait_system_tests::{root, shared, simulate};

/// The recommended feedback parts (opt-in in `default.toml` and `menagerie.toml`).
const RECOMMENDED: [&str; 3] = ["feedback.step", "feedback.gyro", "feedback.stop"];

/// `config/control/<name>` with the `enabled` key of each table in `set` set to its value,
/// paths made absolute, in a temp file.
fn config(name: &str, set: &[(&str, bool)]) -> tempfile::NamedTempFile {
    let dir = root().join("config/control");
    let mut text = std::fs::read_to_string(dir.join(name)).unwrap();
    for (table, on) in set {
        let at = text.find(&format!("[{table}]")).unwrap_or_else(|| panic!("{name}: no [{table}]"));
        let key = at + text[at..].find("\nenabled = ").unwrap_or_else(|| panic!("{name}: [{table}] has no enabled"));
        let end = key + 1 + text[key + 1..].find('\n').unwrap();
        text.replace_range(key..end, &format!("\nenabled = {on}"));
    }
    text = text.replace("\"../", &format!("\"{}/../", dir.display()));
    let mut f = tempfile::Builder::new().suffix(".toml").tempfile().unwrap();
    std::io::Write::write_all(&mut f, text.as_bytes()).unwrap();
    f
}

/// Seed `seed`'s 16 s walk with a push of `ns` N·s toward `dir` at 10 + 0.07·seed s (the push
/// suite's protocol).
fn pushed(cfg: &std::path::Path, seed: u64, ns: f64, dir: &str) -> RunSummary {
    let at = 10.0 + 0.07 * seed as f64;
    simulate(&Scenario {
        control: Some(cfg.to_path_buf()),
        duration_s: 16.0,
        seed,
        perturbations: Perturbations { push: Some(PushSpec::new(at, ns, dir.parse().unwrap())), ..Default::default() },
        ..Scenario::default()
    })
    .unwrap()
}

/// Every seed survives `ns` toward `dir` with the three parts on; with them off, at least
/// `min_falls_off` of them fall.
fn survives_and_falls_without(
    name: &str,
    seeds: std::ops::RangeInclusive<u64>,
    ns: f64,
    dir: &str,
    min_falls_off: usize,
) {
    let on = config(name, &RECOMMENDED.map(|t| (t, true)));
    let off = config(name, &RECOMMENDED.map(|t| (t, false)));
    let mut fell_off = 0;
    for seed in seeds.clone() {
        let s = pushed(on.path(), seed, ns, dir);
        assert!(s.robots[0].fall_tick.is_none(), "{name} seed {seed}: fell after {ns} N·s toward {dir}\n{s}");
        fell_off += usize::from(pushed(off.path(), seed, ns, dir).robots[0].fall_tick.is_some());
    }
    assert!(
        fell_off >= min_falls_off,
        "{name}: open loop {ns} N·s toward {dir} should topple the gait (fell {fell_off} of {:?})",
        seeds
    );
}

#[test]
fn forward_pushes_of_1_5_ns_are_survived_with_the_feedback_and_not_without() {
    survives_and_falls_without("default.toml", 3..=5, 1.5, "1,0", 3);
}

#[test]
fn backward_pushes_of_1_0_ns_are_survived_with_the_feedback_and_not_without() {
    survives_and_falls_without("default.toml", 1..=4, 1.0, "-1,0", 3);
}

#[test]
fn the_menagerie_op3_survives_forward_pushes_of_1_5_ns_with_the_feedback_and_not_without() {
    if shared("data/robots/robotis_op3/scene_lite.xml", "the_menagerie_op3_survives_forward_pushes").is_none() {
        return;
    }
    survives_and_falls_without("menagerie.toml", 3..=4, 1.5, "1,0", 2);
}

#[test]
fn the_stability_stop_pauses_and_resumes_the_gait() {
    let cfg = config("default.toml", &RECOMMENDED.map(|t| (t, true)));
    // Sideways pushes of 1.0 N·s tip the torso beyond the stop's bound.
    let mut stopped = 0;
    for seed in 3..=5 {
        let s = pushed(cfg.path(), seed, 1.0, "left");
        let r = &s.robots[0];
        let st = r.stability_stops;
        if r.fall_tick.is_none() && st.count > 0 {
            stopped += 1;
            let first = st.first_s.unwrap();
            assert!((10.0..12.0).contains(&first), "the stop follows the push: {st:?}");
            // Paused for at least the hold, and not for the rest of the run: it resumed.
            assert!(st.paused_s > 0.5 && st.paused_s < 16.0 - first, "paused, then resumed: {st:?}");
        }
    }
    assert!(stopped >= 2, "stops survived in {stopped} of 3");
    // Unpushed, the gait's own sway never stops it.
    let s = simulate(&Scenario {
        control: Some(cfg.path().to_path_buf()),
        duration_s: 20.0,
        seed: 2,
        ..Scenario::default()
    })
    .unwrap();
    assert_eq!(s.robots[0].stability_stops.count, 0, "{s}");
    assert!(s.robots[0].fall_tick.is_none());
}

/// `name` with the recommended parts on, the push recovery on or off, and the stop's roll bound
/// out of the way (1.5 rad: sideways pushes are left to the recovery).
fn with_recovery(name: &str, on: bool) -> tempfile::NamedTempFile {
    let f = config(
        name,
        &[("feedback.step", true), ("feedback.gyro", true), ("feedback.stop", true), ("feedback.recover", on)],
    );
    let text =
        std::fs::read_to_string(f.path()).unwrap().replace("[feedback.stop]", "[feedback.stop]\nroll_tilt_rad = 1.5");
    std::fs::write(f.path(), text).unwrap();
    f
}

#[test]
fn the_push_recovery_catches_a_sideways_push_of_1_5_ns_that_falls_without_it() {
    // On the shipped gait the recovery changes few trials (README); seed 10 is one of them.
    let (on, off) = (with_recovery("default.toml", true), with_recovery("default.toml", false));
    for seed in [1, 7, 10] {
        let s = pushed(on.path(), seed, 1.5, "right");
        assert!(s.robots[0].fall_tick.is_none(), "seed {seed}: fell after 1.5 N·s to the right with the recovery\n{s}");
        assert!(s.robots[0].push_recoveries >= 1, "seed {seed}: the recovery started (and is counted)");
    }
    let s = pushed(off.path(), 10, 1.5, "right");
    assert_eq!(s.robots[0].push_recoveries, 0, "off: no recovery counted");
    assert!(
        s.robots[0].fall_tick.is_some(),
        "seed 10 should fall after 1.5 N·s to the right without the recovery\n{s}"
    );
}
