//! The per-tick path (write_targets, tick, read_states, sensors) does not allocate.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use firmware_bridge::{JointCommand, JointState, ServoBus};
use synergait_sim::{SceneConfig, World};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn tick_path_does_not_allocate() {
    let mut world = World::new(&SceneConfig::grid(common::own_op3(), 2, 1.0)).unwrap();
    let stand = world.stand_pose(0).unwrap().to_vec();
    let mut cmd: Vec<JointCommand> = stand.iter().map(|&p| JointCommand { position: p }).collect();
    let mut states = vec![JointState::default(); cmd.len()];
    let mut sink = 0.0;
    let mut cycle = |world: &mut World, i: usize, cmd: &mut [JointCommand], states: &mut [JointState]| {
        cmd[4].position = stand[4] + 0.3 * (i as f64 * 0.05).sin();
        for r in 0..2 {
            let mut bus = world.bus(r).unwrap();
            bus.read_states(states).unwrap();
            bus.write_targets(cmd).unwrap();
        }
        world.tick();
        for r in 0..2 {
            sink += world.imu(r).unwrap().accel[2] + world.foot_contacts(r).unwrap().left.force[2];
            sink += world.base_state(r).unwrap().position[2];
        }
    };
    for i in 0..20 {
        cycle(&mut world, i, &mut cmd, &mut states);
    }
    let before = ALLOCS.load(Ordering::Relaxed);
    for i in 20..520 {
        cycle(&mut world, i, &mut cmd, &mut states);
    }
    let after = ALLOCS.load(Ordering::Relaxed);
    assert!(sink.is_finite());
    assert_eq!(after - before, 0, "{} allocations in 500 ticks", after - before);
}
