//! Motion capture as other exporters and other takes deliver it, built from the shared clips
//! (../shared/data/mocap): a skeleton without a chest joint, a clip of one cycle and a part,
//! a walk with a stop spliced in. Each must load, and its synergy quality must stay within 0.01
//! of the clean clip's. Skipped (with a message) when ../shared is absent.

mod demo_support;

use std::path::Path;
use std::process::Command;

use demo_support::{clip, cut, drop_joint, parse, q3_of};
use synergait::demo::{load, LoadOptions};

/// The anechoic quality with 3 sources (`synergait compare --json`).
fn q3(p: &Path) -> f64 {
    let out = Command::new(env!("CARGO_BIN_EXE_synergait"))
        .args(["compare", "--json", "--max-sources", "3"])
        .arg(p)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}: {}", p.display(), String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    v["quality"]["anechoic"][2].as_f64().unwrap()
}

#[test]
fn a_skeleton_without_a_chest_loads_with_the_chest_filled_and_fits_as_well() {
    let Some(p) = clip("bandai_dataset-1_walk_normal_001.bvh") else { return };
    let dir = tempfile::tempdir().unwrap();
    let nochest = dir.path().join("nochest.bvh");
    std::fs::write(&nochest, drop_joint(&parse(&p), "Chest").to_bvh_string()).unwrap();
    let d = load(&nochest, &LoadOptions::default()).unwrap();
    assert!(d.info.filled_identity.iter().any(|j| j == "chest"), "{:?}", d.info.filled_identity);
    let strict = LoadOptions { strict: true, ..LoadOptions::default() };
    let e = load(&nochest, &strict).unwrap_err().to_string();
    assert!(e.contains("chest"), "{e}");
    let (clean, repaired) = (q3(&p), q3(&nochest));
    eprintln!("q@3 clean {clean:.4}, without a chest {repaired:.4}");
    assert!((clean - repaired).abs() <= 0.01, "clean {clean:.4}, without a chest {repaired:.4}");
}

#[test]
fn a_clip_of_one_cycle_and_a_part_yields_its_whole_cycle() {
    let Some(p) = clip("bandai_dataset-1_walk_normal_001.bvh") else { return };
    let b = parse(&p);
    let full = load(&p, &LoadOptions::default()).unwrap();
    let period = full.cycles.period_s.unwrap();
    let frames = (1.3 * period / b.frame_time_s).round() as usize;
    let dir = tempfile::tempdir().unwrap();
    let short = dir.path().join("short.bvh");
    // From the clip's first whole cycle on (the walk's start is not steady).
    let start = (full.cycles.whole_cycles_s()[0].0 / b.frame_time_s).round() as usize;
    std::fs::write(&short, cut(&b, start, start + frames).to_bvh_string()).unwrap();
    let d = load(&short, &LoadOptions::default()).unwrap();
    assert_eq!(d.cycles.count(), 1, "{:?}", d.cycles.whole_cycles_s());
    let found = d.cycles.whole_cycles_s()[0];
    assert!((found.1 - found.0 - period).abs() < 0.03 * period, "period {period:.3} s, found {found:?}");
    // Against the same stride as the clean clip's own cycle detection cuts it.
    let clean = q3_of(full.cycle_matrix(0, 100).unwrap());
    let repaired = q3_of(d.average_cycle(100).unwrap());
    eprintln!("q@3 of one stride: clean {clean:.4}, from the 1.3-cycle clip {repaired:.4}");
    assert!((clean - repaired).abs() <= 0.01, "clean {clean:.4}, 1.3 cycles {repaired:.4}");
}
