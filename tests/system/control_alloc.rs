//! The control loop's per-tick path allocates nothing: a run of 400 ticks makes exactly as many
//! heap allocations (all at set-up) as a run of 50, telemetry included (counting allocator).
//! The counting allocator counts per thread, so the other tests running meanwhile are not counted.
//! Both plants: MuJoCo (the physics step included), and the whole tick as `synergait run` does it
//! on the OP3 — the Dynamixel backend over a pty to the emulated 20 servos and OpenCR (Sync Write
//! of the goals, Fast Sync Read, the board read, the IMU filter), paced at the control rate.

use synergait::control::telemetry::Telemetry;
use synergait::control::{run, LoopOptions, SimPlant};
use synergait::scenario::build::load_control;
use synergait::scenario::sim::world as build_world;

use synergait_system_tests as common;

fn allocations(ticks: u64) -> usize {
    let cfg = load_control(None).unwrap();
    let world = build_world(&cfg, Some(2)).unwrap();
    let synergait::scenario::build::Built { model, generator: mut g, .. } =
        synergait::scenario::build::generator(&cfg, None, 2).unwrap();
    let styles: Vec<String> = model.styles.iter().map(|s| s.name.clone()).collect();
    let mut plant = SimPlant::new(world);
    let mut tel = Telemetry::new(Box::new(std::io::sink()));
    let never = || false;
    let opts = LoopOptions { ticks, paced: false, seed: 3, stand_only: false, stop: &never, styles: &styles };
    let before = common::allocations_so_far();
    let s = run(&mut plant, &cfg, &mut g, &opts, Some(&mut tel)).unwrap();
    let n = common::allocations_so_far() - before;
    assert_eq!(s.ticks, ticks);
    assert_eq!(tel.rows(), 2 * ticks);
    n
}

#[test]
fn per_tick_path_does_not_allocate() {
    let short = allocations(50);
    let long = allocations(400);
    assert_eq!(short, long, "allocations grow with the number of ticks: {short} for 50, {long} for 400");
}

/// Allocations of a paced run of `ticks` on the Dynamixel backend over the emulated chain (the
/// emulator answers on its own thread, which the per-thread counter does not count).
fn bus_allocations(ticks: u64) -> usize {
    use firmware_bridge::dynamixel::DynamixelBus;
    use firmware_bridge::emulator::{ChainOptions, Emulator, TimeMode};
    use synergait::control::BusPlant;

    let cfg = load_control(None).unwrap();
    let emu =
        Emulator::spawn(ChainOptions { time: TimeMode::PerSyncWrite(cfg.control_dt()), ..ChainOptions::default() })
            .unwrap();
    let mut rc = firmware_bridge::RobotConfig::load(common::root().join("config/robots/op3-dynamixel.toml")).unwrap();
    rc.bus.reply_margin_s = 0.05;
    rc.faults.silent_cycles = 10;
    let mut bus = DynamixelBus::open_port(rc, emu.path().to_str().unwrap()).unwrap();
    bus.start().unwrap();
    let mut plant = BusPlant::new(bus, cfg.control_dt());
    let synergait::scenario::build::Built { model, generator: mut g, .. } =
        synergait::scenario::build::generator(&cfg, None, 1).unwrap();
    let styles: Vec<String> = model.styles.iter().map(|s| s.name.clone()).collect();
    let mut tel = Telemetry::new(Box::new(std::io::sink()));
    let never = || false;
    let opts = LoopOptions { ticks, paced: true, seed: 3, stand_only: false, stop: &never, styles: &styles };
    let before = common::allocations_so_far();
    let s = run(&mut plant, &cfg, &mut g, &opts, Some(&mut tel)).unwrap();
    let n = common::allocations_so_far() - before;
    assert_eq!(s.ticks, ticks, "{s}");
    assert_eq!(s.stop, synergait::control::StopReason::Duration, "{s}");
    n
}

#[test]
fn the_whole_tick_on_the_dynamixel_backend_does_not_allocate() {
    let short = bus_allocations(50);
    let long = bus_allocations(400);
    assert_eq!(short, long, "allocations grow with the number of ticks: {short} for 50, {long} for 400");
}
