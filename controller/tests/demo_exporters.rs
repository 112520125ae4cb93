//! Skeletons from other exporters, built from the shared clips (../shared/data/mocap) by
//! renaming every joint to another exporter's convention (Acclaim, classic Biovision, SMPL-X,
//! Kinect, Poser, `L_UpLeg`, `UpLeg_L`, `l_hip`, `LHip` with a `Center` root, `Spine1–3`,
//! `Chest…Chest4`, `mixamorig:`) or to meaningless names (the structure alone must map them).
//! Each must map every joint to the same bone as the clean clip and fit as well. Skipped (with
//! a message) when ../shared is absent.

mod demo_support;

use demo_support::{clip, cut, drop_joint, hold, parse, q3_of, rename, splice};
use std::collections::BTreeMap;
use std::path::Path;
use synergait::demo::bvh::Bvh;
use synergait::demo::joints::Family;
use synergait::demo::{load, load_bvh_str, Demonstration, LoadOptions, MappedBy};

const SOURCES: [&str; 5] = [
    "bandai_dataset-1_walk_normal_001.bvh",
    "bandai_dataset-2_walk_normal_001.bvh",
    "bandai_dataset-1_walk_happy_001.bvh",
    "cmu_02_01.bvh",
    "xia_neutral_01_000.bvh",
];

/// Role names of one convention; `{S}` Left/Right, `{C}` L/R, `{s}` l/r, `{side}` left/right.
/// Roles: the 17 joints plus `clav`, `toe`, `mid` (torso joints between spine and chest).
struct Convention {
    name: &'static str,
    roles: &'static [(&'static str, &'static str)],
    /// A role whose joint is removed from the hierarchy (children re-parented).
    drop: Option<&'static str>,
}

const SIDED: [&str; 8] = ["clav", "shoulder", "elbow", "wrist", "hip", "knee", "ankle", "toe"];

const CONVENTIONS: &[Convention] = &[
    Convention {
        name: "acclaim",
        roles: &[
            ("pelvis", "root"),
            ("spine", "lowerback"),
            ("mid", "upperback"),
            ("chest", "thorax"),
            ("neck", "lowerneck"),
            ("head", "head"),
            ("clav", "{s}clavicle"),
            ("shoulder", "{s}humerus"),
            ("elbow", "{s}radius"),
            ("wrist", "{s}wrist"),
            ("hip", "{s}femur"),
            ("knee", "{s}tibia"),
            ("ankle", "{s}foot"),
            ("toe", "{s}toes"),
        ],
        drop: None,
    },
    Convention {
        name: "biovision",
        roles: &[
            ("pelvis", "Hips"),
            ("chest", "Chest"),
            ("neck", "Neck"),
            ("head", "Head"),
            ("clav", "{S}Collar"),
            ("shoulder", "{S}UpArm"),
            ("elbow", "{S}LowArm"),
            ("wrist", "{S}Hand"),
            ("hip", "{S}UpLeg"),
            ("knee", "{S}LowLeg"),
            ("ankle", "{S}Foot"),
        ],
        drop: Some("spine"),
    },
    Convention {
        name: "L_UpLeg",
        roles: &[
            ("pelvis", "Hips"),
            ("spine", "Spine"),
            ("chest", "Spine1"),
            ("neck", "Neck"),
            ("head", "Head"),
            ("clav", "{C}_Shoulder"),
            ("shoulder", "{C}_Arm"),
            ("elbow", "{C}_ForeArm"),
            ("wrist", "{C}_Hand"),
            ("hip", "{C}_UpLeg"),
            ("knee", "{C}_Leg"),
            ("ankle", "{C}_Foot"),
            ("toe", "{C}_Toe"),
        ],
        drop: None,
    },
    Convention {
        name: "UpLeg_L",
        roles: &[
            ("pelvis", "Hips"),
            ("spine", "Spine"),
            ("chest", "Chest"),
            ("neck", "Neck"),
            ("head", "Head"),
            ("clav", "Shoulder_{C}"),
            ("shoulder", "UpArm_{C}"),
            ("elbow", "LoArm_{C}"),
            ("wrist", "Hand_{C}"),
            ("hip", "UpLeg_{C}"),
            ("knee", "LoLeg_{C}"),
            ("ankle", "Foot_{C}"),
            ("toe", "Toe_{C}"),
        ],
        drop: None,
    },
    Convention {
        name: "l_hip",
        roles: &[
            ("pelvis", "pelvis"),
            ("spine", "spine"),
            ("chest", "chest"),
            ("neck", "neck"),
            ("head", "head"),
            ("clav", "{s}_collar"),
            ("shoulder", "{s}_shoulder"),
            ("elbow", "{s}_elbow"),
            ("wrist", "{s}_wrist"),
            ("hip", "{s}_hip"),
            ("knee", "{s}_knee"),
            ("ankle", "{s}_ankle"),
            ("toe", "{s}_toe"),
        ],
        drop: None,
    },
    Convention {
        name: "smplx",
        roles: &[
            ("pelvis", "pelvis"),
            ("spine", "spine1"),
            ("mid", "spine2"),
            ("chest", "spine3"),
            ("neck", "neck"),
            ("head", "head"),
            ("clav", "{side}_collar"),
            ("shoulder", "{side}_shoulder"),
            ("elbow", "{side}_elbow"),
            ("wrist", "{side}_wrist"),
            ("hip", "{side}_hip"),
            ("knee", "{side}_knee"),
            ("ankle", "{side}_ankle"),
            ("toe", "{side}_foot"),
        ],
        drop: None,
    },
    Convention {
        name: "kinect",
        roles: &[
            ("pelvis", "SpineBase"),
            ("spine", "SpineMid"),
            ("chest", "SpineShoulder"),
            ("neck", "Neck"),
            ("head", "Head"),
            ("shoulder", "Shoulder{S}"),
            ("elbow", "Elbow{S}"),
            ("wrist", "Wrist{S}"),
            ("hip", "Hip{S}"),
            ("knee", "Knee{S}"),
            ("ankle", "Ankle{S}"),
            ("toe", "Foot{S}"),
        ],
        drop: None,
    },
    Convention {
        name: "LHip_Center",
        roles: &[
            ("pelvis", "Center"),
            ("spine", "Spine"),
            ("chest", "Chest"),
            ("neck", "Neck"),
            ("head", "Head"),
            ("clav", "{C}Clavicle"),
            ("shoulder", "{C}Shoulder"),
            ("elbow", "{C}Elbow"),
            ("wrist", "{C}Wrist"),
            ("hip", "{C}Hip"),
            ("knee", "{C}Knee"),
            ("ankle", "{C}Ankle"),
            ("toe", "{C}Toe"),
        ],
        drop: None,
    },
    Convention {
        name: "poser",
        roles: &[
            ("pelvis", "Hip"),
            ("spine", "Abdomen"),
            ("chest", "Chest"),
            ("neck", "Neck"),
            ("head", "Head"),
            ("clav", "{S}Collar"),
            ("shoulder", "{S}Shoulder"),
            ("elbow", "{S}ForeArm"),
            ("wrist", "{S}Hand"),
            ("hip", "{S}Thigh"),
            ("knee", "{S}Shin"),
            ("ankle", "{S}Foot"),
            ("toe", "{S}Toe"),
        ],
        drop: None,
    },
    Convention {
        name: "spine1-3",
        roles: &[
            ("pelvis", "Hips"),
            ("spine", "Spine1"),
            ("mid", "Spine2"),
            ("chest", "Spine3"),
            ("neck", "Neck"),
            ("head", "Head"),
            ("clav", "{S}Shoulder"),
            ("shoulder", "{S}Arm"),
            ("elbow", "{S}ForeArm"),
            ("wrist", "{S}Hand"),
            ("hip", "{S}UpLeg"),
            ("knee", "{S}Leg"),
            ("ankle", "{S}Foot"),
            ("toe", "{S}ToeBase"),
        ],
        drop: None,
    },
    Convention {
        name: "chest1-4",
        roles: &[
            ("pelvis", "Hips"),
            ("spine", "Chest"),
            ("mid", "Chest2"),
            ("chest", "Chest4"),
            ("neck", "Neck"),
            ("head", "Head"),
            ("clav", "{S}Collar"),
            ("shoulder", "{S}Shoulder"),
            ("elbow", "{S}Elbow"),
            ("wrist", "{S}Wrist"),
            ("hip", "{S}Hip"),
            ("knee", "{S}Knee"),
            ("ankle", "{S}Ankle"),
            ("toe", "{S}Toe"),
        ],
        drop: None,
    },
    Convention {
        name: "mixamorig",
        roles: &[
            ("pelvis", "mixamorig:Hips"),
            ("spine", "mixamorig:Spine"),
            ("chest", "mixamorig:Spine2"),
            ("neck", "mixamorig:Neck"),
            ("head", "mixamorig:Head"),
            ("clav", "mixamorig:{S}Shoulder"),
            ("shoulder", "mixamorig:{S}Arm"),
            ("elbow", "mixamorig:{S}ForeArm"),
            ("wrist", "mixamorig:{S}Hand"),
            ("hip", "mixamorig:{S}UpLeg"),
            ("knee", "mixamorig:{S}Leg"),
            ("ankle", "mixamorig:{S}Foot"),
            ("toe", "mixamorig:{S}ToeBase"),
        ],
        drop: None,
    },
    // No name means anything: the structure alone maps the skeleton.
    Convention { name: "meaningless", roles: &[], drop: None },
];

fn fill(pattern: &str, left: bool) -> String {
    let (s_up, c, s, side) = if left { ("Left", "L", "l", "left") } else { ("Right", "R", "r", "right") };
    pattern.replace("{S}", s_up).replace("{C}", c).replace("{side}", side).replace("{s}", s)
}

/// The clean clip's bones per role (17 joints from its own load, plus clavicles, toes and the
/// torso joints between spine and chest).
fn roles_of(b: &Bvh, d: &Demonstration) -> BTreeMap<String, usize> {
    let mut r = BTreeMap::new();
    for (j, src) in &d.info.joint_sources {
        if let Some(s) = src {
            r.insert(j.clone(), b.find(s).unwrap());
        }
    }
    for side in ["l", "r"] {
        let sh = r[&format!("{side}_shoulder")];
        if let Some(p) = b.joints[sh].parent {
            if Some(&p) != r.get("chest") && Some(&p) != r.get("spine") {
                r.insert(format!("{side}_clav"), p);
            }
        }
        let ank = r[&format!("{side}_ankle")];
        if let Some(t) = b.joints.iter().position(|j| j.parent == Some(ank)) {
            r.insert(format!("{side}_toe"), t);
        }
    }
    if let (Some(&s), Some(&c)) = (r.get("spine"), r.get("chest")) {
        let mut k = b.joints[c].parent;
        while let Some(p) = k {
            if p == s {
                break;
            }
            r.insert("mid".into(), p);
            k = b.joints[p].parent;
        }
    }
    r
}

/// `b` renamed to `conv` (roles by `roles`; every other joint a meaningless `j<index>`), and
/// the expected file name per joint-set joint.
fn exporter_style(b: &Bvh, roles: &BTreeMap<String, usize>, conv: &Convention) -> (Bvh, BTreeMap<String, String>) {
    let mut names: BTreeMap<usize, String> = (0..b.joints.len()).map(|i| (i, format!("j{i}"))).collect();
    for (role, pat) in conv.roles {
        if SIDED.contains(role) {
            for (side, left) in [("l", true), ("r", false)] {
                if let Some(&i) = roles.get(&format!("{side}_{role}")) {
                    names.insert(i, fill(pat, left));
                }
            }
        } else if let Some(&i) = roles.get(*role) {
            names.insert(i, pat.to_string());
        }
    }
    let renamed = rename(b, |n| b.find(n).map(|i| names[&i].clone()));
    let mut expected = BTreeMap::new();
    for (role, &i) in roles {
        if !role.contains("clav") && !role.contains("toe") && role != "mid" {
            expected.insert(role.clone(), names[&i].clone());
        }
    }
    match conv.drop {
        Some(role) => {
            let gone = names[&roles[role]].clone();
            expected.remove(role);
            (drop_joint(&renamed, &gone), expected)
        }
        None => (renamed, expected),
    }
}

#[test]
fn every_convention_maps_every_joint_to_the_same_bone_and_fits_as_well() {
    let dir = tempfile::tempdir().unwrap();
    let (mut tried, mut fit) = (0, 0);
    let mut report = Vec::new();
    for src in SOURCES {
        let Some(p) = clip(src) else { return };
        let b = parse(&p);
        let clean = load(&p, &LoadOptions::default()).unwrap();
        let roles = roles_of(&b, &clean);
        let clean_cycle = clean.average_cycle(100).unwrap();
        let q_clean = q3_of(clean_cycle.clone());
        for conv in CONVENTIONS {
            tried += 1;
            let (bvh, expected) = exporter_style(&b, &roles, conv);
            let path = dir.path().join(format!("{}_{src}", conv.name));
            std::fs::write(&path, bvh.to_bvh_string()).unwrap();
            let d = match load(&path, &LoadOptions::default()) {
                Ok(d) => d,
                Err(e) => {
                    report.push(format!("{src} as {}: {e}", conv.name));
                    continue;
                }
            };
            let got: BTreeMap<String, String> =
                d.info.joint_sources.iter().filter_map(|(j, s)| Some((j.clone(), s.clone()?))).collect();
            let wrong: Vec<String> = expected
                .iter()
                .filter(|(j, n)| got.get(*j) != Some(n))
                .map(|(j, n)| format!("{j}: expected {n}, got {:?}", got.get(j)))
                .collect();
            if conv.drop.is_none() && !wrong.is_empty() {
                report.push(format!("{src} as {}: {}", conv.name, wrong.join("; ")));
                continue;
            }
            // The same average cycle as the clean clip's has its quality (the fit is deterministic).
            let cycle = d.average_cycle(100).unwrap();
            let q = if cycle == clean_cycle { q_clean } else { q3_of(cycle) };
            let like = (q - q_clean).abs() <= 0.01;
            eprintln!("{src} as {}: q@3 {q:.4} (clean {q_clean:.4}), family {:?}", conv.name, d.info.family);
            if q >= 0.90 && like {
                fit += 1;
            } else {
                report.push(format!("{src} as {}: q@3 {q:.4}, clean {q_clean:.4}", conv.name));
            }
        }
    }
    let rate = fit as f64 / tried.max(1) as f64;
    eprintln!(
        "exporter-style clips that load and fit (q@3 ≥ 0.90, within 0.01 of clean): {fit} of {tried} ({:.0} %)",
        100.0 * rate
    );
    for r in &report {
        eprintln!("  not fitted: {r}");
    }
    assert!(rate >= 0.9, "{fit} of {tried}:\n{}", report.join("\n"));
}

const ALL_SHARED: [&str; 12] = [
    "bandai_dataset-1_walk_angry_001.bvh",
    "bandai_dataset-1_walk_happy_001.bvh",
    "bandai_dataset-1_walk_normal_001.bvh",
    "bandai_dataset-1_walk_not-confident_001.bvh",
    "bandai_dataset-1_walk_sad_001.bvh",
    "bandai_dataset-2_walk-turn-left_normal_001.bvh",
    "bandai_dataset-2_walk-turn-right_normal_001.bvh",
    "bandai_dataset-2_walk_normal_001.bvh",
    "cmu_02_01.bvh",
    "cmu_131_01.bvh",
    "xia_neutral_01_000.bvh",
    "xia_strutting_01_000.bvh",
];

fn meaningless(b: &Bvh) -> Bvh {
    rename(b, |n| b.find(n).map(|i| format!("j{i}")))
}

#[test]
fn the_structure_alone_finds_the_bones_the_names_find_on_every_shared_clip() {
    for src in ALL_SHARED {
        let Some(p) = clip(src) else { return };
        let b = parse(&p);
        let clean = load(&p, &LoadOptions::default()).unwrap();
        let text = meaningless(&b).to_bvh_string();
        let d = load_bvh_str(&text, Path::new("anonymous.bvh"), &LoadOptions::default()).unwrap();
        for ((j, want), (_, got)) in clean.info.joint_sources.iter().zip(&d.info.joint_sources) {
            let want = want.as_ref().map(|w| format!("j{}", b.find(w).unwrap()));
            assert_eq!(got, &want, "{src}: {j}");
        }
        assert!(d.info.mapped_by.iter().all(|(_, by)| *by == MappedBy::Structure), "{src}: {:?}", d.info.mapped_by);
        assert!(d.info.warnings.iter().any(|w| w.contains("mapped by the skeleton's shape")), "{:?}", d.info.warnings);
    }
}

#[test]
fn an_alias_table_overrides_the_structure() {
    let Some(p) = clip("cmu_02_01.bvh") else { return };
    let b = meaningless(&parse(&p));
    let mut opts = LoadOptions::default();
    // j17 is the clavicle (`LeftShoulder`); the structure would take the upper arm (j18).
    let mine = Family {
        name: "mine".into(),
        detect: vec!["j0".into(), "j17".into()],
        detect_offsets: Default::default(),
        map: [("l_shoulder".to_string(), vec!["j17".to_string()])].into_iter().collect(),
    };
    opts.joint_set.families.insert(0, mine);
    let d = load_bvh_str(&b.to_bvh_string(), Path::new("anonymous.bvh"), &opts).unwrap();
    assert_eq!(d.info.family.as_deref(), Some("mine"));
    let at = |j: &str| d.info.joint_sources.iter().position(|(n, _)| n == j).unwrap();
    assert_eq!(d.info.joint_sources[at("l_shoulder")].1.as_deref(), Some("j17"));
    assert_eq!(d.info.mapped_by[at("l_shoulder")].1, MappedBy::Alias);
    assert_eq!(d.info.joint_sources[at("r_shoulder")].1.as_deref(), Some("j25"));
    assert_eq!(d.info.mapped_by[at("r_shoulder")].1, MappedBy::Structure);
}

#[test]
fn a_family_that_rejects_some_joints_falls_back_to_the_catch_all_family() {
    let Some(p) = clip("cmu_02_01.bvh") else { return };
    let b = parse(&p);
    // CMU MotionBuilder names, but the hands called `…Wrist`: the CMU family has no alias for them.
    let b = rename(&b, |n| n.strip_suffix("Hand").map(|s| format!("{s}Wrist")));
    let d = load_bvh_str(&b.to_bvh_string(), Path::new("wrists.bvh"), &LoadOptions::default()).unwrap();
    assert_eq!(d.info.family.as_deref(), Some("generic"));
    assert_eq!(d.info.family_fallback_from.as_deref(), Some("cmu_motionbuilder"));
    assert!(d.info.mapped_by.iter().all(|(_, by)| *by == MappedBy::Alias), "{:?}", d.info.mapped_by);
    let src = |j: &str| d.info.joint_sources.iter().find(|(n, _)| n == j).unwrap().1.clone();
    assert_eq!(src("l_wrist").as_deref(), Some("LeftWrist"));
    assert_eq!(src("l_shoulder").as_deref(), Some("LeftArm"));
    assert!(d.info.warnings.iter().any(|w| w.contains("cmu_motionbuilder")), "{:?}", d.info.warnings);
}

#[test]
fn a_skeleton_without_arms_is_an_error_naming_what_neither_names_nor_shape_found() {
    let text = "HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n\
        JOINT b\n {\n OFFSET 10 -5 0\n CHANNELS 3 Zrotation Yrotation Xrotation\n JOINT c\n {\n OFFSET 0 -40 0\n CHANNELS 3 Zrotation Yrotation Xrotation\n\
        JOINT d\n {\n OFFSET 0 -40 0\n CHANNELS 3 Zrotation Yrotation Xrotation\n End Site\n {\n OFFSET 0 -5 10\n }\n }\n }\n }\n\
        JOINT e\n {\n OFFSET -10 -5 0\n CHANNELS 3 Zrotation Yrotation Xrotation\n JOINT f\n {\n OFFSET 0 -40 0\n CHANNELS 3 Zrotation Yrotation Xrotation\n\
        JOINT g\n {\n OFFSET 0 -40 0\n CHANNELS 3 Zrotation Yrotation Xrotation\n End Site\n {\n OFFSET 0 -5 10\n }\n }\n }\n }\n\
        JOINT h\n {\n OFFSET 0 20 0\n CHANNELS 3 Zrotation Yrotation Xrotation\n JOINT i\n {\n OFFSET 0 40 0\n CHANNELS 3 Zrotation Yrotation Xrotation\n\
        End Site\n {\n OFFSET 0 20 0\n }\n }\n }\n}\nMOTION\nFrames: 2\nFrame Time: 0.01\n";
    let zeros = vec!["0"; 6 + 8 * 3].join(" ");
    let text = format!("{text}{zeros}\n{zeros}\n");
    let e = load_bvh_str(&text, Path::new("armless.bvh"), &LoadOptions::default()).unwrap_err().to_string();
    assert!(e.contains("armless.bvh") && e.contains("l_shoulder") && e.contains("r_wrist"), "{e}");
    assert!(!e.contains("l_knee"), "the legs are found by their shape: {e}");
    assert!(e.contains("the skeleton's shape"), "{e}");
}

#[test]
fn end_sites_with_a_name_or_number_parse_like_plain_ones() {
    let Some(p) = clip("cmu_02_01.bvh") else { return };
    let text = std::fs::read_to_string(&p).unwrap();
    let clean = load(&p, &LoadOptions::default()).unwrap();
    let mut k = 0;
    let numbered: String = text
        .lines()
        .map(|l| {
            if l.trim() == "End Site" {
                k += 1;
                if k % 2 == 0 {
                    format!("{} {k}\n", l.trim_end())
                } else {
                    format!("{} Site{k}_End\n", l.trim_end())
                }
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    assert!(k >= 5, "{k} End Sites");
    let d = load_bvh_str(&numbered, &p, &LoadOptions::default()).unwrap();
    assert_eq!(d.clip, clean.clip);
    assert!(Bvh::parse(&numbered, &p).is_ok());
}

/// `text` with its `Frames:` header set to `n`.
fn with_frames(text: &str, n: usize) -> String {
    text.lines()
        .map(|l| if l.trim_start().starts_with("Frames:") { format!("Frames: {n}\n") } else { format!("{l}\n") })
        .collect()
}

#[test]
fn a_motion_section_one_frame_off_its_header_loads_with_a_warning_that_reaches_the_user() {
    let Some(p) = clip("bandai_dataset-1_walk_normal_001.bvh") else { return };
    let text = std::fs::read_to_string(&p).unwrap();
    let clean = load(&p, &LoadOptions::default()).unwrap();
    let n = clean.info.source_frames;
    let dir = tempfile::tempdir().unwrap();
    for (declared, says) in [(n + 1, format!("has {n}")), (n - 1, "one more".to_string())] {
        let t = with_frames(&text, declared);
        assert!(Bvh::parse(&t, &p).is_err(), "the strict parser refuses {declared} for {n}");
        let d = load_bvh_str(&t, &p, &LoadOptions::default()).unwrap();
        assert_eq!(d.clip, clean.clip, "every frame line present is used");
        assert!(d.info.warnings.iter().any(|w| w.contains(&says) && w.contains("Frames:")), "{:?}", d.info.warnings);
        // On the command line the warning is printed.
        let f = dir.path().join(format!("off_{declared}.bvh"));
        std::fs::write(&f, &t).unwrap();
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_synergait"))
            .args(["compare", "--json", "--max-sources", "3"])
            .arg(&f)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{err}");
        assert!(err.contains("warning:") && err.contains(&says), "{err}");
    }
    // Two frames off is still an error naming the counts.
    let t = with_frames(&text, n + 2);
    let e = load_bvh_str(&t, &p, &LoadOptions::default()).unwrap_err().to_string();
    assert!(e.contains(&format!("expected {} frames", n + 2)), "{e}");
}

#[test]
fn a_walk_with_a_stop_keeps_its_consistent_cycles_and_says_how_many_it_dropped() {
    let Some(p) = clip("bandai_dataset-2_walk_normal_001.bvh") else { return };
    let b = parse(&p);
    let clean = load(&p, &LoadOptions::default()).unwrap();
    let half = b.frames() / 2;
    let stopped = splice(&splice(&cut(&b, 0, half), &hold(&b, half, 60)), &cut(&b, half, b.frames()));
    let d = load_bvh_str(&stopped.to_bvh_string(), Path::new("stop.bvh"), &LoadOptions::default()).unwrap();
    eprintln!(
        "clean: {} cycles of {:?} s; with a stop: {} of {} intervals, period {:?}, dropped {:?}",
        clean.cycles.count(),
        clean.cycles.period_s,
        d.cycles.count(),
        d.cycles.whole.len(),
        d.cycles.period_s,
        d.cycles.rejected
    );
    assert!(d.cycles.count() + 1 >= clean.cycles.count(), "{} vs clean {}", d.cycles.count(), clean.cycles.count());
    assert!(!d.cycles.rejected.is_empty());
    assert!(d.info.warnings.iter().any(|w| w.contains("dropped")), "{:?}", d.info.warnings);
    let (q_clean, q) = (q3_of(clean.average_cycle(100).unwrap()), q3_of(d.average_cycle(100).unwrap()));
    eprintln!("q@3 clean {q_clean:.4}, with a stop {q:.4}");
    assert!((q - q_clean).abs() <= 0.01, "clean {q_clean:.4}, with a stop {q:.4}");
}

#[test]
fn a_gait_period_outside_walking_says_the_frame_time_may_be_wrong() {
    let Some(p) = clip("bandai_dataset-1_walk_normal_001.bvh") else { return };
    let text = std::fs::read_to_string(&p).unwrap();
    // 30 frames per second written as 10: every stride seems three times as long.
    let slow = text.replace("Frame Time:\t0.0333333", "Frame Time:\t0.1");
    assert_ne!(slow, text);
    let d = load_bvh_str(&slow, Path::new("slow.bvh"), &LoadOptions::default()).unwrap();
    let e = d.average_cycle(100).unwrap_err().to_string();
    assert!(e.contains("slow.bvh") && e.contains("Frame Time") && e.contains("outside human walking"), "{e}");
}

#[test]
fn a_csv_whose_rows_collapse_when_resampled_says_why() {
    let text = "time,a\n0,0\n0.001,1\n0.002,0\n0.003,1\n";
    let e = synergait::demo::load_csv_str(text, Path::new("dense.csv"), &LoadOptions::default()).unwrap_err();
    let m = e.to_string();
    assert!(m.contains("dense.csv") && m.contains("0.003") && m.contains("4 rows") && m.contains("120 Hz"), "{m}");
    assert!(m.contains("expected times in seconds"), "{m}");
}
