//! Perturbations for robustness tests: pushes on the torso, the floor's friction, random initial
//! joint offsets.
//!
//! - A [`Push`] is an impulse (N·s) spread as a constant force over a short window (default
//!   [`DEFAULT_PUSH_WINDOW_S`]) on the robot's root (torso) body, world frame, applied through
//!   MuJoCo's `xfrc_applied` at the body's centre of mass. [`Pushes::apply`] is called once per
//!   control tick, before [`World::tick`]: it sets each robot's force to the push's average
//!   force over the coming tick (the window's overlap with the tick, so the delivered impulse is
//!   exact whatever the window and the control period). [`Pushes`] is also a
//!   [`crate::hook::TickHook`] that does just that before every tick.
//! - The floor friction: [`World::set_floor_friction`].
//! - Joint offsets: [`joint_offsets`] draws them (seeded, uniform in ±a rad),
//!   [`World::offset_initial_pose`] applies them to the standing pose after a reset.
//! - A [`Variation`] of one robot (servo gain, damping, armature, supply voltage and latency,
//!   link masses, a torso payload and centre-of-mass offset, IMU noise and bias):
//!   [`World::apply_variation`], right after [`World::new`] (it resets the world).
//!
//! Units: N·s, N, s, rad. World frame: Z up.

use std::str::FromStr;

use crate::harness::{set_actuator, set_dof, World};
use crate::hook::TickHook;
use crate::sensors::ImuReading;
use crate::servo::MotorParams;

/// Default push window, s: the impulse is delivered as a constant force over this time.
pub const DEFAULT_PUSH_WINDOW_S: f64 = 0.1;

/// Errors of perturbation settings; each names the setting and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PerturbError {
    /// A push direction that is not `left`, `right`, `forward`, `backward` or `x,y`.
    #[error(
        "push direction '{0}': expected left, right, forward, backward, or a world-frame direction x,y (e.g. 0,1)"
    )]
    Direction(String),
    /// A numeric setting out of its range.
    #[error("{name}: expected {expected}, found {value}")]
    Range {
        /// The setting (e.g. `push impulse`).
        name: &'static str,
        /// What is allowed.
        expected: &'static str,
        /// The value given.
        value: f64,
    },
    /// The scene has no floor geom named `floor`.
    #[error("the scene has no geom named 'floor' to set the friction of")]
    NoFloor,
    /// The robot index does not exist.
    #[error("no robot {index}: the scene has {count}")]
    NoSuchRobot {
        /// The index asked for.
        index: usize,
        /// Robots in the scene.
        count: usize,
    },
    /// A wrong number of joint offsets.
    #[error("joint offsets: robot {robot} has {joints} joints, {given} offsets given")]
    Offsets {
        /// The robot.
        robot: usize,
        /// Its joints.
        joints: usize,
        /// Offsets given.
        given: usize,
    },
}

/// Which way a push goes (horizontal).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PushDirection {
    /// Toward the robot's left (+Y of its heading when the push starts).
    Left,
    /// Toward the robot's right (−Y of its heading when the push starts).
    Right,
    /// Along the robot's heading when the push starts (from behind).
    Forward,
    /// Against the robot's heading when the push starts (from the front).
    Backward,
    /// At this angle from the robot's heading when the push starts, rad, counter-clockwise
    /// seen from above (0 = forward, π/2 = left).
    Heading(f64),
    /// A fixed world-frame direction (x, y), normalised.
    World([f64; 2]),
}

impl PushDirection {
    /// The angle from the robot's heading, rad (0 = forward, π/2 = left); `None` for a
    /// world-frame direction.
    pub fn heading_angle(&self) -> Option<f64> {
        use std::f64::consts::{FRAC_PI_2, PI};
        match *self {
            Self::Left => Some(FRAC_PI_2),
            Self::Right => Some(-FRAC_PI_2),
            Self::Forward => Some(0.0),
            Self::Backward => Some(PI),
            Self::Heading(a) => Some(a),
            Self::World(_) => None,
        }
    }
}

impl FromStr for PushDirection {
    type Err = PerturbError;
    /// `left`, `right`, `forward`, `backward` (of the heading), or `x,y` (world frame, any
    /// non-zero length).
    fn from_str(s: &str) -> Result<Self, PerturbError> {
        let t = s.trim();
        match t.to_ascii_lowercase().as_str() {
            "left" => return Ok(Self::Left),
            "right" => return Ok(Self::Right),
            "forward" => return Ok(Self::Forward),
            "backward" => return Ok(Self::Backward),
            _ => {}
        }
        let bad = || PerturbError::Direction(s.to_string());
        let mut it = t.split(',').map(|x| x.trim().parse::<f64>());
        let (Some(Ok(x)), Some(Ok(y)), None) = (it.next(), it.next(), it.next()) else {
            return Err(bad());
        };
        let n = x.hypot(y);
        if !(n.is_finite() && n > 0.0) {
            return Err(bad());
        }
        Ok(Self::World([x / n, y / n]))
    }
}

/// One push on a robot's torso.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Push {
    /// Robot index.
    pub robot: usize,
    /// Start of the push, s of simulated time.
    pub at_s: f64,
    /// Impulse magnitude, N·s (horizontal).
    pub impulse_ns: f64,
    /// Direction.
    pub direction: PushDirection,
    /// Window over which the impulse is spread as a constant force, s.
    pub window_s: f64,
}

impl Push {
    /// A push of `impulse_ns` N·s toward `direction` on robot `robot` at `at_s` s, over
    /// [`DEFAULT_PUSH_WINDOW_S`]. Errors name the bad value.
    pub fn new(robot: usize, at_s: f64, impulse_ns: f64, direction: PushDirection) -> Result<Self, PerturbError> {
        let p = Self { robot, at_s, impulse_ns, direction, window_s: DEFAULT_PUSH_WINDOW_S };
        p.validate()?;
        Ok(p)
    }

    /// Checks the numbers: time ≥ 0, impulse ≥ 0, window > 0, all finite.
    pub fn validate(&self) -> Result<(), PerturbError> {
        let range = |name, expected, value: f64, ok: bool| {
            if ok && value.is_finite() {
                Ok(())
            } else {
                Err(PerturbError::Range { name, expected, value })
            }
        };
        range("push time", "seconds >= 0", self.at_s, self.at_s >= 0.0)?;
        range("push impulse", "N·s >= 0", self.impulse_ns, self.impulse_ns >= 0.0)?;
        range("push window", "seconds > 0", self.window_s, self.window_s > 0.0)?;
        Ok(())
    }

    /// The push's average force magnitude over the tick `[t, t + dt)`, N.
    pub fn force_over(&self, t: f64, dt: f64) -> f64 {
        let overlap = (t + dt).min(self.at_s + self.window_s) - t.max(self.at_s);
        if overlap <= 0.0 || dt <= 0.0 {
            0.0
        } else {
            self.impulse_ns / self.window_s * overlap / dt
        }
    }
}

/// A set of pushes applied tick by tick (see the module docs). No allocation per tick.
#[derive(Debug, Clone, Default)]
pub struct Pushes {
    pushes: Vec<Push>,
    /// World-frame unit direction of each push, fixed when it starts.
    resolved: Vec<Option<[f64; 2]>>,
    /// Robots that had a force set in the last tick (cleared when no push acts).
    active: Vec<bool>,
}

impl Pushes {
    /// The pushes (validated).
    pub fn new(pushes: Vec<Push>) -> Result<Self, PerturbError> {
        for p in &pushes {
            p.validate()?;
        }
        let n = pushes.len();
        Ok(Self { pushes, resolved: vec![None; n], active: Vec::new() })
    }

    /// No pushes.
    pub fn is_empty(&self) -> bool {
        self.pushes.is_empty()
    }

    /// The pushes.
    pub fn pushes(&self) -> &[Push] {
        &self.pushes
    }

    /// Sets every pushed robot's torso force for the tick about to run (`world.time()` to
    /// `+ control_dt`); call right before [`World::tick`]. Left/right are resolved against the
    /// robot's heading (ground-truth yaw) in the tick the push starts. A robot index past the
    /// scene's robots is an error.
    pub fn apply(&mut self, world: &mut World) -> Result<(), PerturbError> {
        if self.pushes.is_empty() {
            return Ok(());
        }
        let n = world.robot_count();
        if self.active.len() != n {
            self.active = vec![false; n];
        }
        let (t, dt) = (world.time(), world.control_dt());
        // Accumulate per robot without allocating: robots with pushes are few; loop over them.
        for r in 0..n {
            let mut f = [0.0; 3];
            let mut any = false;
            for (p, dir) in self.pushes.iter().zip(self.resolved.iter_mut()) {
                if p.robot != r {
                    continue;
                }
                let m = p.force_over(t, dt);
                if m == 0.0 {
                    continue;
                }
                let d = *dir.get_or_insert_with(|| match (p.direction, p.direction.heading_angle()) {
                    (PushDirection::World(d), _) => d,
                    (_, a) => {
                        let yaw = world.base_state(r).map(|b| yaw_of(&b.quat)).unwrap_or(0.0);
                        let a = yaw + a.unwrap_or(0.0);
                        [a.cos(), a.sin()]
                    }
                });
                f[0] += m * d[0];
                f[1] += m * d[1];
                any = true;
            }
            if any || self.active[r] {
                world.set_base_force(r, f).map_err(|_| PerturbError::NoSuchRobot { index: r, count: n })?;
                self.active[r] = any;
            }
        }
        for p in &self.pushes {
            if p.robot >= n {
                return Err(PerturbError::NoSuchRobot { index: p.robot, count: n });
            }
        }
        Ok(())
    }
}

/// The pushes as a hook: before every tick, [`Pushes::apply`] (so a run through
/// [`crate::hook::Hooks::tick`] is bit-identical to calling `apply` and then [`World::tick`]).
impl TickHook for Pushes {
    fn before_tick(&mut self, world: &mut World) -> crate::Result<()> {
        Ok(self.apply(world)?)
    }
}

use crate::sensors::yaw_of;

/// splitmix64 step → uniform in [0, 1).
fn splitmix(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

/// `n` joint offsets uniform in `[−amplitude, amplitude]` rad, from `seed` (same seed → same
/// offsets, on every platform). `amplitude` must be finite and ≥ 0.
pub fn joint_offsets(seed: u64, n: usize, amplitude: f64) -> Result<Vec<f64>, PerturbError> {
    if !(amplitude.is_finite() && amplitude >= 0.0) {
        return Err(PerturbError::Range { name: "joint noise", expected: "radians >= 0", value: amplitude });
    }
    let mut s = seed ^ 0x4A01_7E5E;
    Ok((0..n).map(|_| amplitude * (2.0 * splitmix(&mut s) - 1.0)).collect())
}

/// A uniform number in `[lo, hi]` from `seed` (e.g. a trial's floor friction).
pub fn uniform(seed: u64, lo: f64, hi: f64) -> f64 {
    let mut s = seed ^ 0xF41C_7105;
    lo + (hi - lo) * splitmix(&mut s)
}

/// A standard normal number from two splitmix draws of `state` (Box–Muller).
fn gaussian(state: &mut u64) -> f64 {
    let u = splitmix(state).max(1e-300);
    let v = splitmix(state);
    (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
}

/// Noise and bias of one robot's IMU. Each reading adds the bias and white Gaussian noise of
/// the given standard deviation per axis; the noise is drawn from `seed` and the control tick,
/// so it is deterministic and a reading repeated within one tick is the same. The orientation's
/// bias is a fixed tilt of the measured frame (a mounting error: roll about X, then pitch about
/// Y of the IMU frame). No allocation.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct ImuNoise {
    /// Seed of the noise.
    pub seed: u64,
    /// Gyro noise, rad/s (standard deviation per axis).
    pub gyro_noise_rad_s: f64,
    /// Gyro bias, rad/s, IMU frame.
    pub gyro_bias_rad_s: [f64; 3],
    /// Accelerometer noise, m/s² (standard deviation per axis).
    pub accel_noise_m_s2: f64,
    /// Accelerometer bias, m/s², IMU frame.
    pub accel_bias_m_s2: [f64; 3],
    /// Orientation bias: roll and pitch of the measured frame against the true one, rad.
    pub tilt_bias_rad: [f64; 2],
}

impl ImuNoise {
    /// `r` with this noise and bias, at control tick `tick`.
    pub fn apply(&self, r: ImuReading, tick: u64) -> ImuReading {
        let mut st = self.seed ^ tick.wrapping_mul(0xD1B5_4A32_D192_ED03);
        let mut out = r;
        for ((g, gb), (a, ab)) in
            out.gyro.iter_mut().zip(&self.gyro_bias_rad_s).zip(out.accel.iter_mut().zip(&self.accel_bias_m_s2))
        {
            *g += gb + self.gyro_noise_rad_s * gaussian(&mut st);
            *a += ab + self.accel_noise_m_s2 * gaussian(&mut st);
        }
        let [bx, by] = self.tilt_bias_rad;
        if bx != 0.0 || by != 0.0 {
            let (sx, cx) = (0.5 * bx).sin_cos();
            let (sy, cy) = (0.5 * by).sin_cos();
            // Roll about X then pitch about Y of the IMU frame: q ⊗ qx ⊗ qy.
            let d = [cx * cy, sx * cy, cx * sy, sx * sy];
            out.quat = quat_mul(&r.quat, &d);
        }
        out
    }
}

fn quat_mul(a: &[f64; 4], b: &[f64; 4]) -> [f64; 4] {
    let [w1, x1, y1, z1] = *a;
    let [w2, x2, y2, z2] = *b;
    [
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ]
}

/// How one robot differs from its config: the sim-to-real randomisation of one trial.
/// [`Variation::default`] changes nothing.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Variation {
    /// Seed of the per-link mass draws.
    pub seed: u64,
    /// Servo position gain factor (the xm430 model: its P gain register; flat: `kp`).
    pub kp_scale: f64,
    /// Damping factor: the actuator's `kv` (the xm430 model: its back-EMF slope) and the joint
    /// damping.
    pub damping_scale: f64,
    /// Joint armature factor.
    pub armature_scale: f64,
    /// Every link's mass (and inertia) is scaled by its own factor drawn uniformly in
    /// `1 ± link_mass_spread` from `seed`.
    pub link_mass_spread: f64,
    /// Payload on the torso (root body), kg, at its centre of mass.
    pub payload_kg: f64,
    /// Torso centre-of-mass offset (x forward, y left, torso frame), m.
    pub com_offset_m: [f64; 2],
    /// Bus latency, control ticks (`None`: the config's).
    pub latency_ticks: Option<usize>,
    /// Servo supply voltage, V (`None`: the config's; the flat model has no voltage and ignores
    /// it).
    pub supply_voltage: Option<f64>,
    /// IMU noise and bias (`None`: exact readings).
    pub imu: Option<ImuNoise>,
}

impl Default for Variation {
    fn default() -> Self {
        Self {
            seed: 0,
            kp_scale: 1.0,
            damping_scale: 1.0,
            armature_scale: 1.0,
            link_mass_spread: 0.0,
            payload_kg: 0.0,
            com_offset_m: [0.0; 2],
            latency_ticks: None,
            supply_voltage: None,
            imu: None,
        }
    }
}

impl Variation {
    fn check(&self) -> Result<(), PerturbError> {
        let pos = |name, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(PerturbError::Range { name, expected: "a factor > 0", value: v })
            }
        };
        pos("servo kp factor", self.kp_scale)?;
        pos("damping factor", self.damping_scale)?;
        pos("armature factor", self.armature_scale)?;
        if !(self.link_mass_spread.is_finite() && (0.0..0.9).contains(&self.link_mass_spread)) {
            return Err(PerturbError::Range {
                name: "link mass spread",
                expected: "a fraction in [0, 0.9)",
                value: self.link_mass_spread,
            });
        }
        if !(self.payload_kg.is_finite() && self.payload_kg >= 0.0) {
            return Err(PerturbError::Range { name: "payload", expected: "kg >= 0", value: self.payload_kg });
        }
        if let Some(c) = self.com_offset_m.iter().find(|c| !(c.is_finite() && c.abs() <= 0.1)) {
            return Err(PerturbError::Range { name: "CoM offset", expected: "metres in [-0.1, 0.1]", value: *c });
        }
        if let Some(l) = self.latency_ticks {
            if l > 64 {
                return Err(PerturbError::Range { name: "latency", expected: "ticks <= 64", value: l as f64 });
            }
        }
        if let Some(v) = self.supply_voltage {
            if !(v.is_finite() && v > 0.0) {
                return Err(PerturbError::Range { name: "supply voltage", expected: "volts > 0", value: v });
            }
        }
        Ok(())
    }
}

impl World {
    /// Applies `v` to robot `index` (see [`Variation`]): servo gains, damping, armature, voltage
    /// and latency; the masses of the robot's links (each scaled with its inertia); the payload
    /// (added to the torso's mass, inertia scaled with it) and the torso's centre-of-mass
    /// offset; the IMU noise. MuJoCo's derived constants are then recomputed and the world is
    /// reset (every robot back to its standing pose). Call it right after [`World::new`],
    /// before other perturbations. Allocates (set-up, not per tick).
    pub fn apply_variation(&mut self, index: usize, v: &Variation) -> Result<(), PerturbError> {
        let count = self.robot_count();
        if index >= count {
            return Err(PerturbError::NoSuchRobot { index, count });
        }
        v.check()?;
        let robot = &mut self.robots[index];
        if let Some(m) = robot.motor {
            let m = MotorParams {
                position_p_gain: m.position_p_gain * v.kp_scale,
                supply_voltage: v.supply_voltage.unwrap_or(m.supply_voltage),
                ..m
            };
            robot.motor = Some(m);
            for (i, (g, p)) in robot.gains.iter_mut().zip(robot.p_gain.iter_mut()).enumerate() {
                *p *= v.kp_scale;
                let mj = MotorParams { position_p_gain: *p, ..m };
                robot.servo.set_joint_saturation_error(i, mj.saturation_error());
                *g = [mj.kp(), mj.kv() * v.damping_scale, mj.torque_limit_now()];
            }
        } else {
            for g in &mut robot.gains {
                g[0] *= v.kp_scale;
                g[1] *= v.damping_scale;
            }
        }
        if let Some(l) = v.latency_ticks {
            robot.servo.set_latency_ticks(l);
        }
        robot.imu_noise = v.imu;
        let root = robot.map.root_body;
        let dofs: Vec<usize> = robot.map.joints.iter().map(|j| j.dof_adr).collect();
        let acts: Vec<(usize, [f64; 3])> =
            robot.map.joints.iter().map(|j| j.actuator).zip(robot.gains.iter().copied()).collect();
        {
            // SAFETY: parameter values only; no size, index or address table changes.
            let model = unsafe { self.data.model_mut() };
            for &d in &dofs {
                let (damp, arm) = (model.dof_damping()[d], model.dof_armature()[d]);
                set_dof(model, d, Some(damp * v.damping_scale), Some(arm * v.armature_scale), None);
            }
            for &(a, g) in &acts {
                set_actuator(model, a, g[0], g[1], g[2]);
            }
            let bodies: Vec<usize> = (0..model.body_rootid().len())
                .filter(|&b| model.body_rootid()[b] as usize == root && model.body_mass()[b] > 0.0)
                .collect();
            let mut st = v.seed ^ 0x3A55_0F1E;
            for b in bodies {
                let f = 1.0 + v.link_mass_spread * (2.0 * splitmix(&mut st) - 1.0);
                let extra = if b == root { v.payload_kg } else { 0.0 };
                let m0 = model.body_mass()[b];
                let m1 = m0 * f + extra;
                let k = m1 / m0;
                // SAFETY: parameter values only.
                unsafe {
                    let mm = model.ffi_mut();
                    *mm.body_mass.add(b) = m1;
                    for i in 0..3 {
                        *mm.body_inertia.add(3 * b + i) *= k;
                    }
                    if b == root {
                        *mm.body_ipos.add(3 * b) += v.com_offset_m[0];
                        *mm.body_ipos.add(3 * b + 1) += v.com_offset_m[1];
                    }
                }
            }
        }
        self.data.set_const();
        self.reset();
        Ok(())
    }
}

#[cfg(test)]
mod variation_tests {
    use super::*;

    #[test]
    fn imu_noise_is_deterministic_per_tick_and_has_its_bias() {
        let n = ImuNoise {
            seed: 7,
            gyro_noise_rad_s: 0.01,
            gyro_bias_rad_s: [0.02, 0.0, 0.0],
            accel_noise_m_s2: 0.0,
            accel_bias_m_s2: [0.0, 0.0, 0.1],
            tilt_bias_rad: [0.0; 2],
        };
        let r = ImuReading { quat: [1.0, 0.0, 0.0, 0.0], gyro: [0.0; 3], accel: [0.0, 0.0, 9.81] };
        assert_eq!(n.apply(r, 5), n.apply(r, 5));
        assert_ne!(n.apply(r, 5).gyro, n.apply(r, 6).gyro);
        let mean: f64 = (0..4000).map(|k| n.apply(r, k).gyro[0]).sum::<f64>() / 4000.0;
        assert!((mean - 0.02).abs() < 0.001, "mean gyro x {mean}");
        let sd = ((0..4000).map(|k| (n.apply(r, k).gyro[1]).powi(2)).sum::<f64>() / 4000.0).sqrt();
        assert!((sd - 0.01).abs() < 0.001, "gyro y sd {sd}");
        assert!((n.apply(r, 3).accel[2] - 9.91).abs() < 1e-12);
    }

    #[test]
    fn tilt_bias_tilts_the_measured_frame() {
        let n = ImuNoise { tilt_bias_rad: [0.02, 0.0], ..ImuNoise::default() };
        let r = ImuReading { quat: [1.0, 0.0, 0.0, 0.0], gyro: [0.0; 3], accel: [0.0; 3] };
        let t = n.apply(r, 0).tilt();
        assert!((t - 0.02).abs() < 1e-9, "{t}");
    }
}
