//! Dynamixel Protocol 2.0 framing: CRC-16, byte stuffing, and packet encode/decode.
//!
//! Used by the emulator (which must speak the protocol on the servo side) and by the backend's
//! Fast Sync Read decoder. The backend's regular traffic goes through `dynamixel2`.
//!
//! Packet layout (instruction): `FF FF FD 00 | ID | LEN_L LEN_H | INST | PARAMS… | CRC_L CRC_H`,
//! status: the same with `INST = 0x55` followed by an `ERROR` byte. `LEN` counts everything after
//! itself (instruction, error, parameters, CRC). Stuffing inserts `FD` after every `FF FF FD`
//! inside the parameters.

/// Header prefix of every packet.
pub const HEADER: [u8; 4] = [0xFF, 0xFF, 0xFD, 0x00];
/// Broadcast packet ID.
pub const BROADCAST_ID: u8 = 0xFE;
/// Largest valid servo ID.
pub const MAX_ID: u8 = 252;

/// Instruction codes (ROBOTIS Protocol 2.0).
pub mod inst {
    /// Ping.
    pub const PING: u8 = 0x01;
    /// Read.
    pub const READ: u8 = 0x02;
    /// Write.
    pub const WRITE: u8 = 0x03;
    /// Registered write (executed on ACTION).
    pub const REG_WRITE: u8 = 0x04;
    /// Execute registered writes.
    pub const ACTION: u8 = 0x05;
    /// Factory reset.
    pub const FACTORY_RESET: u8 = 0x06;
    /// Reboot.
    pub const REBOOT: u8 = 0x08;
    /// Clear (multi-turn / error).
    pub const CLEAR: u8 = 0x10;
    /// Status (reply) packet.
    pub const STATUS: u8 = 0x55;
    /// Sync read.
    pub const SYNC_READ: u8 = 0x82;
    /// Sync write.
    pub const SYNC_WRITE: u8 = 0x83;
    /// Fast sync read: all servos answer in one combined status packet.
    pub const FAST_SYNC_READ: u8 = 0x8A;
    /// Bulk read.
    pub const BULK_READ: u8 = 0x92;
    /// Bulk write.
    pub const BULK_WRITE: u8 = 0x93;
    /// Fast bulk read: like bulk read (each servo its own address and length), all servos answer
    /// in one combined status packet laid out as the Fast Sync Read reply.
    pub const FAST_BULK_READ: u8 = 0x9A;
}

/// Status packet error numbers (lower 7 bits of the error byte).
pub mod status_error {
    /// Result fail.
    pub const RESULT_FAIL: u8 = 0x01;
    /// Undefined instruction, or ACTION without REG_WRITE.
    pub const INSTRUCTION: u8 = 0x02;
    /// CRC of the received packet does not match.
    pub const CRC: u8 = 0x03;
    /// Data to write is out of the item's range.
    pub const DATA_RANGE: u8 = 0x04;
    /// Data shorter or longer than the item.
    pub const DATA_LENGTH: u8 = 0x05;
    /// Data exceeds a configured limit.
    pub const DATA_LIMIT: u8 = 0x06;
    /// Write to a read-only item, read of a write-only item, or EEPROM write with torque on.
    pub const ACCESS: u8 = 0x07;
    /// Alert bit: the servo has a hardware error (see Hardware Error Status).
    pub const ALERT: u8 = 0x80;
}

const fn make_crc_table() -> [u16; 256] {
    let mut table = [0u16; 256];
    let mut i = 0;
    while i < 256 {
        let mut crc = (i as u16) << 8;
        let mut bit = 0;
        while bit < 8 {
            crc = if crc & 0x8000 != 0 { (crc << 1) ^ 0x8005 } else { crc << 1 };
            bit += 1;
        }
        table[i] = crc;
        i += 1;
    }
    table
}

static CRC_TABLE: [u16; 256] = make_crc_table();

/// Continue a Protocol 2.0 CRC-16 (polynomial 0x8005, initial value 0, not reflected).
pub fn crc16_update(mut crc: u16, data: &[u8]) -> u16 {
    for &b in data {
        let idx = ((crc >> 8) as u8 ^ b) as usize;
        crc = (crc << 8) ^ CRC_TABLE[idx];
    }
    crc
}

/// CRC-16 of a whole byte slice.
pub fn crc16(data: &[u8]) -> u16 {
    crc16_update(0, data)
}

/// Append `data` to `out` with byte stuffing, given how many bytes of the current
/// `FF FF FD` pattern the bytes already in the stuffed region ended with (`state`, 0..=2).
/// Returns the new state.
fn stuff_into(out: &mut Vec<u8>, data: &[u8], mut state: u8) -> u8 {
    for &b in data {
        out.push(b);
        state = match (state, b) {
            (0, 0xFF) => 1,
            (1, 0xFF) => 2,
            (2, 0xFF) => 2,
            (2, 0xFD) => {
                out.push(0xFD);
                0
            }
            _ => 0,
        };
    }
    state
}

/// Remove byte stuffing in place; returns the unstuffed length.
pub fn unstuff_in_place(data: &mut [u8]) -> usize {
    let mut w = 0;
    let mut state = 0u8;
    let mut r = 0;
    while r < data.len() {
        let b = data[r];
        if state == 3 && b == 0xFD {
            // The stuffing byte after FF FF FD: drop it.
            state = 0;
            r += 1;
            continue;
        }
        state = match (state, b) {
            (0, 0xFF) | (3, 0xFF) => 1,
            (1, 0xFF) => 2,
            (2, 0xFF) => 2,
            (2, 0xFD) => 3,
            _ => 0,
        };
        data[w] = b;
        w += 1;
        r += 1;
    }
    w
}

/// Remove byte stuffing in place, refusing broken stuffing: every `FF FF FD` in the stuffed
/// region must be followed by the stuffing byte `FD` (a correct sender always adds it, so its
/// absence means the packet was damaged or built wrongly). Returns the unstuffed length, or
/// `None` for broken stuffing.
pub fn unstuff_checked(data: &mut [u8]) -> Option<usize> {
    let mut state = 0u8;
    for &b in data.iter() {
        state = match (state, b) {
            (3, 0xFD) => 0,
            (3, _) => return None,
            (0, 0xFF) => 1,
            (1 | 2, 0xFF) => 2,
            (2, 0xFD) => 3,
            _ => 0,
        };
    }
    if state == 3 {
        return None;
    }
    Some(unstuff_in_place(data))
}

/// Append a complete instruction packet to `out` (stuffing and CRC included).
pub fn encode_instruction(out: &mut Vec<u8>, id: u8, instruction: u8, params: &[u8]) {
    let start = out.len();
    out.extend_from_slice(&HEADER);
    out.push(id);
    out.extend_from_slice(&[0, 0]);
    out.push(instruction);
    let body_start = out.len();
    stuff_into(out, params, 0);
    finish_packet(out, start, body_start - 1);
}

/// Append a complete status packet to `out`.
pub fn encode_status(out: &mut Vec<u8>, id: u8, error: u8, params: &[u8]) {
    let start = out.len();
    out.extend_from_slice(&HEADER);
    out.push(id);
    out.extend_from_slice(&[0, 0]);
    out.push(inst::STATUS);
    // The error byte is inside the stuffed region (the receiver unstuffs from it on): an error
    // byte FF followed by parameters FF FD needs a stuffing byte too.
    let state = stuff_into(out, &[error], 0);
    stuff_into(out, params, state);
    finish_packet(out, start, start + 7);
}

/// Fill in the length field and append the CRC. `inst_pos` is the index of the instruction byte.
fn finish_packet(out: &mut Vec<u8>, start: usize, inst_pos: usize) {
    // LEN = bytes from the instruction byte through the CRC.
    let len = (out.len() - inst_pos + 2) as u16;
    out[start + 5..start + 7].copy_from_slice(&len.to_le_bytes());
    let crc = crc16(&out[start..]);
    out.extend_from_slice(&crc.to_le_bytes());
}

/// Encode a Fast Sync Read combined status packet in one go (servo side).
///
/// `blocks` yields `(error, id, data)` per answering servo, in request order. Layout (ROBOTIS
/// e-manual): `FF FF FD 00 | FE | LEN | 55 | ERR1 ID1 DATA1 CRC1 | ERR2 ID2 DATA2 CRC2 | …`, where
/// each `CRCk` is the running CRC of the whole packet up to and including `DATAk` (computed with
/// the final LEN), the last one being the packet's CRC. This packet is **not** byte-stuffed.
pub fn encode_fast_sync_status<'a>(out: &mut Vec<u8>, blocks: impl IntoIterator<Item = (u8, u8, &'a [u8])>) {
    let start = out.len();
    out.extend_from_slice(&HEADER);
    out.push(BROADCAST_ID);
    out.extend_from_slice(&[0, 0]);
    out.push(inst::STATUS);
    let mut slots: [usize; 256] = [0; 256];
    let mut n = 0usize;
    for (error, id, data) in blocks {
        out.push(error);
        out.push(id);
        out.extend_from_slice(data);
        if n < slots.len() {
            slots[n] = out.len();
        }
        out.extend_from_slice(&[0, 0]);
        n += 1;
    }
    if n == 0 {
        out.truncate(start);
        return;
    }
    let inst_pos = start + 7;
    let len = (out.len() - inst_pos) as u16;
    out[start + 5..start + 7].copy_from_slice(&len.to_le_bytes());
    let mut crc = 0u16;
    let mut from = start;
    for &slot in slots.iter().take(n.min(256)) {
        crc = crc16_update(crc, &out[from..slot]);
        out[slot..slot + 2].copy_from_slice(&crc.to_le_bytes());
        crc = crc16_update(crc, &out[slot..slot + 2]);
        from = slot + 2;
    }
}

/// A decoded packet borrowed from a framer's buffer (parameters already unstuffed).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Packet<'a> {
    /// Packet ID.
    pub id: u8,
    /// Instruction byte (0x55 for status packets).
    pub instruction: u8,
    /// Parameters after the instruction byte (for status packets this starts with the error byte).
    pub params: &'a [u8],
}

/// What the framer found in the byte stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Frame<'a> {
    /// A complete packet with a valid CRC.
    Packet(Packet<'a>),
    /// A complete packet whose CRC did not match (or whose byte stuffing is broken); carries the
    /// packet ID for the error reply.
    BadCrc {
        /// ID field of the damaged packet.
        id: u8,
    },
}

/// Incremental packet framer over a byte stream: finds headers, skips garbage, checks CRCs.
#[derive(Debug)]
pub struct Framer {
    buf: Vec<u8>,
    len: usize,
    consumed: usize,
    scratch: Vec<u8>,
    params_len: usize,
    /// Largest accepted value of the LEN field; longer frames are treated as garbage.
    pub max_len: usize,
}

impl Framer {
    /// A framer with a fixed buffer capacity in bytes.
    pub fn new(capacity: usize) -> Self {
        Self {
            buf: vec![0; capacity],
            len: 0,
            consumed: 0,
            scratch: vec![0; capacity],
            params_len: 0,
            max_len: capacity - 7,
        }
    }

    /// The free tail of the buffer to read new bytes into; call [`Self::commit`] afterwards.
    pub fn spare(&mut self) -> &mut [u8] {
        self.compact();
        &mut self.buf[self.len..]
    }

    /// Mark `n` bytes written into [`Self::spare`] as received.
    pub fn commit(&mut self, n: usize) {
        self.len = (self.len + n).min(self.buf.len());
    }

    /// Append received bytes (copying).
    pub fn push(&mut self, data: &[u8]) {
        for chunk in data.chunks(self.buf.len().max(1)) {
            let spare = self.spare();
            let n = chunk.len().min(spare.len());
            spare[..n].copy_from_slice(&chunk[..n]);
            self.commit(n);
            if n < chunk.len() {
                // Buffer full of garbage: drop it.
                self.len = 0;
                self.consumed = 0;
            }
        }
    }

    fn compact(&mut self) {
        if self.consumed > 0 {
            self.buf.copy_within(self.consumed..self.len, 0);
            self.len -= self.consumed;
            self.consumed = 0;
        }
        if self.len == self.buf.len() {
            // Full and no packet found: discard.
            self.len = 0;
        }
    }

    /// Drop everything buffered.
    pub fn clear(&mut self) {
        self.len = 0;
        self.consumed = 0;
    }

    /// Return the next complete frame, or `None` if more bytes are needed.
    pub fn next_frame(&mut self) -> Option<Frame<'_>> {
        match self.next_head()? {
            FrameHead::Packet { id, instruction, .. } => {
                Some(Frame::Packet(Packet { id, instruction, params: self.params() }))
            }
            FrameHead::BadCrc { id } => Some(Frame::BadCrc { id }),
        }
    }

    /// Parameters (unstuffed) of the packet last returned by [`Self::next_head`].
    pub fn params(&self) -> &[u8] {
        &self.scratch[..self.params_len]
    }

    /// Like [`Self::next_frame`] but returns only the head (no borrow); read the parameters with
    /// [`Self::params`].
    pub fn next_head(&mut self) -> Option<FrameHead> {
        loop {
            let data = &self.buf[self.consumed..self.len];
            // Find a header prefix.
            let mut pos = None;
            for i in 0..data.len() {
                let n = (data.len() - i).min(4);
                if data[i..i + n] == HEADER[..n] {
                    pos = Some(i);
                    break;
                }
            }
            let Some(pos) = pos else {
                self.consumed = self.len;
                return None;
            };
            self.consumed += pos;
            let data = &self.buf[self.consumed..self.len];
            if data.len() < 7 {
                return None;
            }
            let body_len = u16::from_le_bytes([data[5], data[6]]) as usize;
            if !(3..=self.max_len).contains(&body_len) {
                self.consumed += 1;
                continue;
            }
            let total = 7 + body_len;
            if data.len() < total {
                return None;
            }
            let id = data[4];
            let crc_msg = u16::from_le_bytes([data[total - 2], data[total - 1]]);
            let crc = crc16(&data[..total - 2]);
            let start = self.consumed;
            self.consumed += total;
            if crc != crc_msg {
                self.params_len = 0;
                return Some(FrameHead::BadCrc { id });
            }
            let instruction = self.buf[start + 7];
            let raw = &self.buf[start + 8..start + total - 2];
            let n = raw.len();
            self.scratch[..n].copy_from_slice(raw);
            // A Fast Sync Read reply (broadcast ID, status) is not byte-stuffed.
            self.params_len = if id == BROADCAST_ID && instruction == inst::STATUS {
                n
            } else {
                match unstuff_checked(&mut self.scratch[..n]) {
                    Some(len) => len,
                    None => {
                        self.params_len = 0;
                        return Some(FrameHead::BadCrc { id });
                    }
                }
            };
            return Some(FrameHead::Packet { id, instruction, len: self.params_len });
        }
    }
}

/// Head of a frame found by [`Framer::next_head`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameHead {
    /// A packet with a valid CRC; parameters via [`Framer::params`].
    Packet {
        /// Packet ID.
        id: u8,
        /// Instruction byte.
        instruction: u8,
        /// Parameter count (unstuffed).
        len: usize,
    },
    /// A packet whose CRC did not match (or whose byte stuffing is broken).
    BadCrc {
        /// Its ID field.
        id: u8,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc_matches_manual_example() {
        // e-manual ping example: FF FF FD 00 01 03 00 01 -> CRC 0x4E19 (sent as 19 4E).
        assert_eq!(crc16(&[0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x03, 0x00, 0x01]), 0x4E19);
    }

    #[test]
    fn golden_packets_from_the_manual() {
        // Protocol 2.0 e-manual examples (XM430-W210 at ID 1).
        let mut out = Vec::new();
        encode_status(&mut out, 1, 0, &[0x06, 0x04, 0x26]); // ping reply: model 1030, fw 38
        assert_eq!(out, [0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00, 0x55, 0x00, 0x06, 0x04, 0x26, 0x65, 0x5D]);
        out.clear();
        encode_instruction(&mut out, BROADCAST_ID, inst::PING, &[]);
        assert_eq!(out, [0xFF, 0xFF, 0xFD, 0x00, 0xFE, 0x03, 0x00, 0x01, 0x31, 0x42]);
        out.clear();
        encode_instruction(&mut out, 1, inst::READ, &[0x84, 0x00, 0x04, 0x00]); // Present Position
        assert_eq!(out, [0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00, 0x02, 0x84, 0x00, 0x04, 0x00, 0x1D, 0x15]);
        out.clear();
        encode_status(&mut out, 1, 0, &[0xA6, 0, 0, 0]);
        assert_eq!(&out[out.len() - 2..], &[0x8C, 0xC0]);
        out.clear();
        encode_instruction(&mut out, 1, inst::WRITE, &[0x74, 0x00, 0x00, 0x02, 0x00, 0x00]); // Goal 512
        assert_eq!(&out[out.len() - 2..], &[0xCA, 0x89]);
    }

    #[test]
    fn stuffing_round_trip() {
        let params = [0xFF, 0xFF, 0xFD, 0x01, 0xFF, 0xFF, 0xFD, 0xFD, 0x00];
        let mut out = Vec::new();
        encode_instruction(&mut out, 3, inst::WRITE, &params);
        // Two FF FF FD patterns -> two stuffing bytes.
        assert_eq!(out.len(), 10 + params.len() + 2);
        let mut f = Framer::new(256);
        f.push(&[0x00, 0x12]); // leading garbage
        f.push(&out);
        match f.next_frame() {
            Some(Frame::Packet(p)) => {
                assert_eq!(p.id, 3);
                assert_eq!(p.instruction, inst::WRITE);
                assert_eq!(p.params, &params);
            }
            other => panic!("unexpected {other:?}"),
        }
        assert!(f.next_frame().is_none());
    }

    #[test]
    fn stuffing_handles_runs_of_ff() {
        // FF FF FF FD needs a stuffing byte (the last three bytes form the pattern); dynamixel2
        // 0.9.1's state machine misses this case, which is why the backend frames replies itself.
        let params = [0x00, 0xFF, 0xFF, 0xFF, 0xFD, 0x07];
        let mut out = Vec::new();
        encode_status(&mut out, 1, 0, &params);
        assert_eq!(&out[9..16], &[0x00, 0xFF, 0xFF, 0xFF, 0xFD, 0xFD, 0x07]);
        let mut f = Framer::new(64);
        f.push(&out);
        match f.next_frame() {
            Some(Frame::Packet(p)) => assert_eq!(&p.params[1..], &params),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn fast_sync_matches_the_manual_example() {
        // e-manual: IDs 3, 7, 4 read Present Position (132, 4 bytes) = 166, 2079, 1023.
        let mut req = Vec::new();
        encode_instruction(&mut req, BROADCAST_ID, inst::FAST_SYNC_READ, &[0x84, 0x00, 0x04, 0x00, 3, 7, 4]);
        assert_eq!(&req[5..7], &[0x0A, 0x00]);
        assert_eq!(&req[req.len() - 2..], &[0x20, 0xF2]);
        let mut out = Vec::new();
        encode_fast_sync_status(
            &mut out,
            [
                (0u8, 3u8, &166u32.to_le_bytes()[..]),
                (0, 7, &2079u32.to_le_bytes()[..]),
                (0, 4, &1023u32.to_le_bytes()[..]),
            ],
        );
        assert_eq!(
            &out[..16],
            &[0xFF, 0xFF, 0xFD, 0x00, 0xFE, 0x19, 0x00, 0x55, 0x00, 0x03, 0xA6, 0, 0, 0, 0x84, 0x08]
        );
        assert_eq!(&out[16..24], &[0x00, 0x07, 0x1F, 0x08, 0, 0, 0x16, 0xCA]);
        // 1023 = FF 03 00 00: no stuffing in this packet, and the framer must not unstuff it.
        let mut f = Framer::new(256);
        f.push(&out);
        match f.next_frame() {
            Some(Frame::Packet(p)) => {
                assert_eq!(p.id, BROADCAST_ID);
                assert_eq!(p.params.len(), 3 * 8 - 2);
                assert_eq!(&p.params[16..22], &[0x00, 0x04, 0xFF, 0x03, 0x00, 0x00]);
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn fast_sync_data_with_the_header_pattern_is_not_stuffed() {
        let data = [0xFF, 0xFF, 0xFD, 0x00];
        let mut out = Vec::new();
        encode_fast_sync_status(&mut out, [(0u8, 1u8, &data[..])]);
        assert_eq!(out.len(), 8 + 8);
        let mut f = Framer::new(64);
        f.push(&out);
        match f.next_frame() {
            Some(Frame::Packet(p)) => assert_eq!(&p.params[2..6], &data),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn fast_sync_status_layout() {
        let mut out = Vec::new();
        encode_fast_sync_status(&mut out, [(0u8, 1u8, &[0xAA, 0xBB][..]), (0x80, 2, &[0xCC, 0xDD][..])]);
        // header(4) id len(2) inst | err id d d crc crc | err id d d crc crc
        assert_eq!(out.len(), 8 + 2 * 6);
        assert_eq!(u16::from_le_bytes([out[5], out[6]]) as usize, 1 + 2 * 6);
        assert_eq!(&out[8..12], &[0, 1, 0xAA, 0xBB]);
        assert_eq!(&out[14..18], &[0x80, 2, 0xCC, 0xDD]);
        assert_eq!(u16::from_le_bytes([out[12], out[13]]), crc16(&out[..12]));
        assert_eq!(u16::from_le_bytes([out[18], out[19]]), crc16(&out[..18]));
    }

    #[test]
    fn framer_reports_bad_crc_and_recovers() {
        let mut a = Vec::new();
        encode_instruction(&mut a, 5, inst::PING, &[]);
        let last = a.len() - 1;
        a[last] ^= 0x55;
        encode_instruction(&mut a, 6, inst::PING, &[]);
        let mut f = Framer::new(256);
        f.push(&a);
        assert_eq!(f.next_frame(), Some(Frame::BadCrc { id: 5 }));
        assert!(matches!(f.next_frame(), Some(Frame::Packet(Packet { id: 6, .. }))));
    }

    #[test]
    fn split_delivery_is_reassembled() {
        let mut a = Vec::new();
        encode_status(&mut a, 9, 0, &[1, 2, 3, 4]);
        let mut f = Framer::new(64);
        for b in &a[..a.len() - 1] {
            f.push(&[*b]);
            assert!(f.next_frame().is_none());
        }
        f.push(&a[a.len() - 1..]);
        match f.next_frame() {
            Some(Frame::Packet(p)) => assert_eq!(p.params, &[0, 1, 2, 3, 4]),
            other => panic!("unexpected {other:?}"),
        }
    }
}
