//! Retargeting human motion onto the OP3: anatomical angles on a synthetic skeleton with known
//! angles, real clips (physiological knee range, left/right half a cycle apart), the OP3 map
//! (clamping), config errors. The MuJoCo sign checks and the CLI are in `tests/system/retarget.rs`.

use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use synergait::demo::bvh::Bvh;
use synergait::demo::retarget::{
    anatomical_angles, anatomical_angles_file, retarget, AnatomicalAngles, AnatomyOptions, RetargetConfig,
};
use synergait::demo::{load_csv_str, LoadOptions};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn mocap() -> Option<PathBuf> {
    let p = root().join("../shared/data/mocap");
    if p.is_dir() {
        Some(p)
    } else {
        println!("SKIPPED: {} is absent (real-clip retarget checks need the BVH files)", p.display());
        None
    }
}

/// One joint of the synthetic skeleton: name, parent, offset (cm, Y-up, facing +Z, left = +X),
/// channel order, and whether it has an End Site.
struct J {
    name: &'static str,
    parent: Option<usize>,
    offset: [f64; 3],
    order: &'static str,
    end: Option<[f64; 3]>,
}

/// The synthetic skeleton (identity rest frames, standing, arms hanging). Joint indices:
/// 0 Hips, 1 LeftUpLeg, 2 LeftLeg, 3 LeftFoot, 4 LeftToeBase, 5 RightUpLeg, 6 RightLeg,
/// 7 RightFoot, 8 RightToeBase, 9 Spine, 10 Spine1, 11 Neck, 12 Head, 13 LeftArm,
/// 14 LeftForeArm, 15 LeftHand, 16 RightArm, 17 RightForeArm, 18 RightHand.
/// Hips use `Y Z X` (= the robot's yaw, roll, pitch: world Y up, Z forward, X left), ankles
/// and upper arms `X Z Y` (robot pitch then roll), the rest `Z X Y`.
fn skeleton() -> Vec<J> {
    let j = |name, parent, offset, order, end| J { name, parent, offset, order, end };
    vec![
        j("Hips", None, [0.0, 0.0, 0.0], "ZXY", None),
        j("LeftUpLeg", Some(0), [10.0, 0.0, 0.0], "YZX", None),
        j("LeftLeg", Some(1), [0.0, -42.0, 0.0], "ZXY", None),
        j("LeftFoot", Some(2), [0.0, -42.0, 0.0], "XZY", None),
        j("LeftToeBase", Some(3), [0.0, -5.0, 12.0], "ZXY", Some([0.0, 0.0, 4.0])),
        j("RightUpLeg", Some(0), [-10.0, 0.0, 0.0], "YZX", None),
        j("RightLeg", Some(5), [0.0, -42.0, 0.0], "ZXY", None),
        j("RightFoot", Some(6), [0.0, -42.0, 0.0], "XZY", None),
        j("RightToeBase", Some(7), [0.0, -5.0, 12.0], "ZXY", Some([0.0, 0.0, 4.0])),
        j("Spine", Some(0), [0.0, 10.0, 0.0], "ZXY", None),
        j("Spine1", Some(9), [0.0, 15.0, 0.0], "ZXY", None),
        j("Neck", Some(10), [0.0, 20.0, 0.0], "ZXY", None),
        j("Head", Some(11), [0.0, 8.0, 0.0], "ZXY", Some([0.0, 10.0, 0.0])),
        j("LeftArm", Some(10), [18.0, 15.0, 0.0], "XZY", None),
        j("LeftForeArm", Some(13), [0.0, -28.0, 0.0], "ZXY", None),
        j("LeftHand", Some(14), [0.0, -25.0, 0.0], "ZXY", Some([0.0, -8.0, 0.0])),
        j("RightArm", Some(10), [-18.0, 15.0, 0.0], "XZY", None),
        j("RightForeArm", Some(16), [0.0, -28.0, 0.0], "ZXY", None),
        j("RightHand", Some(17), [0.0, -25.0, 0.0], "ZXY", Some([0.0, -8.0, 0.0])),
    ]
}

/// Per frame: (joint index, [x, y, z] rotation in degrees about the world-aligned axes).
type Pose = Vec<(usize, [f64; 3])>;

/// BVH text of the synthetic skeleton moving through `frames` (30 Hz).
fn bvh_text(frames: &[Pose]) -> String {
    let sk = skeleton();
    let mut s = String::from("HIERARCHY\n");
    fn write(sk: &[J], i: usize, depth: usize, s: &mut String) {
        let ind = "  ".repeat(depth);
        let j = &sk[i];
        let kw = if j.parent.is_none() { "ROOT" } else { "JOINT" };
        let ch: Vec<String> = j.order.chars().map(|c| format!("{c}rotation")).collect();
        let pos = if j.parent.is_none() { "6 Xposition Yposition Zposition " } else { "3 " };
        let _ = writeln!(
            s,
            "{ind}{kw} {}\n{ind}{{\n{ind}  OFFSET {} {} {}\n{ind}  CHANNELS {pos}{}",
            j.name,
            j.offset[0],
            j.offset[1],
            j.offset[2],
            ch.join(" ")
        );
        for c in (0..sk.len()).filter(|&c| sk[c].parent == Some(i)) {
            write(sk, c, depth + 1, s);
        }
        if let Some(e) = j.end {
            let _ = writeln!(s, "{ind}  End Site\n{ind}  {{\n{ind}    OFFSET {} {} {}\n{ind}  }}", e[0], e[1], e[2]);
        }
        let _ = writeln!(s, "{ind}}}");
    }
    write(&sk, 0, 0, &mut s);
    let _ = writeln!(s, "MOTION\nFrames: {}\nFrame Time: 0.0333333", frames.len());
    for pose in frames {
        let mut vals = vec![0.0, 90.0, 0.0];
        for (i, j) in sk.iter().enumerate() {
            let r = pose.iter().find(|(k, _)| *k == i).map_or([0.0; 3], |p| p.1);
            for c in j.order.chars() {
                vals.push(match c {
                    'X' => r[0],
                    'Y' => r[1],
                    _ => r[2],
                });
            }
        }
        let line: Vec<String> = vals.iter().map(|v| format!("{v}")).collect();
        let _ = writeln!(s, "{}", line.join(" "));
    }
    s
}

fn angles_of(frames: &[Pose]) -> AnatomicalAngles {
    let text = bvh_text(frames);
    let bvh = Bvh::parse(&text, Path::new("synthetic.bvh")).expect("synthetic BVH parses");
    let opts = AnatomyOptions { drop_frame0: Some(false), ..AnatomyOptions::default() };
    anatomical_angles(&bvh, Path::new("synthetic.bvh"), &opts).expect("angles of the synthetic skeleton")
}

fn close(name: &str, got: &[f64], want: &[f64], tol: f64) {
    assert_eq!(got.len(), want.len(), "{name}: frame count");
    for (f, (g, w)) in got.iter().zip(want).enumerate() {
        assert!((g - w).abs() < tol, "{name} frame {f}: got {g:.6} rad, want {w:.6} rad");
    }
}

/// A 40-frame oscillation: value at frame f (degrees) = mean + amp · sin(2π f / 40).
fn wave(mean: f64, amp: f64, f: usize) -> f64 {
    mean + amp * (2.0 * PI * f as f64 / 40.0).sin()
}

#[test]
fn synthetic_known_leg_angles() {
    // Left leg: hip flexion 10 ± 25°, knee flexion 35 ± 30°, ankle dorsiflexion 5 ± 10°.
    let n = 40;
    let frames: Vec<Pose> = (0..n)
        .map(|f| {
            vec![
                (1, [-wave(10.0, 25.0, f), 0.0, 0.0]),
                (2, [wave(35.0, 30.0, f), 0.0, 0.0]),
                (3, [-wave(5.0, 10.0, f), 0.0, 0.0]),
            ]
        })
        .collect();
    let a = angles_of(&frames);
    let deg = |m, amp| -> Vec<f64> { (0..n).map(|f| f64::to_radians(wave(m, amp, f))).collect() };
    close("l_hip_flexion", a.get("l_hip_flexion").unwrap(), &deg(10.0, 25.0), 1e-9);
    close("l_knee_flexion", a.get("l_knee_flexion").unwrap(), &deg(35.0, 30.0), 1e-9);
    // The foot vector (ankle → toe: 12 forward, 5 down) points 0.395 rad below the shank's normal.
    let neutral = -(5.0f64 / 12.0).atan();
    let want: Vec<f64> = deg(5.0, 10.0).iter().map(|d| d + neutral).collect();
    close("l_ankle_dorsiflexion", a.get("l_ankle_dorsiflexion").unwrap(), &want, 1e-9);
    // The right leg did not move.
    close("r_hip_flexion", a.get("r_hip_flexion").unwrap(), &vec![0.0; n], 1e-9);
    close("r_knee_flexion", a.get("r_knee_flexion").unwrap(), &vec![0.0; n], 1e-9);
    close("l_hip_abduction", a.get("l_hip_abduction").unwrap(), &vec![0.0; n], 1e-9);
    // Thigh forward is positive hip flexion (not just |angle|).
    let peak = a.get("l_hip_flexion").unwrap().iter().cloned().fold(f64::MIN, f64::max);
    assert!((peak - 35f64.to_radians()).abs() < 1e-9, "peak hip flexion {peak}");
}

#[test]
fn synthetic_mirror_left_right_equal() {
    // Mirrored motion: the same flexion on both sides, abduction and internal rotation mirrored
    // (left abduction = +Z rotation, right = −Z; left internal rotation = −Y, right = +Y).
    let n = 40;
    let frames: Vec<Pose> = (0..n)
        .map(|f| {
            let (fl, ab, rot, kn) = (wave(10.0, 20.0, f), wave(0.0, 8.0, f), wave(0.0, 10.0, f), wave(30.0, 25.0, f));
            let (sf, sa, el) = (wave(0.0, 30.0, f), wave(15.0, 5.0, f), wave(20.0, 10.0, f));
            vec![
                (1, [-fl, -rot, ab]),
                (5, [-fl, rot, -ab]),
                (2, [kn, 0.0, 0.0]),
                (6, [kn, 0.0, 0.0]),
                (13, [-sf, 0.0, sa]),
                (16, [-sf, 0.0, -sa]),
                (14, [-el, 0.0, 0.0]),
                (17, [-el, 0.0, 0.0]),
            ]
        })
        .collect();
    let a = angles_of(&frames);
    for base in [
        "hip_flexion",
        "hip_abduction",
        "hip_rotation",
        "knee_flexion",
        "ankle_dorsiflexion",
        "ankle_inversion",
        "shoulder_flexion",
        "shoulder_abduction",
        "elbow_flexion",
    ] {
        let (l, r) = (a.get(&format!("l_{base}")).unwrap(), a.get(&format!("r_{base}")).unwrap());
        close(&format!("{base} left vs right"), l, r, 1e-9);
    }
    let rad = |m, amp| -> Vec<f64> { (0..n).map(|f| f64::to_radians(wave(m, amp, f))).collect() };
    // Yaw, roll and pitch together are recovered exactly: the thigh's lateral axis is the knee's
    // hinge axis, and the hip decomposition is the robot's yaw–roll–pitch chain.
    close("l_hip_abduction", a.get("l_hip_abduction").unwrap(), &rad(0.0, 8.0), 1e-9);
    close("l_hip_flexion", a.get("l_hip_flexion").unwrap(), &rad(10.0, 20.0), 1e-9);
    close("l_shoulder_flexion", a.get("l_shoulder_flexion").unwrap(), &rad(0.0, 30.0), 1e-9);
    close("l_elbow_flexion", a.get("l_elbow_flexion").unwrap(), &rad(20.0, 10.0), 1e-9);
    close("l_hip_rotation", a.get("l_hip_rotation").unwrap(), &rad(0.0, 10.0), 1e-9);
    // Shoulder abduction of the arm-sideways Z rotation (flexion makes it a compound angle).
    let ab = a.get("l_shoulder_abduction").unwrap();
    assert!(ab.iter().all(|v| *v > 0.0 && *v < 0.4), "shoulder abduction {ab:?}");
}

#[test]
fn synthetic_frames_do_not_depend_on_heading_or_units() {
    // The same leg motion with the whole body turned 90° (root Y) and lengths in metres.
    let n = 40;
    let mk = |yaw: f64| -> Vec<Pose> {
        (0..n)
            .map(|f| {
                vec![(0, [0.0, yaw, 0.0]), (1, [-wave(10.0, 25.0, f), 0.0, 0.0]), (2, [wave(35.0, 30.0, f), 0.0, 0.0])]
            })
            .collect()
    };
    let a = angles_of(&mk(0.0));
    let text = bvh_text(&mk(90.0)).replace("OFFSET 0 -42 0", "OFFSET 0 -0.42 0");
    let bvh = Bvh::parse(&text, Path::new("turned.bvh")).unwrap();
    let b = anatomical_angles(
        &bvh,
        Path::new("turned.bvh"),
        &AnatomyOptions { drop_frame0: Some(false), ..AnatomyOptions::default() },
    )
    .unwrap();
    for name in ["l_hip_flexion", "l_knee_flexion"] {
        close(name, b.get(name).unwrap(), a.get(name).unwrap(), 1e-9);
    }
}

/// Lag (frames) in 0..n that maximises the correlation of mean-removed `a` and `b` shifted.
fn best_lag(a: &[f64], b: &[f64], max: usize) -> usize {
    let ma = a.iter().sum::<f64>() / a.len() as f64;
    let mb = b.iter().sum::<f64>() / b.len() as f64;
    (1..max)
        .map(|l| (l, (0..a.len() - l).map(|i| (a[i] - ma) * (b[i + l] - mb)).sum::<f64>() / (a.len() - l) as f64))
        .max_by(|x, y| x.1.total_cmp(&y.1))
        .map(|x| x.0)
        .unwrap()
}

#[test]
fn real_walks_have_physiological_knees_half_a_cycle_apart() {
    let Some(dir) = mocap() else { return };
    for (file, family) in [
        ("bandai_dataset-1_walk_normal_001.bvh", "bandai"),
        ("bandai_dataset-1_walk_happy_001.bvh", "bandai"),
        ("cmu_02_01.bvh", "cmu_motionbuilder"),
        ("xia_neutral_01_000.bvh", "xia"),
    ] {
        let a = anatomical_angles_file(&dir.join(file), &AnatomyOptions::default()).unwrap();
        assert_eq!(a.family, family, "{file}");
        let fps = 1.0 / a.frame_time_s;
        for side in ["l", "r"] {
            let k = a.get(&format!("{side}_knee_flexion")).unwrap();
            let (lo, hi) = k.iter().fold((f64::MAX, f64::MIN), |(l, h), &v| (l.min(v), h.max(v)));
            println!("{file} {side} knee flexion {lo:.3}..{hi:.3} rad");
            assert!((0.9..=1.35).contains(&hi), "{file}: {side} knee peak {hi:.3} rad, expected 0.9–1.35 in swing");
            assert!(
                lo > -0.2 && lo < 0.35,
                "{file}: {side} knee minimum {lo:.3} rad, expected a nearly straight stance knee"
            );
            let h = a.get(&format!("{side}_hip_flexion")).unwrap();
            let (hlo, hhi) = h.iter().fold((f64::MAX, f64::MIN), |(l, x), &v| (l.min(v), x.max(v)));
            assert!(
                hhi > 0.3 && hhi < 0.9 && hlo < 0.05 && hlo > -0.5,
                "{file}: {side} hip flexion {hlo:.3}..{hhi:.3} rad"
            );
        }
        // Period of the left knee (first autocorrelation peak), and the left→right lag.
        let l = a.get("l_knee_flexion").unwrap();
        let r = a.get("r_knee_flexion").unwrap();
        let min_lag = (0.7 * fps) as usize;
        let max_lag = ((1.5 * fps) as usize).min(l.len() / 2);
        let ml = l.iter().sum::<f64>() / l.len() as f64;
        let per = (min_lag..max_lag)
            .map(|g| (g, (0..l.len() - g).map(|i| (l[i] - ml) * (l[i + g] - ml)).sum::<f64>() / (l.len() - g) as f64))
            .max_by(|x, y| x.1.total_cmp(&y.1))
            .unwrap()
            .0;
        let lag = best_lag(l, r, per);
        let frac = lag as f64 / per as f64;
        println!("{file}: knee period {:.3} s, right knee lags the left by {frac:.2} cycles", per as f64 / fps);
        assert!((frac - 0.5).abs() < 0.1, "{file}: left/right knee lag {frac:.2} cycles, expected ≈ 0.5");
    }
}

/// `text` with every `scale = <number>` multiplied by `k`.
fn scale_gains(text: &str, k: f64) -> String {
    let mut out = String::new();
    let mut rest = text;
    while let Some(i) = rest.find("scale = ") {
        out.push_str(&rest[..i + 8]);
        rest = &rest[i + 8..];
        let n = rest.find(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-')).unwrap_or(rest.len());
        let v: f64 = rest[..n].parse().expect("a number after `scale = `");
        let _ = write!(out, "{:?}", v * k);
        rest = &rest[n..];
    }
    out.push_str(rest);
    out
}

fn op3_config() -> RetargetConfig {
    RetargetConfig::load(&root().join("config/retarget/op3.toml")).expect("shipped retarget config loads")
}

#[test]
fn op3_map_signs_and_clamps() {
    let cfg = op3_config();
    // Left hip flexes: l_hip_pitch goes negative of stand, right stays.
    let n = 40;
    let frames: Vec<Pose> =
        (0..n).map(|f| vec![(1, [-wave(0.0, 20.0, f), 0.0, 0.0]), (5, [wave(0.0, 20.0, f), 0.0, 0.0])]).collect();
    let a = angles_of(&frames);
    let m = retarget(&a, &cfg, None);
    let col = |j: &str| m.values[m.joints.iter().position(|x| x == j).unwrap()].clone();
    let (lh, rh) = (col("l_hip_pitch"), col("r_hip_pitch"));
    let f_peak = 10; // sin peak: left thigh forward, right back
    assert!(lh[f_peak] < -0.3 - 0.1 && rh[f_peak] < 0.3 - 0.1, "l {} r {}", lh[f_peak], rh[f_peak]);
    for f in 0..n {
        // mirrored: r − stand_r = −(l − stand_l) when both thighs move the same way; here they
        // move in opposite directions, so the deviations are equal.
        assert!(((rh[f] - 0.3) - (lh[f] + 0.3)).abs() < 1e-9, "frame {f}");
    }
    // Huge gains: every value stays within the limits and clamping is counted.
    let text = scale_gains(&std::fs::read_to_string(root().join("config/retarget/op3.toml")).unwrap(), 40.0);
    let limits_path = root().join("config/control/default.toml");
    let big = RetargetConfig::from_toml_str(
        &text,
        Path::new("big.toml"),
        &std::fs::read_to_string(&limits_path).unwrap(),
        &limits_path,
    )
    .expect("scaled config");
    let frames: Vec<Pose> = (0..n)
        .map(|f| {
            vec![
                (1, [-wave(10.0, 30.0, f), 0.0, wave(0.0, 10.0, f)]),
                (2, [wave(30.0, 30.0, f), 0.0, 0.0]),
                (13, [-wave(0.0, 40.0, f), 0.0, 0.0]),
            ]
        })
        .collect();
    let m = retarget(&angles_of(&frames), &big, None);
    let mut clamped = 0;
    for ((j, v), c) in m.joints.iter().zip(&m.values).zip(&m.clamped) {
        let lim = big.joints.iter().find(|x| &x.robot == j).unwrap().limits;
        assert!(v.iter().all(|q| *q >= lim[0] && *q <= lim[1]), "{j} outside {lim:?}");
        clamped += c;
    }
    assert!(clamped > 0, "a 40× gain must hit the limits");
}

#[test]
fn csv_output_is_a_demonstration() {
    let cfg = op3_config();
    let n = 90;
    let frames: Vec<Pose> =
        (0..n).map(|f| vec![(1, [-wave(10.0, 20.0, f), 0.0, 0.0]), (2, [wave(30.0, 25.0, f), 0.0, 0.0])]).collect();
    let m = retarget(&angles_of(&frames), &cfg, None);
    let csv = m.to_csv();
    assert!(csv.starts_with("time,r_hip_pitch,l_hip_pitch,"), "{}", &csv[..60]);
    let d =
        load_csv_str(&csv, Path::new("rt.csv"), &LoadOptions::default()).expect("the loader reads the retargeted CSV");
    assert_eq!(d.clip.channel_names, cfg.joints.iter().map(|j| j.robot.clone()).collect::<Vec<_>>());
    // 40-frame period at 30 Hz = 1.333 s, found by the loader's cycle detection.
    let p = d.cycles.period_s.expect("a period");
    assert!((p - 40.0 / 30.0).abs() < 0.05, "period {p}");
}

fn cfg_err(text: &str) -> String {
    let limits = "[limits]\nr_knee = [-1.6, 0.0]\nl_knee = [0.0, 1.6]\n";
    match RetargetConfig::from_toml_str(text, Path::new("bad.toml"), limits, Path::new("lim.toml")) {
        Ok(_) => panic!("accepted: {text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn config_errors_name_file_and_key() {
    let ok = "limits = 'lim.toml'\n[[joint]]\nop3 = 'r_knee'\nsource = 'r_knee_flexion'\nscale = 0.5\nsign = -1.0\noffset = -0.6\n";
    let limits = "[limits]\nr_knee = [-1.6, 0.0]\n";
    assert!(RetargetConfig::from_toml_str(ok, Path::new("bad.toml"), limits, Path::new("lim.toml")).is_ok());
    let e = cfg_err(&ok.replace("r_knee_flexion", "r_knee_bend"));
    assert!(
        e.contains("bad.toml") && e.contains("joint[0]") && e.contains("r_knee_bend") && e.contains("l_hip_flexion"),
        "{e}"
    );
    let e = cfg_err(&ok.replace("op3 = 'r_knee'", "op3 = 'r_kne'"));
    assert!(e.contains("joint[0].op3") && e.contains("lim.toml") && e.contains("r_kne"), "{e}");
    let e = cfg_err(&ok.replace("sign = -1.0", "sign = 2.0"));
    assert!(e.contains("joint[0].sign") && e.contains("1.0 or -1.0"), "{e}");
    let e = cfg_err(&ok.replace("scale = 0.5\n", ""));
    assert!(e.contains("joint[0].source") && e.contains("terms"), "{e}");
    let e = cfg_err(&ok.replace("offset = -0.6\n", ""));
    assert!(e.contains("bad.toml") && e.contains("offset"), "{e}");
    let e = cfg_err(&format!(
        "{ok}\n[[joint]]\nop3 = 'r_knee'\nsource = 'r_knee_flexion'\nscale = 0.5\nsign = -1.0\noffset = -0.6\n"
    ));
    assert!(e.contains("joint[1].op3") && e.contains("once"), "{e}");
    // Limits file problems name the limits file.
    let e = match RetargetConfig::from_toml_str(
        ok,
        Path::new("bad.toml"),
        "[limits]\nr_knee = [0.5, -0.5]\n",
        Path::new("lim.toml"),
    ) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("inverted limits accepted"),
    };
    assert!(e.contains("lim.toml") && e.contains("limits.r_knee"), "{e}");
}

#[test]
fn missing_joints_are_named() {
    // Knees under names no alias knows are found by the skeleton's shape.
    let text = bvh_text(&[vec![], vec![]]);
    let cut = text.replace("LeftLeg", "LeftShin_").replace("RightLeg", "RightShin_");
    let bvh = Bvh::parse(&cut, Path::new("renamed.bvh")).unwrap();
    let opts = AnatomyOptions { drop_frame0: Some(false), ..AnatomyOptions::default() };
    assert!(anatomical_angles(&bvh, Path::new("renamed.bvh"), &opts).is_ok());
    // Zero-length legs: refused with the file named, not mapped to nonsense.
    let mut b = bvh.clone();
    for j in &mut b.joints {
        if j.name.ends_with("Shin_") || j.name.ends_with("Foot") || j.name.ends_with("ToeBase") {
            j.offset *= 0.0;
        }
    }
    let msg = anatomical_angles(&b, Path::new("legless.bvh"), &opts).unwrap_err().to_string();
    assert!(msg.contains("legless.bvh"), "{msg}");
    // An ankle with neither a child joint nor an End Site: no foot direction.
    let text = bvh_text(&[vec![], vec![]]);
    let start = text.find("JOINT LeftToeBase").unwrap();
    let mut depth = 0;
    let mut end = start;
    for (i, c) in text[start..].char_indices() {
        match c {
            '{' => depth += 1,
            '}' => {
                depth -= 1;
                if depth == 0 {
                    end = start + i + 1;
                    break;
                }
            }
            _ => {}
        }
    }
    let toeless = format!("{}{}", &text[..start], &text[end..]);
    // Rebuild the motion lines with one joint fewer (3 channels less per frame).
    let (head, _) = toeless.split_once("MOTION").unwrap();
    let channels = 3 + 3 * (skeleton().len() - 1);
    let row = format!("0 90 0{}\n", " 0".repeat(channels - 3));
    let toeless = format!("{head}MOTION\nFrames: 2\nFrame Time: 0.0333333\n{row}{row}");
    let bvh = Bvh::parse(&toeless, Path::new("toeless.bvh")).unwrap();
    let e = anatomical_angles(
        &bvh,
        Path::new("toeless.bvh"),
        &AnatomyOptions { drop_frame0: Some(false), ..AnatomyOptions::default() },
    )
    .unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("toeless.bvh") && msg.contains("LeftFoot") && msg.contains("End Site"), "{msg}");
}

#[test]
fn styles_carry_onto_the_op3() {
    let Some(dir) = mocap() else { return };
    let cfg = op3_config();
    let opts = AnatomyOptions::default();
    let normal = anatomical_angles_file(&dir.join("bandai_dataset-1_walk_normal_001.bvh"), &opts).unwrap().means();
    let robot = |style: &str| {
        let a = anatomical_angles_file(&dir.join(format!("bandai_dataset-1_walk_{style}_001.bvh")), &opts).unwrap();
        retarget(&a, &cfg, Some(&normal))
    };
    let (happy, sad) = (robot("happy"), robot("sad"));
    let col = |m: &synergait::demo::retarget::RobotMotion, j: &str| {
        m.values[m.joints.iter().position(|x| x == j).unwrap()].clone()
    };
    let pp = |v: &[f64]| v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    for arm in ["r_sho_pitch", "l_sho_pitch"] {
        let (h, s) = (pp(&col(&happy, arm)), pp(&col(&sad, arm)));
        assert!(h > 4.0 * s && h > 0.8, "{arm}: happy arm swing {h:.2} rad vs sad {s:.2} rad");
    }
    // Posture relative to the normal walk: the sad walker looks down, the happy one up.
    let (h, s) = (mean(&col(&happy, "head_tilt")), mean(&col(&sad, "head_tilt")));
    assert!(s < -0.15 && h > 0.0, "head tilt: happy {h:+.3}, sad {s:+.3} rad");
    // The shipped model keeps the human cadence per style.
    let model = synergait::synergy::model::SynergyModel::load(&root().join("config/models/op3-human.toml"))
        .expect("shipped human model");
    let period = |n: &str| model.styles.iter().find(|s| s.name == n).unwrap_or_else(|| panic!("no style {n}")).period_s;
    assert!(
        period("happy") < period("normal") && period("normal") < period("sad"),
        "periods happy {} normal {} sad {}",
        period("happy"),
        period("normal"),
        period("sad")
    );
    assert!((period("sad") - 1.65).abs() < 0.1 && (period("happy") - 1.02).abs() < 0.1);
}

#[test]
fn shipped_human_model_matches_code_and_config() {
    // The shipped model records the SHA-256 of each retargeted CSV it was learned from: the
    // current code and config/retarget/op3.toml must reproduce them byte for byte (else rerun
    // scripts/make-human-model.sh).
    let Some(dir) = mocap() else { return };
    use sha2::{Digest, Sha256};
    let cfg = op3_config();
    let opts = AnatomyOptions::default();
    let normal = anatomical_angles_file(&dir.join("bandai_dataset-1_walk_normal_001.bvh"), &opts).unwrap().means();
    let model = synergait::synergy::model::SynergyModel::load(&root().join("config/models/op3-human.toml")).unwrap();
    assert_eq!(model.inputs.len(), 4);
    for input in &model.inputs {
        let style = input.path.trim_start_matches("out/human/").trim_end_matches(".csv");
        let a = anatomical_angles_file(&dir.join(format!("bandai_dataset-1_walk_{style}_001.bvh")), &opts).unwrap();
        let csv = retarget(&a, &cfg, Some(&normal)).to_csv();
        let hash: String = Sha256::digest(csv.as_bytes()).iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(hash, input.sha256, "{style}: the retargeted CSV differs from the one the shipped model was learned from; rerun scripts/make-human-model.sh");
    }
}

#[test]
fn a_motion_section_one_frame_longer_than_its_header_retargets_with_a_warning() {
    let n = 40;
    let frames: Vec<Pose> = (0..n).map(|f| vec![(2, [wave(35.0, 30.0, f), 0.0, 0.0])]).collect();
    let text = bvh_text(&frames);
    let last = text.lines().last().unwrap().to_string();
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("extra.bvh");
    std::fs::write(&p, format!("{}\n{last}\n", text.trim_end())).unwrap();
    // The strict parser refuses it; the retarget reads it as `learn` does, and says so.
    assert!(Bvh::parse(&std::fs::read_to_string(&p).unwrap(), &p).is_err());
    let opts = AnatomyOptions { drop_frame0: Some(false), ..AnatomyOptions::default() };
    let a = anatomical_angles_file(&p, &opts).unwrap();
    assert_eq!(a.warnings.len(), 1, "{:?}", a.warnings);
    assert!(a.warnings[0].contains("Frames:") && a.warnings[0].contains("extra.bvh"), "{}", a.warnings[0]);
    assert_eq!(a.get("l_knee_flexion").unwrap().len(), n + 1, "every frame present is used");
    // A clean file has no warning.
    let q = dir.path().join("clean.bvh");
    std::fs::write(&q, &text).unwrap();
    assert!(anatomical_angles_file(&q, &opts).unwrap().warnings.is_empty());
}
