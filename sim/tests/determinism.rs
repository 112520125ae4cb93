//! Determinism: the same scene and the same inputs give bit-identical physics states, across two
//! worlds and across a reset of one world.

mod common;

use firmware_bridge::{JointCommand, ServoBus};
use synergait_sim::{SceneConfig, World};

fn run(world: &mut World, ticks: usize) -> Vec<u64> {
    let mut out = Vec::new();
    let mut state = vec![0.0; world.state_len()];
    let n_robots = world.robot_count();
    for i in 0..ticks {
        for r in 0..n_robots {
            let stand = world.stand_pose(r).unwrap().to_vec();
            let cmd: Vec<JointCommand> = stand
                .iter()
                .enumerate()
                .map(|(j, &p)| JointCommand { position: p + 0.2 * ((i as f64) * 0.05 + j as f64 + r as f64).sin() })
                .collect();
            world.bus(r).unwrap().write_targets(&cmd).unwrap();
        }
        world.tick();
        let n = world.read_physics_state(&mut state);
        out.extend(state[..n].iter().map(|v| v.to_bits()));
        for r in 0..n_robots {
            let f = world.foot_contacts(r).unwrap();
            out.extend(f.left.force.iter().chain(&f.right.force).map(|v| v.to_bits()));
            let imu = world.imu(r).unwrap();
            out.extend(imu.accel.iter().chain(&imu.gyro).map(|v| v.to_bits()));
        }
    }
    out
}

#[test]
fn same_inputs_bit_identical_states() {
    let cfg = SceneConfig::grid(common::own_op3(), 2, 1.0);
    let mut a = World::new(&cfg).unwrap();
    let mut b = World::new(&cfg).unwrap();
    let ra = run(&mut a, 250);
    let rb = run(&mut b, 250);
    assert_eq!(ra.len(), rb.len());
    let first = ra.iter().zip(&rb).position(|(x, y)| x != y);
    assert_eq!(first, None, "states differ at value {first:?}");
    // Reset replays bit-identically.
    a.reset();
    assert_eq!(a.time(), 0.0);
    let rc = run(&mut a, 250);
    assert!(ra == rc, "replay after reset differs");
}
