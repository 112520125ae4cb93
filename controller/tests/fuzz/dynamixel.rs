//! Dynamixel Protocol 2.0 in both directions: our encoder → framer round trip (instruction and
//! status packets, payloads full of `FF FF FD` runs, every error byte), corrupted packets (CRC,
//! length, missing stuffing byte, truncation) never decoded as a packet, Fast Sync Read replies
//! split into servo slots with nothing lost silently, the emulated chain's handling of malformed
//! host instruction packets (no state change, no success reply), and the host side's
//! instruction writer (`Link::send`, the bytes that go to real servos) read back off a pty.

use std::io::Read;
use std::sync::mpsc;
use std::time::Duration;

use firmware_bridge::dynamixel::control_table::TABLE_SIZE;
use firmware_bridge::dynamixel::fast_sync_read::{parse_fast_sync, Link, ReadSlot, MAX_BLOCK};
use firmware_bridge::dynamixel::protocol::{
    crc16, encode_fast_sync_status, encode_instruction, encode_status, inst, Frame, Framer, BROADCAST_ID,
};
use firmware_bridge::emulator::{Chain, ChainOptions};
use proptest::prelude::*;

use super::{draw, ensure, runner, Tally};

/// Payload bytes biased towards the header and stuffing bytes.
fn payload(max: usize) -> impl Strategy<Value = Vec<u8>> {
    proptest::collection::vec(
        prop_oneof![3 => Just(0xFFu8), 2 => Just(0xFDu8), 1 => Just(0x00u8), 3 => any::<u8>()],
        0..max,
    )
}

/// Every frame the framer finds in `bytes` delivered in the given chunk sizes.
/// A decoded frame: `(id, instruction, parameters)`, or the ID of a damaged packet.
type Decoded = Result<(u8, u8, Vec<u8>), u8>;

fn frames(bytes: &[u8], cuts: &[usize]) -> Vec<Decoded> {
    let mut f = Framer::new(1024);
    let mut out = Vec::new();
    let mut pos = 0;
    let mut cuts = cuts.iter();
    while pos < bytes.len() {
        let n = cuts.next().map_or(bytes.len() - pos, |c| (c % 40 + 1).min(bytes.len() - pos));
        f.push(&bytes[pos..pos + n]);
        pos += n;
        while let Some(fr) = f.next_frame() {
            out.push(match fr {
                Frame::Packet(p) => Ok((p.id, p.instruction, p.params.to_vec())),
                Frame::BadCrc { id } => Err(id),
            });
        }
    }
    out
}

/// Encode → frame must give back exactly the packet (garbage before it, split delivery).
pub fn round_trip(n: usize) -> Tally {
    let mut t = Tally::new("Dynamixel encode → decode");
    let mut r = runner(0xD1);
    let s = (
        any::<bool>(),
        0u8..=BROADCAST_ID,
        any::<u8>(),
        prop_oneof![Just(0xFFu8), any::<u8>()],
        payload(80),
        proptest::collection::vec(any::<u8>().prop_filter("no header byte", |b| *b != 0xFF), 0..6),
        proptest::collection::vec(any::<usize>(), 0..12),
    );
    for _ in 0..n {
        let (status, id, instruction, error, params, garbage, cuts) = draw(&mut r, &s);
        // A status packet from the broadcast ID is the (unstuffed) Fast Sync Read reply.
        let id = if status && id == BROADCAST_ID { 1 } else { id };
        let instruction = if instruction == inst::STATUS { inst::PING } else { instruction };
        let mut bytes = garbage.clone();
        let want = if status {
            encode_status(&mut bytes, id, error, &params);
            let mut p = vec![error];
            p.extend_from_slice(&params);
            (id, inst::STATUS, p)
        } else {
            encode_instruction(&mut bytes, id, instruction, &params);
            (id, instruction, params.clone())
        };
        t.case(
            || format!("{bytes:02X?}"),
            || {
                let got = frames(&bytes, &cuts);
                ensure(got == vec![Ok(want.clone())], || format!("expected {want:02X?}, decoded {got:02X?}"))
            },
        );
    }
    t
}

#[derive(Debug, Clone)]
enum Corruption {
    CrcBit(u8),
    BodyBit(usize, u8),
    LengthOff(i16),
    DropStuffing(usize),
    Truncate(usize),
}

fn corruption() -> impl Strategy<Value = Corruption> {
    prop_oneof![
        (0u8..16).prop_map(Corruption::CrcBit),
        (any::<usize>(), 0u8..8).prop_map(|(i, b)| Corruption::BodyBit(i, b)),
        prop_oneof![-8i16..=-1, 1i16..=8].prop_map(Corruption::LengthOff),
        any::<usize>().prop_map(Corruption::DropStuffing),
        any::<usize>().prop_map(Corruption::Truncate),
    ]
}

/// Recompute LEN and CRC of a packet after its body changed.
fn reseal(pkt: &mut Vec<u8>) {
    pkt.truncate(pkt.len() - 2);
    let len = (pkt.len() - 7 + 2) as u16;
    pkt[5..7].copy_from_slice(&len.to_le_bytes());
    let crc = crc16(pkt);
    pkt.extend_from_slice(&crc.to_le_bytes());
}

/// Apply `c` to an encoded packet; `None` if it does not apply (no stuffing to drop, or the byte
/// after the dropped one is itself `FD`: then the wire bytes are another valid packet).
fn corrupt(pkt: &[u8], c: &Corruption) -> Option<Vec<u8>> {
    let mut p = pkt.to_vec();
    let n = p.len();
    match c {
        Corruption::CrcBit(b) => p[n - 2 + usize::from(*b / 8)] ^= 1 << (b % 8),
        Corruption::BodyBit(i, b) => p[4 + i % (n - 6)] ^= 1 << b,
        Corruption::LengthOff(d) => {
            let len = u16::from_le_bytes([p[5], p[6]]) as i32 + i32::from(*d);
            if !(0..=0xFFFF).contains(&len) {
                return None;
            }
            p[5..7].copy_from_slice(&(len as u16).to_le_bytes());
            // Enough trailing bytes for a longer frame to complete.
            p.extend_from_slice(&[0u8; 12]);
        }
        Corruption::DropStuffing(k) => {
            let stuffed: Vec<usize> = (10..n - 2)
                .filter(|&i| p[i] == 0xFD && p[i - 1] == 0xFD && p[i - 2] == 0xFF && p[i - 3] == 0xFF)
                .collect();
            if stuffed.is_empty() {
                return None;
            }
            let i = stuffed[k % stuffed.len()];
            if i + 1 < n - 2 && p[i + 1] == 0xFD {
                return None;
            }
            p.remove(i);
            reseal(&mut p);
        }
        Corruption::Truncate(k) => p.truncate(k % (n - 1)),
    }
    Some(p)
}

/// Corrupted packets must never come out of the framer as a packet.
pub fn corrupted(n: usize) -> Tally {
    let mut t = Tally::new("Dynamixel corrupted packets");
    let mut r = runner(0xD2);
    let s = (any::<bool>(), 0u8..=252, any::<u8>(), payload(48), corruption(), any::<bool>());
    for _ in 0..n {
        let (status, id, error, mut params, c, force) = draw(&mut r, &s);
        if force {
            // Make sure there is something to stuff.
            let at = params.len() / 2;
            params.splice(at..at, [0xFF, 0xFF, 0xFD, 0x17]);
        }
        let mut pkt = Vec::new();
        if status {
            encode_status(&mut pkt, id, error & 0x87, &params);
        } else {
            encode_instruction(&mut pkt, id, inst::WRITE, &params);
        }
        let Some(bad) = corrupt(&pkt, &c) else { continue };
        t.case(
            || format!("{c:?} of {pkt:02X?} -> {bad:02X?}"),
            || {
                let got = frames(&bad, &[]);
                ensure(got.iter().all(|f| f.is_err()), || format!("{c:?} decoded as {got:02X?}"))
            },
        );
    }
    t
}

/// Fast Sync Read replies: every servo's block lands in its slot; a ragged or foreign reply is
/// counted as corrupt, never silently shortened.
pub fn fast_sync(n: usize) -> Tally {
    let mut t = Tally::new("Dynamixel Fast Sync Read replies");
    let mut r = runner(0xD3);
    let s = (
        1u16..=MAX_BLOCK as u16,
        proptest::sample::subsequence((1u8..=20).collect::<Vec<_>>(), 1..=20),
        proptest::collection::vec(payload(MAX_BLOCK + 1), 20),
        proptest::collection::vec(any::<u8>(), 20),
        prop_oneof![Just(0i32), -6i32..=-1, 1i32..=6],
    );
    for _ in 0..n {
        let (len, ids, datas, errors, ragged) = draw(&mut r, &s);
        let l = usize::from(len);
        let blocks: Vec<(u8, u8, Vec<u8>)> = ids
            .iter()
            .enumerate()
            .map(|(k, &id)| {
                let mut d = datas[k].clone();
                d.resize(l, 0xA5);
                (errors[k], id, d)
            })
            .collect();
        let mut pkt = Vec::new();
        encode_fast_sync_status(&mut pkt, blocks.iter().map(|(e, id, d)| (*e, *id, d.as_slice())));
        let mut f = Framer::new(4096);
        f.push(&pkt);
        let params = match f.next_frame() {
            Some(Frame::Packet(p)) => p.params.to_vec(),
            other => {
                let o = format!("{other:?}");
                t.case(|| format!("{pkt:02X?}"), || Err(format!("combined reply not framed: {o}")));
                continue;
            }
        };
        let mut p = params.clone();
        if ragged < 0 {
            let cut = (-ragged) as usize;
            if cut >= p.len() {
                continue;
            }
            p.truncate(p.len() - cut);
        } else {
            p.extend(std::iter::repeat_n(0x11, ragged as usize));
        }
        t.case(
            || format!("len {len}, ragged {ragged}, params {p:02X?}"),
            || {
                let mut slots: Vec<ReadSlot> = (1..=20).map(ReadSlot::new).collect();
                let sum = parse_fast_sync(&p, len, &mut slots);
                if ragged == 0 {
                    ensure(sum.answered == ids.len() && sum.corrupt == 0, || {
                        format!("{sum:?} for {} servos", ids.len())
                    })?;
                    for (e, id, d) in &blocks {
                        let s = &slots[usize::from(*id) - 1];
                        ensure(s.seen && s.error == *e && s.data[..l] == d[..], || format!("servo {id}: wrong slot"))?;
                    }
                    Ok(())
                } else if (p.len() + 2).is_multiple_of(l + 4) {
                    // Whole blocks again: a well-formed reply of fewer (or more) servos.
                    ensure(sum.answered <= (p.len() + 2) / (l + 4), || {
                        format!("{sum:?} from {} blocks", (p.len() + 2) / (l + 4))
                    })
                } else {
                    ensure(sum.corrupt > 0, || format!("a reply {ragged} bytes off accepted as {sum:?}"))
                }
            },
        );
    }
    t
}

fn table_of(c: &Chain, id: u8) -> Vec<i64> {
    let s = c.servo(id).expect("servo on the chain");
    (0..TABLE_SIZE as u16).map(|a| s.get(a, 1)).collect()
}

#[derive(Debug, Clone)]
enum HostPacket {
    /// A Write of LED + Goal Position bytes, corrupted on the wire.
    Corrupted(Corruption),
    /// A Sync Write whose parameter count is not a whole number of entries (cut by an odd count).
    RaggedSyncWrite(usize),
    /// A Bulk Write whose last entry is cut short.
    RaggedBulkWrite(usize),
    /// A Write with fewer than 3 parameter bytes.
    ShortWrite(usize),
}

fn host_packet() -> impl Strategy<Value = HostPacket> {
    prop_oneof![
        3 => corruption().prop_map(HostPacket::Corrupted),
        1 => proptest::sample::select(&[1usize, 3, 5, 7][..]).prop_map(HostPacket::RaggedSyncWrite),
        1 => (1usize..=5).prop_map(HostPacket::RaggedBulkWrite),
        1 => (0usize..3).prop_map(HostPacket::ShortWrite),
    ]
}

/// The emulated chain must not act on a malformed host packet, nor answer it with success.
pub fn emulator(n: usize) -> Tally {
    let mut t = Tally::new("emulator: host instruction packets");
    let mut r = runner(0xD4);
    let s = (1u8..=4, host_packet());
    for _ in 0..n {
        let (id, hp) = draw(&mut r, &s);
        let mut chain = Chain::new(ChainOptions { ids: vec![1, 2, 3, 4], opencr: false, ..Default::default() });
        let before: Vec<Vec<i64>> = (1..=4).map(|i| table_of(&chain, i)).collect();
        let mut pkt = Vec::new();
        let wire = match &hp {
            HostPacket::Corrupted(c) => {
                // LED on (65) is a legal write: only the corruption can make it fail.
                let params = [65, 0, 1];
                encode_instruction(&mut pkt, id, inst::WRITE, &params);
                match corrupt(&pkt, c) {
                    Some(b) => b,
                    None => continue,
                }
            }
            HostPacket::RaggedSyncWrite(cut) => {
                let mut params = vec![65, 0, 1, 0];
                for i in 1..=4u8 {
                    params.extend_from_slice(&[i, 1]);
                }
                params.truncate(params.len() - cut);
                encode_instruction(&mut pkt, BROADCAST_ID, inst::SYNC_WRITE, &params);
                pkt
            }
            HostPacket::RaggedBulkWrite(cut) => {
                let mut params = Vec::new();
                for i in 1..=4u8 {
                    params.extend_from_slice(&[i, 65, 0, 1, 0, 1]);
                }
                params.truncate(params.len() - cut);
                encode_instruction(&mut pkt, BROADCAST_ID, inst::BULK_WRITE, &params);
                pkt
            }
            HostPacket::ShortWrite(k) => {
                encode_instruction(&mut pkt, id, inst::WRITE, &[65, 0, 1][..*k]);
                pkt
            }
        };
        t.case(
            || format!("{hp:?}: {wire:02X?}"),
            || {
                let mut f = Framer::new(1024);
                f.push(&wire);
                let mut out = Vec::new();
                while let Some(fr) = f.next_frame() {
                    chain.handle_frame(fr, &mut out);
                }
                for i in 1..=4u8 {
                    ensure(table_of(&chain, i) == before[usize::from(i) - 1], || format!("servo {i} changed"))?;
                }
                let mut g = Framer::new(4096);
                g.push(&out);
                while let Some(fr) = g.next_frame() {
                    if let Frame::Packet(p) = fr {
                        ensure(p.params.first().is_some_and(|e| e & 0x7F != 0), || "answered with success".into())?;
                    }
                }
                Ok(())
            },
        );
    }
    t
}

/// The host's instruction writer (what goes to real servos), read back off a pty and framed.
pub fn host_link(n: usize) -> Tally {
    let mut t = Tally::new("host instruction writer (pty)");
    let (master, _slave, path) = firmware_bridge::emulator::pty::terminal_pair().expect("a pty");
    let mut link = Link::open(&path.to_string_lossy(), 1_000_000).expect("open the pty as a serial port");
    let (tx, rx) = mpsc::channel::<Vec<u8>>();
    let mut master = std::fs::File::from(master);
    let reader = std::thread::spawn(move || {
        let mut buf = [0u8; 4096];
        while let Ok(k) = master.read(&mut buf) {
            if k == 0 || tx.send(buf[..k].to_vec()).is_err() {
                break;
            }
        }
    });
    let mut r = runner(0xD5);
    let s = (0u8..=BROADCAST_ID, any::<u8>(), payload(64));
    let mut f = Framer::new(4096);
    for _ in 0..n {
        let (id, instruction, params) = draw(&mut r, &s);
        let instruction = if instruction == inst::STATUS { inst::WRITE } else { instruction };
        t.case(
            || format!("id {id} inst {instruction:#04x} params {params:02X?}"),
            || {
                link.send(id, instruction, params.len(), |b| b.copy_from_slice(&params)).map_err(|e| e.to_string())?;
                loop {
                    if let Some(fr) = f.next_frame() {
                        return match fr {
                            Frame::Packet(p) if p.id == id && p.instruction == instruction && p.params == params => {
                                Ok(())
                            }
                            other => Err(format!("sent {params:02X?}, servo side decoded {other:02X?}")),
                        };
                    }
                    match rx.recv_timeout(Duration::from_secs(5)) {
                        Ok(b) => f.push(&b),
                        Err(_) => {
                            f.clear();
                            return Err(format!("sent {params:02X?}, no complete packet arrived"));
                        }
                    }
                }
            },
        );
        f.clear();
    }
    drop(link);
    drop(_slave);
    let _ = reader.join();
    t
}
