//! Fuzzing every parser the project reads untrusted input with: BVH and CSV demonstrations, the
//! TOML configs (control, CPG, walking pattern, robot bus, robot map, scene), model files and
//! Dynamixel Protocol 2.0 packets in both directions (the emulator reading host instructions, the
//! host writing them). Deterministic seeds and a fixed number of inputs per family; the table of
//! inputs, crashes and silent successes is printed with
//! `cargo test --release -p synergait --test fuzz_parsers -- --nocapture`.

mod fuzz;

use std::path::{Path, PathBuf};

use fuzz::toml_configs::{config_dir, run, seed, Family, Reader};
use fuzz::{dynamixel, table, text, Tally};

fn reader(f: impl Fn(&str) -> Result<Option<String>, String> + Sync + 'static) -> Reader {
    Box::new(f)
}

fn control() -> Family {
    let path = config_dir().join("control/fuzz-control.toml");
    Family {
        name: "control config",
        seeds: ["default", "menagerie", "op3-human"].iter().map(|n| seed(&format!("control/{n}.toml"))).collect(),
        file: "fuzz-control.toml".into(),
        read: reader(move |s| {
            synergait::control::config::ControlConfig::parse(s, &path).map(|_| None).map_err(|e| e.to_string())
        }),
        free: &[],
    }
}

fn cpg() -> Family {
    Family {
        name: "CPG config",
        seeds: vec![seed("gaits/default-cpg.toml")],
        file: "fuzz-cpg.toml".into(),
        read: reader(|s| {
            synergait::config::cpg::CpgConfig::from_toml_str(s, Path::new("fuzz-cpg.toml"))
                .map(|_| None)
                .map_err(|e| e.to_string())
        }),
        free: &[("omega0_rad_s", "its keys are style names, checked against the model's styles when both are loaded")],
    }
}

fn pattern() -> Family {
    Family {
        name: "walking pattern config",
        seeds: vec![seed("gaits/op3-walk.toml")],
        file: "fuzz-walk.toml".into(),
        read: reader(|s| {
            synergait::pattern::config::PatternConfig::parse(s, Path::new("fuzz-walk.toml"))
                .map(|_| None)
                .map_err(|e| e.to_string())
        }),
        free: &[],
    }
}

fn robot_bus() -> Family {
    Family {
        name: "robot config (bus)",
        seeds: vec![seed("robots/op3-dynamixel.toml"), seed("robots/mit-can-example.toml")],
        file: "fuzz-robot.toml".into(),
        read: reader(|s| {
            firmware_bridge::robot::RobotBackendConfig::parse(s, "fuzz-robot.toml")
                .map(|_| None)
                .map_err(|e| e.to_string())
        }),
        free: &[],
    }
}

#[cfg(feature = "sim")]
fn robot_map() -> Family {
    let path = config_dir().join("robots/fuzz-map.toml");
    Family {
        name: "robot map (sim)",
        seeds: vec![seed("robots/op3-sim.toml")],
        file: "fuzz-map.toml".into(),
        read: reader(move |s| {
            synergait_sim::config::RobotConfig::parse(s, &path).map(|_| None).map_err(|e| e.to_string())
        }),
        free: &[],
    }
}

/// A scratch folder laid out like `config/` (its `robots/` is the shipped one) for the
/// families that read from a path.
fn scratch() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().expect("temp dir");
    std::os::unix::fs::symlink(config_dir().join("robots"), dir.path().join("robots")).expect("symlink");
    std::fs::create_dir(dir.path().join("scenes")).expect("scenes dir");
    let p = dir.path().to_path_buf();
    (dir, p)
}

#[cfg(feature = "sim")]
fn scene(dir: PathBuf) -> Family {
    let path = dir.join("scenes/fuzz-scene.toml");
    Family {
        name: "scene",
        seeds: ["op3", "op3-16", "crowd", "folk-dance", "follow", "meet"]
            .iter()
            .map(|n| seed(&format!("scenes/{n}.toml")))
            .collect(),
        file: "fuzz-scene.toml".into(),
        read: reader(move |s| {
            std::fs::write(&path, s).map_err(|e| e.to_string())?;
            synergait::scenario::scene::Scene::load(&path).map(|_| None).map_err(|e| e.to_string())
        }),
        free: &[],
    }
}

fn model(dir: PathBuf) -> Family {
    let (path, again) = (dir.join("fuzz-model.toml"), dir.join("fuzz-model-saved.toml"));
    Family {
        name: "model file",
        seeds: vec![seed("models/op3-walk.toml"), seed("models/op3-human.toml")],
        file: "fuzz-model.toml".into(),
        read: reader(move |s| {
            std::fs::write(&path, s).map_err(|e| e.to_string())?;
            let m = synergait::synergy::model::SynergyModel::load(&path).map_err(|e| e.to_string())?;
            m.save(&again).map_err(|e| format!("accepted model cannot be saved: {e}"))?;
            let saved = std::fs::read_to_string(&again).map_err(|e| e.to_string())?;
            // The saved file is read back under the name the errors are checked against.
            std::fs::write(&path, &saved).map_err(|e| e.to_string())?;
            let back = synergait::synergy::model::SynergyModel::load(&path)
                .map_err(|e| format!("saved model refused: {e}"))?;
            if back != m {
                return Err("saved model reads back differently".into());
            }
            Ok(Some(saved))
        }),
        free: &[],
    }
}

/// Inputs per family (the whole table runs in well under a minute in release on 2 cores).
const N_TEXT: usize = 700;
const N_TOML: usize = 400;
const N_MODEL: usize = 150;
const N_PACKETS: usize = 3000;
const N_LINK: usize = 300;

fn all_families() -> Vec<Tally> {
    std::thread::scope(|s| {
        let mut jobs: Vec<std::thread::ScopedJoinHandle<'_, Tally>> = vec![
            s.spawn(|| text::bvh(N_TEXT)),
            s.spawn(|| text::csv(N_TEXT)),
            s.spawn(|| run(&control(), N_TOML, 1)),
            s.spawn(|| run(&cpg(), N_TOML, 2)),
            s.spawn(|| run(&pattern(), N_TOML, 3)),
            s.spawn(|| run(&robot_bus(), N_TOML, 4)),
        ];
        #[cfg(feature = "sim")]
        {
            jobs.push(s.spawn(|| run(&robot_map(), N_TOML, 5)));
            jobs.push(s.spawn(|| {
                let (_keep, dir) = scratch();
                run(&scene(dir), N_TOML, 6)
            }));
        }
        jobs.push(s.spawn(|| {
            let (_keep, dir) = scratch();
            run(&model(dir), N_MODEL, 7)
        }));
        jobs.push(s.spawn(|| dynamixel::round_trip(N_PACKETS)));
        jobs.push(s.spawn(|| dynamixel::corrupted(N_PACKETS)));
        jobs.push(s.spawn(|| dynamixel::fast_sync(N_PACKETS)));
        jobs.push(s.spawn(|| dynamixel::emulator(N_PACKETS)));
        jobs.push(s.spawn(|| dynamixel::host_link(N_LINK)));
        jobs.into_iter().map(|j| j.join().expect("family thread")).collect()
    })
}

#[test]
fn every_parser_family_has_no_crash_and_no_silent_success() {
    let rows = all_families();
    println!("{}", table(&rows));
    let mut failures = String::new();
    for r in &rows {
        if r.crashes + r.silent > 0 {
            failures.push_str(&format!("\n== {}: {} crashes, {} silent successes\n", r.family, r.crashes, r.silent));
            for e in &r.examples {
                failures.push_str(&format!("- {e}\n"));
            }
        }
    }
    assert!(failures.is_empty(), "{failures}");
}

// Inputs the fuzzing found accepted although they were invalid, kept as regressions.

const TWO_JOINTS: &str = "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 3 Xposition Yposition Zposition\n\tJOINT Knee\n\t{\n\t\tOFFSET 0 -10 0\n\t\tCHANNELS 2 Zrotation Yrotation\n\t\tEnd Site\n\t\t{\n\t\t\tOFFSET 0 -10 0\n\t\t}\n\t}\n}\nMOTION\nFrames: 2\nFrame Time: 0.01\n1 2 3 4 5\n1 2 3 4 5\n";

#[test]
fn bvh_joint_with_two_channels_lines_is_refused() {
    use synergait::demo::bvh::Bvh;
    assert!(Bvh::parse(TWO_JOINTS, Path::new("ok.bvh")).is_ok());
    // A second CHANNELS line replaced the first while both were counted: frames of 6 values
    // were read against a skeleton of 4 channels.
    let bad = TWO_JOINTS
        .replace(
            "\t\tCHANNELS 2 Zrotation Yrotation\n",
            "\t\tCHANNELS 2 Zrotation Yrotation\n\t\tCHANNELS 1 Xrotation\n",
        )
        .replace("1 2 3 4 5\n", "1 2 3 4 5 6\n");
    let e = Bvh::parse(&bad, Path::new("twice.bvh")).unwrap_err().to_string();
    assert!(
        e.starts_with("twice.bvh:10:") && e.contains("CHANNELS line in joint `Knee`") && e.contains("line 9"),
        "{e}"
    );
    let bad =
        TWO_JOINTS.replace("\t\tOFFSET 0 -10 0\n\t\tCHANNELS", "\t\tOFFSET 0 -10 0\n\t\tOFFSET 0 -12 0\n\t\tCHANNELS");
    let e = Bvh::parse(&bad, Path::new("twice.bvh")).unwrap_err().to_string();
    assert!(e.starts_with("twice.bvh:9:") && e.contains("OFFSET line in joint `Knee`"), "{e}");
}

#[test]
fn walking_pattern_refuses_a_stand_key_it_would_ignore() {
    let text = seed("gaits/op3-walk.toml").replacen("l_sho_pitch = 0.0", "l_sho_pitch = 0.0\nl_sho_pich = 0.3", 1);
    let e = synergait::pattern::config::PatternConfig::parse(&text, Path::new("walk.toml")).unwrap_err().to_string();
    assert!(e.contains("walk.toml") && e.contains("stand.l_sho_pich") && e.contains("r_sho_pitch"), "{e}");
}

#[test]
fn config_numbers_that_are_not_finite_or_beyond_1e9_name_file_and_key() {
    let text = seed("control/default.toml");
    let line = text.lines().find(|l| l.trim_start().starts_with("l_sho_pitch")).expect("a standing angle");
    let bad = text.replacen(line, "l_sho_pitch = nan", 1);
    let e = synergait::control::config::ControlConfig::parse(&bad, Path::new("c.toml")).unwrap_err().to_string();
    assert!(e.contains("c.toml") && e.contains("l_sho_pitch") && e.contains("NaN"), "{e}");
    let text = seed("gaits/op3-walk.toml").replacen("cycles = 8", "cycles = 9223372036854775807", 1);
    let e = synergait::pattern::config::PatternConfig::parse(&text, Path::new("w.toml")).unwrap_err().to_string();
    assert!(e.contains("w.toml") && e.contains("output.cycles"), "{e}");
}

#[test]
fn model_with_a_quality_outside_minus_one_to_one_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.toml");
    let text = seed("models/op3-walk.toml");
    let line = text.lines().find(|l| l.starts_with("quality")).expect("a top-level quality");
    std::fs::write(&path, text.replacen(line, "quality = -1000000000000.0", 1)).unwrap();
    let e = synergait::synergy::model::SynergyModel::load(&path).unwrap_err().to_string();
    assert!(e.contains("m.toml") && e.contains("'quality'") && e.contains("-1..=1"), "{e}");
}
