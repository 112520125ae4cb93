//! Cost of the harness's control tick (per robot `world.bus(r)` read + write, then
//! `World::tick`, the path `synergait sim` runs) vs. raw `mj_step`, and real-time factor at 2 ms
//! physics / 8 ms control for 1 and 16 robots (project OP3 model), and for 1 robot on the
//! realistic xm430 servo model (its PWM saturation and torque–speed curve run per physics step).
//!
//! Run: `cargo bench -p synergait-sim --bench step`. Criterion reports time per control tick;
//! the closing lines print the real-time factor (simulated time / wall time).

use std::path::PathBuf;
use std::time::Instant;

use criterion::{black_box, Criterion};
use firmware_bridge::{JointCommand, JointState, ServoBus};
use mujoco_rs::prelude::*;
use synergait_sim::servo::ServoModel;
use synergait_sim::{RobotConfig, SceneConfig, World};

fn robot() -> RobotConfig {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../config/robots/op3-sim.toml");
    RobotConfig::load(p).expect("config/robots/op3-sim.toml")
}

/// The same robot on the realistic servo model, as `config/scenes/op3-xm430.toml` places it
/// (the servo file `servo-xm430.toml` in place of the flat `[servo]`; the per-physics-step PWM
/// saturation and torque–speed curve run in every step).
fn robot_xm430() -> RobotConfig {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../config/scenes/op3-xm430.toml");
    let cfg = SceneConfig::load(p).expect("config/scenes/op3-xm430.toml").robots.remove(0).robot;
    assert!(matches!(cfg.servo.model, ServoModel::Xm430(_)), "the xm430 scene's servo file is the xm430 one");
    cfg
}

fn world(robot: RobotConfig, n: usize) -> World {
    World::new(&SceneConfig::grid(robot, n, 1.0)).expect("scene builds")
}

/// One control cycle as the control loop would run it: read, write (stand pose + one moving
/// joint), tick.
fn cycle(w: &mut World, i: u64, cmd: &mut [JointCommand], states: &mut [JointState], stand: &[f64]) {
    cmd[4].position = stand[4] + 0.3 * (i as f64 * 0.05).sin();
    for r in 0..w.robot_count() {
        let mut bus = w.bus(r).expect("robot");
        bus.read_states(states).expect("read");
        bus.write_targets(cmd).expect("write");
    }
    w.tick();
}

fn bench(c: &mut Criterion) {
    for (group, n, cfg) in
        [("1_robot", 1usize, robot()), ("16_robot", 16, robot()), ("1_robot_xm430", 1, robot_xm430())]
    {
        let mut g = c.benchmark_group(group);
        g.sample_size(20);
        g.measurement_time(std::time::Duration::from_secs(4));
        g.warm_up_time(std::time::Duration::from_secs(1));

        let w = world(cfg, n);
        let substeps = w.substeps();
        // Raw MuJoCo: the same compiled scene in the same (standing) state, `substeps` × mj_step
        // per tick, ctrl held at the standing pose.
        let mut data = MjData::new(w.model());
        data.copy_state_from_data(w.data(), mujoco_rs::mujoco_c::mjtState::mjSTATE_INTEGRATION as u32)
            .expect("same model");
        g.bench_function("mj_step_x_substeps", |b| {
            b.iter(|| {
                for _ in 0..substeps {
                    data.step();
                }
                black_box(data.time())
            })
        });
        drop(data);

        let mut w = w;
        let stand = w.stand_pose(0).expect("robot 0").to_vec();
        let mut cmd: Vec<JointCommand> = stand.iter().map(|&p| JointCommand { position: p }).collect();
        let mut states = vec![JointState::default(); cmd.len()];
        let mut i = 0u64;
        g.bench_function("harness_tick", |b| {
            b.iter(|| {
                cycle(&mut w, i, &mut cmd, &mut states, &stand);
                i += 1;
                black_box(states[0].position)
            })
        });
        g.finish();
    }
}

/// Real-time factor: simulated seconds per wall-clock second, over `sim_s` simulated seconds.
fn real_time_factor(robot: RobotConfig, n: usize, sim_s: f64) -> (f64, f64) {
    let mut w = world(robot, n);
    let stand = w.stand_pose(0).expect("robot 0").to_vec();
    let mut cmd: Vec<JointCommand> = stand.iter().map(|&p| JointCommand { position: p }).collect();
    let mut states = vec![JointState::default(); cmd.len()];
    let ticks = (sim_s / w.control_dt()).round() as u64;
    let t0 = Instant::now();
    for i in 0..ticks {
        cycle(&mut w, i, &mut cmd, &mut states, &stand);
    }
    let wall = t0.elapsed().as_secs_f64();
    (w.time() / wall, wall / ticks as f64)
}

fn main() {
    let mut c = Criterion::default().configure_from_args();
    bench(&mut c);
    c.final_summary();
    println!(
        "\nreal-time factor (project OP3, 2 ms physics, 8 ms control, MuJoCo {}):",
        synergait_sim::mujoco_version()
    );
    for (name, n, cfg, sim_s) in
        [("flat", 1usize, robot(), 20.0), ("flat", 16, robot(), 5.0), ("xm430", 1, robot_xm430(), 20.0)]
    {
        let (rtf, per_tick) = real_time_factor(cfg, n, sim_s);
        println!(
            "  {n:>2} robot(s), {name:<5} servos: RTF {rtf:8.1}x  ({:.1} µs per control tick, {:.1} µs per robot-tick)",
            per_tick * 1e6,
            per_tick * 1e6 / n as f64
        );
    }
}
