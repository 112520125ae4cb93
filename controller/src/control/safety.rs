//! The safety filter between the generator and the servos, one per robot: start-up ramp from the
//! measured pose, non-finite guard, per-joint velocity limit, joint limits, and fall detection
//! from the torso tilt. Allocation-free per tick. Units: radians, seconds.

use firmware_bridge::JointCommand;

/// Why a robot is in its safe state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SafeReason {
    /// The torso tilt stayed above the limit (a fall).
    Fall,
    /// The bus (or simulator) reported a fault.
    BusFault,
    /// The run ended (duration, Ctrl-C): the shutdown policy ran.
    Shutdown,
}

/// The filter's mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Not started: no measured pose yet.
    Idle,
    /// Blending from the measured start pose to the commanded pose.
    Ramping,
    /// Commanded targets pass (limited).
    Running,
    /// Safe state entered; no more targets are written.
    Safe(SafeReason),
}

impl Mode {
    /// Short name for telemetry: `idle`, `ramp`, `run`, `fall`, `fault`, `shutdown`.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Idle => "idle",
            Mode::Ramping => "ramp",
            Mode::Running => "run",
            Mode::Safe(SafeReason::Fall) => "fall",
            Mode::Safe(SafeReason::BusFault) => "fault",
            Mode::Safe(SafeReason::Shutdown) => "shutdown",
        }
    }
}

/// Limits and timings of a [`SafetyFilter`].
#[derive(Debug, Clone, PartialEq)]
pub struct SafetyLimits {
    /// Lower joint limits, rad (bus order).
    pub min: Vec<f64>,
    /// Upper joint limits, rad (bus order).
    pub max: Vec<f64>,
    /// Target speed limit, rad/s.
    pub max_velocity: f64,
    /// Start-up ramp duration, s.
    pub ramp_s: f64,
    /// Fall detection tilt, rad.
    pub max_tilt: f64,
    /// Consecutive ticks above the tilt that count as a fall.
    pub fall_ticks: u32,
}

/// The per-robot safety filter.
#[derive(Debug, Clone)]
pub struct SafetyFilter {
    lim: SafetyLimits,
    start: Vec<f64>,
    prev: Vec<f64>,
    mode: Mode,
    over_tilt: u32,
    clamped: u64,
    rate_limited: u64,
    non_finite: u64,
}

fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

impl SafetyFilter {
    /// A filter for `lim.min.len()` joints, in [`Mode::Idle`].
    pub fn new(lim: SafetyLimits) -> Self {
        let n = lim.min.len();
        Self { lim, start: vec![0.0; n], prev: vec![0.0; n], mode: Mode::Idle, over_tilt: 0, clamped: 0, rate_limited: 0, non_finite: 0 }
    }

    /// Arm the start-up ramp from the measured pose `measured` (rad; non-finite entries and
    /// entries outside the limits are clamped into them).
    pub fn begin(&mut self, measured: &[f64]) {
        for (i, (s, p)) in self.start.iter_mut().zip(self.prev.iter_mut()).enumerate() {
            let q = measured.get(i).copied().filter(|q| q.is_finite()).unwrap_or(0.5 * (self.lim.min[i] + self.lim.max[i]));
            *s = q.clamp(self.lim.min[i], self.lim.max[i]);
            *p = *s;
        }
        self.mode = if self.lim.ramp_s > 0.0 { Mode::Ramping } else { Mode::Running };
        self.over_tilt = 0;
    }

    /// The mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Enter the safe state for `reason` (the caller commands the servos).
    pub fn enter_safe(&mut self, reason: SafeReason) {
        self.mode = Mode::Safe(reason);
    }

    /// True once in a safe state.
    pub fn is_safe(&self) -> bool {
        matches!(self.mode, Mode::Safe(_))
    }

    /// Filter the commanded pose `cmd` (rad, bus order) at time `t` since start (s) with tick
    /// `dt` (s) into `out`. In [`Mode::Idle`] or a safe state `out` gets the last targets.
    pub fn filter(&mut self, t: f64, dt: f64, cmd: &[f64], out: &mut [JointCommand]) {
        let active = matches!(self.mode, Mode::Ramping | Mode::Running);
        if active {
            let a = if self.lim.ramp_s > 0.0 { smoothstep(t / self.lim.ramp_s) } else { 1.0 };
            if self.mode == Mode::Ramping && t >= self.lim.ramp_s {
                self.mode = Mode::Running;
            }
            let step = self.lim.max_velocity * if dt.is_finite() && dt > 0.0 { dt } else { 0.0 };
            for i in 0..self.prev.len() {
                let c = match cmd.get(i) {
                    Some(&c) if c.is_finite() => c,
                    _ => {
                        self.non_finite += 1;
                        self.prev[i]
                    }
                };
                let mut q = self.start[i] + a * (c - self.start[i]);
                let p = self.prev[i];
                if q > p + step {
                    q = p + step;
                    self.rate_limited += 1;
                } else if q < p - step {
                    q = p - step;
                    self.rate_limited += 1;
                }
                if q < self.lim.min[i] || q > self.lim.max[i] {
                    q = q.clamp(self.lim.min[i], self.lim.max[i]);
                    self.clamped += 1;
                }
                self.prev[i] = q;
            }
        }
        for (o, &p) in out.iter_mut().zip(&self.prev) {
            o.position = p;
        }
    }

    /// Feed one torso tilt reading (rad; `None`: no IMU). Returns true when this reading
    /// completes a fall (`fall_ticks` consecutive readings above `max_tilt`; NaN counts as above).
    pub fn check_fall(&mut self, tilt: Option<f64>) -> bool {
        let Some(tilt) = tilt else { return false };
        if tilt.is_nan() || tilt > self.lim.max_tilt {
            self.over_tilt += 1;
        } else {
            self.over_tilt = 0;
        }
        self.over_tilt >= self.lim.fall_ticks && !self.is_safe()
    }

    /// Counters: (targets clamped to a joint limit, targets speed-limited, non-finite commands).
    pub fn counters(&self) -> (u64, u64, u64) {
        (self.clamped, self.rate_limited, self.non_finite)
    }

    /// The last filtered targets, rad.
    pub fn last(&self) -> &[f64] {
        &self.prev
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn filter() -> SafetyFilter {
        SafetyFilter::new(SafetyLimits { min: vec![-1.0, -1.0], max: vec![1.0, 1.0], max_velocity: 10.0, ramp_s: 1.0, max_tilt: 0.5, fall_ticks: 2 })
    }

    #[test]
    fn ramp_starts_at_the_measured_pose_and_ends_at_the_command() {
        let mut f = filter();
        f.begin(&[0.5, -0.5]);
        let mut out = [JointCommand::default(); 2];
        f.filter(0.0, 0.01, &[0.0, 0.0], &mut out);
        assert_eq!([out[0].position, out[1].position], [0.5, -0.5]);
        assert_eq!(f.mode(), Mode::Ramping);
        let mut t = 0.0;
        while t < 1.2 {
            t += 0.01;
            f.filter(t, 0.01, &[0.0, 0.0], &mut out);
        }
        assert_eq!(f.mode(), Mode::Running);
        assert!(out[0].position.abs() < 1e-12 && out[1].position.abs() < 1e-12);
    }

    #[test]
    fn limits_velocity_and_non_finite() {
        let mut f = filter();
        f.lim.ramp_s = 0.0;
        f.begin(&[0.0, 0.0]);
        let mut out = [JointCommand::default(); 2];
        f.filter(0.0, 0.01, &[5.0, f64::NAN], &mut out);
        assert!((out[0].position - 0.1).abs() < 1e-12, "speed limit 10 rad/s × 10 ms");
        assert_eq!(out[1].position, 0.0);
        for k in 1..100 {
            f.filter(k as f64 * 0.01, 0.01, &[5.0, -5.0], &mut out);
        }
        assert_eq!([out[0].position, out[1].position], [1.0, -1.0]);
        let (clamped, limited, nf) = f.counters();
        assert!(clamped > 0 && limited > 0 && nf == 1);
    }

    #[test]
    fn fall_needs_consecutive_ticks() {
        let mut f = filter();
        f.begin(&[0.0, 0.0]);
        assert!(!f.check_fall(Some(0.6)));
        assert!(!f.check_fall(Some(0.1)));
        assert!(!f.check_fall(Some(0.6)));
        assert!(f.check_fall(Some(f64::NAN)));
        assert!(!f.check_fall(None));
        f.enter_safe(SafeReason::Fall);
        let mut out = [JointCommand::default(); 2];
        f.filter(0.5, 0.01, &[0.9, 0.9], &mut out);
        assert_eq!(out[0].position, 0.0, "no new targets in the safe state");
    }
}
