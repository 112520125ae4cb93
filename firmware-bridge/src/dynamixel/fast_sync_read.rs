//! Group reads on dynamixel2's raw instruction layer, allocation-free:
//! Fast Sync Read (0x8A, one combined status packet) and plain Sync Read (0x82) with replies
//! matched to servos by ID, so a missing servo is reported instead of silently dropped.
//!
//! Instructions are encoded here ([`Link::send`]) and written to dynamixel2's serial port;
//! replies are framed here too ([`Link::recv`]) rather than by dynamixel2's
//! `read_status_response`, because 0.9.1's stuffing and un-stuffing miss `FF FF FF FD` (a run
//! of three `FF`, e.g. a velocity of −1 followed by a position whose low byte is `FD`), its
//! reply check rejects a combined packet whose first servo
//! reports an error, and serial2's read timeout has 1 ms resolution (we wait with `ppoll`).

use std::os::fd::AsRawFd;
use std::time::{Duration, Instant};

use dynamixel2::{ReadError, WriteError};

use super::protocol::{encode_instruction, inst, FrameHead, Framer, BROADCAST_ID};

/// The dynamixel2 bus type used by the backend (4 KiB buffers: a 20-servo read does not fit 128 B).
pub type DxlBus = dynamixel2::Bus<Vec<u8>, Vec<u8>>;

/// A Protocol 2.0 link: dynamixel2 for sending, our own framer for replies.
#[derive(Debug)]
pub struct Link {
    bus: DxlBus,
    framer: Framer,
    params: Vec<u8>,
    tx: Vec<u8>,
}

/// Largest parameter count of one instruction packet, bytes.
pub const MAX_PARAMS: usize = 4096;

impl Link {
    /// Open `port` at `baud` (raw 8N1), with 4 KiB buffers.
    pub fn open(port: &str, baud: u32) -> std::io::Result<Self> {
        let bus = DxlBus::open_with_buffers(port, baud, vec![0; 4096], vec![0; 4096])?;
        Ok(Self {
            bus,
            framer: Framer::new(4096),
            params: Vec::with_capacity(MAX_PARAMS),
            tx: Vec::with_capacity(2 * MAX_PARAMS + 16),
        })
    }

    /// Baud rate, bits/s.
    pub fn baud(&self) -> u32 {
        self.bus.baud_rate()
    }

    /// Send one instruction; `encode` fills exactly `param_count` parameter bytes.
    /// Discards any unread input first (stale replies).
    ///
    /// The packet is built by [`encode_instruction`] (not dynamixel2's writer, whose 0.9.1 byte
    /// stuffing misses `FF FF FF FD`: a servo would drop a following `FD` data byte) into
    /// preallocated buffers, so sending does not allocate.
    pub fn send<F: FnOnce(&mut [u8])>(
        &mut self,
        id: u8,
        instruction: u8,
        param_count: usize,
        encode: F,
    ) -> Result<(), XferError> {
        self.framer.clear();
        if param_count > MAX_PARAMS {
            return Err(XferError::Transport(std::io::Error::other(format!(
                "instruction with {param_count} parameter bytes (at most {MAX_PARAMS})"
            ))));
        }
        self.params.clear();
        self.params.resize(param_count, 0);
        encode(&mut self.params);
        self.tx.clear();
        encode_instruction(&mut self.tx, id, instruction, &self.params);
        let port = self.bus.serial_port();
        port.discard_input_buffer().map_err(XferError::Transport)?;
        port.write_all(&self.tx).map_err(XferError::Transport)
    }

    /// Wait for the next frame until `deadline`.
    pub fn recv(&mut self, deadline: Instant) -> Result<FrameHead, XferError> {
        let fd = self.bus.serial_port().as_raw_fd();
        loop {
            if let Some(h) = self.framer.next_head() {
                return Ok(h);
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(XferError::Timeout);
            }
            let rem = deadline - now;
            let ts =
                libc::timespec { tv_sec: rem.as_secs() as libc::time_t, tv_nsec: rem.subsec_nanos() as libc::c_long };
            let mut pfd = libc::pollfd { fd, events: libc::POLLIN, revents: 0 };
            // SAFETY: pfd and ts are valid for the call; no signal mask change.
            let r = unsafe { libc::ppoll(&mut pfd, 1, &ts, std::ptr::null()) };
            if r < 0 {
                let e = std::io::Error::last_os_error();
                if e.kind() == std::io::ErrorKind::Interrupted {
                    continue;
                }
                return Err(XferError::Transport(e));
            }
            if r == 0 {
                continue;
            }
            if pfd.revents & libc::POLLIN == 0 && pfd.revents & (libc::POLLHUP | libc::POLLERR | libc::POLLNVAL) != 0 {
                return Err(XferError::Transport(std::io::Error::other("serial port hung up")));
            }
            let spare = self.framer.spare();
            // SAFETY: spare is a valid writable buffer of spare.len() bytes.
            let n = unsafe { libc::read(fd, spare.as_mut_ptr().cast(), spare.len()) };
            if n > 0 {
                self.framer.commit(n as usize);
            } else if n == 0 {
                return Err(XferError::Transport(std::io::Error::other("serial port closed")));
            } else {
                let e = std::io::Error::last_os_error();
                match e.kind() {
                    std::io::ErrorKind::Interrupted | std::io::ErrorKind::WouldBlock => continue,
                    _ => return Err(XferError::Transport(e)),
                }
            }
        }
    }

    /// Parameters of the last packet returned by [`Self::recv`] (status: error byte first).
    pub fn params(&self) -> &[u8] {
        self.framer.params()
    }
}

/// Largest per-servo read block, bytes.
pub const MAX_BLOCK: usize = 32;

/// One servo's slot in a group read (preallocated, reused every cycle).
#[derive(Debug, Clone, Copy)]
pub struct ReadSlot {
    /// Servo ID this slot belongs to.
    pub id: u8,
    /// True if the servo answered this cycle.
    pub seen: bool,
    /// Error byte of its reply (0x80 = alert).
    pub error: u8,
    /// Data read (first `len` bytes valid).
    pub data: [u8; MAX_BLOCK],
}

impl ReadSlot {
    /// An empty slot for servo `id`.
    pub fn new(id: u8) -> Self {
        Self { id, seen: false, error: 0, data: [0; MAX_BLOCK] }
    }
}

/// How a transfer failed.
#[derive(Debug)]
pub enum XferError {
    /// No (complete) reply before the deadline.
    Timeout,
    /// A reply with a bad CRC (or otherwise malformed).
    Corrupt,
    /// The servo replied with this error byte (instruction not executed).
    Motor(u8),
    /// The port failed: the bus is gone.
    Transport(std::io::Error),
}

impl std::fmt::Display for XferError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            XferError::Timeout => write!(f, "no reply"),
            XferError::Corrupt => write!(f, "corrupt reply"),
            XferError::Motor(e) => write!(f, "servo error 0x{e:02x}"),
            XferError::Transport(e) => write!(f, "port failed: {e}"),
        }
    }
}

/// Map a dynamixel2 write error.
pub fn from_write(e: WriteError) -> XferError {
    match e {
        WriteError::Write(e) | WriteError::DiscardBuffer(e) => XferError::Transport(e),
        WriteError::BufferTooSmall(b) => XferError::Transport(std::io::Error::other(format!(
            "write buffer too small ({} < {})",
            b.total_size, b.required_size
        ))),
    }
}

/// Map a dynamixel2 read error.
pub fn from_read(e: ReadError) -> XferError {
    match e {
        ReadError::Io(e) if e.kind() == std::io::ErrorKind::TimedOut => XferError::Timeout,
        ReadError::Io(e) if e.kind() == std::io::ErrorKind::WouldBlock => XferError::Timeout,
        ReadError::Io(e) => XferError::Transport(e),
        ReadError::MotorError(m) => XferError::Motor(m.raw),
        ReadError::InvalidMessage(_) | ReadError::BufferFull(_) => XferError::Corrupt,
    }
}

/// Send one instruction to `id` and wait for its status reply until `timeout`; the reply's
/// parameters (after the error byte) are copied into `out`, returning (error byte, length).
pub fn transact(
    link: &mut Link,
    id: u8,
    instruction: u8,
    params: &[u8],
    timeout: Duration,
    out: &mut [u8],
) -> Result<(u8, usize), XferError> {
    link.send(id, instruction, params.len(), |b| b.copy_from_slice(params))?;
    let deadline = Instant::now() + timeout;
    loop {
        match link.recv(deadline)? {
            FrameHead::Packet { id: rid, instruction: inst::STATUS, len } if rid == id && len >= 1 => {
                let p = link.params();
                let n = (len - 1).min(out.len());
                out[..n].copy_from_slice(&p[1..1 + n]);
                return Ok((p[0], n));
            }
            FrameHead::BadCrc { id: rid } if rid == id => return Err(XferError::Corrupt),
            _ => continue,
        }
    }
}

/// [`transact`] with up to `attempts` tries when the reply is missing or corrupt (for transfers
/// outside the control cycle: configuration, pings, fault handling; all of them idempotent).
pub fn transact_retry(
    link: &mut Link,
    id: u8,
    instruction: u8,
    params: &[u8],
    timeout: Duration,
    out: &mut [u8],
    attempts: u32,
) -> Result<(u8, usize), XferError> {
    let mut last = XferError::Timeout;
    for _ in 0..attempts.max(1) {
        match transact(link, id, instruction, params, timeout, out) {
            Err(e @ (XferError::Timeout | XferError::Corrupt)) => last = e,
            other => return other,
        }
    }
    Err(last)
}

/// Counts from one group read.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GroupReadSummary {
    /// Servos that answered.
    pub answered: usize,
    /// Replies rejected (bad CRC, malformed).
    pub corrupt: u32,
}

/// Mark every slot as not yet answered.
pub fn reset(slots: &mut [ReadSlot]) {
    for s in slots.iter_mut() {
        s.seen = false;
    }
}

/// Fast Sync Read of `len` bytes at `address` from every slot's servo, one combined reply.
///
/// Reply parameters: `ERR1 ID1 DATA1 CRC1 ERR2 ID2 DATA2 CRC2 … ERRn IDn DATAn` (the last CRC is
/// the packet's; the intermediate ones are the servos' running CRCs and are not checked, as the
/// e-manual allows). The reply is not byte-stuffed. A servo that does not answer is left out;
/// its slot stays `seen = false`.
pub fn fast_sync_read(
    link: &mut Link,
    address: u16,
    len: u16,
    slots: &mut [ReadSlot],
    timeout: Duration,
) -> Result<GroupReadSummary, XferError> {
    reset(slots);
    let n = slots.len();
    link.send(BROADCAST_ID, inst::FAST_SYNC_READ, 4 + n, |b| {
        b[0..2].copy_from_slice(&address.to_le_bytes());
        b[2..4].copy_from_slice(&len.to_le_bytes());
        for (k, s) in slots.iter().enumerate() {
            b[4 + k] = s.id;
        }
    })?;
    let deadline = Instant::now() + timeout;
    let mut summary = GroupReadSummary::default();
    loop {
        match link.recv(deadline) {
            Ok(FrameHead::Packet { id: BROADCAST_ID, instruction: inst::STATUS, .. }) => break,
            Ok(FrameHead::BadCrc { .. }) => {
                summary.corrupt += 1;
                return Ok(summary);
            }
            Ok(_) => continue,
            Err(XferError::Timeout) => return Ok(summary),
            Err(e) => return Err(e),
        }
    }
    let p = link.params();
    let parsed = parse_fast_sync(p, len, slots);
    summary.answered = parsed.answered;
    summary.corrupt += parsed.corrupt;
    Ok(summary)
}

/// Split the parameters of a Fast Sync Read reply (`ERR ID DATA CRC …`, error byte first) into
/// the slots, matched by ID. Stops at the first block that matches no slot (or a duplicate). A
/// reply that is not a whole number of blocks counts as corrupt (its whole blocks are kept).
pub fn parse_fast_sync(p: &[u8], len: u16, slots: &mut [ReadSlot]) -> GroupReadSummary {
    let l = usize::from(len).min(MAX_BLOCK);
    let mut summary = GroupReadSummary::default();
    if !(p.len() + 2).is_multiple_of(l + 4) {
        summary.corrupt += 1;
    }
    let mut pos = 0usize;
    while pos + 2 + l <= p.len() {
        let (err, id) = (p[pos], p[pos + 1]);
        let data = &p[pos + 2..pos + 2 + l];
        pos += 2 + l + 2;
        match slots.iter_mut().find(|s| s.id == id) {
            Some(s) if !s.seen => {
                s.seen = true;
                s.error = err;
                s.data[..l].copy_from_slice(data);
                summary.answered += 1;
            }
            _ => {
                summary.corrupt += 1;
                break;
            }
        }
    }
    summary
}

/// Plain Sync Read of `len` bytes at `address`; replies are matched to slots by ID and
/// missing servos stay `seen = false` (dynamixel2's list `sync_read` would drop them silently).
pub fn sync_read(
    link: &mut Link,
    address: u16,
    len: u16,
    slots: &mut [ReadSlot],
    timeout: Duration,
) -> Result<GroupReadSummary, XferError> {
    reset(slots);
    let n = slots.len();
    link.send(BROADCAST_ID, inst::SYNC_READ, 4 + n, |b| {
        b[0..2].copy_from_slice(&address.to_le_bytes());
        b[2..4].copy_from_slice(&len.to_le_bytes());
        for (k, s) in slots.iter().enumerate() {
            b[4 + k] = s.id;
        }
    })?;
    let deadline = Instant::now() + timeout;
    let mut summary = GroupReadSummary::default();
    let l = usize::from(len).min(MAX_BLOCK);
    while summary.answered < n {
        match link.recv(deadline) {
            Ok(FrameHead::Packet { id, instruction: inst::STATUS, len: plen }) => {
                let p = link.params();
                match slots.iter_mut().find(|s| s.id == id) {
                    Some(s) if plen == l + 1 && !s.seen => {
                        s.seen = true;
                        s.error = p[0];
                        s.data[..l].copy_from_slice(&p[1..1 + l]);
                        summary.answered += 1;
                    }
                    _ => summary.corrupt += 1,
                }
            }
            Ok(FrameHead::BadCrc { .. }) => summary.corrupt += 1,
            Ok(_) => continue,
            Err(XferError::Timeout) => break,
            Err(e) => return Err(e),
        }
    }
    Ok(summary)
}
