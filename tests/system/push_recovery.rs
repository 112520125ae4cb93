//! Push recovery on short runs (the full suite is `scripts/push-suite.py`, see the README): the
//! step adjustment and stability stop (opt-in in `[feedback]`) survive backward pushes the open-loop gait falls
//! over, the stop pauses and resumes the gait, and neither fires on an unpushed walk.

use synergait::control::RunSummary;
use synergait::scenario::{Perturbations, PushSpec, Scenario};
use synergait_system_tests::{root, simulate};

/// `config/control/default.toml` with `edits` applied, paths made absolute, in a temp file.
fn config(edits: &[(&str, &str)]) -> tempfile::NamedTempFile {
    let dir = root().join("config/control");
    let mut text = std::fs::read_to_string(dir.join("default.toml")).unwrap();
    for (from, to) in edits {
        assert!(text.contains(from), "{from}");
        text = text.replacen(from, to, 1);
    }
    text = text.replace("\"../", &format!("\"{}/../", dir.display()));
    let mut f = tempfile::Builder::new().suffix(".toml").tempfile().unwrap();
    std::io::Write::write_all(&mut f, text.as_bytes()).unwrap();
    f
}

/// Seed `seed`'s 16 s walk with a push of `ns` N·s toward `dir` at 10 + 0.07·seed s.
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

/// The step adjustment and the stability stop switched on (both ship off, opt-in).
const ON: [(&str, &str); 2] = [
    ("[feedback.step]          # step adjustment: the capture point's error moves the swing foot\nenabled = false", "[feedback.step]\nenabled = true"),
    ("[feedback.stop]          # stability stop: pause the gait and stand when the torso tips, then resume\nenabled = false", "[feedback.stop]\nenabled = true"),
];

#[test]
fn backward_pushes_are_survived_with_step_adjustment_and_stop_and_not_without() {
    let on = config(&ON);
    let off = config(&[]);
    let mut fell_off = 0;
    for seed in 1..=4 {
        let s = pushed(on.path(), seed, 1.0, "-1,0");
        assert!(s.robots[0].fall_tick.is_none(), "seed {seed}: fell with step adjustment and stop\n{s}");
        let o = pushed(off.path(), seed, 1.0, "-1,0");
        fell_off += usize::from(o.robots[0].fall_tick.is_some());
    }
    assert!(fell_off >= 3, "open loop the backward push topples the gait (fell {fell_off} of 4)");
}

#[test]
fn the_stability_stop_pauses_and_resumes_the_gait() {
    let cfg = config(&ON);
    // Sideways pushes of 1.0 N·s tip the torso beyond the stop's bound.
    let mut stopped = 0;
    for seed in 1..=3 {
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
