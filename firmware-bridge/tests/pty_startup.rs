//! Start-up pings and `bus scan` on a lossy emulated chain (real pseudo-terminal): half of the
//! replies dropped must not fail the start at once, and the scan retries every expected ID,
//! counting the missed and corrupt replies.

use firmware_bridge::config::RobotConfig;
use firmware_bridge::dynamixel::DynamixelBus;
use firmware_bridge::emulator::{ChainOptions, Emulator, TimeMode};

fn op3_without_board() -> RobotConfig {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/robots/op3-dynamixel.toml");
    let mut c = RobotConfig::load(path).unwrap();
    c.bus.reply_margin_s = 0.05;
    c.opencr.present = false;
    c
}

fn lossy(drop_rate: f64, corrupt_rate: f64, seed: u64) -> Emulator {
    Emulator::spawn(ChainOptions {
        time: TimeMode::PerSyncWrite(0.008),
        drop_rate,
        corrupt_rate,
        seed,
        opencr: false,
        ..ChainOptions::default()
    })
    .unwrap()
}

#[test]
fn start_up_pings_find_every_servo_with_half_the_replies_dropped() {
    for seed in [1, 2, 3] {
        let emu = lossy(0.5, 0.0, seed);
        let mut bus = DynamixelBus::open_port(op3_without_board(), emu.path().to_str().unwrap()).unwrap();
        let found = bus.check_servos().unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        assert_eq!(found.iter().map(|d| d.id).collect::<Vec<_>>(), (1..=20).collect::<Vec<u8>>());
    }
    // A servo that is not there is still reported, after a bounded number of pings.
    let emu =
        Emulator::spawn(ChainOptions { ids: (1..=19).collect(), opencr: false, ..ChainOptions::default() }).unwrap();
    let mut bus = DynamixelBus::open_port(op3_without_board(), emu.path().to_str().unwrap()).unwrap();
    let t0 = std::time::Instant::now();
    let e = bus.check_servos().unwrap_err().to_string();
    assert!(e.contains("servo 20") && e.contains("does not answer a ping"), "{e}");
    assert!(t0.elapsed().as_secs_f64() < 5.0, "bounded: {:?}", t0.elapsed());
}

#[test]
fn scan_retries_expected_ids_and_counts_missed_and_corrupt_replies() {
    let emu = lossy(0.5, 0.1, 7);
    let mut raw = firmware_bridge::tools::open_raw(emu.path().to_str().unwrap(), 2_000_000).unwrap();
    let expect: Vec<u8> = (1..=20).collect();
    let once = firmware_bridge::tools::broadcast_scan(&mut raw, 2_000_000).unwrap();
    assert!(once.len() < 20, "the plain broadcast misses servos here: {}", once.len());
    let r = firmware_bridge::tools::scan_expecting(&mut raw, 2_000_000, &expect).unwrap();
    assert_eq!(r.devices.iter().map(|d| d.id).collect::<Vec<_>>(), expect, "{r:?}");
    assert!(!r.recovered.is_empty() && r.missed > 0 && r.corrupt > 0, "{r:?}");
    // An ID that is not on the bus: pinged a bounded number of times, then reported missing.
    let more: Vec<u8> = (1..=21).collect();
    let r = firmware_bridge::tools::scan_expecting(&mut raw, 2_000_000, &more).unwrap();
    assert!(!r.devices.iter().any(|d| d.id == 21));
    assert!(r.missed >= firmware_bridge::tools::SCAN_PING_ATTEMPTS, "{r:?}");
}
