//! Bad input gives typed errors naming file, line and expectation — never a panic.

use std::path::Path;
use synergait::demo::{load, load_bvh_str, load_csv_str, DemoError, JointSet, LoadOptions, TposeMode};

const SET: &str = "name='tiny'\n[[joint]]\nname='pelvis'\nroot=true\n[[joint]]\nname='knee'\n[[family]]\nname='t'\n[family.map]\npelvis=['Hips']\nknee=['Knee','LeftLeg']\n";

fn opts() -> LoadOptions {
    LoadOptions {
        joint_set: JointSet::from_toml_str(SET, Path::new("s.toml")).unwrap(),
        drop_tpose: TposeMode::Keep,
        ..LoadOptions::default()
    }
}

// line numbers: HIERARCHY=1 … MOTION=16, Frames=17, Frame Time=18, frames from 19
const HEAD: &str = "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n JOINT Knee\n {\n  OFFSET 0 -10 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  End Site\n  {\n   OFFSET 0 -10 0\n  }\n }\n}\nMOTION\n";

fn bvh(frames_decl: usize, lines: &[&str]) -> String {
    format!("{HEAD}Frames: {frames_decl}\nFrame Time: 0.0083333\n{}\n", lines.join("\n"))
}

const F: &str = "0 90 0 0 0 0 10 0 0";

fn err(text: &str) -> String {
    let e = load_bvh_str(text, Path::new("bad.bvh"), &opts()).unwrap_err();
    let m = e.to_string();
    assert!(m.starts_with("bad.bvh"), "{m}");
    m
}

#[test]
fn valid_base_file_loads() {
    let d = load_bvh_str(&bvh(3, &[F, F, F]), Path::new("ok.bvh"), &opts()).unwrap();
    assert_eq!(d.clip.frames(), 3);
}

#[test]
fn truncated_motion() {
    let m = err(&bvh(4, &[F, F]));
    assert!(m.contains("MOTION section truncated") && m.contains("expected 4 frames") && m.contains("found 2"), "{m}");
    // cut in the middle of the header
    let m = err(&format!("{HEAD}Frames: 3\n"));
    assert!(m.contains("Frame Time") && m.contains("end of file"), "{m}");
    // cut inside the hierarchy
    let m = err(&HEAD[..HEAD.find(" JOINT").unwrap()]);
    assert!(m.contains("expected") && m.contains("end of HIERARCHY"), "{m}");
}

#[test]
fn too_many_and_too_few_numbers_on_a_frame_line() {
    let m = err(&bvh(3, &[F, "0 90 0 0 0 0 10 0 0 7", F]));
    assert!(m.contains("bad.bvh:20:") && m.contains("frame 1 has 10 numbers, expected 9"), "{m}");
    let m = err(&bvh(3, &[F, F, "0 90 0 0 0 0 10 0"]));
    assert!(m.contains("bad.bvh:21:") && m.contains("frame 2 has 8 numbers, expected 9"), "{m}");
    // One frame line more than `Frames:` is accepted with a warning (as other readers do); two are not.
    let d = load_bvh_str(&bvh(2, &[F, F, F]), Path::new("bad.bvh"), &opts()).unwrap();
    assert_eq!(d.info.source_frames, 3);
    assert!(
        d.info.warnings.iter().any(|w| w.contains("bad.bvh:21:") && w.contains("one more")),
        "{:?}",
        d.info.warnings
    );
    let m = err(&bvh(2, &[F, F, F, F]));
    assert!(m.contains("bad.bvh:22:") && m.contains("expected 2 frames") && m.contains("extra frame line"), "{m}");
}

#[test]
fn non_numbers_nan_and_inf() {
    let m = err(&bvh(2, &[F, "0 90 0 0 abc 0 10 0 0"]));
    assert!(
        m.contains("bad.bvh:20:") && m.contains("Hips.Yrotation") && m.contains("expected a number, found `abc`"),
        "{m}"
    );
    let m = err(&bvh(2, &[F, "0 90 0 0 0 0 NaN 0 0"]));
    assert!(
        m.contains("bad.bvh:20:")
            && m.contains("Knee.Zrotation")
            && m.contains("expected a finite number, found `NaN`"),
        "{m}"
    );
    let m = err(&bvh(2, &["0 inf 0 0 0 0 10 0 0", F]));
    assert!(m.contains("bad.bvh:19:") && m.contains("finite") && m.contains("`inf`"), "{m}");
    let m = err(&HEAD.replace("OFFSET 0 -10 0\n  CHANNELS", "OFFSET 0 x 0\n  CHANNELS"));
    assert!(m.contains("bad.bvh:8:") && m.contains("OFFSET value") && m.contains("`x`"), "{m}");
    let m = err(&bvh(2, &[F, F]).replace("0.0083333", "-1"));
    assert!(m.contains("bad.bvh:18:") && m.contains("Frame Time"), "{m}");
}

#[test]
fn zero_or_one_frame() {
    let m = err(&bvh(0, &[]));
    assert!(m.contains("expected at least 2 frames, found 0"), "{m}");
    let m = err(&bvh(1, &[F]));
    assert!(m.contains("expected at least 2 frames, found 1"), "{m}");
    // two frames, one of them a forced-dropped T-pose
    let o = LoadOptions { drop_tpose: TposeMode::Drop, ..opts() };
    let m = load_bvh_str(&bvh(2, &[F, F]), Path::new("bad.bvh"), &o).unwrap_err().to_string();
    assert!(m.contains("expected at least 2 frames, found 1"), "{m}");
}

#[test]
fn bad_channel_declarations() {
    let m = err(&HEAD.replace("CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 3 Zrotation Xrotation"));
    assert!(m.contains("bad.bvh:10:") && m.contains("3 channel names") && m.contains("`End`"), "{m}");
    let m = err(&HEAD.replace("CHANNELS 3 Zrotation", "CHANNELS 9 Zrotation"));
    assert!(m.contains("bad.bvh:9:") && m.contains("channel count 0..=6"), "{m}");
    let m = err(&HEAD.replace("Zrotation Xrotation Yrotation", "Zrotation Wrotation Yrotation"));
    assert!(m.contains("`Wrotation`"), "{m}");
}

#[test]
fn joint_set_the_file_cannot_fill() {
    let e = load_bvh_str(&bvh(2, &[F, F]), Path::new("bad.bvh"), &LoadOptions::default()).unwrap_err();
    let m = e.to_string();
    assert!(matches!(e, DemoError::MissingJoints { .. }));
    assert!(m.contains("family `generic`") && m.contains("paper17"), "{m}");
    assert!(m.contains("missing joint(s) spine, head, l_shoulder"), "{m}");
    assert!(m.contains("l_knee: [LeftLeg, LeftLowLeg"), "{m}");
    assert!(m.contains("the skeleton's shape"), "{m}");
    assert!(!m.contains("pelvis:"), "pelvis (Hips) was found: {m}");
    // neck and chest are identity-on-missing, so they are not listed
    assert!(!m.contains("neck") && !m.contains("chest"), "{m}");
}

#[test]
fn csv_errors() {
    let o = LoadOptions::default();
    let csv = |t: &str| load_csv_str(t, Path::new("log.csv"), &o).unwrap_err().to_string();
    let m = csv("time,a,b\n0,1,2\n0.1,1,x\n");
    assert!(m.contains("log.csv:3:") && m.contains("column `b`") && m.contains("expected a number, found `x`"), "{m}");
    let m = csv("time,a,b\n0,1,2\n0.1,1\n");
    assert!(
        m.contains("log.csv:3:") && m.contains("expected 3 comma-separated fields") && m.contains("found 2"),
        "{m}"
    );
    let m = csv("sec,a\n0,1\n1,2\n");
    assert!(m.contains("log.csv:1:") && m.contains("missing column(s) time") && m.contains("[sec, a]"), "{m}");
    let m = csv("t,a\n0,1\n0.1,nan\n");
    assert!(m.contains("log.csv:3:") && m.contains("finite"), "{m}");
    let m = csv("t,a\n0,1\n0.2,2\n0.1,3\n");
    assert!(m.contains("log.csv:4:") && m.contains("strictly increasing") && m.contains("0.2"), "{m}");
    let m = csv("t,a\n0,1\n");
    assert!(m.contains("expected at least 2 frames, found 1"), "{m}");
    let m = csv("");
    assert!(m.contains("header"), "{m}");
    let o2 = LoadOptions { csv_columns: Some(vec!["a".into(), "knee".into(), "hip".into()]), ..LoadOptions::default() };
    let m = load_csv_str("time,a\n0,1\n1,2\n", Path::new("log.csv"), &o2).unwrap_err().to_string();
    assert!(m.contains("missing column(s) knee, hip") && m.contains("joint columns [a, knee, hip]"), "{m}");
}

#[test]
fn file_level_errors() {
    let m = load(Path::new("/nonexistent/x.bvh"), &LoadOptions::default()).unwrap_err().to_string();
    assert!(m.contains("/nonexistent/x.bvh") && m.contains("cannot read"), "{m}");
    let m = load(Path::new("walk.c3d"), &LoadOptions::default()).unwrap_err().to_string();
    assert!(m.contains("walk.c3d") && m.contains(".bvh or .csv"), "{m}");
    let m = err("");
    assert!(m.contains("HIERARCHY"), "{m}");
    let m = err(&HEAD.replace("MOTION\n", ""));
    assert!(m.contains("MOTION"), "{m}");
    let o = LoadOptions { rate_hz: 0.0, ..opts() };
    let m = load_bvh_str(&bvh(2, &[F, F]), Path::new("bad.bvh"), &o).unwrap_err().to_string();
    assert!(m.contains("rate_hz"), "{m}");
}

#[test]
fn errors_are_std_errors() {
    fn is_error<E: std::error::Error>(_: &E) {}
    let e = load_bvh_str("", Path::new("e.bvh"), &opts()).unwrap_err();
    is_error(&e);
}

#[test]
fn a_byte_order_mark_is_skipped() {
    let d = load_bvh_str(&format!("\u{feff}{}", bvh(3, &[F, F, F])), Path::new("bom.bvh"), &opts()).unwrap();
    assert_eq!(d.clip.frames(), 3);
    let csv = "\u{feff}time,pelvis,knee\n0,0,0.1\n0.01,0,0.2\n0.02,0,0.3\n";
    let set = "name='j'\n[[joint]]\nname='pelvis'\nroot=true\n[[joint]]\nname='knee'\n";
    let o = LoadOptions {
        joint_set: JointSet::from_toml_str(set, Path::new("s.toml")).unwrap(),
        drop_tpose: TposeMode::Keep,
        ..LoadOptions::default()
    };
    // The header is read as `time`, not `\u{feff}time`: whatever the loader then says about the
    // clip, it is not a missing time column.
    if let Err(e) = load_csv_str(csv, Path::new("bom.csv"), &o) {
        assert!(!e.to_string().contains("missing column(s) time"), "{e}");
    }
}

#[test]
fn repeated_names_are_refused_naming_both_lines() {
    // A second joint named like the first (line 6 → the knee renamed `Hips`).
    let m = err(&bvh(3, &[F, F, F]).replacen("JOINT Knee", "JOINT Hips", 1));
    assert!(m.contains("bad.bvh:6: joint name `Hips` appears twice (first at line 2)"), "{m}");
    // The same rotation axis twice in one CHANNELS list.
    let m = err(&bvh(3, &[F, F, F]).replacen(
        "CHANNELS 3 Zrotation Xrotation Yrotation",
        "CHANNELS 3 Zrotation Zrotation Yrotation",
        1,
    ));
    assert!(m.contains("bad.bvh:9: channel `Zrotation` in the CHANNELS list of `Knee` appears twice"), "{m}");
    // A CSV column twice.
    let csv = "time,pelvis,knee,knee\n0,0,0.1,0.1\n0.01,0,0.2,0.2\n";
    let e = load_csv_str(csv, Path::new("dup.csv"), &opts()).unwrap_err().to_string();
    assert!(e.contains("dup.csv:1: column `knee` (header field 4) appears twice"), "{e}");
}

#[test]
fn a_frame_time_outside_any_capture_rate_is_refused() {
    for ft in ["1e300", "5", "1e-9"] {
        let text = bvh(3, &[F, F, F]).replace("Frame Time: 0.0083333", &format!("Frame Time: {ft}"));
        let m = err(&text);
        assert!(m.contains("bad.bvh:18: `Frame Time:` (seconds per frame): expected 0.0001..=1 s"), "{m}");
    }
}
