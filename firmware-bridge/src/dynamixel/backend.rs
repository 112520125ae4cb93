//! [`DynamixelBus`]: the [`ServoBus`] over Dynamixel Protocol 2.0 servos on a serial port, with
//! the OP3's OpenCR on the same bus when the robot file has an `[opencr]` table.
//!
//! Start-up ([`DynamixelBus::start`]): with a board, ping it, check its model and switch servo
//! power on through it (register 24, `opencr.power_on_attempts` tries, then
//! `opencr.power_on_wait_s`); ping every configured servo ID and check its model number, torque
//! off, write Return Delay Time, Operating Mode, Profile Velocity/Acceleration and Bus Watchdog;
//! read the board's block once; time the cycle's reads over `bus.reply_samples` transfers and set
//! the reply deadlines from them (`bus.reply_deadline = "measured"`, refusing a control rate the
//! measured round trips do not fit); read the present pose, set Goal Position = present pose,
//! torque on. The first targets are then approached by a ramp over `bus.ramp_time_s` (counted in
//! control cycles, so it is deterministic), never a jump ([`crate::supervise::StartupRamp`]).
//!
//! Per cycle: [`ServoBus::write_targets`] sends one Sync Write of Goal Position (a non-finite
//! target refuses the whole write, see the [`ServoBus`] contract);
//! [`ServoBus::read_states`] sends one Fast Sync Read (or Sync Read) of Present Current,
//! Velocity, Position (and Temperature), then one plain Read of the board's 14-byte block
//! (decoded by [`crate::opencr::CycleBlock`] into [`ServoBus::board`]), and evaluates faults
//! (missed replies through [`crate::supervise::ReplyWatch`]; a board silent for
//! `faults.silent_cycles` is a fault like a silent servo); both use preallocated buffers.
//!
//! Why a plain Read for the board: the OpenCR does not answer Fast Sync Read, so its block cannot
//! ride in the servos' combined reply; a Bulk Read of everyone would trade the combined reply for
//! 21 status packets (≈ 240 bytes more per cycle at 21 bytes per servo, 1.2 ms at 2 Mbps), while
//! the extra Read costs 39 bytes (0.195 ms) plus one more turnaround.

use std::time::{Duration, Instant};

use crate::bus::{self, BusError, DeviceInfo, Discover, JointCommand, JointState, ServoBus};
use crate::config::{BudgetPolicy, HardwareErrorPolicy, ReplyDeadline, RobotConfig, SafeState};
use crate::fault::{BusHealth, BusMode, FaultEvent};
use crate::opencr::{self, CycleBlock};
use crate::sensors::{BoardReading, Indicator};
use crate::supervise::{ReplyWatch, Silence, StartupRamp};

use super::budget::{self, BudgetInput, ReadKind, ReplyTiming, RoundTrip};
use super::control_table::{self as ct, addr};
use super::fast_sync_read::{self as fsr, Link, ReadSlot, XferError};
use super::protocol::{inst, status_error, BROADCAST_ID};

/// Tries for transfers outside the control cycle (configuration, fault handling).
const RETRIES: u32 = 3;

/// Tries for a ping (start-up, reboot): a lost reply costs one short timeout, and at start-up a
/// servo that misses half of its replies must still be found (0.5¹² ≈ 2·10⁻⁴ per servo).
pub const PING_ATTEMPTS: u32 = 12;

/// First address of the per-cycle read block (Present Current).
const READ_ADDR: u16 = addr::PRESENT_CURRENT;

/// Warnings found while opening and starting (budget, latency timer, measured round trips,
/// battery) for the caller to print.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OpenReport {
    /// Human-readable warnings.
    pub warnings: Vec<String>,
    /// Wire time per cycle, seconds (servos and board).
    pub wire_time_s: f64,
}

/// Timeout of each transfer timed at start-up (and of the first board read): long enough for a
/// slow responder or a USB adapter's latency timer.
const MEASURE_TIMEOUT_S: f64 = 0.1;
/// Hysteresis of the low-battery flag, V.
const BATTERY_HYSTERESIS_V: f64 = 0.2;

/// The sensor board as the backend keeps it: latest reading, silence, battery watch.
#[derive(Debug)]
struct Board {
    id: u8,
    reading: BoardReading,
    last_good: Option<Instant>,
    missed: u32,
    /// Per-cycle reply deadline (measured), or None: wire time + margin.
    deadline: Option<Duration>,
    low_since: Option<Instant>,
    info: Option<DeviceInfo>,
}

/// The Dynamixel backend.
#[derive(Debug)]
pub struct DynamixelBus {
    cfg: RobotConfig,
    bus: Link,
    names: Vec<String>,
    slots: Vec<ReadSlot>,
    states: Vec<JointState>,
    watch: ReplyWatch,
    present_ticks: Vec<i32>,
    goal_ticks: Vec<i32>,
    ramp: StartupRamp,
    read_len: u16,
    health: BusHealth,
    cycle_time: Duration,
    report: OpenReport,
    board: Option<Board>,
    /// Per-cycle deadline of the servo group read (measured), or None: wire time + margin.
    read_deadline: Option<Duration>,
    timing: Option<ReplyTiming>,
}

fn tx(e: XferError) -> BusError {
    match e {
        XferError::Transport(e) => BusError::BusLost(format!("serial port failed: {e}")),
        other => BusError::Transport(other.to_string()),
    }
}

impl DynamixelBus {
    /// Open the configured port, check the bus budget (refusing or warning per `bus.budget`) and
    /// the USB latency timer. Nothing is written to the servos yet.
    pub fn open(cfg: RobotConfig) -> Result<Self, BusError> {
        let port = cfg.bus.port.clone();
        Self::open_port(cfg, &port)
    }

    /// Like [`Self::open`] but on an explicit port path (e.g. an emulator's pty); messages name
    /// that port, not the config's `bus.port`.
    pub fn open_port(mut cfg: RobotConfig, port: &str) -> Result<Self, BusError> {
        cfg.bus.port = port.to_string();
        let n = cfg.joint.len();
        let read_len: u16 = if cfg.bus.read_temperature { 21 } else { 10 };
        let kind = if cfg.bus.fast_sync_read { ReadKind::FastSync } else { ReadKind::Sync };
        let b = budget::cycle_budget(&BudgetInput {
            baud: cfg.bus.baud,
            servos: n,
            return_delay_s: cfg.bus.return_delay_s,
            read_bytes: usize::from(read_len),
            read: kind,
            board_bytes: if cfg.opencr.present { usize::from(opencr::CYCLE_READ_LEN) } else { 0 },
        });
        let mut report = OpenReport { wire_time_s: b.wire_time_s, ..Default::default() };
        let allowed = cfg.bus.control_period_s * cfg.bus.max_utilisation;
        if b.wire_time_s > allowed {
            let msg = format!(
                "{}: {} servos{} at {} baud need {:.3} ms of wire time per cycle, more than {:.0} % of the {:.3} ms control period \
                 (fields bus.baud, bus.control_period_s, bus.return_delay_s, bus.read_temperature, bus.max_utilisation)",
                cfg.source.display(),
                n,
                if cfg.opencr.present { " and the OpenCR" } else { "" },
                cfg.bus.baud,
                b.wire_time_s * 1e3,
                cfg.bus.max_utilisation * 100.0,
                cfg.bus.control_period_s * 1e3
            );
            match cfg.bus.budget {
                BudgetPolicy::Refuse => return Err(BusError::Budget(msg)),
                BudgetPolicy::Warn => report.warnings.push(msg),
            }
        }
        if let Some(ms) = budget::usb_latency_timer_ms(port) {
            if ms >= 16 {
                report.warnings.push(format!(
                    "USB-serial latency timer of {port} is {ms} ms: every read waits up to {ms} ms. \
                     Set it to 1: echo 1 | sudo tee /sys/bus/usb-serial/devices/$(basename $(readlink -f {port}))/latency_timer"
                ));
            }
        }
        let bus = Link::open(port, cfg.bus.baud)
            .map_err(|e| BusError::NotOpened(format!("cannot open {port} at {} baud: {e}", cfg.bus.baud)))?;
        let names = cfg.joint.iter().map(|j| j.name.clone()).collect();
        let slots = cfg.joint.iter().map(|j| ReadSlot::new(j.id)).collect();
        let nan = JointState { temperature_c: f64::NAN, effort_is_current: true, ..Default::default() };
        let health = BusHealth { fast_sync_read: cfg.bus.fast_sync_read, ..Default::default() };
        let cycle_time = Duration::from_secs_f64(b.wire_time_s);
        let board = cfg.opencr.present.then(|| Board {
            id: cfg.opencr.id,
            reading: BoardReading { age_s: f64::INFINITY, ..Default::default() },
            last_good: None,
            missed: 0,
            deadline: None,
            low_since: None,
            info: None,
        });
        Ok(Self {
            bus,
            names,
            slots,
            states: vec![nan; n],
            watch: ReplyWatch::new(n, cfg.faults.silent_cycles),
            present_ticks: vec![ct::CENTER_TICK; n],
            goal_ticks: vec![ct::CENTER_TICK; n],
            ramp: StartupRamp::new(n),
            read_len,
            health,
            cycle_time,
            report,
            board,
            read_deadline: None,
            timing: None,
            cfg,
        })
    }

    /// What start-up measured of the cycle's reads and the deadlines it set (None before
    /// [`Self::start`] or with `bus.reply_deadline = "fixed"`).
    pub fn reply_timing(&self) -> Option<&ReplyTiming> {
        self.timing.as_ref()
    }

    /// The sensor board found at start-up (ID, model 29696, firmware), if the robot has one.
    pub fn board_info(&self) -> Option<DeviceInfo> {
        self.board.as_ref().and_then(|b| b.info)
    }

    /// Warnings and wire time found by [`Self::open`].
    pub fn open_report(&self) -> &OpenReport {
        &self.report
    }

    /// The config this bus was opened with.
    pub fn config(&self) -> &RobotConfig {
        &self.cfg
    }

    /// Reply timeout for single transfers outside the control cycle (start-up, fault handling):
    /// wire time plus the larger of the configured margin and 20 ms.
    fn timeout(&self, params: usize) -> Duration {
        budget::reply_time(params, self.cfg.bus.baud) + Duration::from_secs_f64(self.cfg.bus.reply_margin_s.max(0.02))
    }

    /// Per-cycle deadline of the servo group read: measured at start-up, else wire time + margin.
    fn group_timeout(&self) -> Duration {
        if let Some(d) = self.read_deadline {
            return d;
        }
        let n = self.slots.len();
        let bytes = n * (usize::from(self.read_len) + 11);
        budget::reply_time(bytes, self.cfg.bus.baud)
            + Duration::from_secs_f64(self.cfg.bus.reply_margin_s.max(0.001) + n as f64 * self.cfg.bus.return_delay_s)
    }

    /// Per-cycle deadline of the board read: measured at start-up, else wire time + margin.
    fn board_timeout(&self) -> Duration {
        match self.board.as_ref().and_then(|b| b.deadline) {
            Some(d) => d,
            None => {
                budget::reply_time(usize::from(opencr::CYCLE_READ_LEN), self.cfg.bus.baud)
                    + Duration::from_secs_f64(self.cfg.bus.reply_margin_s.max(0.001))
            }
        }
    }

    /// Wire time of the servo group read (instruction, replies, return delays), seconds.
    fn group_wire_s(&self) -> f64 {
        let kind = if self.health.fast_sync_read { ReadKind::FastSync } else { ReadKind::Sync };
        let n = self.slots.len();
        let delays = if self.health.fast_sync_read { 1.0 } else { n as f64 };
        budget::group_read_bytes(n, usize::from(self.read_len), kind) as f64 * 10.0
            / f64::from(self.cfg.bus.baud.max(1))
            + delays * self.cfg.bus.return_delay_s
    }

    /// "servo 7" or "the OpenCR (ID 200)", for messages.
    fn device(&self, id: u8) -> String {
        if self.board.as_ref().is_some_and(|b| b.id == id) {
            format!("the OpenCR (ID {id})")
        } else {
            format!("servo {id}")
        }
    }

    /// Write `data` at `address` of servo `id`, waiting for its acknowledgement.
    pub fn write_register(&mut self, id: u8, address: u16, data: &[u8]) -> Result<(), BusError> {
        let mut params = [0u8; 66];
        let n = data.len().min(64);
        params[..2].copy_from_slice(&address.to_le_bytes());
        params[2..2 + n].copy_from_slice(&data[..n]);
        if id == BROADCAST_ID {
            return self.bus.send(id, inst::WRITE, 2 + n, |b| b.copy_from_slice(&params[..2 + n])).map_err(tx);
        }
        let t = self.timeout(0);
        let mut out = [0u8; 8];
        match fsr::transact_retry(&mut self.bus, id, inst::WRITE, &params[..2 + n], t, &mut out, RETRIES) {
            Ok((e, _)) if e & 0x7F == 0 => Ok(()),
            Ok((e, _)) | Err(XferError::Motor(e)) => Err(BusError::Config(format!(
                "{} refused a write of {n} bytes at address {address}: status error 0x{e:02x}",
                self.device(id)
            ))),
            Err(XferError::Timeout) => Err(BusError::Timeout { id, detail: format!("write at address {address}") }),
            Err(e) => Err(tx(e)),
        }
    }

    /// Read `len` bytes at `address` of servo `id` into `out`; returns the bytes read.
    pub fn read_register(&mut self, id: u8, address: u16, len: u16, out: &mut [u8]) -> Result<usize, BusError> {
        let mut params = [0u8; 4];
        params[..2].copy_from_slice(&address.to_le_bytes());
        params[2..].copy_from_slice(&len.to_le_bytes());
        let t = self.timeout(usize::from(len));
        match fsr::transact_retry(&mut self.bus, id, inst::READ, &params, t, out, RETRIES) {
            Ok((e, n)) if e & 0x7F == 0 => Ok(n),
            Ok((e, _)) | Err(XferError::Motor(e)) => Err(BusError::Config(format!(
                "{} refused a read of {len} bytes at address {address}: status error 0x{e:02x}",
                self.device(id)
            ))),
            Err(XferError::Timeout) => Err(BusError::Timeout { id, detail: format!("read at address {address}") }),
            Err(e) => Err(tx(e)),
        }
    }

    /// Ping one servo (up to [`PING_ATTEMPTS`] tries): (model, firmware), or None if it does not
    /// answer.
    pub fn ping(&mut self, id: u8) -> Result<Option<DeviceInfo>, BusError> {
        let t = self.timeout(3);
        let mut out = [0u8; 8];
        match fsr::transact_retry(&mut self.bus, id, inst::PING, &[], t, &mut out, PING_ATTEMPTS) {
            Ok((_, n)) if n >= 3 => {
                Ok(Some(DeviceInfo { id, model: u16::from_le_bytes([out[0], out[1]]), firmware: out[2] }))
            }
            Ok(_) | Err(XferError::Corrupt) | Err(XferError::Motor(_)) => Ok(None),
            Err(XferError::Timeout) => Ok(None),
            Err(e) => Err(tx(e)),
        }
    }

    fn joint_label(&self, i: usize) -> String {
        format!("servo {} ('{}', {})", self.cfg.joint[i].id, self.cfg.joint[i].name, self.cfg.source.display())
    }

    /// Ping every configured servo and check its model number against the config.
    pub fn check_servos(&mut self) -> Result<Vec<DeviceInfo>, BusError> {
        let mut found = Vec::with_capacity(self.cfg.joint.len());
        for i in 0..self.cfg.joint.len() {
            let id = self.cfg.joint[i].id;
            let want = self.cfg.joint[i].model.model_number();
            match self.ping(id)? {
                None => {
                    let hint = if self.cfg.opencr.present {
                        ""
                    } else {
                        "; if the servos get their power through an OpenCR (as on the OP3), add an [opencr] table"
                    };
                    return Err(BusError::Config(format!(
                        "{} does not answer a ping (field joint[{i}].id){hint}",
                        self.joint_label(i)
                    )));
                }
                Some(d) if d.model != want => {
                    return Err(BusError::Config(format!(
                        "{} reports model {} but the config says {:?} ({want}) (field joint[{i}].model)",
                        self.joint_label(i),
                        d.model,
                        self.cfg.joint[i].model
                    )))
                }
                Some(d) => found.push(d),
            }
        }
        Ok(found)
    }

    /// Write the configured EEPROM/RAM settings to servo `i` (torque must be off).
    fn configure_one(&mut self, i: usize) -> Result<(), BusError> {
        let id = self.cfg.joint[i].id;
        let b = self.cfg.bus.clone();
        let rdt = (b.return_delay_s / ct::RETURN_DELAY_UNIT_S).round().clamp(0.0, 254.0) as u8;
        self.write_register(id, addr::TORQUE_ENABLE, &[0])?;
        self.write_register(id, addr::RETURN_DELAY_TIME, &[rdt])?;
        self.write_register(id, addr::OPERATING_MODE, &[b.operating_mode])?;
        self.write_register(id, addr::PROFILE_ACCELERATION, &b.profile_acceleration.to_le_bytes())?;
        self.write_register(id, addr::PROFILE_VELOCITY, &b.profile_velocity.to_le_bytes())?;
        // Writing 0 first clears a tripped watchdog (which reads back as 0xFF).
        let wd = (b.bus_watchdog_s / ct::WATCHDOG_UNIT_S).round().clamp(0.0, 127.0) as u8;
        self.write_register(id, addr::BUS_WATCHDOG, &[0])?;
        if wd > 0 {
            self.write_register(id, addr::BUS_WATCHDOG, &[wd])?;
        }
        Ok(())
    }

    /// With a board: ping it, check its model, switch servo power on through it (retried up to
    /// `opencr.power_on_attempts` times), then wait `opencr.power_on_wait_s` if it was off.
    /// Without a board: nothing. Errors name the robot file and the `[opencr]` table.
    pub fn power_servos(&mut self) -> Result<(), BusError> {
        let Some(id) = self.board.as_ref().map(|b| b.id) else { return Ok(()) };
        let oc = self.cfg.opencr.clone();
        let file = self.cfg.source.display().to_string();
        let info = match self.ping(id)? {
            None => {
                return Err(BusError::Config(format!(
                    "{file}: no OpenCR answered a ping at ID {id} (table [opencr], field opencr.id): the OP3's servos \
                     get their power through it. Check that the board is switched on and on this bus, or set \
                     `present = false` in [opencr] for a robot whose servos are powered otherwise"
                )))
            }
            Some(d) if d.model != opencr::MODEL_NUMBER => {
                return Err(BusError::Config(format!(
                    "{file}: the device at ID {id} reports model {}, not the OpenCR's OP3 firmware ({}) \
                     (table [opencr], field opencr.id)",
                    d.model,
                    opencr::MODEL_NUMBER
                )))
            }
            Some(d) => d,
        };
        if let Some(b) = &mut self.board {
            b.info = Some(info);
        }
        let mut reg = [0u8; 4];
        let on = matches!(self.read_register(id, opencr::addr::DXL_POWER, 1, &mut reg), Ok(1) if reg[0] == 1);
        if on {
            return Ok(());
        }
        let t = self.timeout(0);
        let mut ack = [0u8; 4];
        let params = [opencr::addr::DXL_POWER as u8, 0, 1];
        let mut done = false;
        for _ in 0..oc.power_on_attempts.max(1) {
            match fsr::transact(&mut self.bus, id, inst::WRITE, &params, t, &mut ack) {
                Ok((0, _)) => {
                    done = true;
                    break;
                }
                Ok(_) | Err(XferError::Timeout | XferError::Corrupt | XferError::Motor(_)) => {}
                Err(e) => return Err(tx(e)),
            }
        }
        if !done {
            return Err(BusError::Config(format!(
                "{file}: the OpenCR at ID {id} did not acknowledge switching servo power on (register 24) in {} \
                 attempts (table [opencr], field opencr.power_on_attempts)",
                oc.power_on_attempts
            )));
        }
        std::thread::sleep(Duration::from_secs_f64(oc.power_on_wait_s));
        Ok(())
    }

    /// One group read with `timeout`; true if any servo answered.
    fn probe_group(&mut self, timeout: Duration) -> Result<bool, BusError> {
        let r = if self.health.fast_sync_read {
            fsr::fast_sync_read(&mut self.bus, READ_ADDR, self.read_len, &mut self.slots, timeout)
        } else {
            fsr::sync_read(&mut self.bus, READ_ADDR, self.read_len, &mut self.slots, timeout)
        };
        r.map(|s| s.answered > 0).map_err(tx)
    }

    /// Time the cycle's reads over `bus.reply_samples` transfers, set the per-cycle deadlines
    /// from them and check that a typical cycle fits the control period (`bus.budget` decides
    /// between refusing and warning). With `bus.reply_deadline = "fixed"` nothing is measured.
    fn measure_replies(&mut self) -> Result<(), BusError> {
        self.read_deadline = None;
        self.timing = None;
        if let Some(b) = &mut self.board {
            b.deadline = None;
        }
        if self.cfg.bus.reply_deadline == ReplyDeadline::Fixed {
            return Ok(());
        }
        let n = self.cfg.bus.reply_samples as usize;
        let t = Duration::from_secs_f64(MEASURE_TIMEOUT_S);
        let mut servo = Vec::with_capacity(n);
        let mut board = Vec::with_capacity(n);
        for _ in 0..n {
            let t0 = Instant::now();
            self.probe_group(t)?;
            servo.push(t0.elapsed().as_secs_f64());
            if self.board.is_some() {
                let t0 = Instant::now();
                self.board_transfer(t)?;
                board.push(t0.elapsed().as_secs_f64());
            }
        }
        let (margin, baud) = (self.cfg.bus.reply_margin_s, self.cfg.bus.baud);
        let servos = RoundTrip::from_samples(&mut servo, self.group_wire_s(), margin);
        let board_wire = budget::read_bytes(usize::from(opencr::CYCLE_READ_LEN)) as f64 * 10.0 / f64::from(baud.max(1));
        let board = self.board.is_some().then(|| RoundTrip::from_samples(&mut board, board_wire, margin));
        let timing = ReplyTiming {
            samples: n,
            servos,
            board,
            write_wire_s: budget::sync_write_bytes(self.slots.len()) as f64 * 10.0 / f64::from(baud.max(1)),
            period_s: self.cfg.bus.control_period_s,
        };
        let allowed = self.cfg.bus.control_period_s * self.cfg.bus.max_utilisation;
        if timing.cycle_p90_s() > allowed {
            let latency = match budget::usb_latency_timer_ms(&self.cfg.bus.port) {
                Some(ms) => format!("; the USB-serial latency timer of {} is {ms} ms (set it to 1)", self.cfg.bus.port),
                None => "; on a USB-serial adapter (U2D2, FTDI) set its latency timer to 1 ms".to_string(),
            };
            let msg = format!(
                "{}: the measured round trips do not fit the control period: {}; a typical cycle (goal Sync Write \
                 {:.3} ms + the reads' 90th percentiles) takes {:.3} ms, more than {:.0} % of the {:.3} ms control \
                 period (fields bus.control_period_s, bus.max_utilisation, bus.baud, bus.reply_deadline){latency}",
                self.cfg.source.display(),
                timing.summary(),
                timing.write_wire_s * 1e3,
                timing.cycle_p90_s() * 1e3,
                self.cfg.bus.max_utilisation * 100.0,
                self.cfg.bus.control_period_s * 1e3
            );
            match self.cfg.bus.budget {
                BudgetPolicy::Refuse => return Err(BusError::Budget(msg)),
                BudgetPolicy::Warn => self.report.warnings.push(msg),
            }
        }
        self.read_deadline = Some(Duration::from_secs_f64(servos.deadline_s));
        if let (Some(b), Some(r)) = (&mut self.board, board) {
            b.deadline = Some(Duration::from_secs_f64(r.deadline_s));
        }
        self.timing = Some(timing);
        Ok(())
    }

    /// Power on (with a board), scan, check models, configure, read the board, measure the reply
    /// deadlines, read the present pose, hold it with torque on, and arm the start-up ramp.
    /// Afterwards targets may be written.
    pub fn start(&mut self) -> Result<Vec<DeviceInfo>, BusError> {
        self.power_servos()?;
        let found = self.check_servos()?;
        for i in 0..self.cfg.joint.len() {
            self.configure_one(i)?;
        }
        if let Some(id) = self.board.as_ref().map(|b| b.id) {
            if !self.board_transfer(Duration::from_secs_f64(MEASURE_TIMEOUT_S))? {
                return Err(BusError::Config(format!(
                    "{}: the OpenCR at ID {id} answered a ping but not the read of its sensor block \
                     ({} bytes at address {}) (table [opencr])",
                    self.cfg.source.display(),
                    opencr::CYCLE_READ_LEN,
                    opencr::CYCLE_READ_ADDR
                )));
            }
            self.check_battery_at_start();
        }
        // Fall back from Fast Sync Read to Sync Read if nobody answers it.
        let t = Duration::from_secs_f64(MEASURE_TIMEOUT_S);
        if self.health.fast_sync_read && !self.probe_group(t)? {
            self.health.fast_sync_read = false;
        }
        self.measure_replies()?;
        // Read the present pose with the per-cycle deadline.
        let mut out = self.states.clone();
        self.read_group()?;
        self.absorb(&mut out);
        if let Some(i) = self.slots.iter().position(|s| !s.seen) {
            return Err(BusError::Timeout {
                id: self.slots[i].id,
                detail: "reading the present pose at start-up".into(),
            });
        }
        // A servo that already has a hardware error cannot be torqued on: say so before starting.
        for i in 0..self.slots.len() {
            if self.slots[i].error & status_error::ALERT != 0 {
                let id = self.slots[i].id;
                let mut b = [0u8; 4];
                self.read_register(id, addr::HARDWARE_ERROR_STATUS, 1, &mut b)?;
                return Err(BusError::Hardware { id, flags: b[0], codes: &ct::hw_error::CODES });
            }
        }
        // Goal = present, then torque on: nothing moves.
        self.goal_ticks.copy_from_slice(&self.present_ticks);
        self.send_goals()?;
        self.set_torque_raw(true)?;
        self.arm_ramp_from_states();
        self.health.mode = BusMode::Ramping;
        Ok(found)
    }

    /// Arm the start-up ramp from the last read joint positions.
    fn arm_ramp_from_states(&mut self) {
        let (t, p) = (self.cfg.bus.ramp_time_s, self.cfg.bus.control_period_s);
        self.ramp.arm(self.states.iter().map(|s| s.position), t, p);
    }

    fn set_torque_raw(&mut self, on: bool) -> Result<(), BusError> {
        let n = self.slots.len();
        let v = u8::from(on);
        let slots = &self.slots;
        self.bus
            .send(BROADCAST_ID, inst::SYNC_WRITE, 4 + 2 * n, |b| {
                b[0..2].copy_from_slice(&addr::TORQUE_ENABLE.to_le_bytes());
                b[2..4].copy_from_slice(&1u16.to_le_bytes());
                for (k, s) in slots.iter().enumerate() {
                    b[4 + 2 * k] = s.id;
                    b[5 + 2 * k] = v;
                }
            })
            .map_err(tx)
    }

    fn send_goals(&mut self) -> Result<(), BusError> {
        let n = self.slots.len();
        let slots = &self.slots;
        let goals = &self.goal_ticks;
        self.bus
            .send(BROADCAST_ID, inst::SYNC_WRITE, 4 + 5 * n, |b| {
                b[0..2].copy_from_slice(&addr::GOAL_POSITION.to_le_bytes());
                b[2..4].copy_from_slice(&4u16.to_le_bytes());
                for (k, s) in slots.iter().enumerate() {
                    let o = 4 + 5 * k;
                    b[o] = s.id;
                    b[o + 1..o + 5].copy_from_slice(&goals[k].to_le_bytes());
                }
            })
            .map_err(tx)
    }

    fn read_group(&mut self) -> Result<fsr::GroupReadSummary, BusError> {
        let t = self.group_timeout();
        let r = if self.health.fast_sync_read {
            fsr::fast_sync_read(&mut self.bus, READ_ADDR, self.read_len, &mut self.slots, t)
        } else {
            fsr::sync_read(&mut self.bus, READ_ADDR, self.read_len, &mut self.slots, t)
        };
        match r {
            Ok(s) => {
                self.health.crc_errors += u64::from(s.corrupt);
                Ok(s)
            }
            Err(e) => Err(tx(e)),
        }
    }

    /// One Read of the board's cycle block with `timeout`: on an answer the reading is decoded
    /// (torso frame, SI units) and the board's silence count reset; else the miss is counted.
    /// Returns whether it answered; only a failed port is an error. Allocation-free.
    fn board_transfer(&mut self, timeout: Duration) -> Result<bool, BusError> {
        let Some(b) = &mut self.board else { return Ok(false) };
        let a = opencr::CYCLE_READ_ADDR.to_le_bytes();
        let l = opencr::CYCLE_READ_LEN.to_le_bytes();
        let params = [a[0], a[1], l[0], l[1]];
        let mut buf = [0u8; 32];
        let answered = match fsr::transact(&mut self.bus, b.id, inst::READ, &params, timeout, &mut buf) {
            Ok((0, n)) => match CycleBlock::parse(&buf[..n]) {
                Some(block) => {
                    let now = Instant::now();
                    b.reading = block.decode();
                    b.last_good = Some(now);
                    b.missed = 0;
                    true
                }
                None => false,
            },
            Err(XferError::Corrupt) => {
                self.health.crc_errors += 1;
                false
            }
            Ok(_) | Err(XferError::Timeout | XferError::Motor(_)) => false,
            Err(e) => return Err(tx(e)),
        };
        if !answered {
            b.missed = b.missed.saturating_add(1);
            self.health.board_missed += 1;
        }
        Ok(answered)
    }

    /// The board's part of a cycle: read its block, age the reading, watch the battery.
    fn read_board_cycle(&mut self) -> Result<(), BusError> {
        if self.board.is_none() {
            return Ok(());
        }
        let t = self.board_timeout();
        let answered = self.board_transfer(t)?;
        let now = Instant::now();
        self.age_board(now);
        if answered {
            self.watch_battery(now);
        }
        Ok(())
    }

    fn age_board(&mut self, now: Instant) {
        if let Some(b) = &mut self.board {
            b.reading.age_s = b.last_good.map_or(f64::INFINITY, |t| now.duration_since(t).as_secs_f64());
        }
    }

    /// Battery low once the voltage has stayed below `opencr.low_voltage_v` for
    /// `opencr.low_voltage_s`; clear again 0.2 V above. A reading below a fifth of the level is
    /// no battery at all (a board fed over USB) and is ignored, as the board's firmware does.
    fn watch_battery(&mut self, now: Instant) {
        let (level, hold) = (self.cfg.opencr.low_voltage_v, self.cfg.opencr.low_voltage_s);
        let Some(b) = &mut self.board else { return };
        let v = b.reading.voltage_v;
        if v < 0.2 * level {
            return;
        }
        if v < level {
            let since = *b.low_since.get_or_insert(now);
            if now.duration_since(since).as_secs_f64() >= hold {
                self.health.battery_low = true;
            }
        } else if v >= level + BATTERY_HYSTERESIS_V {
            b.low_since = None;
            self.health.battery_low = false;
        }
    }

    fn check_battery_at_start(&mut self) {
        let level = self.cfg.opencr.low_voltage_v;
        let Some(b) = &self.board else { return };
        let v = b.reading.voltage_v;
        if v >= 0.2 * level && v < level {
            self.report.warnings.push(format!(
                "the OpenCR reports a supply of {v:.1} V, below the warning level of {level:.1} V \
                 (field opencr.low_voltage_v in {}): charge or change the battery",
                self.cfg.source.display()
            ));
        }
    }

    /// Decode the slots into `self.states` (answered servos) and ages into `out`.
    fn absorb(&mut self, out: &mut [JointState]) {
        let now = Instant::now();
        for (i, s) in self.slots.iter().enumerate() {
            if s.seen {
                let j = &self.cfg.joint[i];
                let st = &mut self.states[i];
                self.present_ticks[i] = decode_state(j, &s.data, self.read_len, st);
                if s.error & status_error::ALERT == 0 {
                    st.hardware_error = 0;
                }
            }
            if self.watch.record(i, s.seen, now) {
                self.health.missed_replies += 1;
            }
        }
        for (i, o) in out.iter_mut().enumerate().take(self.states.len()) {
            *o = self.states[i];
            o.age_s = self.watch.age_s(i, now);
        }
    }

    /// Put the robot in `state` now (best effort on a failing bus).
    fn enter(&mut self, state: SafeState) -> Result<BusMode, BusError> {
        match state {
            SafeState::Hold => {
                self.goal_ticks.copy_from_slice(&self.present_ticks);
                self.send_goals()?;
                self.health.mode = BusMode::Holding;
            }
            SafeState::TorqueOff => {
                self.set_torque_raw(false)?;
                self.health.mode = BusMode::TorqueOff;
            }
        }
        Ok(self.health.mode)
    }

    fn fault(&mut self, event: FaultEvent, state: SafeState) -> BusError {
        self.health.last_fault = Some(event);
        match self.enter(state) {
            Ok(mode) => BusError::Fault { event, mode },
            Err(e) => {
                self.health.mode = BusMode::Failed;
                BusError::BusLost(format!("{event}; entering the safe state failed too: {e}"))
            }
        }
    }

    fn bus_lost(&mut self, why: String) -> BusError {
        self.health.last_fault = Some(FaultEvent::BusLost);
        let state = self.cfg.faults.safe_state;
        let extra = match self.enter(state) {
            Ok(_) => "safe state sent".to_string(),
            Err(_) => "the safe state could not be sent (servos with a bus watchdog stop by themselves)".to_string(),
        };
        self.health.mode = BusMode::Failed;
        BusError::BusLost(format!("{why} ({} on {}); {extra}", self.cfg.source.display(), self.cfg.bus.port))
    }

    /// Handle a servo whose alert bit is set; returns the error to report (None if recovered).
    fn handle_alert(&mut self, i: usize) -> Option<BusError> {
        let id = self.cfg.joint[i].id;
        self.health.alerts += 1;
        let mut buf = [0u8; 4];
        let flags = match self.read_register(id, addr::HARDWARE_ERROR_STATUS, 1, &mut buf) {
            Ok(_) => buf[0],
            Err(BusError::BusLost(w)) => return Some(self.bus_lost(w)),
            Err(_) => 0xFF,
        };
        self.states[i].hardware_error = flags;
        let event = FaultEvent::Hardware { joint: i, id, flags, codes: &ct::hw_error::CODES };
        match self.cfg.faults.hardware_error {
            HardwareErrorPolicy::TorqueOff => Some(self.fault(event, SafeState::TorqueOff)),
            HardwareErrorPolicy::Hold => Some(self.fault(event, SafeState::Hold)),
            HardwareErrorPolicy::RebootAndResume => {
                self.health.last_fault = Some(event);
                // Everyone else holds while the servo reboots.
                self.goal_ticks.copy_from_slice(&self.present_ticks);
                if let Err(e) = self.send_goals() {
                    return Some(e);
                }
                match self.reboot_and_resume(i) {
                    Ok(()) => None,
                    Err(_) => Some(self.fault(event, self.cfg.faults.safe_state)),
                }
            }
        }
    }

    fn reboot_and_resume(&mut self, i: usize) -> Result<(), BusError> {
        let id = self.cfg.joint[i].id;
        let t = self.timeout(0);
        let mut out = [0u8; 4];
        // A lost acknowledgement is fine: the ping loop below finds out whether it rebooted.
        match fsr::transact(&mut self.bus, id, inst::REBOOT, &[], t, &mut out) {
            Ok(_) | Err(XferError::Timeout | XferError::Corrupt) => {}
            Err(e) => return Err(tx(e)),
        }
        self.health.reboots += 1;
        let deadline = Instant::now() + Duration::from_millis(1500);
        while self.ping(id)?.is_none() {
            if Instant::now() > deadline {
                return Err(BusError::Timeout { id, detail: "coming back after a reboot".into() });
            }
        }
        self.configure_one(i)?;
        let mut b = [0u8; 4];
        self.read_register(id, addr::PRESENT_POSITION, 4, &mut b)?;
        self.present_ticks[i] = i32::from_le_bytes(b);
        self.goal_ticks[i] = self.present_ticks[i];
        self.write_register(id, addr::GOAL_POSITION, &b)?;
        self.write_register(id, addr::TORQUE_ENABLE, &[1])?;
        self.states[i].hardware_error = 0;
        // Ramp every joint from where it is now back to the commanded targets.
        let from =
            self.cfg.joint.iter().zip(&self.present_ticks).map(|(j, &t)| j.joint_from_servo(ct::ticks_to_rad(t)));
        self.ramp.arm(from, self.cfg.bus.ramp_time_s, self.cfg.bus.control_period_s);
        self.health.mode = BusMode::Ramping;
        Ok(())
    }

    /// Run the configured shutdown (`faults.shutdown`: torque off or hold). Best effort.
    pub fn shutdown(&mut self) -> Result<(), BusError> {
        if matches!(self.health.mode, BusMode::Failed | BusMode::Idle) {
            return Ok(());
        }
        let s = self.cfg.faults.shutdown;
        self.enter(s)?;
        Ok(())
    }

    /// Leave a safe state. From Holding (torque still on): re-read the pose, hold it, and ramp to
    /// the next targets, without ever switching torque off. From TorqueOff or Idle: the full
    /// [`Self::start`]. A failed bus must be reopened.
    pub fn resume(&mut self) -> Result<(), BusError> {
        match self.health.mode {
            BusMode::Failed => Err(BusError::BusLost("cannot resume a failed bus; reopen it".into())),
            BusMode::Running | BusMode::Ramping => Ok(()),
            BusMode::Holding => {
                let mut out = self.states.clone();
                self.read_group()?;
                self.absorb(&mut out);
                if let Some(i) = self.slots.iter().position(|s| !s.seen || s.error & status_error::ALERT != 0) {
                    return Err(BusError::Timeout {
                        id: self.slots[i].id,
                        detail: "resuming from hold (missing or in error)".into(),
                    });
                }
                if let Some(id) = self.board.as_ref().map(|b| b.id) {
                    let t = self.board_timeout();
                    if !self.board_transfer(t)? {
                        return Err(BusError::Timeout { id, detail: "the OpenCR, resuming from hold".into() });
                    }
                }
                self.goal_ticks.copy_from_slice(&self.present_ticks);
                self.send_goals()?;
                self.arm_ramp_from_states();
                self.health.mode = BusMode::Ramping;
                Ok(())
            }
            BusMode::Idle | BusMode::TorqueOff => self.start().map(|_| ()),
        }
    }

    /// Goal Position ticks sent in the latest Sync Write (for tests and diagnostics).
    pub fn goal_ticks(&self) -> &[i32] {
        &self.goal_ticks
    }
}

/// Decode one servo's read block (Present Current at offset 0, Velocity at 2, Position at 6,
/// Temperature at 20 if `read_len` ≥ 21) into joint units; returns the raw position in ticks.
pub fn decode_state(
    j: &crate::config::JointConfig,
    d: &[u8; fsr::MAX_BLOCK],
    read_len: u16,
    st: &mut JointState,
) -> i32 {
    let cur = i16::from_le_bytes([d[0], d[1]]);
    let vel = i32::from_le_bytes([d[2], d[3], d[4], d[5]]);
    let pos = i32::from_le_bytes([d[6], d[7], d[8], d[9]]);
    st.position = j.joint_from_servo(ct::ticks_to_rad(pos));
    st.velocity = j.direction * f64::from(vel) * ct::RAD_S_PER_VELOCITY_UNIT;
    st.effort = j.direction * f64::from(cur) * ct::AMPERE_PER_CURRENT_UNIT;
    st.effort_is_current = true;
    st.temperature_c = if read_len >= 21 { f64::from(d[20]) } else { f64::NAN };
    pos
}

impl ServoBus for DynamixelBus {
    fn joint_names(&self) -> &[String] {
        &self.names
    }

    fn set_torque(&mut self, enabled: bool) -> Result<(), BusError> {
        if enabled && self.health.mode != BusMode::Ramping && self.health.mode != BusMode::Running {
            // Torque on only through start(): it holds the present pose and ramps.
            return self.start().map(|_| ());
        }
        if !enabled {
            self.set_torque_raw(false)?;
            self.health.mode = BusMode::TorqueOff;
        }
        Ok(())
    }

    fn write_targets(&mut self, targets: &[JointCommand]) -> Result<(), BusError> {
        bus::check_len(self.names.len(), targets.len())?;
        match self.health.mode {
            BusMode::Running | BusMode::Ramping => {}
            BusMode::Idle => return Err(BusError::Config("call start() before writing targets".into())),
            BusMode::Failed => return Err(BusError::BusLost("the bus failed earlier; reopen it".into())),
            mode @ (BusMode::Holding | BusMode::TorqueOff) => {
                let event = self.health.last_fault.unwrap_or(FaultEvent::BusLost);
                return Err(BusError::Fault { event, mode });
            }
        }
        bus::check_finite(&self.names, targets)?;
        let ramping = self.health.mode == BusMode::Ramping;
        let s = if ramping { self.ramp.fraction() } else { 1.0 };
        for (i, t) in targets.iter().enumerate() {
            let j = &self.cfg.joint[i];
            let target = t.position.clamp(j.min, j.max);
            let q = if ramping { self.ramp.blend(i, target, s) } else { target };
            self.goal_ticks[i] = ct::rad_to_ticks(j.servo_from_joint(q));
        }
        if ramping && self.ramp.advance() {
            self.health.mode = BusMode::Running;
        }
        match self.send_goals() {
            Ok(()) => Ok(()),
            Err(BusError::BusLost(w)) => Err(self.bus_lost(w)),
            Err(e) => Err(e),
        }
    }

    fn read_states(&mut self, out: &mut [JointState]) -> Result<(), BusError> {
        bus::check_len(self.names.len(), out.len())?;
        if self.health.mode == BusMode::Failed {
            self.absorb_none(out);
            return Err(BusError::BusLost("the bus failed earlier; reopen it".into()));
        }
        match self.read_group().and_then(|_| self.read_board_cycle()) {
            Ok(()) => {}
            Err(BusError::BusLost(w)) => {
                self.absorb_none(out);
                return Err(self.bus_lost(w));
            }
            Err(e) => return Err(e),
        };
        self.health.cycles += 1;
        self.absorb(out);
        let active = matches!(self.health.mode, BusMode::Running | BusMode::Ramping);
        let verdict = self.watch.verdict();
        if verdict == Silence::All {
            let e = self.bus_lost(format!("no servo answered for {} cycles", self.watch.limit()));
            return Err(e);
        }
        if !active {
            return Ok(());
        }
        for i in 0..self.slots.len() {
            if self.slots[i].seen && self.slots[i].error & status_error::ALERT != 0 {
                if let Some(e) = self.handle_alert(i) {
                    self.refresh_out(out);
                    return Err(e);
                }
            }
        }
        if let Silence::Servo { joint, cycles } = verdict {
            let event = FaultEvent::Silent { joint, id: self.slots[joint].id, cycles };
            let e = self.fault(event, self.cfg.faults.safe_state);
            return Err(e);
        }
        if let Some(b) = self.board.as_ref().filter(|b| b.missed >= self.watch.limit()) {
            let event = FaultEvent::BoardSilent { id: b.id, cycles: b.missed };
            return Err(self.fault(event, self.cfg.faults.safe_state));
        }
        Ok(())
    }

    fn safe_state(&mut self) -> Result<(), BusError> {
        let s = self.cfg.faults.safe_state;
        self.enter(s).map(|_| ())
    }

    fn cycle_time(&self) -> Duration {
        self.cycle_time
    }

    fn health(&self) -> BusHealth {
        self.health
    }

    fn shutdown(&mut self) -> Result<(), BusError> {
        DynamixelBus::shutdown(self)
    }

    fn board(&self) -> Option<&BoardReading> {
        self.board.as_ref().map(|b| &b.reading)
    }

    /// One Write of the board's LED, RGB LED and buzzer registers
    /// ([`opencr::IndicatorRegisters::of`]); nothing without a board.
    fn set_indicator(&mut self, state: Indicator) -> Result<(), BusError> {
        let Some(id) = self.board.as_ref().map(|b| b.id) else { return Ok(()) };
        if self.health.mode == BusMode::Failed {
            return Err(BusError::BusLost("the bus failed earlier; reopen it".into()));
        }
        let regs = opencr::IndicatorRegisters::of(state).to_bytes();
        match self.write_register(id, opencr::addr::LED, &regs) {
            Err(BusError::Timeout { id, .. }) => {
                Err(BusError::Timeout { id, detail: format!("the OpenCR, writing its LEDs and buzzer for {state:?}") })
            }
            other => other,
        }
    }
}

impl Discover for DynamixelBus {
    /// Broadcast ping (twice, merged), every answering device sorted by ID.
    fn scan(&mut self) -> Result<Vec<DeviceInfo>, BusError> {
        crate::tools::broadcast_scan(&mut self.bus, self.cfg.bus.baud)
    }
}

impl DynamixelBus {
    fn absorb_none(&mut self, out: &mut [JointState]) {
        let now = Instant::now();
        self.age_board(now);
        for (i, o) in out.iter_mut().enumerate().take(self.states.len()) {
            *o = self.states[i];
            o.age_s = self.watch.age_s(i, now);
        }
    }

    fn refresh_out(&mut self, out: &mut [JointState]) {
        for (i, o) in out.iter_mut().enumerate().take(self.states.len()) {
            o.hardware_error = self.states[i].hardware_error;
        }
    }
}

impl Drop for DynamixelBus {
    fn drop(&mut self) {
        let _ = self.shutdown();
    }
}
