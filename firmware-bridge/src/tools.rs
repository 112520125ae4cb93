//! The operations behind `synergait bus …`, for people at a real robot: scan, raw register read
//! and write, torque on/off, and the present pose by joint name.

use std::time::{Duration, Instant};

use crate::bus::{BusError, DeviceInfo};
use crate::config::RobotConfig;
use crate::dynamixel::budget;
use crate::dynamixel::control_table::{self as ct, addr};
use crate::dynamixel::fast_sync_read::{self as fsr, Link, XferError};
use crate::dynamixel::protocol::FrameHead;
use crate::dynamixel::protocol::{inst, BROADCAST_ID};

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
    Link::open(port, baud)
        .map_err(|e| BusError::BusLost(format!("cannot open {port} at {baud} baud: {e}")))
}

/// Serial ports the OS lists (USB-serial adapters and ACM devices), for error hints.
pub fn list_ports() -> Vec<String> {
    serialport::available_ports().map(|v| v.into_iter().map(|p| p.port_name).collect()).unwrap_or_default()
}

/// Broadcast ping; every answering device, sorted by ID.
pub fn broadcast_scan(bus: &mut Link, baud: u32) -> Result<Vec<DeviceInfo>, BusError> {
    bus.send(BROADCAST_ID, inst::PING, 0, |_| ()).map_err(lost)?;
    // Up to 253 replies of 14 bytes, each after its ID's return delay; plus a margin.
    let deadline = Instant::now() + budget::reply_time(3, baud) * 253 + Duration::from_millis(30);
    let mut found: Vec<DeviceInfo> = Vec::new();
    loop {
        match bus.recv(deadline) {
            Ok(FrameHead::Packet { id, instruction: inst::STATUS, len: 4 }) => {
                let p = bus.params();
                if !found.iter().any(|d| d.id == id) {
                    found.push(DeviceInfo { id, model: u16::from_le_bytes([p[1], p[2]]), firmware: p[3] });
                }
            }
            Ok(_) => continue,
            Err(XferError::Timeout) => break,
            Err(XferError::Transport(e)) => return Err(BusError::BusLost(format!("serial port failed: {e}"))),
            Err(_) => continue,
        }
    }
    found.sort_by_key(|d| d.id);
    Ok(found)
}

/// Read `len` bytes at `address` of servo `id` (unsigned little-endian value returned too).
pub fn read_register(bus: &mut Link, id: u8, address: u16, len: u16) -> Result<(Vec<u8>, u8), BusError> {
    let mut params = [0u8; 4];
    params[..2].copy_from_slice(&address.to_le_bytes());
    params[2..].copy_from_slice(&len.to_le_bytes());
    let mut out = vec![0u8; usize::from(len)];
    let t = Duration::from_millis(50);
    match fsr::transact(bus, id, inst::READ, &params, t, &mut out) {
        Ok((e, n)) => {
            out.truncate(n);
            Ok((out, e))
        }
        Err(XferError::Timeout) => Err(BusError::Timeout { id, detail: format!("read of {len} bytes at address {address}") }),
        Err(XferError::Motor(e)) => Err(BusError::Config(format!("servo {id} answered status error 0x{e:02x} ({})", status_text(e)))),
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
    match fsr::transact(bus, id, inst::WRITE, &params, Duration::from_millis(50), &mut out) {
        Ok((e, _)) => Ok(e),
        Err(XferError::Timeout) => Err(BusError::Timeout { id, detail: format!("write at address {address}") }),
        Err(XferError::Motor(e)) => Err(BusError::Config(format!("servo {id} answered status error 0x{e:02x} ({})", status_text(e)))),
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
