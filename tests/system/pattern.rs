//! The walking pattern generator: its IK agrees with the MuJoCo model's joint axes, its
//! demonstrations walk open-loop in MuJoCo, the CLI writes them and reports bad input, and the
//! shipped walking model is what the documented recipe (pattern → learn) produces.

use std::process::Command;

use firmware_bridge::{JointCommand, ServoBus};
use synergait::pattern::ik::{leg_ik, FootTarget, LegGeometry, Side};
use synergait::pattern::{Pattern, PatternConfig};
use synergait::synergy::model::SynergyModel;
use synergait_sim::{SceneConfig, World};

use synergait_system_tests::{root, BIN};

/// Hold the IK pose with both ankle points at (0, y, −0.2) from their hips for 4 s.
fn hold_feet_at(y: f64) -> (synergait_sim::BaseState, synergait_sim::FootContacts) {
    let scene = SceneConfig::load(root().join("config/scenes/op3.toml")).unwrap();
    let mut w = World::new(&scene).unwrap();
    let names = w.joint_names(0).unwrap().to_vec();
    let stand = w.stand_pose(0).unwrap().to_vec();
    let mut goal = stand.clone();
    for side in [Side::Left, Side::Right] {
        let a = leg_ik(&LegGeometry::OP3, side, &FootTarget { ankle: [0.0, y, -0.2], yaw: 0.0 }, 0.0).unwrap();
        for (n, v) in a.named() {
            let j = names.iter().position(|x| *x == format!("{}{n}", side.prefix())).unwrap();
            goal[j] = v;
        }
    }
    let mut cmd = vec![JointCommand::default(); names.len()];
    for k in 0..500 {
        let f = (k as f64 / 250.0).min(1.0);
        for (c, (s, g)) in cmd.iter_mut().zip(stand.iter().zip(&goal)) {
            c.position = s + f * (g - s);
        }
        w.bus(0).unwrap().write_targets(&cmd).unwrap();
        w.tick();
    }
    (w.base_state(0).unwrap(), w.foot_contacts(0).unwrap())
}

#[test]
fn ik_signs_match_the_mujoco_model() {
    // Feet moved 3 cm to the left under the hips: the torso moves 3 cm to the right, stays
    // upright, and both soles stay flat (several contact points each).
    let (b0, _) = hold_feet_at(0.0);
    let (b, c) = hold_feet_at(0.03);
    assert!(
        (b.position[1] - b0.position[1] + 0.03).abs() < 0.006,
        "torso y {:.4} vs {:.4}",
        b.position[1],
        b0.position[1]
    );
    assert!((b.tilt() - b0.tilt()).abs() < 0.02, "tilt {:.4} vs {:.4}", b.tilt(), b0.tilt());
    assert!(c.left.points >= 3 && c.right.points >= 3, "flat soles: {c:?}");
}

#[test]
fn the_straight_demonstration_walks_open_loop() {
    let cfg = PatternConfig::load(&root().join("config/gaits/op3-walk.toml")).unwrap();
    let scene = SceneConfig::load(root().join("config/scenes/op3.toml")).unwrap();
    let p = Pattern::from_config(&cfg, "straight").unwrap();
    let r = synergait::pattern::check::check(&scene, &p, 8.0).unwrap();
    assert!(r.fell_at_s.is_none(), "{r:?}");
    // 1 s ramp, then 7 s at the commanded 2 · step / period.
    let commanded = 2.0 * p.params.step_m / p.params.period_s * 7.0;
    assert!(r.forward_m > 0.8 * commanded, "{r:?} (commanded {commanded:.3} m)");
    let left = synergait::pattern::check::check(&scene, &Pattern::from_config(&cfg, "left").unwrap(), 8.0).unwrap();
    assert!(left.fell_at_s.is_none() && left.heading_deg > 90.0, "{left:?}");
}

#[test]
fn cli_writes_one_csv_per_style_and_names_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(BIN).args(["pattern", "-o"]).arg(dir.path()).current_dir(root()).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for s in ["straight", "left", "right", "slow", "fast"] {
        let text = std::fs::read_to_string(dir.path().join(format!("{s}.csv"))).unwrap();
        let header = text.lines().find(|l| !l.starts_with('#')).unwrap();
        assert!(header.starts_with("time,r_hip_yaw,") && header.ends_with("l_sho_pitch"), "{header}");
    }
    let out = Command::new(BIN)
        .args(["pattern", "--style", "moonwalk", "-o"])
        .arg(dir.path())
        .current_dir(root())
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && e.contains("moonwalk") && e.contains("straight"), "{e}");
    // An unknown key in a style and an out-of-range value are named.
    let text = std::fs::read_to_string(root().join("config/gaits/op3-walk.toml")).unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, text.replace("turn_deg = 45.0", "turn_degs = 45.0")).unwrap();
    let e = PatternConfig::load(&bad).unwrap_err().to_string();
    assert!(e.contains("style[1].turn_degs") && e.contains("bad.toml"), "{e}");
    std::fs::write(&bad, text.replace("height_m = 0.2 ", "height_m = 0.3 ")).unwrap();
    let e = PatternConfig::load(&bad).unwrap_err().to_string();
    assert!(e.contains("height_m") && e.contains("0.3"), "{e}");
}

/// The `period s` column of `synergait learn`'s table for `style`.
fn learned_period(table: &str, style: &str) -> f64 {
    let row = table.lines().find(|l| l.split_whitespace().next() == Some(style)).unwrap_or_else(|| panic!("{table}"));
    row.split_whitespace().nth(1).unwrap().parse().unwrap()
}

#[test]
fn a_gait_cycle_shorter_than_half_a_second_is_learned_at_its_own_period_with_min_period() {
    // A 0.4 s cycle: the default search (cycles of 0.5 s and up) finds the double cycle and
    // says so; `--min-period 0.3` finds the cycle itself and keeps every one of them.
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root().join("config/gaits/op3-walk.toml")).unwrap();
    let walk = text.find("[walk]").unwrap();
    let start = walk + text[walk..].find("period_s = ").unwrap();
    let end = start + text[start..].find('#').unwrap();
    let gait = dir.path().join("gait.toml");
    std::fs::write(&gait, format!("{}period_s = 0.4 {}", &text[..start], &text[end..])).unwrap();
    let out = Command::new(BIN)
        .args(["pattern", "--style", "straight", "--config"])
        .arg(&gait)
        .arg("-o")
        .arg(dir.path())
        .current_dir(root())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let demo = format!("straight={}", dir.path().join("straight.csv").display());
    let learn = |extra: &[&str]| {
        let o = Command::new(BIN)
            .args(["learn", "--style", &demo, "--sources", "3", "--rate", "125", "-o"])
            .arg(dir.path().join("m.toml"))
            .args(extra)
            .output()
            .unwrap();
        (
            o.status.success(),
            String::from_utf8_lossy(&o.stdout).into_owned(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    let (ok, table, err) = learn(&[]);
    assert!(ok, "{err}");
    assert!((learned_period(&table, "straight") - 0.8).abs() < 0.02, "{table}");
    assert!(err.contains("dropped"), "the double cycle leaves cycles out, with a warning: {err}");
    let (ok, table, err) = learn(&["--min-period", "0.3"]);
    assert!(ok, "{err}");
    assert!((learned_period(&table, "straight") - 0.4).abs() < 0.01, "{table}");
    assert!(!err.contains("dropped"), "{err}");
    let (ok, _, err) = learn(&["--min-period", "0"]);
    assert!(!ok && err.contains("--min-period") && err.contains("found 0"), "{err}");
}

/// `scripts/make-walk-model.sh` with `STYLES` (comma list, empty = all) and `SOURCES` into a
/// temp model, compared with the shipped `config/models/<shipped>`; the default gait file.
fn recipe_reproduces(shipped: &str, styles: &str, sources: &str) {
    recipe_reproduces_from("op3-walk.toml", shipped, styles, sources);
}

/// [`recipe_reproduces`] from the gait file `config/gaits/<gait>`.
fn recipe_reproduces_from(gait: &str, shipped: &str, styles: &str, sources: &str) {
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("walk.toml");
    let o = Command::new("bash")
        .arg(root().join("scripts/make-walk-model.sh"))
        .env("SYNERGAIT_BIN", BIN)
        .env("GAIT", root().join("config/gaits").join(gait))
        .env("MODEL", &model)
        .env("DEMOS", dir.path().join("demos"))
        .env("STYLES", styles)
        .env("SOURCES", sources)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let a = SynergyModel::load(&model).unwrap();
    let b = SynergyModel::load(&root().join("config/models").join(shipped)).unwrap();
    assert_eq!(a.channels, b.channels);
    assert_eq!(a.styles.len(), b.styles.len(), "{shipped}");
    let close = |x: &[f64], y: &[f64], what: &str| {
        assert_eq!(x.len(), y.len(), "{what}");
        for (p, q) in x.iter().zip(y) {
            assert!((p - q).abs() < 1e-6, "{what}: {p} vs {q}");
        }
    };
    for (sa, sb) in a.styles.iter().zip(&b.styles) {
        assert_eq!(sa.name, sb.name);
        assert!((sa.period_s - sb.period_s).abs() < 1e-9);
        close(&sa.means, &sb.means, &format!("{shipped} {} means", sa.name));
        close(&sa.weights.concat(), &sb.weights.concat(), &format!("{shipped} {} weights", sa.name));
    }
    assert!((a.quality - b.quality).abs() < 1e-9, "{shipped}");
}

#[test]
fn the_shipped_walking_model_is_reproduced_by_its_recipe() {
    // The two recipes scripts/make-walk-model.sh runs without MODEL.
    recipe_reproduces("op3-walk.toml", "straight,left,right,slow,fast", "4");
}

#[test]
fn the_shipped_omnidirectional_model_is_reproduced_by_its_recipe() {
    let cfg = PatternConfig::load(&root().join("config/gaits/op3-walk.toml")).unwrap();
    let m = SynergyModel::load(&root().join("config/models/op3-omni.toml")).unwrap();
    let names: Vec<&str> = m.styles.iter().map(|s| s.name.as_str()).collect();
    let all: Vec<&str> = cfg.styles.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, all, "the omnidirectional model has every style of the gait file");
    recipe_reproduces("op3-omni.toml", "", "5");
}

#[test]
fn the_shipped_fast_model_is_reproduced_by_its_recipe() {
    recipe_reproduces_from("op3-fast.toml", "op3-fast.toml", "", "4");
}
