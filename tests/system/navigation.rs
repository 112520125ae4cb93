//! Navigation in MuJoCo, closed on the robots' own pose estimates: walking to a goal (ahead,
//! behind) and standing there, around an obstacle in the straight path, two robots meeting
//! head-on on swapped goals, velocity commands, task errors naming their key, and a navigating
//! two-robot run that allocates nothing per tick. Clearances are computed from the ground-truth
//! torso positions in the telemetry.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use synergait::control::pose::Obstacle;
use synergait::control::task::RobotTask;
use synergait::control::RunSummary;
use synergait::scenario::{Runner, Scenario};
use synergait_system_tests::{root, BIN};

/// The shipped `arrive_m`.
const ARRIVE_M: f64 = 0.25;

/// Ground-truth torso positions per robot: `(t, x, y)` per tick.
type Paths = Vec<Vec<(f64, f64, f64)>>;

fn read_paths(csv: &Path) -> Paths {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap_or_else(|| panic!("no column {n}"));
    let (ct, cr, cx, cy) = (col("t"), col("robot"), col("base_x"), col("base_y"));
    let mut paths: Paths = Vec::new();
    for l in lines {
        let f: Vec<&str> = l.split(',').collect();
        let r: usize = f[cr].parse().unwrap();
        if paths.len() <= r {
            paths.resize(r + 1, Vec::new());
        }
        paths[r].push((f[ct].parse().unwrap(), f[cx].parse().unwrap(), f[cy].parse().unwrap()));
    }
    paths
}

/// Runs `s` with telemetry in `dir`; the summary and the robots' paths.
fn run_logged(s: &Scenario, dir: &Path) -> (RunSummary, Paths) {
    let csv = dir.join("run.csv");
    let r = Runner::new(s).telemetry(Some(csv.clone())).sim().unwrap();
    (r.summary, read_paths(&csv))
}

/// Smallest distance from a path to the edge of `o`, m.
fn clearance(path: &[(f64, f64, f64)], o: &Obstacle) -> f64 {
    path.iter().map(|&(_, x, y)| (x - o.x).hypot(y - o.y) - o.radius).fold(f64::INFINITY, f64::min)
}

/// How far the torso moved over the last `window_s` of `path`, m (largest distance from the
/// position at the start of the window).
fn movement_at_end(path: &[(f64, f64, f64)], window_s: f64) -> f64 {
    let t_end = path.last().unwrap().0;
    let from = path.iter().position(|p| p.0 >= t_end - window_s).unwrap();
    let (_, x0, y0) = path[from];
    path[from..].iter().map(|&(_, x, y)| (x - x0).hypot(y - y0)).fold(0.0, f64::max)
}

fn assert_arrived(s: &RunSummary, r: usize, goal: [f64; 2], what: &str) {
    let rs = &s.robots[r];
    assert!(rs.fall_tick.is_none(), "{what}: robot {r} fell\n{s}");
    assert!(rs.behaviour.arrived_s.is_some(), "{what}: robot {r} did not arrive\n{s}");
    let [x, y] = rs.odometry.end_xy_m;
    let miss = (x - goal[0]).hypot(y - goal[1]);
    assert!(miss <= ARRIVE_M, "{what}: robot {r} ends {miss:.3} m from {goal:?} at ({x:.2}, {y:.2})");
}

/// A scene file in `dir` with OP3s at `(x, y, yaw)`, and the shipped control config pointed at
/// it (paths made absolute).
fn scene(dir: &Path, robots: &[(f64, f64, f64)]) -> PathBuf {
    scene_with(dir, robots, None)
}

/// [`scene`], with the shipped CPG config's coupling `topology` replaced if given.
fn scene_with(dir: &Path, robots: &[(f64, f64, f64)], topology: Option<&str>) -> PathBuf {
    let op3 = root().join("config/robots/op3-sim.toml");
    let mut text = String::from("physics_dt = 0.002\ncontrol_dt = 0.008\nintegrator = \"implicitfast\"\n");
    for (x, y, yaw) in robots {
        text.push_str(&format!("\n[[robot]]\nconfig = \"{}\"\nx = {x}\ny = {y}\nyaw = {yaw}\n", op3.display()));
    }
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, text).unwrap();
    let cdir = root().join("config/control");
    let mut c = std::fs::read_to_string(cdir.join("default.toml")).unwrap();
    c = c.replace("\"../", &format!("\"{}/../", cdir.display()));
    let line = c.lines().find(|l| l.starts_with("scene = ")).unwrap().to_string();
    c = c.replace(&line, &format!("scene = \"{}\"", scene.display()));
    if let Some(t) = topology {
        let gaits = root().join("config/gaits");
        let cpg = std::fs::read_to_string(gaits.join("default-cpg.toml")).unwrap();
        let line = cpg.lines().find(|l| l.starts_with("topology = ")).unwrap().to_string();
        let cpg_path = dir.join("cpg.toml");
        std::fs::write(&cpg_path, cpg.replace(&line, &format!("topology = \"{t}\""))).unwrap();
        let line = c.lines().find(|l| l.starts_with("cpg = ")).unwrap().to_string();
        c = c.replace(&line, &format!("cpg = \"{}\"", cpg_path.display()));
    }
    let cfg = dir.join("control.toml");
    std::fs::write(&cfg, c).unwrap();
    cfg
}

#[test]
fn sim_goal_walks_there_and_stands() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("goal.csv");
    let out = Command::new(BIN)
        .args(["sim", "--duration", "40", "--goal", "3,2", "--json", "--log"])
        .arg(&csv)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["falls"], 0, "{j}");
    assert_eq!(j["goals_reached"], 1, "{j}");
    let arrived = j["arrived_s"].as_f64().expect("arrived");
    assert!(arrived < 35.0, "arrived at {arrived} s");
    let end = [j["end_xy_m"][0].as_f64().unwrap(), j["end_xy_m"][1].as_f64().unwrap()];
    let miss = (end[0] - 3.0).hypot(end[1] - 2.0);
    assert!(miss <= ARRIVE_M, "ends {miss:.3} m from the goal: {end:?}");
    // Standing: upright, and the torso still over the last 5 s (after the gait faded out).
    assert!(j["final_height_m"].as_f64().unwrap() > 0.24, "{j}");
    let paths = read_paths(&csv);
    let moved = movement_at_end(&paths[0], 5.0);
    assert!(moved < 0.01, "the torso moved {moved:.3} m in the last 5 s");
}

#[test]
fn a_goal_behind_the_robot_is_reached() {
    for (goal, seed) in [([-2.0, 0.0], 1), ([-1.5, -1.0], 2)] {
        let s = Scenario { duration_s: 40.0, seed, ..Scenario::default() }.goal(goal[0], goal[1]);
        let r = synergait_system_tests::simulate(&s).unwrap();
        assert_arrived(&r, 0, goal, &format!("goal {goal:?}"));
    }
}

#[test]
fn waypoints_from_the_schedule_are_walked_in_order() {
    // A goal set at 0 s, replaced by another at 12 s: the robot ends at the second.
    let s = Scenario { duration_s: 40.0, ..Scenario::default() }.goal_at(0.0, 1.5, 0.0).goal_at(12.0, 1.5, 1.5);
    let r = synergait_system_tests::simulate(&s).unwrap();
    assert_arrived(&r, 0, [1.5, 1.5], "schedule goals");
}

#[test]
fn an_obstacle_in_the_straight_path_is_avoided() {
    let dir = tempfile::tempdir().unwrap();
    let o = Obstacle { x: 1.5, y: 0.0, radius: 0.2 };
    let s = Scenario { duration_s: 40.0, obstacles: vec![o], ..Scenario::default() }.goal(3.0, 0.0);
    let (r, paths) = run_logged(&s, dir.path());
    assert_arrived(&r, 0, [3.0, 0.0], "around the obstacle");
    let c = clearance(&paths[0], &o);
    assert!(c > 0.12, "torso came {c:.3} m from the obstacle's edge (the footprint radius is 0.12 m)");
    // Without the obstacle it walks straight through where the obstacle was.
    let free = Scenario { duration_s: 40.0, ..Scenario::default() }.goal(3.0, 0.0);
    let (_, straight) = run_logged(&free, dir.path());
    assert!(
        clearance(&straight[0], &o) < 0.0,
        "the straight path does not cross the obstacle: the test proves nothing"
    );
}

#[test]
fn two_robots_head_on_to_swapped_goals_avoid_each_other() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = scene(dir.path(), &[(0.0, 0.0, 0.0), (4.0, 0.0, std::f64::consts::PI)]);
    let task = |x, y| RobotTask { goals: vec![[x, y]], ..RobotTask::default() };
    let s = Scenario {
        control: Some(cfg),
        duration_s: 60.0,
        tasks: vec![task(4.0, 0.0), task(0.0, 0.0)],
        ..Scenario::default()
    };
    let (r, paths) = run_logged(&s, dir.path());
    assert_arrived(&r, 0, [4.0, 0.0], "head-on");
    assert_arrived(&r, 1, [0.0, 0.0], "head-on");
    let closest =
        paths[0].iter().zip(&paths[1]).map(|(a, b)| (a.1 - b.1).hypot(a.2 - b.2)).fold(f64::INFINITY, f64::min);
    // Two footprints of 0.12 m radius: anything above 0.24 m between the torsos is no contact.
    assert!(closest > 0.4, "the robots came {closest:.3} m close (torso to torso)");
    println!(
        "head-on: closest {closest:.2} m torso to torso; arrived at {:.1} s and {:.1} s",
        r.robots[0].behaviour.arrived_s.unwrap_or(f64::NAN),
        r.robots[1].behaviour.arrived_s.unwrap_or(f64::NAN)
    );
}

#[test]
fn velocity_commands_change_speed_and_turn_in_the_commanded_direction() {
    let run = |vx: f64, wz: f64| {
        let s = Scenario { duration_s: 16.0, ..Scenario::default() }.cmd_at(4.0, vx, wz);
        synergait_system_tests::simulate(&s).unwrap().robots[0]
    };
    let slow = run(0.06, 0.0);
    let fast = run(0.21, 0.0);
    assert!(slow.fall_tick.is_none() && fast.fall_tick.is_none());
    let (vs, vf) = (slow.odometry.mean_speed_mps, fast.odometry.mean_speed_mps);
    assert!(vf > vs + 0.05, "fast {vf:.3} m/s vs slow {vs:.3} m/s");
    let left = run(0.1, 0.5);
    let right = run(0.1, -0.5);
    let (hl, hr) = (left.odometry.heading_change_deg, right.odometry.heading_change_deg);
    assert!(hl > 90.0 && hr < -90.0, "heading change: left {hl:.0}°, right {hr:.0}°");
    // A zero command stands: the torso stops moving.
    let dir = tempfile::tempdir().unwrap();
    let s = Scenario { duration_s: 16.0, ..Scenario::default() }.cmd_at(0.0, 0.15, 0.0).cmd_at(6.0, 0.0, 0.0);
    let (r, paths) = run_logged(&s, dir.path());
    assert!(r.robots[0].fall_tick.is_none());
    assert!(r.robots[0].odometry.distance_m > 0.3, "{r}");
    let moved = movement_at_end(&paths[0], 5.0);
    assert!(moved < 0.01, "the torso moved {moved:.3} m in the last 5 s after the stop command");
}

#[test]
fn bad_commands_and_tasks_name_their_flag_or_key() {
    let s = Scenario { duration_s: 1.0, ..Scenario::default() }.cmd_at(1.0, 2.0, 0.0);
    let e = synergait_system_tests::simulate(&s).unwrap_err().to_string();
    assert!(e.contains("--cmd-at") && e.contains("max_forward_mps"), "{e}");
    let bad_style = RobotTask { style: Some("moonwalk".into()), ..RobotTask::default() };
    let s = Scenario {
        duration_s: 1.0,
        robots: Some(2),
        tasks: vec![RobotTask::default(), bad_style],
        ..Scenario::default()
    };
    let e = synergait_system_tests::simulate(&s).unwrap_err().to_string();
    assert!(e.contains("robot[1].task.style") && e.contains("moonwalk"), "{e}");
    let bad_follow = RobotTask { follow: Some(5), ..RobotTask::default() };
    let s = Scenario { duration_s: 1.0, robots: Some(2), tasks: vec![bad_follow], ..Scenario::default() };
    let e = synergait_system_tests::simulate(&s).unwrap_err().to_string();
    assert!(e.contains("robot[0].task.follow"), "{e}");
    // Following with the shipped phase coupling between the robots: refused, saying why.
    let follow = RobotTask { follow: Some(0), ..RobotTask::default() };
    let s =
        Scenario { duration_s: 1.0, robots: Some(2), tasks: vec![RobotTask::default(), follow], ..Scenario::default() };
    let e = synergait_system_tests::simulate(&s).unwrap_err().to_string();
    assert!(e.contains("robot[1].task.follow") && e.contains("coupling.topology"), "{e}");
    let out = Command::new(BIN).args(["sim", "--goal", "3"]).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--goal") && err.contains("X,Y"), "{err}");
}

#[test]
fn a_follower_keeps_behind_its_leader() {
    let dir = tempfile::tempdir().unwrap();
    // Distance → frequency alone: the phase coupling of the shipped CPG config (`leader`, through
    // one oscillator) would hold the follower's frequency at the leader's.
    let cfg = scene_with(dir.path(), &[(1.0, 0.0, 0.0), (0.0, 0.0, 0.0)], Some("none"));
    let s = Scenario {
        control: Some(cfg),
        duration_s: 40.0,
        tasks: vec![
            RobotTask { goals: vec![[6.0, 0.0]], ..RobotTask::default() },
            RobotTask { follow: Some(0), follow_distance_m: Some(0.8), ..RobotTask::default() },
        ],
        ..Scenario::default()
    };
    let (r, paths) = run_logged(&s, dir.path());
    assert!(r.robots.iter().all(|x| x.fall_tick.is_none()), "{r}");
    // Over the second half of the walk the follower stays behind the leader, near the distance.
    let n = paths[0].len();
    let d: Vec<f64> =
        paths[0][n / 2..].iter().zip(&paths[1][n / 2..]).map(|(a, b)| (a.1 - b.1).hypot(a.2 - b.2)).collect();
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    let ends = |p: &[(f64, f64, f64)]| (p[0], p[p.len() / 2], p[p.len() - 1]);
    assert!(
        (0.4..1.4).contains(&mean),
        "mean distance {mean:.2} m (asked 0.8 m); leader {:?}, follower {:?}",
        ends(&paths[0]),
        ends(&paths[1])
    );
    assert!(paths[1][n - 1].1 < paths[0][n - 1].1, "the follower is not behind");
    let closest = d.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(closest > 0.3, "the follower came {closest:.2} m close to its leader");
}

/// Heap allocations of a `ticks`-tick two-robot run, both navigating to goals around an obstacle
/// and each other, then a keyboard-style command for both (after tick 300), telemetry included.
fn navigating_allocations(ticks: u64) -> usize {
    use synergait::control::command::{SharedCommand, VelocityCommand};
    use synergait::control::telemetry::Telemetry;
    use synergait::control::{ControlLoop, LoopOptions, SimPlant};
    use synergait::scenario::build::{generator, load_control};

    let cfg = load_control(None).unwrap();
    let world = synergait::scenario::sim::world(&cfg, Some(2)).unwrap();
    let mut built = generator(&cfg, None, 2).unwrap();
    let styles = built.styles();
    let mut plant = SimPlant::new(world);
    let mut tel = Telemetry::new(Box::new(std::io::sink()));
    let never = || false;
    let opts = LoopOptions { ticks, paced: false, seed: 3, stand_only: false, stop: &never, styles: &styles };
    let tasks = [
        RobotTask { goals: vec![[2.0, 0.0], [2.0, 2.0]], ..RobotTask::default() },
        RobotTask { goals: vec![[0.0, 1.0]], ..RobotTask::default() },
    ];
    let obstacles = [Obstacle { x: 1.0, y: 0.1, radius: 0.2 }];
    let cmd = SharedCommand::new();
    let mut l = ControlLoop::new(&mut plant, &cfg, &mut built.generator, &opts)
        .unwrap()
        .with_tasks(&tasks, &obstacles)
        .unwrap()
        .with_command(&cmd)
        .unwrap()
        .with_telemetry(&mut tel)
        .unwrap();
    let before = synergait_system_tests::allocations_so_far();
    for k in 0..ticks {
        if k == 300 {
            cmd.set(VelocityCommand { vx: 0.3, vy: 0.0, wz: 0.2 });
        }
        l.step().unwrap();
    }
    let n = synergait_system_tests::allocations_so_far() - before;
    assert_eq!(l.ticks(), ticks);
    assert!(l.agents().iter().all(|a| a.walking), "{:?}", l.agents());
    n
}

#[test]
fn a_navigating_two_robot_run_allocates_nothing_per_tick() {
    // Both runs pass the start-up ramp (250 ticks), the walk and the command.
    let short = navigating_allocations(320);
    let long = navigating_allocations(900);
    assert_eq!(short, long, "allocations grow with the number of ticks: {short} for 320, {long} for 900");
}

#[test]
fn teleop_without_a_terminal_is_a_clear_error() {
    for args in [&["sim", "--teleop", "--duration", "1"][..], &["run", "--teleop", "--port", "/dev/null"][..]] {
        let out = Command::new(BIN).args(args).stdin(Stdio::null()).output().unwrap();
        assert!(!out.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("--teleop") && err.contains("not a terminal"), "{args:?}: {err}");
    }
}
