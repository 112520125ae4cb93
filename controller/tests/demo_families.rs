//! Skeleton family 3 of PROVENANCE.md (X Y Z rotation order, inches, no neck), written here,
//! plus alias correctness on the shared clips (clavicle vs upper arm).

use std::path::{Path, PathBuf};
use synergait::demo::{load, load_bvh_str, LoadOptions};

/// A Mixamo-like skeleton: X Y Z rotation order everywhere, inches, no neck, with clavicles
/// called LeftShoulder (the upper arm is LeftArm).
fn xyz_inches_no_neck(frames: usize) -> String {
    let mut s = String::from("HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation\n");
    let ch = "CHANNELS 3 Xrotation Yrotation Zrotation";
    s += &format!("\tJOINT Spine\n\t{{\n\t\tOFFSET 0 4 0\n\t\t{ch}\n\t\tJOINT Spine1\n\t\t{{\n\t\t\tOFFSET 0 8 0\n\t\t\t{ch}\n\t\t\tJOINT Head\n\t\t\t{{\n\t\t\t\tOFFSET 0 10 0\n\t\t\t\t{ch}\n\t\t\t\tEnd Site\n\t\t\t\t{{\n\t\t\t\t\tOFFSET 0 7 0\n\t\t\t\t}}\n\t\t\t}}\n");
    for (side, x) in [("Left", 1.0), ("Right", -1.0)] {
        s += &format!("\t\t\tJOINT {side}Shoulder\n\t\t\t{{\n\t\t\t\tOFFSET {} 8 0\n\t\t\t\t{ch}\n\t\t\t\tJOINT {side}Arm\n\t\t\t\t{{\n\t\t\t\t\tOFFSET {} 0 0\n\t\t\t\t\t{ch}\n\t\t\t\t\tJOINT {side}ForeArm\n\t\t\t\t\t{{\n\t\t\t\t\t\tOFFSET {} 0 0\n\t\t\t\t\t\t{ch}\n\t\t\t\t\t\tJOINT {side}Hand\n\t\t\t\t\t\t{{\n\t\t\t\t\t\t\tOFFSET {} 0 0\n\t\t\t\t\t\t\t{ch}\n\t\t\t\t\t\t\tEnd Site\n\t\t\t\t\t\t\t{{\n\t\t\t\t\t\t\t\tOFFSET {} 0 0\n\t\t\t\t\t\t\t}}\n\t\t\t\t\t\t}}\n\t\t\t\t\t}}\n\t\t\t\t}}\n\t\t\t}}\n", 2.0 * x, 5.0 * x, 11.0 * x, 10.0 * x, 3.0 * x);
    }
    s += "\t\t}\n\t}\n";
    for (side, x) in [("Left", 1.0), ("Right", -1.0)] {
        s += &format!("\tJOINT {side}UpLeg\n\t{{\n\t\tOFFSET {} -2 0\n\t\t{ch}\n\t\tJOINT {side}Leg\n\t\t{{\n\t\t\tOFFSET 0 -17 0\n\t\t\t{ch}\n\t\t\tJOINT {side}Foot\n\t\t\t{{\n\t\t\t\tOFFSET 0 -16.5 0\n\t\t\t\t{ch}\n\t\t\t\tJOINT {side}ToeBase\n\t\t\t\t{{\n\t\t\t\t\tOFFSET 0 -2 4\n\t\t\t\t\t{ch}\n\t\t\t\t\tEnd Site\n\t\t\t\t\t{{\n\t\t\t\t\t\tOFFSET 0 0 2\n\t\t\t\t\t}}\n\t\t\t\t}}\n\t\t\t}}\n\t\t}}\n\t}}\n", 3.5 * x);
    }
    s += "}\n";
    let nch = 6 + 3 * (3 + 8 + 8);
    s += &format!("MOTION\nFrames: {frames}\nFrame Time: 0.0333333\n");
    for f in 0..frames {
        let ph = 2.0 * std::f64::consts::PI * f as f64 / 33.0; // 1.1 s gait at 30 Hz
        let mut v = vec![0.0; nch];
        v[1] = 37.0; // pelvis height, inches
        v[2] = 40.0 * f as f64 / 30.0; // walking along +Z at 40 in/s
        v[4] = 30.0 + 5.0 * ph.sin(); // pelvis heading (Y) — must vanish
                                      // joint order: Spine, Spine1, Head, LShoulder, LArm, LForeArm, LHand, RShoulder, RArm,
                                      // RForeArm, RHand, LUpLeg, LLeg, LFoot, LToe, RUpLeg, RLeg, RFoot, RToe
        let j = |k: usize| 6 + 3 * k;
        v[j(4) + 2] = -80.0 + 10.0 * ph.cos(); // left arm down, swinging
        v[j(8) + 2] = 80.0 - 10.0 * ph.cos();
        v[j(11)] = 25.0 * ph.cos(); // left hip flexion (X)
        v[j(12)] = 30.0 + 30.0 * (2.0 * ph).cos() + 10.0 * ph.sin(); // knee
        v[j(15)] = -25.0 * ph.cos();
        v[j(16)] = 30.0 - 30.0 * (2.0 * ph).cos() - 10.0 * ph.sin();
        s += &v.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>().join(" ");
        s += "\n";
    }
    s
}

#[test]
fn xyz_inches_no_neck_family_loads_to_51_channels() {
    let d = load_bvh_str(&xyz_inches_no_neck(150), Path::new("mixamo.bvh"), &LoadOptions::default()).unwrap();
    assert_eq!(d.clip.channels(), 51);
    assert_eq!(d.info.family.as_deref(), Some("generic"));
    assert_eq!(d.info.filled_identity, ["neck"]);
    assert_eq!(d.info.units_label.as_deref(), Some("in"));
    let src = |j: &str| d.info.joint_sources.iter().find(|(n, _)| n == j).unwrap().1.clone();
    assert_eq!(src("l_shoulder").as_deref(), Some("LeftArm"), "LeftShoulder is the clavicle here");
    assert_eq!(src("r_elbow").as_deref(), Some("RightForeArm"));
    assert_eq!(src("chest").as_deref(), Some("Spine1"));
    // neck channels are zero, pelvis heading removed (only tilt left: y component 0)
    let neck = 3 * 3;
    assert!((0..d.clip.frames()).all(|c| d.clip.data.fixed_view::<3, 1>(neck, c).norm() == 0.0));
    assert!((0..d.clip.frames()).all(|c| d.clip.data[(1, c)].abs() < 1e-9 && d.clip.data[(0, c)].abs() < 1e-9));
    // inches → metres: pelvis height 37 in = 0.94 m; speed 40 in/s ≈ 1.016 m/s
    let r = d.root_translation_m.as_ref().unwrap();
    assert!((r[(1, 0)] - 0.9398).abs() < 1e-9);
    let last = r.ncols() - 1;
    assert!(((r[(2, last)] - r[(2, 0)]) / (last as f64 / 120.0) - 1.016).abs() < 1e-3);
    // gait period from the synthetic 1.1 s cycle
    let p = d.cycles.period_s.unwrap();
    assert!((p - 1.1).abs() < 0.02, "{p}");
    assert!(d.cycles.count() >= 3);
    // left hip flexion is a pure X rotation of 25° amplitude
    let lhip = 3 * d.info.joint_sources.iter().position(|(n, _)| n == "l_hip").unwrap();
    let amp = d.clip.data.row(lhip).iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!((amp - 25f64.to_radians()).abs() < 1e-3, "{amp}");
}

#[test]
fn strict_mode_reports_missing_neck_and_names_tried() {
    let o = LoadOptions { strict: true, ..LoadOptions::default() };
    let m = load_bvh_str(&xyz_inches_no_neck(10), Path::new("mixamo.bvh"), &o).unwrap_err().to_string();
    assert!(m.contains("mixamo.bvh") && m.contains("missing joint(s) neck;"), "{m}");
    assert!(m.contains("neck: [Neck, Neck1, neckLower, lowerneck]"), "{m}");
}

fn shared(name: &str) -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/mocap").join(name);
    if p.is_file() {
        Some(p)
    } else {
        eprintln!("SKIPPED: {} not found", p.display());
        None
    }
}

#[test]
fn shoulder_aliases_pick_the_upper_arm_in_each_family() {
    let cases = [
        (
            "cmu_02_01.bvh",
            [("l_shoulder", "LeftArm"), ("r_shoulder", "RightArm"), ("neck", "Neck"), ("l_knee", "LeftLeg")],
        ),
        (
            "cmu_131_01.bvh",
            [
                ("l_shoulder", "LeftShoulder"),
                ("r_shoulder", "RightShoulder"),
                ("neck", "lowerneck"),
                ("l_knee", "LeftKnee"),
            ],
        ),
        (
            "bandai_dataset-2_walk_normal_001.bvh",
            [("l_shoulder", "UpperArm_L"), ("r_shoulder", "UpperArm_R"), ("neck", "Neck"), ("l_knee", "LowerLeg_L")],
        ),
        (
            "xia_neutral_01_000.bvh",
            [("l_shoulder", "LeftArm"), ("r_shoulder", "RightArm"), ("neck", "Neck"), ("l_knee", "LeftLeg")],
        ),
    ];
    for (f, want) in cases {
        let Some(p) = shared(f) else { return };
        let d = load(&p, &LoadOptions::default()).unwrap();
        for (j, b) in want {
            let got = d.info.joint_sources.iter().find(|(n, _)| n == j).unwrap().1.clone();
            assert_eq!(got.as_deref(), Some(b), "{f}: {j}");
        }
    }
}
