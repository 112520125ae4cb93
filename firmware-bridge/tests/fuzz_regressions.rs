//! Inputs the parser fuzzing (`controller/tests/fuzz_parsers.rs`) found accepted although they
//! were damaged or lost data, kept as regressions.

use std::io::Read;

use firmware_bridge::dynamixel::fast_sync_read::{parse_fast_sync, Link, ReadSlot};
use firmware_bridge::dynamixel::protocol::{
    crc16, encode_fast_sync_status, encode_instruction, encode_status, inst, Frame, Framer, BROADCAST_ID,
};
use firmware_bridge::emulator::{Chain, ChainOptions};
use firmware_bridge::robot::RobotBackendConfig;

/// A decoded frame: `(id, instruction, parameters)`, or the ID of a damaged packet.
type Decoded = Result<(u8, u8, Vec<u8>), u8>;

fn decode(bytes: &[u8]) -> Vec<Decoded> {
    let mut f = Framer::new(512);
    f.push(bytes);
    let mut out = Vec::new();
    while let Some(fr) = f.next_frame() {
        out.push(match fr {
            Frame::Packet(p) => Ok((p.id, p.instruction, p.params.to_vec())),
            Frame::BadCrc { id } => Err(id),
        });
    }
    out
}

/// A packet with a valid CRC whose parameters hold `FF FF FD` without the stuffing byte.
#[test]
fn a_header_pattern_without_its_stuffing_byte_is_refused() {
    let mut p = vec![0xFF, 0xFF, 0xFD, 0x00, 3, 0, 0, inst::WRITE, 0x10, 0xFF, 0xFF, 0xFD, 0x17];
    let len = (p.len() - 7 + 2) as u16;
    p[5..7].copy_from_slice(&len.to_le_bytes());
    let crc = crc16(&p);
    p.extend_from_slice(&crc.to_le_bytes());
    assert_eq!(decode(&p), vec![Err(3)]);
    // The same pattern as the last parameter bytes (followed by the CRC).
    let mut q = vec![0xFF, 0xFF, 0xFD, 0x00, 4, 0, 0, inst::WRITE, 0xFF, 0xFF, 0xFD];
    let len = (q.len() - 7 + 2) as u16;
    q[5..7].copy_from_slice(&len.to_le_bytes());
    let crc = crc16(&q);
    q.extend_from_slice(&crc.to_le_bytes());
    assert_eq!(decode(&q), vec![Err(4)]);
}

/// The error byte is part of the stuffed region: error `FF` then parameters `FF FD FD`.
#[test]
fn a_status_error_byte_ff_is_stuffed_with_its_parameters() {
    let mut out = Vec::new();
    encode_status(&mut out, 1, 0xFF, &[0xFF, 0xFD, 0xFD]);
    assert_eq!(decode(&out), vec![Ok((1, inst::STATUS, vec![0xFF, 0xFF, 0xFD, 0xFD]))]);
}

#[test]
fn a_fast_sync_reply_cut_inside_a_block_counts_as_corrupt() {
    let mut out = Vec::new();
    let d = [1u8, 2, 3, 4];
    encode_fast_sync_status(&mut out, [(0u8, 1u8, &d[..]), (0, 2, &d[..])]);
    let got = decode(&out);
    let Some(Ok((BROADCAST_ID, inst::STATUS, params))) = got.first().cloned() else { panic!("not framed: {got:?}") };
    let params = params.as_slice();
    let mut slots: Vec<ReadSlot> = (1..=2).map(ReadSlot::new).collect();
    let whole = parse_fast_sync(params, 4, &mut slots);
    assert_eq!((whole.answered, whole.corrupt), (2, 0));
    for cut in 1..=3 {
        let mut slots: Vec<ReadSlot> = (1..=2).map(ReadSlot::new).collect();
        let s = parse_fast_sync(&params[..params.len() - cut], 4, &mut slots);
        assert_eq!((s.answered, s.corrupt), (1, 1), "cut {cut}");
    }
    let mut longer = params.to_vec();
    longer.push(0);
    let mut slots: Vec<ReadSlot> = (1..=2).map(ReadSlot::new).collect();
    assert_eq!(parse_fast_sync(&longer, 4, &mut slots).corrupt, 1);
}

#[test]
fn a_ragged_bulk_write_changes_no_servo() {
    let mut chain = Chain::new(ChainOptions { ids: vec![1, 2], opencr: false, ..Default::default() });
    // LED (65) := 1 on servo 1 and servo 2, the last data byte missing.
    let mut pkt = Vec::new();
    encode_instruction(&mut pkt, BROADCAST_ID, inst::BULK_WRITE, &[1, 65, 0, 1, 0, 1, 2, 65, 0, 1, 0]);
    let mut f = Framer::new(256);
    f.push(&pkt);
    let mut out = Vec::new();
    while let Some(fr) = f.next_frame() {
        chain.handle_frame(fr, &mut out);
    }
    assert_eq!(chain.servo(1).unwrap().get(65, 1), 0);
    assert_eq!(chain.servo(2).unwrap().get(65, 1), 0);
    // The whole packet is applied.
    let mut pkt = Vec::new();
    encode_instruction(&mut pkt, BROADCAST_ID, inst::BULK_WRITE, &[1, 65, 0, 1, 0, 1, 2, 65, 0, 1, 0, 1]);
    f.push(&pkt);
    while let Some(fr) = f.next_frame() {
        chain.handle_frame(fr, &mut out);
    }
    assert_eq!((chain.servo(1).unwrap().get(65, 1), chain.servo(2).unwrap().get(65, 1)), (1, 1));
}

/// dynamixel2 0.9.1 sends `FF FF FF FD FD` unstuffed, which a servo reads as `FF FF FF FD`.
#[test]
fn the_host_stuffs_a_run_of_three_ff_before_fd() {
    let (master, slave, path) = firmware_bridge::emulator::pty::terminal_pair().unwrap();
    let mut link = Link::open(&path.to_string_lossy(), 1_000_000).unwrap();
    let params = [0x74, 0x00, 0xFF, 0xFF, 0xFF, 0xFD, 0xFD, 0x01];
    link.send(7, inst::WRITE, params.len(), |b| b.copy_from_slice(&params)).unwrap();
    let mut master = std::fs::File::from(master);
    let mut f = Framer::new(256);
    let mut buf = [0u8; 256];
    let got = loop {
        let n = master.read(&mut buf).unwrap();
        f.push(&buf[..n]);
        if let Some(fr) = f.next_frame() {
            break match fr {
                Frame::Packet(p) => Ok((p.id, p.instruction, p.params.to_vec())),
                Frame::BadCrc { id } => Err(id),
            };
        }
    };
    assert_eq!(got, Ok((7, inst::WRITE, params.to_vec())));
    drop(link);
    drop(slave);
}

fn shipped(name: &str) -> String {
    std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/robots").join(name))
        .unwrap()
}

#[test]
fn robot_config_numbers_out_of_range_name_file_and_key() {
    let bad = shipped("op3-dynamixel.toml").replacen("ramp_time_s = 2.0", "ramp_time_s = 1e300", 1);
    let e = RobotBackendConfig::parse(&bad, "x/op3.toml").unwrap_err().to_string();
    assert!(e.contains("x/op3.toml") && e.contains("bus.ramp_time_s") && e.contains("1e300"), "{e}");
    let nan = shipped("mit-can-example.toml").replacen("p_min = -12.5", "p_min = nan", 1);
    let e = RobotBackendConfig::parse(&nan, "can.toml").unwrap_err().to_string();
    assert!(e.contains("can.toml") && e.contains("models.AK80-6.p_min") && e.contains("NaN"), "{e}");
}

#[test]
fn an_empty_mit_range_names_both_of_its_keys() {
    let text = shipped("mit-can-example.toml").replacen("p_min = -12.5", "p_min = 20.0", 1);
    let e = RobotBackendConfig::parse(&text, "can.toml").unwrap_err().to_string();
    assert!(e.contains("can.toml") && e.contains("models.AK80-6") && e.contains("`p_min` = 20"), "{e}");
    assert!(e.contains("`p_max` = 12.5"), "{e}");
}
