//! A chain of emulated XM430-W350 servos answering Protocol 2.0 instruction packets, with fault
//! injection, and (by default) the OP3's OpenCR at ID 200 ([`OpenCr`]), which switches the
//! servos' power: until the host writes 1 to its register 24 the servos answer nothing, exactly
//! as on a stock OP3. Transport-free: feed it decoded frames, it appends the reply bytes.
//!
//! The servos move by their own model ([`Dynamics::Internal`]) or are driven from outside, e.g.
//! by a physics twin ([`Dynamics::External`], [`Servo::set_present`]).

use crate::dynamixel::control_table::{self as ct, addr};
use crate::dynamixel::protocol::{self as p, inst, status_error, Frame, Packet};

use super::opencr::OpenCr;
use super::servo::Servo;

/// How the chain's clock advances.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TimeMode {
    /// Real elapsed time (what `synergait emulate` uses).
    Wall,
    /// Deterministic: every Sync Write of Goal Position advances the clock by this many seconds
    /// (one control period), after the new goals are applied. Used by tests.
    PerSyncWrite(f64),
}

/// A scheduled fault.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ScheduledFault {
    /// From chain time `at_s` on, servo `id` (or the OpenCR, at its ID) answers nothing.
    Silent {
        /// Servo ID.
        id: u8,
        /// Chain time, s.
        at_s: f64,
    },
    /// At chain time `at_s`, servo `id` raises hardware-error `flags` (torque off until reboot).
    HardwareError {
        /// Servo ID.
        id: u8,
        /// Chain time, s.
        at_s: f64,
        /// Hardware Error Status bits (e.g. 0x20 overload).
        flags: u8,
    },
    /// At chain time `at_s` the whole chain disconnects (the port goes away).
    Disconnect {
        /// Chain time, s.
        at_s: f64,
    },
}

/// Where the servos' motion comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Dynamics {
    /// The emulator's own velocity-limited servo model moves every servo in [`Chain::advance`].
    #[default]
    Internal,
    /// Nothing moves in [`Chain::advance`] (scheduled faults, the bus watchdog and the clock still
    /// run): something outside, e.g. a physics twin, reads Goal Position and Torque Enable with
    /// [`Servo::get`] and sets the present values with [`Servo::set_present`].
    External,
}

/// Options for an emulated chain.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainOptions {
    /// Servo IDs on the chain.
    pub ids: Vec<u8>,
    /// Initial shaft positions, ticks (one per ID; default: centre 2048).
    pub initial_ticks: Vec<i32>,
    /// Clock.
    pub time: TimeMode,
    /// Share of replies silently dropped (0..1).
    pub drop_rate: f64,
    /// Share of replies with one byte corrupted (0..1).
    pub corrupt_rate: f64,
    /// Seed of the fault-injection random stream.
    pub seed: u64,
    /// Scheduled faults.
    pub faults: Vec<ScheduledFault>,
    /// Answer Fast Sync Read (false: ignore it, like older firmware, to exercise the fallback).
    pub fast_sync_read: bool,
    /// An emulated OpenCR at ID 200 (the OP3's sensor board and servo power switch; power off at
    /// boot). false: no board, the servos are powered from the start.
    pub opencr: bool,
    /// Internal servo model or motion set from outside.
    pub dynamics: Dynamics,
    /// Every reply leaves this many seconds (wall clock) after its instruction arrived, like a
    /// slow responder or a USB adapter's latency (applied by the pty server, [`super::Emulator`]).
    pub reply_delay_s: f64,
}

impl Default for ChainOptions {
    fn default() -> Self {
        Self {
            ids: (1..=20).collect(),
            initial_ticks: Vec::new(),
            time: TimeMode::Wall,
            drop_rate: 0.0,
            corrupt_rate: 0.0,
            seed: 1,
            faults: Vec::new(),
            fast_sync_read: true,
            opencr: true,
            dynamics: Dynamics::Internal,
            reply_delay_s: 0.0,
        }
    }
}

/// Counters of what the chain has seen (for tests and the CLI's exit summary).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ChainStats {
    /// Frames with a valid CRC.
    pub packets: u64,
    /// Frames with a bad CRC.
    pub bad_crc: u64,
    /// Status packets sent.
    pub replies: u64,
    /// Replies dropped by injection.
    pub dropped: u64,
    /// Replies corrupted by injection.
    pub corrupted: u64,
    /// Goal-position sync writes.
    pub sync_writes: u64,
}

/// A reply a device sends later than the rest of an answer.
#[derive(Debug, Clone, PartialEq)]
pub struct Deferred {
    /// Delay after the instruction's other replies, seconds (wall clock).
    pub after_s: f64,
    /// The reply's bytes (a complete status packet).
    pub bytes: Vec<u8>,
}

/// How long the OpenCR's firmware waits for each silent ID below its own before answering a
/// broadcast Ping, seconds.
pub const BOARD_PING_WAIT_PER_ID_S: f64 = 0.003;

/// The emulated chain.
#[derive(Debug)]
pub struct Chain {
    servos: Vec<Servo>,
    board: Option<OpenCr>,
    /// The servo supply as last seen (false until the board switches it on).
    powered: bool,
    deferred: Vec<Deferred>,
    opts: ChainOptions,
    now_s: f64,
    rng: u64,
    fired: Vec<bool>,
    disconnected: bool,
    scratch: Vec<u8>,
    /// Counters.
    pub stats: ChainStats,
}

impl Chain {
    /// Build a chain.
    pub fn new(opts: ChainOptions) -> Self {
        let servos = opts
            .ids
            .iter()
            .enumerate()
            .map(|(i, &id)| Servo::new(id, opts.initial_ticks.get(i).copied().unwrap_or(ct::CENTER_TICK)))
            .collect();
        let fired = vec![false; opts.faults.len()];
        let rng = opts.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        let board = opts.opencr.then(|| OpenCr::new(crate::opencr::ID));
        Self {
            servos,
            powered: board.is_none(),
            board,
            deferred: Vec::new(),
            opts,
            now_s: 0.0,
            rng,
            fired,
            disconnected: false,
            scratch: Vec::with_capacity(512),
            stats: ChainStats::default(),
        }
    }

    /// Chain time, seconds.
    pub fn now_s(&self) -> f64 {
        self.now_s
    }

    /// The clock mode.
    pub fn time_mode(&self) -> TimeMode {
        self.opts.time
    }

    /// Where the servos' motion comes from.
    pub fn dynamics(&self) -> Dynamics {
        self.opts.dynamics
    }

    /// Delay of every reply, seconds (see [`ChainOptions::reply_delay_s`]).
    pub fn reply_delay_s(&self) -> f64 {
        self.opts.reply_delay_s.max(0.0)
    }

    /// The emulated OpenCR, if the chain has one.
    pub fn opencr(&self) -> Option<&OpenCr> {
        self.board.as_ref()
    }

    /// The emulated OpenCR, mutable (set the cycle block, buttons, power; fault injection).
    /// Power changes take effect at the next packet or [`Self::advance`].
    pub fn opencr_mut(&mut self) -> Option<&mut OpenCr> {
        self.board.as_mut()
    }

    /// True while the servos have power (always without a board).
    pub fn servos_powered(&self) -> bool {
        self.board.as_ref().is_none_or(|b| b.power_on())
    }

    /// Replies the devices send later than the rest of their answer (the board's answer to a
    /// broadcast Ping), taken out of the chain; the pty server sends them when due.
    pub fn take_deferred(&mut self) -> Vec<Deferred> {
        std::mem::take(&mut self.deferred)
    }

    /// Follow the board's power switch: servos boot when power comes, lose torque when it goes.
    fn sync_power(&mut self) {
        let on = self.servos_powered();
        if on == self.powered {
            return;
        }
        self.powered = on;
        for s in &mut self.servos {
            if on {
                s.power_up();
            } else {
                let _ = s.write(addr::TORQUE_ENABLE, &[0]);
            }
        }
    }

    /// True once a scheduled disconnect has fired (or [`Self::disconnect`] was called).
    pub fn is_disconnected(&self) -> bool {
        self.disconnected
    }

    /// Disconnect the chain now.
    pub fn disconnect(&mut self) {
        self.disconnected = true;
    }

    /// Servo by ID.
    pub fn servo(&self, id: u8) -> Option<&Servo> {
        self.servos.iter().find(|s| s.id() == id)
    }

    /// Mutable servo by ID (fault injection from tests).
    pub fn servo_mut(&mut self, id: u8) -> Option<&mut Servo> {
        self.servos.iter_mut().find(|s| s.id() == id)
    }

    /// Change drop / corrupt shares at run time.
    pub fn set_reply_faults(&mut self, drop_rate: f64, corrupt_rate: f64) {
        self.opts.drop_rate = drop_rate;
        self.opts.corrupt_rate = corrupt_rate;
    }

    fn rand01(&mut self) -> f64 {
        // xorshift64*
        self.rng ^= self.rng >> 12;
        self.rng ^= self.rng << 25;
        self.rng ^= self.rng >> 27;
        (self.rng.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Advance the clock by `dt` seconds: scheduled faults fire, the board follows its buttons,
    /// powered servos move (internal dynamics) or only run their bus watchdog (external).
    pub fn advance(&mut self, dt: f64) {
        self.now_s += dt.max(0.0);
        let now = self.now_s;
        for k in 0..self.opts.faults.len() {
            let f = self.opts.faults[k];
            let at = match f {
                ScheduledFault::Silent { at_s, .. }
                | ScheduledFault::HardwareError { at_s, .. }
                | ScheduledFault::Disconnect { at_s } => at_s,
            };
            if self.fired[k] || now < at {
                continue;
            }
            self.fired[k] = true;
            match f {
                ScheduledFault::Silent { id, .. } => {
                    if let Some(s) = self.servo_mut(id) {
                        s.silent = true;
                    }
                    if let Some(b) = self.board.as_mut().filter(|b| b.id() == id) {
                        b.silent = true;
                    }
                }
                ScheduledFault::HardwareError { id, flags, .. } => {
                    if let Some(s) = self.servo_mut(id) {
                        s.raise_hardware_error(flags);
                    }
                }
                ScheduledFault::Disconnect { .. } => self.disconnected = true,
            }
        }
        if let Some(b) = &mut self.board {
            b.tick(now);
        }
        self.sync_power();
        let (powered, internal) = (self.powered, self.opts.dynamics == Dynamics::Internal);
        for s in &mut self.servos {
            if powered && internal {
                s.step(dt, now);
            } else if powered {
                s.watchdog(now);
            }
            s.set_realtime_tick(now);
        }
    }

    /// Emit one status packet (subject to drop/corrupt injection) from `self.scratch` params.
    fn reply(&mut self, out: &mut Vec<u8>, id: u8, error: u8, params_len: usize) {
        if self.opts.drop_rate > 0.0 && self.rand01() < self.opts.drop_rate {
            self.stats.dropped += 1;
            return;
        }
        let start = out.len();
        let params = std::mem::take(&mut self.scratch);
        p::encode_status(out, id, error, &params[..params_len]);
        self.scratch = params;
        self.finish_reply(out, start);
    }

    fn finish_reply(&mut self, out: &mut [u8], start: usize) {
        self.stats.replies += 1;
        if self.opts.corrupt_rate > 0.0 && self.rand01() < self.opts.corrupt_rate {
            let n = out.len() - start;
            // Corrupt a byte after the header so the frame is still found but fails its CRC.
            let k = start + 7 + ((self.rand01() * (n - 7) as f64) as usize).min(n - 8);
            out[k] ^= 0x5A;
            self.stats.corrupted += 1;
        }
    }

    /// Index of the servo with `id`, if it is powered (an unpowered servo hears nothing).
    fn idx(&self, id: u8) -> Option<usize> {
        if !self.powered {
            return None;
        }
        self.servos.iter().position(|s| s.id() == id)
    }

    fn is_board(&self, id: u8) -> bool {
        self.board.as_ref().is_some_and(|b| b.id() == id)
    }

    /// Answer one frame; reply bytes are appended to `out`.
    pub fn handle_frame(&mut self, frame: Frame<'_>, out: &mut Vec<u8>) {
        self.sync_power();
        match frame {
            Frame::BadCrc { id } => {
                // The board's firmware drops a damaged packet without an answer.
                self.stats.bad_crc += 1;
                if let Some(i) = self.idx(id) {
                    if !self.servos[i].silent {
                        let e = self.servos[i].status_error(status_error::CRC);
                        self.reply(out, id, e, 0);
                    }
                }
            }
            Frame::Packet(pk) => {
                self.stats.packets += 1;
                if self.is_board(pk.id) {
                    self.board_packet(pk, out);
                } else {
                    self.handle_packet(pk, out);
                }
                self.sync_power();
            }
        }
    }

    /// An instruction addressed to the board itself, answered as its firmware does: Ping, Read and
    /// Write only (anything else, Reboot and Fast Sync Read included, gets no answer at all).
    fn board_packet(&mut self, pk: Packet<'_>, out: &mut Vec<u8>) {
        let Some(b) = &mut self.board else { return };
        let (id, silent, prm) = (b.id(), b.silent, pk.params);
        let le16 = |b: &[u8]| u16::from_le_bytes([b[0], b[1]]);
        self.scratch.clear();
        let (err, n) = match pk.instruction {
            inst::PING => {
                self.scratch.extend_from_slice(&crate::opencr::MODEL_NUMBER.to_le_bytes());
                self.scratch.push(crate::opencr::FIRMWARE_VERSION);
                (0, 3)
            }
            inst::READ if prm.len() == 4 => {
                let mut buf = std::mem::take(&mut self.scratch);
                let r = b.read(le16(prm), le16(&prm[2..]), &mut buf);
                self.scratch = buf;
                match r {
                    Ok(()) => (0, self.scratch.len()),
                    Err(code) => (code, 0),
                }
            }
            inst::WRITE if prm.len() > 2 => match b.write(le16(prm), &prm[2..]) {
                Ok(()) => (0, 0),
                Err(code) => (code, 0),
            },
            inst::WRITE => (status_error::DATA_LENGTH, 0),
            _ => return,
        };
        if !silent {
            self.reply(out, id, err, n);
        }
    }

    /// The board's answer inside a Sync or Bulk Read (it only answers after the device listed
    /// before it has, and only for a range inside its table). Returns true if it answered.
    fn board_group_reply(&mut self, out: &mut Vec<u8>, a: u16, n: u16, previous_answered: bool) -> bool {
        let Some(b) = &self.board else { return false };
        if b.silent || !previous_answered || !OpenCr::group_read_fits(a, n) {
            return false;
        }
        let id = b.id();
        let mut buf = std::mem::take(&mut self.scratch);
        buf.clear();
        let ok = b.read(a, n, &mut buf).is_ok();
        self.scratch = buf;
        if ok {
            let len = self.scratch.len();
            self.reply(out, id, 0, len);
        }
        ok
    }

    /// A write to the board inside a Sync or Bulk Write (applied only if the range fits its table).
    fn board_group_write(&mut self, a: u16, data: &[u8]) {
        if let Some(b) = &mut self.board {
            if OpenCr::group_read_fits(a, data.len() as u16) {
                let _ = b.write(a, data);
            }
        }
    }

    /// Targets of a packet: all servos for broadcast, else the one with that ID.
    fn targets(&self, id: u8) -> Vec<usize> {
        if id == p::BROADCAST_ID {
            if !self.powered {
                return Vec::new();
            }
            (0..self.servos.len()).collect()
        } else {
            self.idx(id).into_iter().collect()
        }
    }

    // `%` instead of is_multiple_of: the workspace's rust-version is 1.85.
    #[allow(clippy::manual_is_multiple_of)]
    fn handle_packet(&mut self, pk: Packet<'_>, out: &mut Vec<u8>) {
        let now = self.now_s;
        let bcast = pk.id == p::BROADCAST_ID;
        let prm = pk.params;
        let targets = self.targets(pk.id);
        for &i in &targets {
            self.servos[i].heard(now);
        }
        let le16 = |b: &[u8]| u16::from_le_bytes([b[0], b[1]]);
        match pk.instruction {
            inst::PING => {
                let mut ids: Vec<u8> = targets.iter().map(|&i| self.servos[i].id()).collect();
                ids.sort_unstable();
                let mut highest_below_board = 0u8;
                let board_id = self.board.as_ref().map_or(0, |b| b.id());
                for id in ids {
                    let i = self.idx(id).unwrap_or(0);
                    if self.servos[i].silent {
                        continue;
                    }
                    if id < board_id {
                        highest_below_board = highest_below_board.max(id);
                    }
                    let s = &self.servos[i];
                    let model = s.get(addr::MODEL_NUMBER, 2) as u16;
                    let fw = s.get(addr::FIRMWARE_VERSION, 1) as u8;
                    let e = s.status_error(0);
                    self.scratch.clear();
                    self.scratch.extend_from_slice(&model.to_le_bytes());
                    self.scratch.push(fw);
                    self.reply(out, id, e, 3);
                }
                if bcast && self.board.as_ref().is_some_and(|b| !b.silent) {
                    // The board answers in its turn, after waiting 3 ms per silent ID below it.
                    let wait = f64::from(board_id - highest_below_board - 1) * BOARD_PING_WAIT_PER_ID_S;
                    let mut late = Vec::new();
                    self.scratch.clear();
                    self.scratch.extend_from_slice(&crate::opencr::MODEL_NUMBER.to_le_bytes());
                    self.scratch.push(crate::opencr::FIRMWARE_VERSION);
                    self.reply(&mut late, board_id, 0, 3);
                    if !late.is_empty() {
                        self.deferred.push(Deferred { after_s: wait, bytes: late });
                    }
                }
            }
            inst::READ => {
                if bcast {
                    return;
                }
                for &i in &targets {
                    if self.servos[i].silent || self.servos[i].status_return_level() < 1 {
                        continue;
                    }
                    let id = self.servos[i].id();
                    self.scratch.clear();
                    let r = if prm.len() == 4 {
                        let mut buf = std::mem::take(&mut self.scratch);
                        let r = self.servos[i].read(le16(prm), le16(&prm[2..]), &mut buf);
                        self.scratch = buf;
                        r
                    } else {
                        Err(status_error::DATA_LENGTH)
                    };
                    match r {
                        Ok(()) => {
                            let e = self.servos[i].status_error(0);
                            let n = self.scratch.len();
                            self.reply(out, id, e, n);
                        }
                        Err(code) => {
                            let e = self.servos[i].status_error(code);
                            self.reply(out, id, e, 0);
                        }
                    }
                }
            }
            inst::WRITE | inst::REG_WRITE => {
                for &i in &targets {
                    let r = if prm.len() >= 3 {
                        if pk.instruction == inst::WRITE {
                            self.servos[i].write(le16(prm), &prm[2..])
                        } else {
                            self.servos[i].reg_write(le16(prm), &prm[2..])
                        }
                    } else {
                        Err(status_error::DATA_LENGTH)
                    };
                    self.ack(out, i, bcast, r);
                }
            }
            inst::ACTION => {
                for &i in &targets {
                    let ok = self.servos[i].action();
                    self.ack(out, i, bcast, if ok { Ok(()) } else { Err(status_error::INSTRUCTION) });
                }
            }
            inst::REBOOT => {
                for &i in &targets {
                    self.ack(out, i, bcast, Ok(()));
                    self.servos[i].reboot();
                }
            }
            inst::FACTORY_RESET => {
                let mode = prm.first().copied().unwrap_or(0xFF);
                for &i in &targets {
                    if ![0x01, 0x02, 0xFF].contains(&mode) {
                        self.ack(out, i, bcast, Err(status_error::DATA_RANGE));
                        continue;
                    }
                    if bcast && mode == 0xFF {
                        // Real servos refuse a broadcast reset that would also reset the ID.
                        continue;
                    }
                    self.ack(out, i, bcast, Ok(()));
                    self.servos[i].factory_reset(mode);
                }
            }
            inst::CLEAR => {
                for &i in &targets {
                    let r = if self.servos[i].torque_on() { Err(status_error::RESULT_FAIL) } else { Ok(()) };
                    self.ack(out, i, bcast, r);
                }
            }
            inst::SYNC_READ | inst::FAST_SYNC_READ => {
                if !bcast || prm.len() < 5 {
                    return;
                }
                let (a, n) = (le16(prm), le16(&prm[2..]));
                let ids = &prm[4..];
                if pk.instruction == inst::SYNC_READ {
                    let mut previous_answered = true;
                    for &id in ids {
                        if self.is_board(id) {
                            previous_answered = self.board_group_reply(out, a, n, previous_answered);
                            continue;
                        }
                        previous_answered = false;
                        let Some(i) = self.idx(id) else { continue };
                        if self.servos[i].silent {
                            continue;
                        }
                        self.read_reply(out, i, a, n);
                        previous_answered = true;
                    }
                } else if self.opts.fast_sync_read {
                    self.fast_group_read(out, ids.iter().map(|&id| (id, a, n)));
                }
            }
            inst::SYNC_WRITE => {
                if !bcast || prm.len() < 4 {
                    return;
                }
                let (a, n) = (le16(prm), usize::from(le16(&prm[2..])));
                let stride = n + 1;
                if n == 0 || (prm.len() - 4) % stride != 0 {
                    return;
                }
                for chunk in prm[4..].chunks(stride) {
                    if self.is_board(chunk[0]) {
                        self.board_group_write(a, &chunk[1..]);
                    } else if let Some(i) = self.idx(chunk[0]) {
                        self.servos[i].heard(now);
                        let _ = self.servos[i].write(a, &chunk[1..]);
                    }
                }
                if a == addr::GOAL_POSITION {
                    self.stats.sync_writes += 1;
                    if let TimeMode::PerSyncWrite(dt) = self.opts.time {
                        self.advance(dt);
                    }
                }
            }
            inst::BULK_READ => {
                if !bcast || prm.len() % 5 != 0 {
                    return;
                }
                let mut previous_answered = true;
                for chunk in prm.chunks(5) {
                    let (a, n) = (le16(&chunk[1..]), le16(&chunk[3..]));
                    if self.is_board(chunk[0]) {
                        previous_answered = self.board_group_reply(out, a, n, previous_answered);
                        continue;
                    }
                    previous_answered = false;
                    let Some(i) = self.idx(chunk[0]) else { continue };
                    if self.servos[i].silent {
                        continue;
                    }
                    self.read_reply(out, i, a, n);
                    previous_answered = true;
                }
            }
            inst::FAST_BULK_READ => {
                if !bcast || prm.is_empty() || prm.len() % 5 != 0 {
                    return;
                }
                let entries: Vec<(u8, u16, u16)> =
                    prm.chunks(5).map(|c| (c[0], le16(&c[1..]), le16(&c[3..]))).collect();
                self.fast_group_read(out, entries.into_iter());
            }
            inst::BULK_WRITE => {
                if !bcast || !bulk_write_is_whole(prm) {
                    return;
                }
                let mut rest = prm;
                while rest.len() >= 5 {
                    let n = usize::from(le16(&rest[3..]));
                    if rest.len() < 5 + n {
                        break;
                    }
                    if self.is_board(rest[0]) {
                        self.board_group_write(le16(&rest[1..]), &rest[5..5 + n]);
                    } else if let Some(i) = self.idx(rest[0]) {
                        self.servos[i].heard(now);
                        let _ = self.servos[i].write(le16(&rest[1..]), &rest[5..5 + n]);
                    }
                    rest = &rest[5 + n..];
                }
            }
            _ => {
                if !bcast {
                    for &i in &targets {
                        self.ack(out, i, false, Err(status_error::INSTRUCTION));
                    }
                }
            }
        }
    }

    /// Empty status reply for a unicast write-like instruction (respecting Status Return Level).
    fn ack(&mut self, out: &mut Vec<u8>, i: usize, bcast: bool, r: Result<(), u8>) {
        let s = &self.servos[i];
        if bcast || s.silent || s.status_return_level() < 2 {
            return;
        }
        let e = s.status_error(match r {
            Ok(()) => 0,
            Err(c) => c,
        });
        let id = s.id();
        self.reply(out, id, e, 0);
    }

    fn read_reply(&mut self, out: &mut Vec<u8>, i: usize, a: u16, n: u16) {
        let id = self.servos[i].id();
        let mut buf = std::mem::take(&mut self.scratch);
        buf.clear();
        let r = self.servos[i].read(a, n, &mut buf);
        self.scratch = buf;
        match r {
            Ok(()) => {
                let e = self.servos[i].status_error(0);
                let len = self.scratch.len();
                self.reply(out, id, e, len);
            }
            Err(code) => {
                let e = self.servos[i].status_error(code);
                self.reply(out, id, e, 0);
            }
        }
    }

    /// Fast Sync Read (every entry the same range) or Fast Bulk Read (each its own): one combined
    /// status packet of every answering servo's block, in request order. A silent, unpowered or
    /// absent servo leaves its block out; so does the board, which does not know these
    /// instructions. A servo whose range is refused answers its error with zeros as data.
    fn fast_group_read(&mut self, out: &mut Vec<u8>, entries: impl Iterator<Item = (u8, u16, u16)>) {
        if self.opts.drop_rate > 0.0 && self.rand01() < self.opts.drop_rate {
            self.stats.dropped += 1;
            return;
        }
        let mut data: Vec<(u8, u8, Vec<u8>)> = Vec::new();
        for (id, a, n) in entries {
            if self.is_board(id) {
                continue;
            }
            let Some(i) = self.idx(id) else { continue };
            let s = &self.servos[i];
            if s.silent {
                continue;
            }
            let mut buf = Vec::with_capacity(usize::from(n));
            match s.read(a, n, &mut buf) {
                Ok(()) => data.push((s.status_error(0), id, buf)),
                // The refused range's length in zeros (at most a table's worth).
                Err(code) => data.push((s.status_error(code), id, vec![0; usize::from(n).min(ct::TABLE_SIZE)])),
            }
        }
        if data.is_empty() {
            return;
        }
        let start = out.len();
        p::encode_fast_sync_status(out, data.iter().map(|(e, id, d)| (*e, *id, d.as_slice())));
        self.finish_reply(out, start);
    }
}

/// True if the Bulk Write parameters `prm` are whole entries (`ID ADDR_L ADDR_H LEN_L LEN_H DATA…`)
/// with nothing left over: a damaged packet is ignored as a whole, like a ragged Sync Write.
fn bulk_write_is_whole(prm: &[u8]) -> bool {
    let mut rest = prm;
    while rest.len() >= 5 {
        let n = usize::from(u16::from_le_bytes([rest[3], rest[4]]));
        if rest.len() < 5 + n {
            return false;
        }
        rest = &rest[5 + n..];
    }
    rest.is_empty()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamixel::protocol::Framer;

    fn roundtrip(chain: &mut Chain, id: u8, instruction: u8, params: &[u8]) -> Vec<(u8, u8, Vec<u8>)> {
        let mut pkt = Vec::new();
        p::encode_instruction(&mut pkt, id, instruction, params);
        let mut f = Framer::new(1024);
        f.push(&pkt);
        let mut out = Vec::new();
        if let Some(fr) = f.next_frame() {
            chain.handle_frame(fr, &mut out);
        }
        let mut g = Framer::new(4096);
        g.push(&out);
        let mut replies = Vec::new();
        while let Some(fr) = g.next_frame() {
            if let Frame::Packet(p) = fr {
                replies.push((p.id, p.params[0], p.params[1..].to_vec()));
            }
        }
        replies
    }

    /// A chain of servos only (no board: powered from the start).
    fn servos(ids: Vec<u8>) -> Chain {
        Chain::new(ChainOptions { ids, opencr: false, ..Default::default() })
    }

    #[test]
    fn broadcast_ping_answers_every_servo_in_id_order() {
        let mut c = servos(vec![3, 1, 2]);
        let r = roundtrip(&mut c, p::BROADCAST_ID, inst::PING, &[]);
        assert_eq!(r.iter().map(|x| x.0).collect::<Vec<_>>(), vec![1, 2, 3]);
        assert_eq!(r[0].2, vec![0xFC, 0x03, 48]); // 1020 LE, firmware 48
    }

    #[test]
    fn reg_write_waits_for_action() {
        let mut c = servos(vec![1]);
        roundtrip(&mut c, 1, inst::REG_WRITE, &[65, 0, 1]);
        assert_eq!(c.servo(1).unwrap().get(65, 1), 0);
        roundtrip(&mut c, p::BROADCAST_ID, inst::ACTION, &[]);
        assert_eq!(c.servo(1).unwrap().get(65, 1), 1);
        // ACTION with nothing registered is an instruction error.
        let r = roundtrip(&mut c, 1, inst::ACTION, &[]);
        assert_eq!(r[0].1, status_error::INSTRUCTION);
    }

    #[test]
    fn unknown_instruction_and_bad_crc_get_error_replies() {
        let mut c = servos(vec![1]);
        assert_eq!(roundtrip(&mut c, 1, 0x77, &[])[0].1, status_error::INSTRUCTION);
        let mut pkt = Vec::new();
        p::encode_instruction(&mut pkt, 1, inst::PING, &[]);
        let n = pkt.len();
        pkt[n - 1] ^= 1;
        let mut f = Framer::new(64);
        f.push(&pkt);
        let mut out = Vec::new();
        let fr = f.next_frame().unwrap();
        c.handle_frame(fr, &mut out);
        let mut g = Framer::new(64);
        g.push(&out);
        match g.next_frame() {
            Some(Frame::Packet(p)) => assert_eq!(p.params[0], status_error::CRC),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn bulk_read_returns_each_servos_range() {
        let mut c = servos(vec![1, 2]);
        let r = roundtrip(&mut c, p::BROADCAST_ID, inst::BULK_READ, &[1, 0, 0, 2, 0, 2, 7, 0, 1, 0]);
        assert_eq!(r.len(), 2);
        assert_eq!(r[0].2, vec![0xFC, 0x03]);
        assert_eq!(r[1].2, vec![2]);
    }

    const B: u8 = crate::opencr::ID;

    #[test]
    fn servos_are_silent_until_the_board_switches_power_on() {
        let mut c = Chain::new(ChainOptions { ids: vec![1, 2], ..Default::default() });
        assert!(!c.servos_powered());
        assert!(roundtrip(&mut c, 1, inst::PING, &[]).is_empty());
        // Unpowered servos hear nothing: this write is lost.
        roundtrip(&mut c, p::BROADCAST_ID, inst::WRITE, &[65, 0, 1]);
        let r = roundtrip(&mut c, B, inst::PING, &[]);
        assert_eq!(r, vec![(B, 0, vec![0x00, 0x74, 2])], "model 29696 = 0x7400, firmware 2");
        assert_eq!(roundtrip(&mut c, B, inst::WRITE, &[24, 0, 1]), vec![(B, 0, vec![])]);
        assert!(c.servos_powered() && c.opencr().unwrap().power_on());
        assert_eq!(roundtrip(&mut c, 1, inst::PING, &[]).len(), 1);
        assert_eq!(c.servo(1).unwrap().get(65, 1), 0);
        // Power off again: torque goes, the servos fall silent; back on, they boot.
        roundtrip(&mut c, 1, inst::WRITE, &[64, 0, 1]);
        assert!(c.servo(1).unwrap().torque_on());
        roundtrip(&mut c, B, inst::WRITE, &[24, 0, 0]);
        assert!(!c.servo(1).unwrap().torque_on());
        assert!(roundtrip(&mut c, 1, inst::PING, &[]).is_empty());
    }

    #[test]
    fn the_board_answers_only_what_its_firmware_knows() {
        let mut c = Chain::new(ChainOptions { ids: vec![1], ..Default::default() });
        // No answer at all: Reboot, Fast Sync Read, Reg Write, Action, Factory Reset, Clear,
        // broadcast Read/Write, unicast Sync Read.
        for (instr, prm) in [
            (inst::REBOOT, &[][..]),
            (inst::REG_WRITE, &[24, 0, 1][..]),
            (inst::ACTION, &[][..]),
            (inst::FACTORY_RESET, &[0xFF][..]),
            (inst::CLEAR, &[][..]),
            (inst::SYNC_READ, &[30, 0, 14, 0, B][..]),
            (0x77, &[][..]),
        ] {
            assert!(roundtrip(&mut c, B, instr, prm).is_empty(), "instruction 0x{instr:02x}");
        }
        assert!(roundtrip(&mut c, p::BROADCAST_ID, inst::FAST_SYNC_READ, &[30, 0, 14, 0, B]).is_empty());
        roundtrip(&mut c, p::BROADCAST_ID, inst::WRITE, &[24, 0, 1]);
        assert!(!c.opencr().unwrap().power_on(), "a broadcast write does not reach the board");
        // Read and Write: past the table a data-length error; read-only bytes skipped silently.
        assert_eq!(roundtrip(&mut c, B, inst::READ, &[51, 0, 1, 0])[0].1, status_error::DATA_LENGTH);
        assert_eq!(roundtrip(&mut c, B, inst::WRITE, &[60, 0, 1])[0].1, status_error::DATA_LENGTH);
        assert_eq!(roundtrip(&mut c, B, inst::WRITE, &[31, 0, 99])[0].1, 0);
        let block =
            crate::opencr::CycleBlock { buttons: 0b0101, voltage: 118, gyro: [1, -2, 3], accel: [-4, 5, 16000] };
        c.opencr_mut().unwrap().set_cycle_block(&block);
        let r = roundtrip(&mut c, B, inst::READ, &[30, 0, 14, 0]);
        assert_eq!(r[0].2, block.to_bytes());
        // Bad CRC: no answer from the board.
        let mut pkt = Vec::new();
        p::encode_instruction(&mut pkt, B, inst::PING, &[]);
        let n = pkt.len();
        pkt[n - 1] ^= 1;
        let mut f = Framer::new(64);
        f.push(&pkt);
        let mut out = Vec::new();
        let fr = f.next_frame().unwrap();
        c.handle_frame(fr, &mut out);
        assert!(out.is_empty());
    }

    #[test]
    fn board_in_group_reads_answers_after_its_predecessor() {
        let mut c = Chain::new(ChainOptions { ids: vec![1, 2], ..Default::default() });
        c.opencr_mut().unwrap().set_power(true);
        // Bulk Read: servo 1 Present Position, the board's cycle block, servo 2 ID.
        let mut prm = vec![1, 132, 0, 4, 0, B, 30, 0, 14, 0, 2, 7, 0, 1, 0];
        let r = roundtrip(&mut c, p::BROADCAST_ID, inst::BULK_READ, &prm);
        assert_eq!(r.iter().map(|x| x.0).collect::<Vec<_>>(), vec![1, B, 2]);
        assert_eq!(r[1].2.len(), 14);
        // Its predecessor silent: the board gives up waiting and stays silent too.
        c.servo_mut(1).unwrap().silent = true;
        let r = roundtrip(&mut c, p::BROADCAST_ID, inst::BULK_READ, &prm);
        assert_eq!(r.iter().map(|x| x.0).collect::<Vec<_>>(), vec![2]);
        // A range past its table: silent.
        c.servo_mut(1).unwrap().silent = false;
        prm[8] = 40;
        let r = roundtrip(&mut c, p::BROADCAST_ID, inst::BULK_READ, &prm);
        assert_eq!(r.iter().map(|x| x.0).collect::<Vec<_>>(), vec![1, 2]);
        // Sync Write reaches it (LED register 25).
        roundtrip(&mut c, p::BROADCAST_ID, inst::SYNC_WRITE, &[25, 0, 1, 0, 1, 1, B, 5]);
        assert_eq!(c.opencr().unwrap().leds(), 5);
    }

    #[test]
    fn broadcast_ping_gets_the_boards_answer_late() {
        let mut c = Chain::new(ChainOptions { ids: vec![1, 2, 3], ..Default::default() });
        roundtrip(&mut c, B, inst::WRITE, &[24, 0, 1]);
        let r = roundtrip(&mut c, p::BROADCAST_ID, inst::PING, &[]);
        assert_eq!(r.iter().map(|x| x.0).collect::<Vec<_>>(), vec![1, 2, 3]);
        let late = c.take_deferred();
        assert_eq!(late.len(), 1);
        // 196 silent IDs (4..=199) × 3 ms.
        assert!((late[0].after_s - 196.0 * 0.003).abs() < 1e-9, "{}", late[0].after_s);
        let mut g = Framer::new(64);
        g.push(&late[0].bytes);
        assert!(matches!(g.next_frame(), Some(Frame::Packet(Packet { id: B, .. }))));
    }

    #[test]
    fn fast_bulk_read_is_one_combined_reply_of_mixed_lengths() {
        let mut c = servos(vec![1, 2, 3]);
        c.servo_mut(2).unwrap().silent = true;
        // Servo 1: Present Position (4 bytes); servo 2 (silent): left out; servo 3: ID (1 byte).
        let prm = [1, 132, 0, 4, 0, 2, 132, 0, 4, 0, 3, 7, 0, 1, 0];
        let mut pkt = Vec::new();
        p::encode_instruction(&mut pkt, p::BROADCAST_ID, inst::FAST_BULK_READ, &prm);
        let mut f = Framer::new(256);
        f.push(&pkt);
        let mut out = Vec::new();
        let fr = f.next_frame().unwrap();
        c.handle_frame(fr, &mut out);
        let mut expect = Vec::new();
        p::encode_fast_sync_status(&mut expect, [(0u8, 1u8, &2048i32.to_le_bytes()[..]), (0, 3, &[3u8][..])]);
        assert_eq!(out, expect);
    }

    #[test]
    fn a_read_past_the_table_is_an_access_error() {
        let mut c = servos(vec![1]);
        let end = ct::TABLE_SIZE as u16;
        let r = roundtrip(
            &mut c,
            1,
            inst::READ,
            &(end - 2).to_le_bytes().iter().chain(&[4, 0]).copied().collect::<Vec<_>>(),
        );
        assert_eq!(r[0].1, status_error::ACCESS);
        assert_eq!(roundtrip(&mut c, 1, inst::READ, &[0, 0, 0, 0])[0].1, status_error::DATA_LENGTH);
        // The same inside a Sync Read.
        let r = roundtrip(&mut c, p::BROADCAST_ID, inst::SYNC_READ, &[0x94, 0x02, 4, 0, 1]);
        assert_eq!(r[0].1, status_error::ACCESS);
    }

    #[test]
    fn external_dynamics_moves_nothing_and_takes_present_values_from_outside() {
        let mut c = Chain::new(ChainOptions {
            ids: vec![1],
            opencr: false,
            dynamics: Dynamics::External,
            ..Default::default()
        });
        roundtrip(&mut c, 1, inst::WRITE, &[64, 0, 1]);
        roundtrip(&mut c, 1, inst::WRITE, &[116, 0, 0x00, 0x0C, 0, 0]); // goal 3072
        c.advance(0.5);
        assert_eq!(c.servo(1).unwrap().present_ticks(), 2048);
        assert_eq!(c.servo(1).unwrap().get(addr::GOAL_POSITION, 4), 3072);
        c.servo_mut(1).unwrap().set_present(2500, -7, -120);
        let r = roundtrip(&mut c, 1, inst::READ, &[126, 0, 10, 0]);
        let d = &r[0].2;
        assert_eq!(i16::from_le_bytes([d[0], d[1]]), -120);
        assert_eq!(i32::from_le_bytes([d[2], d[3], d[4], d[5]]), -7);
        assert_eq!(i32::from_le_bytes([d[6], d[7], d[8], d[9]]), 2500);
        // The internal model would have moved it.
        let mut m = servos(vec![1]);
        roundtrip(&mut m, 1, inst::WRITE, &[64, 0, 1]);
        roundtrip(&mut m, 1, inst::WRITE, &[116, 0, 0x00, 0x0C, 0, 0]);
        m.advance(0.5);
        assert_eq!(m.servo(1).unwrap().present_ticks(), 3072);
    }

    #[test]
    fn a_scheduled_silence_at_the_boards_id_silences_the_board() {
        let mut c = Chain::new(ChainOptions {
            ids: vec![1],
            faults: vec![ScheduledFault::Silent { id: B, at_s: 1.0 }],
            ..Default::default()
        });
        assert_eq!(roundtrip(&mut c, B, inst::PING, &[]).len(), 1);
        c.advance(1.0);
        assert!(roundtrip(&mut c, B, inst::PING, &[]).is_empty());
        assert!(c.opencr().unwrap().silent);
    }

    #[test]
    fn external_dynamics_servos_without_power_do_not_answer() {
        let mut c = Chain::new(ChainOptions { ids: vec![1], dynamics: Dynamics::External, ..Default::default() });
        c.advance(0.1);
        assert!(roundtrip(&mut c, 1, inst::PING, &[]).is_empty());
        c.opencr_mut().unwrap().set_power(true);
        c.advance(0.0);
        assert_eq!(roundtrip(&mut c, 1, inst::PING, &[]).len(), 1);
    }
}
