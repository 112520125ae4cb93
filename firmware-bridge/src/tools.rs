//! The operations behind `synergait bus …`, for people at a real robot: scan, raw register read
//! and write, torque on/off, the present pose by joint name, and the OP3's OpenCR (servo power,
//! its sensor block).

use std::time::{Duration, Instant};

use crate::bus::{BusError, DeviceInfo};
use crate::config::RobotConfig;
use crate::dynamixel::budget;
use crate::dynamixel::control_table::{self as ct, addr};
use crate::dynamixel::fast_sync_read::{self as fsr, Link, XferError};
use crate::dynamixel::protocol::FrameHead;
use crate::dynamixel::protocol::{inst, BROADCAST_ID};
use crate::opencr;
use crate::sensors::BoardReading;

/// How long a device may wait, in a broadcast Ping, for each silent ID below its own before it
/// answers, seconds (the OpenCR's OP3 firmware waits exactly this; ROBOTIS' SDK allows servos the
/// same).
pub const PING_WAIT_PER_ID_S: f64 = 0.003;

/// Default serial device: a U2D2 (FTDI) on Linux. An OpenCR appears as `/dev/ttyACM0`.
pub const DEFAULT_PORT: &str = "/dev/ttyUSB0";
/// Default baud rate (OP3's bus).
pub const DEFAULT_BAUD: u32 = 2_000_000;

fn lost(e: XferError) -> BusError {
    match e {
        XferError::Transport(e) => BusError::BusLost(format!("serial port failed: {e}")),
        other => BusError::Transport(other.to_string()),
    }
}

/// Open a raw Protocol 2.0 bus (4 KiB buffers).
pub fn open_raw(port: &str, baud: u32) -> Result<Link, BusError> {
    Link::open(port, baud).map_err(|e| BusError::NotOpened(format!("cannot open {port} at {baud} baud: {e}")))
}

/// Serial ports the OS lists (USB-serial adapters and ACM devices), for error hints.
pub fn list_ports() -> Vec<String> {
    serialport::available_ports().map(|v| v.into_iter().map(|p| p.port_name).collect()).unwrap_or_default()
}

/// Broadcast ping (twice, merged, so one lost reply does not hide a servo); every answering
/// device, sorted by ID.
pub fn broadcast_scan(bus: &mut Link, baud: u32) -> Result<Vec<DeviceInfo>, BusError> {
    let mut found = broadcast_scan_once(bus, baud)?;
    for d in broadcast_scan_once(bus, baud)? {
        if !found.iter().any(|f| f.id == d.id) {
            found.push(d);
        }
    }
    found.sort_by_key(|d| d.id);
    Ok(found)
}

/// How long after a broadcast Ping (or after the reply of ID `after`) devices with higher IDs may
/// still answer: every silent ID in between costs up to [`PING_WAIT_PER_ID_S`] (the OP3's OpenCR
/// at 200 answers about 0.54 s after servos 1–20), each reply its wire time.
fn ping_window(after: u8, baud: u32) -> Duration {
    let ids = 252u32.saturating_sub(u32::from(after));
    (budget::reply_time(3, baud) + Duration::from_secs_f64(PING_WAIT_PER_ID_S)) * ids + Duration::from_millis(16)
}

fn broadcast_scan_once(bus: &mut Link, baud: u32) -> Result<Vec<DeviceInfo>, BusError> {
    broadcast_scan_counted(bus, baud, &mut 0)
}

/// One broadcast ping; replies that arrive corrupt (bad CRC, malformed) are added to `corrupt`.
fn broadcast_scan_counted(bus: &mut Link, baud: u32, corrupt: &mut u32) -> Result<Vec<DeviceInfo>, BusError> {
    bus.send(BROADCAST_ID, inst::PING, 0, |_| ()).map_err(lost)?;
    let mut deadline = Instant::now() + ping_window(0, baud);
    let mut found: Vec<DeviceInfo> = Vec::new();
    loop {
        match bus.recv(deadline) {
            Ok(FrameHead::Packet { id, instruction: inst::STATUS, len: 4 }) => {
                let p = bus.params();
                if !found.iter().any(|d| d.id == id) {
                    found.push(DeviceInfo { id, model: u16::from_le_bytes([p[1], p[2]]), firmware: p[3] });
                }
                deadline = Instant::now() + ping_window(id, baud);
            }
            Ok(_) => continue,
            Err(XferError::Timeout) => break,
            Err(XferError::Transport(e)) => return Err(BusError::BusLost(format!("serial port failed: {e}"))),
            Err(XferError::Corrupt) => *corrupt += 1,
            Err(_) => continue,
        }
    }
    found.sort_by_key(|d| d.id);
    Ok(found)
}

/// Pings of one expected ID that the broadcast did not find, tried at most this often by
/// [`scan_expecting`].
pub const SCAN_PING_ATTEMPTS: u32 = 12;

/// What [`scan_expecting`] found.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ScanReport {
    /// Every device that answered (the broadcast or a retried ping), sorted by ID.
    pub devices: Vec<DeviceInfo>,
    /// Expected IDs the broadcast missed that answered a retried ping: (ID, pings it took).
    pub recovered: Vec<(u8, u32)>,
    /// Pings to expected IDs that got no reply.
    pub missed: u32,
    /// Replies that arrived corrupt (bad CRC, malformed), broadcast or retried.
    pub corrupt: u32,
}

/// A broadcast ping (twice, merged), then, for every ID of `expect` that did not answer, a
/// unicast ping tried up to [`SCAN_PING_ATTEMPTS`] times; counts the missed and corrupt replies.
pub fn scan_expecting(bus: &mut Link, baud: u32, expect: &[u8]) -> Result<ScanReport, BusError> {
    let mut r = ScanReport::default();
    let mut found = broadcast_scan_counted(bus, baud, &mut r.corrupt)?;
    for d in broadcast_scan_counted(bus, baud, &mut r.corrupt)? {
        if !found.iter().any(|f| f.id == d.id) {
            found.push(d);
        }
    }
    let t = Duration::from_millis(30);
    let mut out = [0u8; 8];
    for &id in expect {
        if found.iter().any(|d| d.id == id) {
            continue;
        }
        for attempt in 1..=SCAN_PING_ATTEMPTS {
            match fsr::transact(bus, id, inst::PING, &[], t, &mut out) {
                Ok((_, 3)) => {
                    found.push(DeviceInfo { id, model: u16::from_le_bytes([out[0], out[1]]), firmware: out[2] });
                    r.recovered.push((id, attempt));
                    break;
                }
                Ok(_) | Err(XferError::Corrupt) => r.corrupt += 1,
                Err(XferError::Timeout | XferError::Motor(_)) => r.missed += 1,
                Err(e) => return Err(lost(e)),
            }
        }
    }
    found.sort_by_key(|d| d.id);
    r.devices = found;
    Ok(r)
}

/// Tries of the ping to the OpenCR before the servos' power is switched on (a lost reply must
/// not leave the servos unpowered).
pub const BOARD_PING_ATTEMPTS: u32 = 6;

/// What [`ensure_servo_power`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ServoPower {
    /// No OpenCR answered at that ID: the servos are powered some other way (or not at all).
    NoBoard,
    /// The board's servo power was already on.
    AlreadyOn,
    /// The board's servo power was off and has been switched on (then 0.1 s waited).
    SwitchedOn,
}

/// If an OpenCR with the OP3 firmware answers at `id`, make sure it powers the servos: write 1 to
/// its register 24 (up to 5 tries, as ROBOTIS' manager does) and wait 0.1 s for them to boot.
/// Servos come up with torque off, so this moves nothing.
pub fn ensure_servo_power(bus: &mut Link, id: u8) -> Result<ServoPower, BusError> {
    let mut out = [0u8; 8];
    let t = Duration::from_millis(30);
    match fsr::transact_retry(bus, id, inst::PING, &[], t, &mut out, BOARD_PING_ATTEMPTS) {
        Ok((_, 3)) if u16::from_le_bytes([out[0], out[1]]) == opencr::MODEL_NUMBER => {}
        Ok(_) | Err(XferError::Timeout | XferError::Corrupt | XferError::Motor(_)) => return Ok(ServoPower::NoBoard),
        Err(e) => return Err(lost(e)),
    }
    let reg = [opencr::addr::DXL_POWER as u8, 0];
    if let Ok((0, 1)) = fsr::transact_retry(bus, id, inst::READ, &[reg[0], reg[1], 1, 0], t, &mut out, 3) {
        if out[0] == 1 {
            return Ok(ServoPower::AlreadyOn);
        }
    }
    for _ in 0..5 {
        if let Ok((0, _)) = fsr::transact(bus, id, inst::WRITE, &[reg[0], reg[1], 1], t, &mut out) {
            std::thread::sleep(Duration::from_millis(100));
            return Ok(ServoPower::SwitchedOn);
        }
    }
    Err(BusError::Timeout { id, detail: "the OpenCR, switching servo power on (register 24)".into() })
}

/// What the OP3's OpenCR shows: its ping answer, the servo power switch and its sensor block
/// (torso frame, SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoardStatus {
    /// ID, model (29696), firmware.
    pub info: DeviceInfo,
    /// Servo power (register 24) on.
    pub servo_power: bool,
    /// Gyro, accelerometer, buttons, voltage.
    pub reading: BoardReading,
}

/// Read the OpenCR at `id` (ping, power register, sensor block); None if no OpenCR answers there.
pub fn read_board(bus: &mut Link, id: u8) -> Result<Option<BoardStatus>, BusError> {
    let mut out = [0u8; 32];
    let t = Duration::from_millis(30);
    let info = match fsr::transact_retry(bus, id, inst::PING, &[], t, &mut out, 2) {
        Ok((_, 3)) => DeviceInfo { id, model: u16::from_le_bytes([out[0], out[1]]), firmware: out[2] },
        Ok(_) | Err(XferError::Timeout | XferError::Corrupt | XferError::Motor(_)) => return Ok(None),
        Err(e) => return Err(lost(e)),
    };
    if info.model != opencr::MODEL_NUMBER {
        return Ok(None);
    }
    let (a, l) =
        (opencr::addr::DXL_POWER.to_le_bytes(), (opencr::addr::ACCEL + 6 - opencr::addr::DXL_POWER).to_le_bytes());
    match fsr::transact_retry(bus, id, inst::READ, &[a[0], a[1], l[0], l[1]], t, &mut out, 3) {
        Ok((0, n)) if n == usize::from(u16::from_le_bytes(l)) => {
            let off = usize::from(opencr::CYCLE_READ_ADDR - opencr::addr::DXL_POWER);
            let reading = opencr::CycleBlock::parse(&out[off..n]).map(|b| b.decode()).unwrap_or_default();
            Ok(Some(BoardStatus { info, servo_power: out[0] == 1, reading }))
        }
        Ok(_) | Err(XferError::Timeout | XferError::Corrupt | XferError::Motor(_)) => Ok(None),
        Err(e) => Err(lost(e)),
    }
}

/// Read `len` bytes at `address` of servo `id` (unsigned little-endian value returned too).
pub fn read_register(bus: &mut Link, id: u8, address: u16, len: u16) -> Result<(Vec<u8>, u8), BusError> {
    let mut params = [0u8; 4];
    params[..2].copy_from_slice(&address.to_le_bytes());
    params[2..].copy_from_slice(&len.to_le_bytes());
    let mut out = vec![0u8; usize::from(len)];
    let t = Duration::from_millis(50);
    match fsr::transact_retry(bus, id, inst::READ, &params, t, &mut out, 3) {
        Ok((e, n)) => {
            out.truncate(n);
            Ok((out, e))
        }
        Err(XferError::Timeout) => {
            Err(BusError::Timeout { id, detail: format!("read of {len} bytes at address {address}") })
        }
        Err(XferError::Motor(e)) => {
            Err(BusError::Config(format!("servo {id} answered status error 0x{e:02x} ({})", status_text(e))))
        }
        Err(e) => Err(lost(e)),
    }
}

/// Write `data` at `address` of servo `id`; returns the reply's error byte.
pub fn write_register(bus: &mut Link, id: u8, address: u16, data: &[u8]) -> Result<u8, BusError> {
    let mut params = Vec::with_capacity(2 + data.len());
    params.extend_from_slice(&address.to_le_bytes());
    params.extend_from_slice(data);
    if id == BROADCAST_ID {
        bus.send(id, inst::WRITE, params.len(), |b| b.copy_from_slice(&params)).map_err(lost)?;
        return Ok(0);
    }
    let mut out = [0u8; 4];
    match fsr::transact_retry(bus, id, inst::WRITE, &params, Duration::from_millis(50), &mut out, 3) {
        Ok((e, _)) => Ok(e),
        Err(XferError::Timeout) => Err(BusError::Timeout { id, detail: format!("write at address {address}") }),
        Err(XferError::Motor(e)) => {
            Err(BusError::Config(format!("servo {id} answered status error 0x{e:02x} ({})", status_text(e))))
        }
        Err(e) => Err(lost(e)),
    }
}

/// Size of the control-table item at `address` (1 if unknown).
pub fn item_size(address: u16) -> u16 {
    ct::item_at(address).map_or(1, |i| u16::from(i.size))
}

/// Text for a status error byte.
pub fn status_text(e: u8) -> &'static str {
    match e & 0x7F {
        0 => "ok",
        1 => "result fail",
        2 => "instruction error",
        3 => "CRC error",
        4 => "data range error",
        5 => "data length error",
        6 => "data limit error",
        7 => "access error",
        _ => "unknown error",
    }
}

/// Torque on or off on every servo (broadcast write of Torque Enable).
pub fn torque_all(bus: &mut Link, on: bool) -> Result<(), BusError> {
    write_register(bus, BROADCAST_ID, addr::TORQUE_ENABLE, &[u8::from(on)]).map(|_| ())
}

/// One joint's present position.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct JointPose {
    /// Joint name.
    pub name: String,
    /// Servo ID.
    pub id: u8,
    /// Joint angle, radians (None if the servo did not answer).
    pub position_rad: Option<f64>,
}

/// Present pose of every configured joint, radians, via single reads (robust, not fast).
pub fn pose(bus: &mut Link, cfg: &RobotConfig) -> Vec<JointPose> {
    cfg.joint
        .iter()
        .map(|j| {
            let position_rad = read_register(bus, j.id, addr::PRESENT_POSITION, 4).ok().and_then(|(d, e)| {
                (d.len() == 4 && e & 0x7F == 0)
                    .then(|| j.joint_from_servo(ct::ticks_to_rad(i32::from_le_bytes([d[0], d[1], d[2], d[3]]))))
            });
            JointPose { name: j.name.clone(), id: j.id, position_rad }
        })
        .collect()
}

/// What `synergait bus run` commands after the start-up ramp.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunTarget {
    /// Hold the pose read at start-up.
    Present,
    /// Ramp to 0 rad on every joint.
    Zero,
}

/// Why [`run_loop`] ended. `Display` gives the text printed after `ended_by` ("Ctrl-C",
/// "time limit", "fault: …"); serialised as `"ctrl_c"`, `"time_limit"` or `{"fault": "…"}`.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EndedBy {
    /// Ctrl-C or SIGTERM (the stop flag was set).
    CtrlC,
    /// The requested number of seconds elapsed.
    TimeLimit,
    /// A bus fault ended the loop; the error's text.
    Fault(String),
}

impl EndedBy {
    /// True if a fault ended the loop (the command then fails).
    pub fn is_fault(&self) -> bool {
        matches!(self, EndedBy::Fault(_))
    }
}

impl std::fmt::Display for EndedBy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EndedBy::CtrlC => f.write_str("Ctrl-C"),
            EndedBy::TimeLimit => f.write_str("time limit"),
            EndedBy::Fault(e) => write!(f, "fault: {e}"),
        }
    }
}

/// Result of [`run_loop`].
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// Control cycles completed.
    pub cycles: u64,
    /// Health at the end.
    pub health: crate::fault::BusHealth,
    /// Why the loop ended.
    pub ended_by: EndedBy,
}

/// Run the real control-loop path: open (budget check), start (scan, configure, torque on, ramp),
/// then cycle at `bus.control_period_s` until `should_stop()` (Ctrl-C), `seconds` elapsed, or a
/// fault; then the configured shutdown. Progress lines go to `log`.
pub fn run_loop(
    cfg: RobotConfig,
    port: &str,
    target: RunTarget,
    seconds: Option<f64>,
    should_stop: &dyn Fn() -> bool,
    log: &mut dyn std::io::Write,
) -> Result<RunSummary, BusError> {
    use crate::bus::{JointCommand, JointState, ServoBus};
    let period = Duration::from_secs_f64(cfg.bus.control_period_s);
    let mut bus = crate::dynamixel::DynamixelBus::open_port(cfg, port)?;
    for w in &bus.open_report().warnings {
        let _ = writeln!(log, "warning: {w}");
    }
    let opened_warnings = bus.open_report().warnings.len();
    let found = bus.start()?;
    let n = bus.joint_names().len();
    let mut out = vec![JointState::default(); n];
    bus.read_states(&mut out)?;
    let targets: Vec<JointCommand> = out
        .iter()
        .map(|s| JointCommand { position: if target == RunTarget::Zero { 0.0 } else { s.position } })
        .collect();
    for w in bus.open_report().warnings.iter().skip(opened_warnings) {
        let _ = writeln!(log, "warning: {w}");
    }
    if let Some(d) = bus.board_info() {
        let _ = writeln!(log, "OpenCR at ID {}: servo power on", d.id);
    }
    if let Some(t) = bus.reply_timing() {
        let _ = write!(log, "measured at start-up:\n{}", t.table());
    }
    let _ = writeln!(
        log,
        "running: {} servos on {port}, {:.1} ms cycle, {:.3} ms wire time; Ctrl-C to stop",
        found.len(),
        period.as_secs_f64() * 1e3,
        bus.open_report().wire_time_s * 1e3
    );
    let _ = log.flush();
    let start = Instant::now();
    let mut next = Instant::now();
    let mut cycles = 0u64;
    let ended_by = loop {
        if should_stop() {
            break EndedBy::CtrlC;
        }
        if seconds.is_some_and(|s| start.elapsed().as_secs_f64() >= s) {
            break EndedBy::TimeLimit;
        }
        if let Err(e) = bus.write_targets(&targets).and_then(|()| bus.read_states(&mut out)) {
            break EndedBy::Fault(e.to_string());
        }
        cycles += 1;
        next += period;
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else {
            next = now;
        }
    };
    let shutdown = bus.shutdown();
    let health = bus.health();
    let _ = writeln!(
        log,
        "stopped after {cycles} cycles ({ended_by}); shutdown: {}",
        match &shutdown {
            Ok(()) => "done".to_string(),
            Err(e) => format!("failed: {e}"),
        }
    );
    Ok(RunSummary { cycles, health, ended_by })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ended_by_prints_and_serialises() {
        assert_eq!(EndedBy::CtrlC.to_string(), "Ctrl-C");
        assert_eq!(EndedBy::TimeLimit.to_string(), "time limit");
        let f = EndedBy::Fault("bus lost: x".into());
        assert_eq!(f.to_string(), "fault: bus lost: x");
        assert!(f.is_fault() && !EndedBy::CtrlC.is_fault() && !EndedBy::TimeLimit.is_fault());
        assert_eq!(serde_json::to_string(&EndedBy::TimeLimit).unwrap(), "\"time_limit\"");
        assert_eq!(serde_json::to_string(&f).unwrap(), "{\"fault\":\"bus lost: x\"}");
    }
}
