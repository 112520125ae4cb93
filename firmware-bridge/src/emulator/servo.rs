//! One emulated XM430-W350: its control table, write checks and a velocity-limited motion model.

use crate::dynamixel::control_table::{self as ct, addr, Access};
use crate::dynamixel::protocol::status_error;

/// One emulated servo.
#[derive(Debug, Clone)]
pub struct Servo {
    table: [u8; ct::TABLE_SIZE],
    /// Position in ticks (fractional, integrated by the motion model).
    position: f64,
    /// Velocity over the last motion step, ticks/s.
    velocity: f64,
    /// Pending REG_WRITE: (address, data).
    registered: Option<(u16, Vec<u8>)>,
    /// Chain time of the last instruction addressed to this servo, seconds (bus watchdog).
    last_heard_s: f64,
    /// Fault injection: the servo answers nothing.
    pub silent: bool,
    /// Goal Position (ticks) the servo was holding when a write last switched its torque off,
    /// until [`Self::take_goal_at_torque_off`] reads it.
    goal_at_torque_off: Option<i32>,
}

fn set_le(table: &mut [u8], a: u16, size: u8, v: i64) {
    let a = usize::from(a);
    let bytes = v.to_le_bytes();
    table[a..a + usize::from(size)].copy_from_slice(&bytes[..usize::from(size)]);
}

fn get_le(table: &[u8], a: u16, size: u8) -> i64 {
    let a = usize::from(a);
    match size {
        1 => i64::from(table[a]),
        2 => i64::from(i16::from_le_bytes([table[a], table[a + 1]])),
        _ => i64::from(i32::from_le_bytes([table[a], table[a + 1], table[a + 2], table[a + 3]])),
    }
}

impl Servo {
    /// A servo with factory defaults, the given ID, and its shaft at `position_ticks`.
    pub fn new(id: u8, position_ticks: i32) -> Self {
        let mut s = Self {
            table: [0; ct::TABLE_SIZE],
            position: f64::from(position_ticks),
            velocity: 0.0,
            registered: None,
            last_heard_s: 0.0,
            silent: false,
            goal_at_torque_off: None,
        };
        s.factory_reset(0xFF);
        s.table[usize::from(addr::ID)] = id;
        s.sync_present();
        s
    }

    /// Servo ID.
    pub fn id(&self) -> u8 {
        self.table[usize::from(addr::ID)]
    }

    /// Raw value of an item (sign-extended for 2- and 4-byte items).
    pub fn get(&self, a: u16, size: u8) -> i64 {
        get_le(&self.table, a, size)
    }

    fn set(&mut self, a: u16, size: u8, v: i64) {
        set_le(&mut self.table, a, size, v);
    }

    /// Fault injection / test setup: pretend to be another model (Model Number is read-only on the wire).
    pub fn set_model_number(&mut self, model: u16) {
        self.set(addr::MODEL_NUMBER, 2, i64::from(model));
    }

    /// Torque Enable.
    pub fn torque_on(&self) -> bool {
        self.table[usize::from(addr::TORQUE_ENABLE)] != 0
    }

    /// Hardware Error Status flags.
    pub fn hardware_error(&self) -> u8 {
        self.table[usize::from(addr::HARDWARE_ERROR_STATUS)]
    }

    /// Status Return Level (0 ping only, 1 + reads, 2 all).
    pub fn status_return_level(&self) -> u8 {
        self.table[usize::from(addr::STATUS_RETURN_LEVEL)]
    }

    /// Error byte for a status packet with the given error number (alert bit added as needed).
    pub fn status_error(&self, number: u8) -> u8 {
        number | if self.hardware_error() != 0 { status_error::ALERT } else { 0 }
    }

    /// Raise hardware-error flags: like the real servo, torque goes off until a reboot.
    pub fn raise_hardware_error(&mut self, flags: u8) {
        let f = self.hardware_error() | flags;
        self.table[usize::from(addr::HARDWARE_ERROR_STATUS)] = f;
        // Shutdown bits decide whether torque is cut; all injected errors are in the default set.
        self.table[usize::from(addr::TORQUE_ENABLE)] = 0;
    }

    /// Factory reset: 0xFF all, 0x01 all but ID, 0x02 all but ID and baud rate.
    pub fn factory_reset(&mut self, mode: u8) {
        let id = self.table[usize::from(addr::ID)];
        let baud = self.table[usize::from(addr::BAUD_RATE)];
        self.table = [0; ct::TABLE_SIZE];
        for item in ct::XM430_ITEMS {
            set_le(&mut self.table, item.addr, item.size, item.default);
        }
        // Indirect addresses start out pointing at their own data bytes (224…251, 634…661).
        for n in 0..28u16 {
            set_le(&mut self.table, ct::INDIRECT_ADDRESS_1 + 2 * n, 2, i64::from(ct::INDIRECT_DATA_1 + n));
            set_le(&mut self.table, ct::INDIRECT_ADDRESS_29 + 2 * n, 2, i64::from(ct::INDIRECT_DATA_29 + n));
        }
        match mode {
            0x01 => self.table[usize::from(addr::ID)] = id,
            0x02 => {
                self.table[usize::from(addr::ID)] = id;
                self.table[usize::from(addr::BAUD_RATE)] = baud;
            }
            _ => {}
        }
        let goal = self.position.round() as i64;
        self.set(addr::GOAL_POSITION, 4, goal);
        self.registered = None;
    }

    /// Reboot: RAM back to defaults, hardware error cleared, torque off, EEPROM kept.
    pub fn reboot(&mut self) {
        let eeprom: [u8; 64] = self.table[..64].try_into().unwrap_or([0; 64]);
        let id = self.id();
        self.factory_reset(0xFF);
        self.table[..64].copy_from_slice(&eeprom);
        self.table[usize::from(addr::ID)] = id;
        self.velocity = 0.0;
        self.sync_present();
    }

    /// Power applied after the supply was off: the servo boots like after a reboot (RAM at its
    /// defaults, torque off, hardware error cleared, EEPROM kept).
    pub fn power_up(&mut self) {
        self.reboot();
    }

    /// Read `len` bytes at `a`. Indirect data reads follow their indirect addresses. A read of no
    /// bytes is a data-length error; one that runs past the end of the control table is an access
    /// error, as the XM430 firmware answers.
    pub fn read(&self, a: u16, len: u16, out: &mut Vec<u8>) -> Result<(), u8> {
        let end = usize::from(a) + usize::from(len);
        if len == 0 {
            return Err(status_error::DATA_LENGTH);
        }
        if end > ct::TABLE_SIZE {
            return Err(status_error::ACCESS);
        }
        for x in usize::from(a)..end {
            out.push(match self.indirect_target(x as u16) {
                Some(Some(t)) => self.table[t],
                Some(None) => 0,
                None => self.table[x],
            });
        }
        Ok(())
    }

    /// For an Indirect Data byte: `Some(Some(target))` if its Indirect Address points at a plain
    /// table byte, `Some(None)` if it points nowhere usable; `None` if `a` is not indirect data.
    fn indirect_target(&self, a: u16) -> Option<Option<usize>> {
        let ia = ct::indirect_address_of(a)?;
        let t = self.get(ia, 2) as u16;
        let ok = usize::from(t) < ct::TABLE_SIZE && ct::indirect_address_of(t).is_none();
        Some(ok.then_some(usize::from(t)))
    }

    /// Check that a write of `data` at `a` is allowed (without applying it).
    pub fn check_write(&self, a: u16, data: &[u8]) -> Result<(), u8> {
        let end = usize::from(a) + data.len();
        if data.is_empty() || end > ct::TABLE_SIZE {
            return Err(status_error::DATA_LENGTH);
        }
        let torque = self.torque_on();
        let mut x = usize::from(a);
        while x < end {
            let x16 = x as u16;
            if let Some(item) = ct::item_at(x16) {
                let size = usize::from(item.size);
                if x + size > end {
                    return Err(status_error::DATA_LENGTH);
                }
                if item.access == Access::R {
                    return Err(status_error::ACCESS);
                }
                if item.is_eeprom() && torque {
                    return Err(status_error::ACCESS);
                }
                let off = x - usize::from(a);
                let mut buf = [0u8; 8];
                buf[..size].copy_from_slice(&data[off..off + size]);
                let v = get_le(&buf, 0, item.size);
                let v = if item.size == 1 { i64::from(buf[0]) } else { v };
                if v < item.min || v > item.max {
                    return Err(status_error::DATA_RANGE);
                }
                if item.addr == addr::GOAL_POSITION && self.get(addr::OPERATING_MODE, 1) == 3 {
                    let lo = self.get(addr::MIN_POSITION_LIMIT, 4);
                    let hi = self.get(addr::MAX_POSITION_LIMIT, 4);
                    if v < lo || v > hi {
                        return Err(status_error::DATA_LIMIT);
                    }
                }
                if item.addr == addr::TORQUE_ENABLE && v == 1 && self.hardware_error() != 0 {
                    return Err(status_error::RESULT_FAIL);
                }
                x += size;
            } else if ct::is_indirect_address(x16) {
                // Indirect addresses are EEPROM-like: only with torque off.
                if torque {
                    return Err(status_error::ACCESS);
                }
                x += 1;
            } else if ct::indirect_address_of(x16).is_some() {
                x += 1;
            } else {
                // Reserved byte inside the written range.
                return Err(status_error::ACCESS);
            }
        }
        Ok(())
    }

    /// Apply a write that passed [`Self::check_write`].
    pub fn apply_write(&mut self, a: u16, data: &[u8]) {
        let (was_on, goal_before) = (self.torque_on(), self.get(addr::GOAL_POSITION, 4) as i32);
        for (k, &b) in data.iter().enumerate() {
            let x = usize::from(a) + k;
            match self.indirect_target(x as u16) {
                Some(Some(t)) => self.table[t] = b,
                Some(None) => {}
                None if x < ct::TABLE_SIZE => self.table[x] = b,
                None => {}
            }
        }
        let torque_written = (usize::from(a)..usize::from(a) + data.len()).contains(&usize::from(addr::TORQUE_ENABLE));
        if torque_written && was_on && !self.torque_on() {
            self.goal_at_torque_off = Some(goal_before);
        }
        if torque_written && self.torque_on() {
            // Torque on: the servo holds where it is unless a goal arrives.
            let goal_written =
                (usize::from(a)..usize::from(a) + data.len()).contains(&usize::from(addr::GOAL_POSITION));
            if !goal_written {
                self.set(addr::GOAL_POSITION, 4, self.position.round() as i64);
            }
        }
    }

    /// The Goal Position (ticks) this servo held when a write last switched its torque off, if
    /// one did since the last call (then it is cleared). An observer that samples the table
    /// periodically (the physics twin) sees with it a goal that was written and followed
    /// between two samples, such as a hold just before the torque went off.
    pub fn take_goal_at_torque_off(&mut self) -> Option<i32> {
        self.goal_at_torque_off.take()
    }

    /// Check and apply a write.
    pub fn write(&mut self, a: u16, data: &[u8]) -> Result<(), u8> {
        self.check_write(a, data)?;
        self.apply_write(a, data);
        Ok(())
    }

    /// Store a REG_WRITE for a later ACTION.
    pub fn reg_write(&mut self, a: u16, data: &[u8]) -> Result<(), u8> {
        self.check_write(a, data)?;
        self.registered = Some((a, data.to_vec()));
        self.table[usize::from(addr::REGISTERED_INSTRUCTION)] = 1;
        Ok(())
    }

    /// Execute a pending REG_WRITE. Returns false if none was pending.
    pub fn action(&mut self) -> bool {
        match self.registered.take() {
            Some((a, data)) => {
                self.table[usize::from(addr::REGISTERED_INSTRUCTION)] = 0;
                let _ = self.write(a, &data);
                true
            }
            None => false,
        }
    }

    /// Note that the host addressed this servo at chain time `now_s` (bus watchdog).
    pub fn heard(&mut self, now_s: f64) {
        self.last_heard_s = now_s;
    }

    /// Advance the motion model by `dt` seconds at chain time `now_s`.
    ///
    /// Torque on: move toward Goal Position at Profile Velocity (or Velocity Limit if the profile is
    /// 0), never faster. Torque off: the shaft stays where it is. Profile acceleration is not modelled.
    pub fn step(&mut self, dt: f64, now_s: f64) {
        if dt <= 0.0 {
            return;
        }
        self.watchdog(now_s);
        let before = self.position;
        if self.torque_on() {
            let goal = self.get(addr::GOAL_POSITION, 4) as f64;
            let prof = self.get(addr::PROFILE_VELOCITY, 4);
            let limit = self.get(addr::VELOCITY_LIMIT, 4);
            let units = if prof > 0 && (limit == 0 || prof < limit) { prof } else { limit };
            let units = if units <= 0 { 1023 } else { units };
            let vmax_rad = (units as f64 * ct::RAD_S_PER_VELOCITY_UNIT).min(ct::NO_LOAD_SPEED_RAD_S);
            let vmax_ticks = vmax_rad / ct::RAD_PER_TICK;
            let err = goal - self.position;
            let stepmax = vmax_ticks * dt;
            self.position += err.clamp(-stepmax, stepmax);
        }
        self.velocity = (self.position - before) / dt;
        self.sync_present();
    }

    /// The bus watchdog at chain time `now_s`: if the host has been silent longer than the Bus
    /// Watchdog setting while torque is on, the servo stops where it is (Goal Position = present)
    /// and flags the watchdog register with 0xFF (−1), as the firmware does. Part of
    /// [`Self::step`]; called alone when the motion comes from outside.
    pub fn watchdog(&mut self, now_s: f64) {
        let wd = self.get(addr::BUS_WATCHDOG, 1);
        if wd > 0 && self.torque_on() && now_s - self.last_heard_s > wd as f64 * ct::WATCHDOG_UNIT_S {
            self.set(addr::BUS_WATCHDOG, 1, 0xFF);
            self.set(addr::GOAL_POSITION, 4, self.position.round() as i64);
        }
    }

    /// Set the present values from outside (external dynamics, e.g. a physics twin): Present
    /// Position in ticks (0.088° each, 2048 = centre), Present Velocity in LSB of 0.229 rev/min,
    /// Present Current in LSB of 2.69 mA, all in the servo's own frame and sign. Velocity and
    /// Position Trajectory follow, and Moving is set while the velocity is non-zero. The
    /// internal motion model ([`Self::step`]) would overwrite them, so use this with
    /// [`super::Dynamics::External`].
    pub fn set_present(&mut self, position_ticks: i32, velocity_lsb: i32, current_lsb: i16) {
        self.position = f64::from(position_ticks);
        self.velocity = f64::from(velocity_lsb) * ct::RAD_S_PER_VELOCITY_UNIT / ct::RAD_PER_TICK;
        self.set(addr::PRESENT_POSITION, 4, i64::from(position_ticks));
        self.set(136 + 4, 4, i64::from(position_ticks)); // Position Trajectory
        self.set(addr::PRESENT_VELOCITY, 4, i64::from(velocity_lsb));
        self.set(136, 4, i64::from(velocity_lsb)); // Velocity Trajectory
        self.set(addr::PRESENT_CURRENT, 2, i64::from(current_lsb));
        self.table[usize::from(addr::MOVING)] = u8::from(velocity_lsb != 0);
    }

    /// Set Present Temperature, °C (external dynamics; the internal model keeps 30 °C).
    pub fn set_temperature_c(&mut self, celsius: u8) {
        self.table[usize::from(addr::PRESENT_TEMPERATURE)] = celsius;
    }

    /// Refresh the present-value items from the motion state.
    fn sync_present(&mut self) {
        let pos = self.position.round() as i64;
        self.set(addr::PRESENT_POSITION, 4, pos);
        self.set(136 + 4, 4, pos); // Position Trajectory
        let vel_units = (self.velocity * ct::RAD_PER_TICK / ct::RAD_S_PER_VELOCITY_UNIT).round() as i64;
        self.set(addr::PRESENT_VELOCITY, 4, vel_units);
        self.set(136, 4, vel_units); // Velocity Trajectory
                                     // Crude effort proxy: current proportional to the remaining position error while torque is on.
        let cur = if self.torque_on() {
            let err = self.get(addr::GOAL_POSITION, 4) - pos;
            let lim = self.get(addr::CURRENT_LIMIT, 2);
            (err * 2).clamp(-lim, lim)
        } else {
            0
        };
        self.set(addr::PRESENT_CURRENT, 2, cur);
        self.table[usize::from(addr::MOVING)] = u8::from(self.velocity.abs() > 0.0);
    }

    /// Set Realtime Tick (ms modulo 32768).
    pub fn set_realtime_tick(&mut self, now_s: f64) {
        let ms = ((now_s * 1000.0) as i64).rem_euclid(32768);
        self.set(addr::REALTIME_TICK, 2, ms);
    }

    /// Present position in ticks (rounded).
    pub fn present_ticks(&self) -> i32 {
        self.position.round() as i32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_match_the_manual() {
        let s = Servo::new(3, 2048);
        assert_eq!(s.get(addr::MODEL_NUMBER, 2), 1020);
        assert_eq!(s.get(addr::RETURN_DELAY_TIME, 1), 250);
        assert_eq!(s.get(addr::OPERATING_MODE, 1), 3);
        assert_eq!(s.get(addr::VELOCITY_LIMIT, 4), 350);
        assert_eq!(s.get(40, 4), 32767); // Acceleration Limit
        assert_eq!(s.get(ct::INDIRECT_ADDRESS_1, 2), 224);
        assert_eq!(s.get(ct::INDIRECT_ADDRESS_29 + 2 * 27, 2), 661);
        assert_eq!(s.id(), 3);
    }

    #[test]
    fn eeprom_write_with_torque_on_is_an_access_error() {
        let mut s = Servo::new(1, 2048);
        assert_eq!(s.write(addr::OPERATING_MODE, &[4]), Ok(()));
        s.write(addr::TORQUE_ENABLE, &[1]).unwrap();
        assert_eq!(s.write(addr::OPERATING_MODE, &[3]), Err(status_error::ACCESS));
        assert_eq!(s.write(addr::PRESENT_POSITION, &[0, 0, 0, 0]), Err(status_error::ACCESS));
        assert_eq!(s.write(addr::TORQUE_ENABLE, &[2]), Err(status_error::DATA_RANGE));
    }

    #[test]
    fn a_torque_off_write_keeps_the_goal_it_ended_until_read() {
        let mut s = Servo::new(1, 2048);
        s.write(addr::TORQUE_ENABLE, &[1]).unwrap();
        s.write(addr::GOAL_POSITION, &2100i32.to_le_bytes()).unwrap();
        assert_eq!(s.take_goal_at_torque_off(), None, "torque is still on");
        s.write(addr::TORQUE_ENABLE, &[0]).unwrap();
        assert_eq!(s.take_goal_at_torque_off(), Some(2100));
        assert_eq!(s.take_goal_at_torque_off(), None, "read once");
        s.write(addr::TORQUE_ENABLE, &[0]).unwrap();
        assert_eq!(s.take_goal_at_torque_off(), None, "it was already off");
    }

    #[test]
    fn motion_is_velocity_limited_and_reaches_the_goal() {
        let mut s = Servo::new(1, 2048);
        s.write(addr::TORQUE_ENABLE, &[1]).unwrap();
        s.write(addr::GOAL_POSITION, &3048i32.to_le_bytes()).unwrap();
        s.step(0.01, 0.01);
        let vmax = ct::NO_LOAD_SPEED_RAD_S / ct::RAD_PER_TICK;
        assert!((f64::from(s.present_ticks() - 2048) - vmax * 0.01).abs() <= 1.0);
        for k in 0..100 {
            s.step(0.01, 0.02 + k as f64 * 0.01);
        }
        assert_eq!(s.present_ticks(), 3048);
    }

    #[test]
    fn indirect_data_follows_indirect_address() {
        let mut s = Servo::new(1, 3000);
        // Indirect Address 1..4 -> Present Position (132..135); Indirect Address 29 -> LED (65).
        for k in 0..4u16 {
            s.write(ct::INDIRECT_ADDRESS_1 + 2 * k, &(132 + k).to_le_bytes()).unwrap();
        }
        s.write(ct::INDIRECT_ADDRESS_29, &65u16.to_le_bytes()).unwrap();
        let mut out = Vec::new();
        s.read(ct::INDIRECT_DATA_1, 4, &mut out).unwrap();
        assert_eq!(out, 3000i32.to_le_bytes());
        s.write(ct::INDIRECT_DATA_29, &[1]).unwrap();
        assert_eq!(s.get(65, 1), 1);
        // Indirect addresses are locked while torque is on.
        s.write(addr::TORQUE_ENABLE, &[1]).unwrap();
        assert_eq!(s.write(ct::INDIRECT_ADDRESS_1, &[0, 0]), Err(status_error::ACCESS));
    }

    #[test]
    fn hardware_error_cuts_torque_until_reboot() {
        let mut s = Servo::new(1, 2048);
        s.write(addr::TORQUE_ENABLE, &[1]).unwrap();
        s.raise_hardware_error(ct::hw_error::OVERLOAD);
        assert!(!s.torque_on());
        assert_eq!(s.status_error(0), status_error::ALERT);
        assert_eq!(s.write(addr::TORQUE_ENABLE, &[1]), Err(status_error::RESULT_FAIL));
        s.reboot();
        assert_eq!(s.hardware_error(), 0);
        assert_eq!(s.write(addr::TORQUE_ENABLE, &[1]), Ok(()));
    }
}
