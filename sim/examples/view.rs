//! Shows a scene standing in MuJoCo's viewer, in real time.
//!
//! `cargo run -p synergait-sim --features viewer --example view [-- config/sim/scene.toml]`
//! (needs a display with OpenGL).

use std::time::{Duration, Instant};

use firmware_bridge::{JointCommand, ServoBus};
use mujoco_rs::viewer::MjViewer;
use synergait_sim::{SceneConfig, World};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args().nth(1).unwrap_or_else(|| {
        concat!(env!("CARGO_MANIFEST_DIR"), "/../config/sim/scene.toml").to_string()
    });
    let mut world = World::new(&SceneConfig::load(&path)?)?;
    let mut viewer = MjViewer::launch_passive(world.model(), 0)?;
    let start = Instant::now();
    while viewer.running() {
        for r in 0..world.robot_count() {
            let cmd: Vec<JointCommand> =
                world.stand_pose(r).unwrap_or(&[]).iter().map(|&p| JointCommand { position: p }).collect();
            world.bus(r)?.write_targets(&cmd)?;
        }
        world.tick();
        world.sync_viewer(&mut viewer);
        let ahead = Duration::from_secs_f64(world.time()).saturating_sub(start.elapsed());
        std::thread::sleep(ahead);
    }
    Ok(())
}
