//! Multi-robot scenes (`synergait sim --scene FILE`): the shipped scenes shortened, with their
//! `scene` summary asserted; the collision count from MuJoCo's contacts (robot–obstacle,
//! robot–robot, and none when robots pass through each other); the path plot; and scene files
//! with mistakes, refused with the file and the key.

use std::path::{Path, PathBuf};

use synergait_system_tests::{root, BIN};

/// Runs `synergait sim --scene <scene> --json <extra…>`; the JSON summary (exit status 0, or 4 when
/// a robot fell).
fn sim_scene(scene: &Path, extra: &[&str]) -> serde_json::Value {
    let o = std::process::Command::new(BIN.path())
        .args(["sim", "--json", "--scene"])
        .arg(scene)
        .args(extra)
        .current_dir(root())
        .output()
        .unwrap();
    let fell = o.status.code() == Some(4);
    assert!(
        o.status.success() || fell,
        "sim --scene {} failed: {}",
        scene.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&o.stdout)));
    // Exit status 4 exactly when a robot of the scene fell.
    let falls = v["scene"]["falls"].as_u64().or_else(|| v["falls"].as_u64()).unwrap_or(0);
    assert_eq!(fell, falls > 0, "exit status {:?} with {falls} falls", o.status.code());
    v
}

/// Runs `synergait sim --scene <scene> <extra…>`, expecting it to fail; its stderr.
fn sim_scene_fails(scene: &Path, extra: &[&str]) -> String {
    let o = std::process::Command::new(BIN.path())
        .args(["sim", "--scene"])
        .arg(scene)
        .args(extra)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(!o.status.success(), "expected sim --scene {} to fail", scene.display());
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A scene file in `dir` with the project OP3 (absolute robot config path) and `body` after
/// the rates.
fn scene_file(dir: &Path, name: &str, body: &str) -> PathBuf {
    let robot = root().join("config/robots/op3-sim.toml");
    let text = format!(
        "physics_dt = 0.002\ncontrol_dt = 0.008\n{}\n",
        body.replace("ROBOT", &robot.display().to_string().replace('\\', "/"))
    );
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn f(v: &serde_json::Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or_else(|| panic!("{k} is not a number: {v}"))
}

#[test]
fn crowd_locks_to_the_leader_within_3_cycles_without_falls_or_collisions() {
    // The shipped crowd, shortened: onset at 8 s, 6 s (10 gait cycles) after it.
    let v = sim_scene(&root().join("config/scenes/crowd.toml"), &["--duration", "14"]);
    let s = &v["scene"];
    assert_eq!(s["name"], "crowd");
    assert_eq!(s["robots"], 8);
    assert_eq!(s["falls"], 0, "{s}");
    assert_eq!(v["robots_fallen"], 0);
    assert_eq!(s["collisions"], 0, "{s}");
    let lock = s["lock_cycles"].as_array().unwrap();
    assert_eq!(lock.len(), 8);
    assert_eq!(lock[0].as_f64(), Some(0.0), "the leader is its own reference");
    let max = f(s, "lock_cycles_max");
    assert!(max > 0.0 && max < 3.0, "lock-step within 3 gait cycles of the onset: {s}");
    assert!(f(s, "min_separation_m") > 0.4, "{s}");
    // What the crowd does not measure is null.
    for k in ["goals_reached", "goals_total", "follow_distance_error_rms_m", "rounds"] {
        assert!(s[k].is_null(), "{k}: {s}");
    }
}

#[test]
fn follow_keeps_the_distance_to_its_leader() {
    // The shipped follow scene, shortened: 7 s measured after the 25 s transient.
    let v = sim_scene(&root().join("config/scenes/follow.toml"), &["--duration", "32"]);
    let s = &v["scene"];
    assert_eq!(s["name"], "follow");
    assert_eq!((s["falls"].as_u64(), s["collisions"].as_u64()), (Some(0), Some(0)), "{s}");
    let e = f(s, "follow_distance_error_rms_m");
    assert!(e < 0.1, "distance error RMS {e:.3} m after the transient (target < 0.1 m): {s}");
    assert!(f(s, "min_separation_m") > 0.8, "the follower never came close: {s}");
    assert!(s["lock_cycles_max"].is_null());
}

#[test]
fn meet_reaches_every_goal_around_each_other_and_the_obstacles() {
    let v = sim_scene(&root().join("config/scenes/meet.toml"), &["--duration", "50"]);
    let s = &v["scene"];
    assert_eq!(s["name"], "meet");
    assert_eq!(s["robots"], 3);
    assert_eq!((s["falls"].as_u64(), s["collisions"].as_u64()), (Some(0), Some(0)), "{s}");
    assert_eq!((s["goals_reached"].as_u64(), s["goals_total"].as_u64()), (Some(3), Some(3)), "{s}");
    assert!(f(s, "min_separation_m") > 0.2, "{s}");
    // Style by distance: "slow" near the others, "straight" far from them.
    let st = s["style_by_distance"].as_array().unwrap();
    assert_eq!(st.len(), 3);
    for r in st {
        assert_eq!(r["near_style"], "slow");
        assert!(f(r, "near_weight_far_mean") < 0.05, "{r}");
    }
    // Measured: 0.33, 0.50 and 0.82 at the three robots' closest approaches (the blend follows
    // the distance at the morph's rate, so a robot passing quickly does not reach 1).
    let max = st.iter().map(|r| f(r, "near_weight_at_min_distance")).fold(0.0, f64::max);
    assert!(max > 0.75, "the slow style takes over where two robots come closest: {s}");
    assert!(st.iter().all(|r| f(r, "near_weight_at_min_distance") > 10.0 * f(r, "near_weight_far_mean")), "{s}");
}

#[test]
fn crowd_without_coupling_does_not_lock() {
    // The same crowd with the coupling strength 0: the phases stay unrelated.
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root().join("config/scenes/crowd.toml")).unwrap();
    assert!(text.contains("start_s = 8.0"));
    let text = text
        .replace("start_s = 8.0", "start_s = 4.0\nstrength = 0.0")
        .replace("../robots/op3-sim.toml", &root().join("config/robots/op3-sim.toml").display().to_string());
    let p = dir.path().join("crowd-uncoupled.toml");
    std::fs::write(&p, text).unwrap();
    let v = sim_scene(&p, &["--duration", "8"]);
    let s = &v["scene"];
    assert!(s["lock_cycles_max"].is_null(), "uncoupled robots do not lock: {s}");
    let never = s["lock_cycles"].as_array().unwrap().iter().filter(|c| c.is_null()).count();
    assert!(never >= 4, "most robots never lock: {s}");
    assert_eq!(s["falls"], 0);
}

#[test]
fn collisions_are_counted_from_mujoco_contacts() {
    let dir = tempfile::tempdir().unwrap();
    // A robot walking straight into a box, and two robots walking into each other.
    let body = "robot_collisions = ROBOTS\n\
                [scene]\nname = \"bump\"\n\
                [[robot]]\nconfig = \"ROBOT\"\nx = 0.0\ny = 0.0\n\
                [[robot]]\nconfig = \"ROBOT\"\nx = 0.0\ny = 1.0\n\
                [[robot]]\nconfig = \"ROBOT\"\nx = 0.75\ny = 1.0\nyaw = 3.14159\n\
                [[obstacle]]\nshape = \"box\"\nsize = [0.1, 0.6, 0.4]\nx = 0.3\ny = 0.0\n";
    let on = scene_file(dir.path(), "bump.toml", &body.replace("ROBOTS", "true"));
    let v = sim_scene(&on, &["--duration", "9"]);
    let s = &v["scene"];
    assert!(s["obstacle_collisions"].as_u64().unwrap() >= 1, "robot 0 walks into the box: {s}");
    assert!(s["robot_collisions"].as_u64().unwrap() >= 1, "robots 1 and 2 meet: {s}");
    assert_eq!(
        s["collisions"].as_u64().unwrap(),
        s["obstacle_collisions"].as_u64().unwrap() + s["robot_collisions"].as_u64().unwrap()
    );
    assert!(f(s, "min_separation_m") < 0.4, "{s}");
    // Without robot collisions the two pass through each other: no robot–robot contact.
    let off = scene_file(dir.path(), "ghost.toml", &body.replace("ROBOTS", "false"));
    let s = &sim_scene(&off, &["--duration", "9"])["scene"];
    assert_eq!(s["robot_collisions"], 0, "{s}");
    assert!(s["obstacle_collisions"].as_u64().unwrap() >= 1, "{s}");
}

#[test]
fn scene_plot_draws_every_robot_and_the_obstacles() {
    let dir = tempfile::tempdir().unwrap();
    let body = "[scene]\nname = \"two\"\nduration_s = 3.0\n\
                [[robot]]\nconfig = \"ROBOT\"\ntask = { goals = [[2.0, 0.0]] }\n\
                [[robot]]\nconfig = \"ROBOT\"\ny = 0.8\n\
                [[obstacle]]\nshape = \"cylinder\"\nradius = 0.15\nheight = 0.5\nx = 1.5\ny = 0.4\n";
    let p = scene_file(dir.path(), "two.toml", body);
    let svg = dir.path().join("paths.svg");
    let v = sim_scene(&p, &["--plot", svg.to_str().unwrap()]);
    assert!((f(&v, "duration_s") - 3.0).abs() < 0.01, "the scene's duration applies without --duration");
    assert_eq!(v["scene"]["goals_total"], 1);
    assert_eq!(v["scene"]["goals_reached"], 0, "3 s is too short to walk 2 m");
    let text = std::fs::read_to_string(&svg).unwrap();
    for w in ["robot 0", "robot 1", "x, m (world)", "two"] {
        assert!(text.contains(w), "{w} missing from the path plot");
    }
    assert!(text.contains("<polygon"), "the obstacle's footprint");
}

#[test]
fn scene_file_mistakes_name_the_file_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("[[robot]]\nconfig = \"ROBOT\"\ntask = { gols = [[1.0, 0.0]] }\n", "robot[0].task.gols"),
        ("[[robot]]\nconfig = \"ROBOT\"\ntask = { goals = \"far\" }\n", "robot[0].task.goals"),
        ("[[robot]]\nconfig = \"ROBOT\"\ntask = { follow = 0 }\n", "robot[0].task.follow"),
        ("[[robot]]\nconfig = \"ROBOT\"\ntask = { style = \"moonwalk\" }\n", "robot[0].task.style"),
        ("[[robot]]\nconfig = \"ROBOT\"\n[[obstacle]]\nshape = \"cone\"\nx = 1.0\ny = 0.0\n", "obstacle[0].shape"),
        ("[[robot]]\nconfig = \"ROBOT\"\n[[obstacle]]\nshape = \"box\"\nx = 1.0\ny = 0.0\n", "obstacle[0].size"),
        (
            "[[robot]]\nconfig = \"ROBOT\"\n[[obstacle]]\nshape = \"cylinder\"\nradius = -1.0\nheight = 0.3\nx = 1.0\ny = 0.0\n",
            "obstacle[0].radius",
        ),
        ("[scene]\nlength = 3.0\n[[robot]]\nconfig = \"ROBOT\"\n", "scene.length"),
        ("[scene.coupling]\nstart_s = -1.0\n[[robot]]\nconfig = \"ROBOT\"\n", "scene.coupling.start_s"),
        ("[scene.measure]\nlock_rad = 0.0\n[[robot]]\nconfig = \"ROBOT\"\n", "scene.measure.lock_rad"),
        ("wall = 1\n[[robot]]\nconfig = \"ROBOT\"\n", "wall"),
        ("[[robot]]\nconfig = \"ROBOT\"\ntask = { near_style = \"slow\" }\n", "robot[0].task.near_style"),
        ("[[robot]]\nconfig = \"ROBOT\"\ntask = { near_style = \"slow\", far_style = \"sad\" }\n", "robot[0].task.far_style"),
        ("[[robot]]\nconfig = \"ROBOT\"\ntask = { partner = 3 }\n", "robot[0].task.partner"),
        (
            "[[robot]]\nconfig = \"ROBOT\"\ntask = { partner = 1 }\n[[robot]]\nconfig = \"ROBOT\"\n",
            "robot[0].task.partner",
        ),
        ("[[robot]]\nconfig = \"ROBOT\"\ntask = { goals = [[1.0, 0.0]], laps = 0 }\n", "robot[0].task.laps"),
        ("[[robot]]\nconfig = \"ROBOT\"\ntask = { near_m = 0.5 }\n", "robot[0].task.near_m"),
        ("[scene.measure.entrance]\nx_m = 0.0\n[[robot]]\nconfig = \"ROBOT\"\n", "scene.measure.entrance"),
        ("[scene]\npose = \"gps\"\n[[robot]]\nconfig = \"ROBOT\"\n", "scene.pose"),
        ("[scene.navigation]\nsigma_d_m = -1.0\n[[robot]]\nconfig = \"ROBOT\"\n", "scene.navigation.sigma_d_m"),
    ];
    for (k, (body, key)) in cases.iter().enumerate() {
        let p = scene_file(dir.path(), &format!("bad{k}.toml"), body);
        let e = sim_scene_fails(&p, &["--duration", "0.1"]);
        assert!(e.contains(&format!("bad{k}.toml")) && e.contains(key), "case {k}: expected {key} and the file: {e}");
        assert!(!e.contains("panicked"), "{e}");
    }
    // A scene places its own robots.
    let p = scene_file(dir.path(), "one.toml", "[[robot]]\nconfig = \"ROBOT\"\n");
    let e = sim_scene_fails(&p, &["--robots", "2", "--duration", "0.1"]);
    assert!(e.contains("--robots") && e.contains("one.toml"), "{e}");
}

/// A `[[robot]]` of a dance: robot `i` with `partner`, on the left (`side` = 1) or right (−1)
/// of the corridor y = 0, starting outside at `x` walking −x; its waypoints: the loop back into
/// the corridor (a half circle through x = −0.6) and on to `end_x` (as in
/// `config/scenes/folk-dance.toml`).
fn dancer(i: usize, partner: usize, x: f64, side: f64, end_x: f64) -> String {
    let (yin, yout) = (0.35, 1.55);
    let (rc, yc) = ((yout - yin) / 2.0, (yout + yin) / 2.0);
    let c = rc * std::f64::consts::FRAC_1_SQRT_2;
    let pts = [(0.0, yout), (-c, yc + c), (-rc, yc), (-c, yc - c), (0.0, yin), (end_x, yin)];
    let goals: Vec<String> = pts.iter().map(|(px, py)| format!("[{px:.3}, {:.3}]", side * py)).collect();
    format!(
        "[[robot]] # robot {i}\nconfig = \"ROBOT\"\nx = {x}\ny = {}\nyaw = 3.14159\n\
         task = {{ goals = [{}], partner = {partner}, near_style = \"straight\", far_style = \"fast\", near_m = 0.8, width_m = 0.6 }}\n",
        side * yout,
        goals.join(", ")
    )
}

#[test]
fn dance_couples_reenter_the_corridor_in_step_on_the_same_leg() {
    // The folk dance shortened: 2 couples start outside with unrelated phases (from the seed),
    // partners apart, and walk back into the corridor; one round.
    let dir = tempfile::tempdir().unwrap();
    let mut body = String::from(
        "robot_collisions = true\n[scene]\nname = \"dance\"\nduration_s = 40.0\npose = \"ground_truth\"\n\
         [scene.navigation]\nsigma_d_m = 0.4\n\
         [scene.measure.entrance]\nx_m = 0.0\ny_m = 0.0\nhalf_width_m = 0.6\n",
    );
    for (c, x, end) in [(0usize, 0.6, 4.0), (1, 2.3, 2.0)] {
        body.push_str(&dancer(2 * c, 2 * c + 1, x, 1.0, end));
        body.push_str(&dancer(2 * c + 1, 2 * c, x, -1.0, end));
    }
    let p = scene_file(dir.path(), "dance.toml", &body);
    let v = sim_scene(&p, &["--seed", "3"]);
    let s = &v["scene"];
    assert_eq!((s["falls"].as_u64(), s["collisions"].as_u64()), (Some(0), Some(0)), "{s}");
    let rounds = s["rounds"].as_array().unwrap_or_else(|| panic!("rounds: {s}"));
    assert!(!rounds.is_empty(), "both couples re-entered: {s}");
    for r in rounds {
        assert_eq!(r["partners_same_leg"], true, "{s}");
        let e = f(r, "resync_error_rad");
        assert!((0.0..0.3).contains(&e), "resync error {e:.3} rad on re-entry (target < 0.3): {s}");
    }
    assert!(f(s, "min_separation_m") > 0.3, "{s}");
    // The partners hurried apart ("fast" far from the partner) and walked "straight" together.
    for st in s["style_by_distance"].as_array().unwrap() {
        assert!(f(st, "near_weight_at_min_distance") > 0.5, "{st}");
        assert!(f(st, "near_weight_far_mean") < 0.2, "{st}");
    }
}

#[test]
fn uncoupled_dance_partners_do_not_resync() {
    // The same couple without the phase coupling (strength 0): nothing pulls the partners'
    // phases together, so the seeded phase difference stays.
    let dir = tempfile::tempdir().unwrap();
    let mut body = String::from(
        "[scene]\nname = \"dance\"\nduration_s = 30.0\npose = \"ground_truth\"\n[scene.coupling]\nstrength = 0.0\n\
         [scene.measure.entrance]\nx_m = 0.0\n",
    );
    body.push_str(&dancer(0, 1, 0.6, 1.0, 3.0));
    body.push_str(&dancer(1, 0, 0.6, -1.0, 3.0));
    let p = scene_file(dir.path(), "dance0.toml", &body);
    let s = &sim_scene(&p, &["--seed", "3"])["scene"];
    let rounds = s["rounds"].as_array().unwrap_or_else(|| panic!("rounds: {s}"));
    assert_eq!(rounds.len(), 1, "{s}");
    assert!(f(&rounds[0], "resync_error_rad") > 0.3, "{s}");
}
