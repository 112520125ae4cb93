//! Servo model of one robot: bus latency, setpoint velocity limit, position limits and (with the
//! realistic model) the Dynamixel position loop driving a DC motor.
//!
//! Position control and gain are MuJoCo's `position` actuator (PD with `kp`/`kv`, force clamped
//! to `forcerange`, N·m); this module decides *which setpoint* the actuator sees at each physics
//! step:
//! 1. **Bus latency**: targets written before control tick k become the servo goal at tick
//!    k + `latency_ticks` (default 1: one bus cycle).
//! 2. **Velocity limit**: the setpoint moves towards the goal at most `velocity_limit` rad/s
//!    (like a Dynamixel profile velocity), once per physics step.
//! 3. **Position limits**: goals are clamped to the joint range of the MJCF model.
//! 4. **PWM saturation** ([`ServoModel::Xm430`] only): the firmware's position loop outputs a PWM
//!    duty `d = KPP · e` (see [`MotorParams`]) limited to ±100 %, and the motor gives
//!    `τ = τ_stall(V) · d − (τ_stall / ω_no_load) · ω` (the linear torque–speed curve of a DC
//!    motor through the datasheet's stall torque and no-load speed). Below saturation that is a
//!    PD actuator with `kp = τ_stall(V) · KPP` and `kv = τ_stall / ω_no_load` (integrated
//!    implicitly by MuJoCo); at saturation the actuator's setpoint is moved to within
//!    `1 / KPP` rad of the present angle, which gives exactly `±τ_stall(V) − kv · ω`: the
//!    torque–speed curve. The actuator's `forcerange` is the current-limit torque.
//!
//! The chain also counts, per joint, the control ticks in which the servo was *saturated* in at
//! least one physics step: the velocity limit held the setpoint back (both models) or the PWM
//! duty was at ±100 % (the realistic model: the motor gives all it has at that speed).
//!
//! All angles here are in the MJCF joint frame, radians. Nothing allocates after construction.

use std::f64::consts::PI;

/// Dynamixel X-series PWM units for 100 % duty (the control table's `PWM Limit` range,
/// 0–885; ROBOTIS e-manual, XM430-W350 control table, address 36).
pub const PWM_FULL_SCALE: f64 = 885.0;
/// Encoder pulses per revolution of the X series (12-bit absolute encoder, 4096 pulse/rev).
pub const PULSES_PER_REV: f64 = 4096.0;
/// The firmware's scale of the `Position P Gain` register: `KPP = P gain / 128` (ROBOTIS
/// e-manual, XM430-W350 control table, Position PID Gain, address 84, "KPP = KPP(TBL) / 128").
pub const P_GAIN_DIVISOR: f64 = 128.0;

/// Which servo model the harness runs (robot config `servo.model`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ServoModel {
    /// A position actuator with fixed `kp`, `kv`, torque limit and an optional setpoint
    /// velocity limit: the harness's original model (`model = "flat"`).
    Flat,
    /// The Dynamixel XM430-W350 as its firmware runs it: P position loop → PWM duty (±100 %) →
    /// DC motor with the datasheet's torque–speed curve at the supply voltage (`model = "xm430"`).
    Xm430(MotorParams),
}

/// A DC-motor position servo of the Dynamixel X series. The datasheet gives the stall torque and
/// the no-load speed at a rated voltage; both scale in proportion to the supply voltage (a DC
/// motor's stall current and no-load speed are proportional to its voltage; the XM430-W350's
/// figures, 3.8 N·m / 43 rev/min at 11.1 V and 4.1 N·m / 46 rev/min at 12.0 V, agree with that to
/// 1–1.5 %).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorParams {
    /// Supply voltage, V.
    pub supply_voltage: f64,
    /// Voltage at which `stall_torque` and `no_load_speed` are given, V.
    pub rated_voltage: f64,
    /// Stall torque at `rated_voltage`, N·m (output shaft).
    pub stall_torque: f64,
    /// No-load speed at `rated_voltage`, rad/s (output shaft).
    pub no_load_speed: f64,
    /// The `Position P Gain` register, Dynamixel units (the OP3's init value is 800).
    pub position_p_gain: f64,
    /// The current-limit torque, N·m (the actuator's `forcerange`); `None`: the stall torque at
    /// the supply voltage.
    pub torque_limit: Option<f64>,
}

impl MotorParams {
    /// The XM430-W350 at 11.1 V with P gain 800 (ROBOTIS e-manual, XM430-W350 specifications:
    /// stall torque 3.8 N·m and no-load speed 43 rev/min at 11.1 V).
    pub fn xm430_w350() -> Self {
        Self {
            supply_voltage: 11.1,
            rated_voltage: 11.1,
            stall_torque: 3.8,
            no_load_speed: 43.0 * 2.0 * PI / 60.0,
            position_p_gain: 800.0,
            torque_limit: None,
        }
    }

    /// Stall torque at the supply voltage, N·m.
    pub fn stall_torque_now(&self) -> f64 {
        self.stall_torque * self.supply_voltage / self.rated_voltage
    }

    /// No-load speed at the supply voltage, rad/s.
    pub fn no_load_speed_now(&self) -> f64 {
        self.no_load_speed * self.supply_voltage / self.rated_voltage
    }

    /// The position loop's PWM duty per radian of position error (1/rad): the firmware computes
    /// `PWM = KPP · e` with `KPP = P gain / 128`, `e` in encoder pulses (4096 per revolution) and
    /// PWM in units of which 885 are 100 % duty, so `duty/rad = (P / 128) · (4096 / 2π) / 885`
    /// (P = 800: 4.60 per rad, i.e. full duty at 0.217 rad of error).
    pub fn duty_per_rad(&self) -> f64 {
        self.position_p_gain / P_GAIN_DIVISOR * PULSES_PER_REV / (2.0 * PI) / PWM_FULL_SCALE
    }

    /// Position gain, N·m/rad: stall torque at the supply voltage × duty per radian
    /// (P = 800 at 11.1 V: 17.5 N·m/rad).
    pub fn kp(&self) -> f64 {
        self.stall_torque_now() * self.duty_per_rad()
    }

    /// Back-EMF damping, N·m·s/rad: the slope of the torque–speed curve, stall torque / no-load
    /// speed (independent of the voltage; 0.84 for the XM430-W350).
    pub fn kv(&self) -> f64 {
        self.stall_torque / self.no_load_speed
    }

    /// Position error at which the duty reaches 100 %, rad.
    pub fn saturation_error(&self) -> f64 {
        1.0 / self.duty_per_rad()
    }

    /// The actuator's torque limit, N·m.
    pub fn torque_limit_now(&self) -> f64 {
        self.torque_limit.unwrap_or_else(|| self.stall_torque_now())
    }
}

/// Per-robot servo state. All buffers are sized at construction.
#[derive(Debug, Clone)]
pub struct ServoChain {
    n: usize,
    latency: usize,
    /// Max setpoint change per physics step, rad (inf = unlimited).
    max_step: f64,
    /// Ring of `latency + 1` goal vectors, each `n` long.
    ring: Vec<f64>,
    head: usize,
    /// Goals written since the last tick.
    pending: Vec<f64>,
    /// Goal in effect this tick.
    goal: Vec<f64>,
    /// Setpoint fed to the actuator (rate-limited goal).
    setpoint: Vec<f64>,
    /// Joint ranges `[lo, hi]`.
    range: Vec<[f64; 2]>,
    /// PWM saturation error per joint, rad (inf: the flat model, never saturates).
    sat_error: Vec<f64>,
    /// Actuator commands of the last physics step (the setpoint, moved to within `sat_error`
    /// of the joint angle where the PWM saturates).
    command: Vec<f64>,
    /// Saturated in some physics step of the present tick, per joint.
    sat_now: Vec<bool>,
    /// Ticks with saturation, per joint.
    sat_ticks: Vec<u64>,
    /// Ticks counted.
    ticks: u64,
}

impl ServoChain {
    /// A chain of `ranges.len()` servos holding `initial` (MJCF frame, rad).
    /// `velocity_limit` in rad/s (`None` = unlimited), `physics_dt` in seconds.
    pub fn new(
        ranges: &[[f64; 2]],
        initial: &[f64],
        latency_ticks: usize,
        velocity_limit: Option<f64>,
        physics_dt: f64,
    ) -> Self {
        let n = ranges.len();
        let init: Vec<f64> = (0..n).map(|i| clamp(initial.get(i).copied().unwrap_or(0.0), ranges[i])).collect();
        let mut ring = Vec::with_capacity((latency_ticks + 1) * n);
        for _ in 0..=latency_ticks {
            ring.extend_from_slice(&init);
        }
        Self {
            n,
            latency: latency_ticks,
            max_step: velocity_limit.map_or(f64::INFINITY, |v| v * physics_dt),
            ring,
            head: 0,
            pending: init.clone(),
            goal: init.clone(),
            command: init.clone(),
            setpoint: init,
            range: ranges.to_vec(),
            sat_error: vec![f64::INFINITY; n],
            sat_now: vec![false; n],
            sat_ticks: vec![0; n],
            ticks: 0,
        }
    }

    /// Sets the position error at which every joint's PWM duty saturates, rad
    /// (`f64::INFINITY`: never, the flat model; see [`MotorParams::saturation_error`]).
    pub fn set_saturation_error(&mut self, e: f64) {
        for i in 0..self.n {
            self.set_joint_saturation_error(i, e);
        }
    }

    /// Sets joint `i`'s saturation error, rad (a servo with its own P gain; ignored when `i` is
    /// out of range; a value that is not positive means never).
    pub fn set_joint_saturation_error(&mut self, i: usize, e: f64) {
        if let Some(s) = self.sat_error.get_mut(i) {
            *s = if e > 0.0 { e } else { f64::INFINITY };
        }
    }

    /// The position error at which each joint's PWM saturates, rad (infinite for the flat
    /// model).
    pub fn saturation_errors(&self) -> &[f64] {
        &self.sat_error
    }

    /// Changes the bus latency to `latency_ticks` control ticks, every stage holding the present
    /// setpoints (allocates: call while setting up a run, not per tick).
    pub fn set_latency_ticks(&mut self, latency_ticks: usize) {
        let hold = self.setpoint.clone();
        self.latency = latency_ticks;
        self.ring = Vec::with_capacity((latency_ticks + 1) * self.n);
        for _ in 0..=latency_ticks {
            self.ring.extend_from_slice(&hold);
        }
        self.head = 0;
        self.hold(&hold);
    }

    /// Control ticks counted by [`ServoChain::end_tick`] since construction or
    /// [`ServoChain::reset_counts`].
    pub fn counted_ticks(&self) -> u64 {
        self.ticks
    }

    /// Per joint: the counted ticks in which the servo was saturated in at least one physics
    /// step (velocity limit holding the setpoint back, or PWM duty at ±100 %).
    pub fn saturated_ticks(&self) -> &[u64] {
        &self.sat_ticks
    }

    /// Clears the saturation counts.
    pub fn reset_counts(&mut self) {
        self.sat_ticks.fill(0);
        self.sat_now.fill(false);
        self.ticks = 0;
    }

    /// Ends a control tick: every joint saturated during it counts one tick. No allocation.
    pub fn end_tick(&mut self) {
        for (c, s) in self.sat_ticks.iter_mut().zip(self.sat_now.iter_mut()) {
            *c += u64::from(*s);
            *s = false;
        }
        self.ticks += 1;
    }

    /// Number of servos.
    pub fn len(&self) -> usize {
        self.n
    }

    /// True if the chain has no servos.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Bus latency, control ticks.
    pub fn latency_ticks(&self) -> usize {
        self.latency
    }

    /// Stores goal `i` (MJCF frame, rad, clamped to the joint range) for the next tick.
    #[inline]
    pub fn write(&mut self, i: usize, goal: f64) {
        if i < self.n {
            self.pending[i] = clamp(goal, self.range[i]);
        }
    }

    /// Called once at the start of each control tick: the pending goals enter the latency line
    /// and the goals written `latency` ticks ago take effect.
    pub fn begin_tick(&mut self) {
        let len = self.latency + 1;
        let n = self.n;
        self.ring[self.head * n..(self.head + 1) * n].copy_from_slice(&self.pending);
        let applied = (self.head + 1) % len;
        self.goal.copy_from_slice(&self.ring[applied * n..(applied + 1) * n]);
        self.head = applied;
    }

    /// Advances the setpoints by one physics step towards the goals and returns the actuator
    /// commands (MJCF frame, rad): the setpoints, or with PWM saturation (see the module docs)
    /// the joint angle `q[i]` ± the saturation error. `q` (the joint angles at the start of the
    /// step, MJCF frame) is read only by the realistic model; the flat model accepts `&[]`.
    /// No allocation.
    #[inline]
    pub fn step(&mut self, q: &[f64]) -> &[f64] {
        let m = self.max_step;
        for ((s, g), sat) in self.setpoint.iter_mut().zip(&self.goal).zip(self.sat_now.iter_mut()) {
            let d = g - *s;
            if d.abs() > m {
                *sat = true;
            }
            *s += d.clamp(-m, m);
        }
        for (i, (((c, &s), sat), &e)) in
            self.command.iter_mut().zip(&self.setpoint).zip(self.sat_now.iter_mut()).zip(&self.sat_error).enumerate()
        {
            let qi = q.get(i).copied().unwrap_or(s);
            let err = s - qi;
            if err.abs() >= e {
                *sat = true;
                *c = qi + err.clamp(-e, e);
            } else {
                *c = s;
            }
        }
        &self.command
    }

    /// Present setpoints (MJCF frame, rad).
    pub fn setpoints(&self) -> &[f64] {
        &self.setpoint
    }

    /// Makes every stage (pending, latency line, goal, setpoint) hold `q` (MJCF frame, rad):
    /// used for reset and for the safe state "hold the present pose".
    pub fn hold(&mut self, q: &[f64]) {
        for (i, &qi) in q.iter().enumerate().take(self.n) {
            let v = clamp(qi, self.range[i]);
            self.pending[i] = v;
            self.goal[i] = v;
            self.setpoint[i] = v;
            self.command[i] = v;
            for k in 0..=self.latency {
                self.ring[k * self.n + i] = v;
            }
        }
    }
}

#[inline]
fn clamp(v: f64, r: [f64; 2]) -> f64 {
    v.max(r[0]).min(r[1])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_tick_latency() {
        let mut s = ServoChain::new(&[[-1.0, 1.0]], &[0.0], 1, None, 0.002);
        s.write(0, 0.5);
        s.begin_tick();
        assert_eq!(s.step(&[])[0], 0.0, "written before tick 0, must not act in tick 0");
        s.begin_tick();
        assert_eq!(s.step(&[])[0], 0.5, "acts one tick later");
    }

    #[test]
    fn zero_latency_and_clamp() {
        let mut s = ServoChain::new(&[[-1.0, 1.0]], &[0.0], 0, None, 0.002);
        s.write(0, 3.0);
        s.begin_tick();
        assert_eq!(s.step(&[])[0], 1.0);
    }

    #[test]
    fn velocity_limit() {
        let mut s = ServoChain::new(&[[-10.0, 10.0]], &[0.0], 0, Some(5.0), 0.002);
        s.write(0, 1.0);
        s.begin_tick();
        let a = s.step(&[])[0];
        assert!((a - 0.01).abs() < 1e-12, "{a}");
        for _ in 0..200 {
            s.step(&[]);
        }
        assert_eq!(s.setpoints()[0], 1.0);
    }

    #[test]
    fn velocity_limit_counts_saturated_ticks() {
        let mut s = ServoChain::new(&[[-10.0, 10.0], [-10.0, 10.0]], &[0.0, 0.0], 0, Some(5.0), 0.002);
        s.write(0, 1.0);
        s.begin_tick();
        for _ in 0..4 {
            s.step(&[]);
        }
        s.end_tick();
        assert_eq!(s.saturated_ticks(), &[1, 0]);
        assert_eq!(s.counted_ticks(), 1);
    }

    #[test]
    fn xm430_gain_from_the_firmware_units() {
        let m = MotorParams::xm430_w350();
        // KPP = 800 / 128 = 6.25 PWM units per pulse; 651.9 pulses per rad; 885 units = 100 %.
        assert!((m.duty_per_rad() - 6.25 * 4096.0 / (2.0 * PI) / 885.0).abs() < 1e-12);
        assert!((m.kp() - 17.50).abs() < 0.01, "{}", m.kp());
        assert!((m.kv() - 3.8 / 4.503).abs() < 1e-3, "{}", m.kv());
        assert!((m.saturation_error() - 0.2172).abs() < 1e-3, "{}", m.saturation_error());
        // 12 V: the datasheet's 4.1 N·m within 1 % and 46 rev/min within 1.5 %.
        let v12 = MotorParams { supply_voltage: 12.0, ..m };
        assert!((v12.stall_torque_now() - 4.1).abs() < 0.041, "{}", v12.stall_torque_now());
        assert!(
            (v12.no_load_speed_now() - 46.0 * 2.0 * PI / 60.0).abs() < 0.015 * 4.817,
            "{}",
            v12.no_load_speed_now()
        );
    }

    #[test]
    fn pwm_saturation_clamps_the_command_near_the_angle() {
        let mut s = ServoChain::new(&[[-3.0, 3.0]], &[0.0], 0, None, 0.002);
        s.set_saturation_error(0.2);
        s.write(0, 1.0);
        s.begin_tick();
        let c = s.step(&[0.1])[0];
        assert!((c - 0.3).abs() < 1e-12, "command = angle + saturation error, got {c}");
        assert_eq!(s.setpoints()[0], 1.0, "the setpoint itself is not changed");
        s.end_tick();
        assert_eq!(s.saturated_ticks(), &[1]);
        // Within the error band the command is the setpoint, and the tick is not saturated.
        s.begin_tick();
        assert_eq!(s.step(&[0.9])[0], 1.0);
        s.end_tick();
        assert_eq!(s.saturated_ticks(), &[1]);
        assert_eq!(s.counted_ticks(), 2);
    }

    #[test]
    fn each_joint_saturates_at_its_own_error() {
        let mut s = ServoChain::new(&[[-3.0, 3.0], [-3.0, 3.0]], &[0.0, 0.0], 0, None, 0.002);
        s.set_saturation_error(0.2);
        s.set_joint_saturation_error(1, 0.1);
        assert_eq!(s.saturation_errors(), &[0.2, 0.1]);
        s.write(0, 0.15);
        s.write(1, 0.15);
        s.begin_tick();
        let c = s.step(&[0.0, 0.0]).to_vec();
        assert_eq!(c[0], 0.15, "within joint 0's band");
        assert!((c[1] - 0.1).abs() < 1e-12, "joint 1 saturates at 0.1 rad, got {}", c[1]);
        s.end_tick();
        assert_eq!(s.saturated_ticks(), &[0, 1]);
    }

    #[test]
    fn latency_can_change() {
        let mut s = ServoChain::new(&[[-1.0, 1.0]], &[0.0], 1, None, 0.002);
        s.set_latency_ticks(3);
        assert_eq!(s.latency_ticks(), 3);
        s.write(0, 0.5);
        for k in 0..3 {
            s.begin_tick();
            assert_eq!(s.step(&[])[0], 0.0, "tick {k}");
        }
        s.begin_tick();
        assert_eq!(s.step(&[])[0], 0.5);
    }
}
