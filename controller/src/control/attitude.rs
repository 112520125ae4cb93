//! Torso orientation on the host, from the gyro and accelerometer of a sensor board on the servo
//! bus (the OP3's OpenCR): a Mahony-type complementary filter turning [`BoardReading`]s into the
//! [`ImuReading`] the loop's [`super::sense::Sense`] carries, so fall detection, heading hold and
//! posture feedback run on hardware from the same code as in simulation.
//!
//! Per reading (period `dt`): the gyro, less its bias estimate, is integrated into the
//! orientation quaternion, and the error between the measured "up" (the specific force, about
//! `[0, 0, 9.81]` m/s² upright at rest) and the estimated one pulls roll and pitch back at rate
//! [`AttitudeConfig::kp`] per g of specific force. The correction is weighted by the specific
//! force's magnitude, neither normalised nor limited to readings near 1 g: during a steady walk
//! the torso's mean acceleration is zero, so the specific force averages to gravity over a gait
//! cycle, and only the magnitude-weighted correction averages to the true "up". Normalising, or
//! skipping the readings away from 1 g (a heel strike reaches 3.6 g), weights the phases of a
//! step unequally and biases the tilt: over 20 s of the shipped walk in MuJoCo the tilt error is
//! 1.30° at most (rms 0.61°) with the weighted correction against 1.66° (0.85°) with the band,
//! and on a faster 0.405 s gait cycle the band left it 5–6° nose up.
//! Readings above [`AttitudeConfig::max_accel_g`] (a hard impact) do not correct. Gravity says
//! nothing about yaw: yaw is the integrated gyro z and drifts with the remaining z bias. While
//! the robot is still (low rates, specific force close to gravity), the gyro bias of all three
//! axes is estimated with time constant [`AttitudeConfig::bias_tau_s`] (the wait for the start
//! confirmation calibrates it). The first still reading (or, after [`START_WAIT_S`] without one,
//! the first within [`AttitudeConfig::accel_band`]) sets roll and pitch from the accelerometer
//! directly, yaw 0; until then there is no estimate ([`Attitude::started`]).
//!
//! Frames and units: torso frame X forward, Y left, Z up (as [`firmware_bridge::sensors`]);
//! world frame Z up, yaw 0 at the first reading; quaternions `[w, x, y, z]` rotating torso
//! vectors into the world frame; rad, rad/s, m/s², s. Allocation-free.

use firmware_bridge::sensors::{BoardReading, ImuReading};

/// Standard gravity, m/s².
pub const GRAVITY: f64 = 9.806_65;

/// The filter starts from the first still reading, or after this long from the first one whose
/// specific force is within the band, s.
pub const START_WAIT_S: f64 = 0.5;

/// Gains and thresholds of the [`Attitude`] filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeConfig {
    /// Gravity correction of roll and pitch per g of specific force, 1/s (at rest the tilt error
    /// decays as `exp(−kp·t)`).
    pub kp: f64,
    /// Without a still reading, the filter starts only from a reading whose specific force is
    /// within this fraction of [`GRAVITY`] (0..1).
    pub accel_band: f64,
    /// Readings whose specific force exceeds this many g (1 g = [`GRAVITY`]) do not correct
    /// roll and pitch (a hard impact, e.g. a fall's).
    pub max_accel_g: f64,
    /// Time constant of the gyro-bias estimate while still, s (0: no bias estimate).
    pub bias_tau_s: f64,
    /// "Still": every gyro axis (less the bias) below this rate, rad/s ...
    pub still_rate_rad_s: f64,
    /// ... and the specific force within this of [`GRAVITY`], m/s².
    pub still_accel_m_s2: f64,
    /// The bias estimate is clamped to this per axis, rad/s.
    pub max_bias_rad_s: f64,
}

impl Default for AttitudeConfig {
    /// kp 0.5 /s, start band ±25 %, corrections from readings up to 4 g, bias time constant 2 s
    /// while still (below 0.06 rad/s and within 0.3 m/s² of gravity), bias at most 0.1 rad/s.
    /// kp: over 20 s of walking in MuJoCo (gait cycles of 0.405 s and 0.43 s), 0.4–0.6 /s gives
    /// the smallest tilt error (rms 0.6–0.8°); 2 /s doubles it (the walk's own accelerations
    /// leak in), 0.1 /s lets the gyro's errors last (rms 1.9°). The walks' specific force peaks
    /// at 3.1–3.6 g.
    fn default() -> Self {
        Self {
            kp: 0.5,
            accel_band: 0.25,
            max_accel_g: 4.0,
            bias_tau_s: 2.0,
            still_rate_rad_s: 0.06,
            still_accel_m_s2: 0.3,
            max_bias_rad_s: 0.1,
        }
    }
}

/// The filter's state (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attitude {
    cfg: AttitudeConfig,
    q: [f64; 4],
    bias: [f64; 3],
    started: bool,
    waited_s: f64,
}

fn norm3(v: &[f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn mul(a: &[f64; 4], b: &[f64; 4]) -> [f64; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

fn normalised(q: [f64; 4]) -> [f64; 4] {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if n > 0.0 && n.is_finite() {
        [q[0] / n, q[1] / n, q[2] / n, q[3] / n]
    } else {
        [1.0, 0.0, 0.0, 0.0]
    }
}

/// The orientation with yaw 0 whose "up" is the measured specific force `accel` (torso frame):
/// roll = atan2(a_y, a_z), pitch = atan2(−a_x, √(a_y² + a_z²)), Z-Y-X Euler angles.
pub fn level_from_accel(accel: &[f64; 3]) -> [f64; 4] {
    let [ax, ay, az] = *accel;
    let roll = ay.atan2(az);
    let pitch = (-ax).atan2((ay * ay + az * az).sqrt());
    let (sr, cr) = (0.5 * roll).sin_cos();
    let (sp, cp) = (0.5 * pitch).sin_cos();
    normalised([cr * cp, sr * cp, cr * sp, -sr * sp])
}

/// World "up" (Z) seen in the torso frame for orientation `q` (torso → world): `Rᵀ·[0, 0, 1]`.
fn up_in_body(q: &[f64; 4]) -> [f64; 3] {
    let [w, x, y, z] = *q;
    [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)]
}

impl Attitude {
    /// A filter with `cfg`, not yet started (upright, yaw 0, no bias).
    pub fn new(cfg: AttitudeConfig) -> Self {
        Self { cfg, q: [1.0, 0.0, 0.0, 0.0], bias: [0.0; 3], started: false, waited_s: 0.0 }
    }

    /// The orientation estimate, torso → world, `[w, x, y, z]`.
    pub fn quat(&self) -> [f64; 4] {
        self.q
    }

    /// The gyro bias estimate, rad/s, torso frame.
    pub fn bias(&self) -> [f64; 3] {
        self.bias
    }

    /// True once an accelerometer reading has set roll and pitch (before, [`Attitude::quat`] is
    /// no estimate).
    pub fn started(&self) -> bool {
        self.started
    }

    /// Feed one reading: `gyro` rad/s and `accel` m/s² (specific force), torso frame, `dt` s
    /// since the previous one. Non-finite readings or `dt` are skipped. Returns the orientation.
    pub fn update(&mut self, gyro: &[f64; 3], accel: &[f64; 3], dt: f64) -> [f64; 4] {
        let finite = gyro.iter().chain(accel).all(|v| v.is_finite());
        if !(finite && dt.is_finite() && dt >= 0.0) {
            return self.q;
        }
        let n = norm3(accel);
        if !self.started {
            let still = self.still(gyro, n);
            let near_g = (n - GRAVITY).abs() <= self.cfg.accel_band * GRAVITY;
            self.waited_s += dt;
            if still || (near_g && self.waited_s >= START_WAIT_S) {
                self.q = level_from_accel(accel);
                self.started = true;
            }
            return self.q;
        }
        let mut w = [gyro[0] - self.bias[0], gyro[1] - self.bias[1], gyro[2] - self.bias[2]];
        self.track_bias(&w, n, dt);
        if n <= self.cfg.max_accel_g * GRAVITY {
            // In g, not normalised (see the module docs).
            let a = [accel[0] / GRAVITY, accel[1] / GRAVITY, accel[2] / GRAVITY];
            let e = cross(&a, &up_in_body(&self.q));
            for (wi, ei) in w.iter_mut().zip(e) {
                *wi += self.cfg.kp * ei;
            }
        }
        let th = [w[0] * dt, w[1] * dt, w[2] * dt];
        let angle = norm3(&th);
        let dq = if angle > 1e-12 {
            let (s, c) = (0.5 * angle).sin_cos();
            [c, s * th[0] / angle, s * th[1] / angle, s * th[2] / angle]
        } else {
            [1.0, 0.5 * th[0], 0.5 * th[1], 0.5 * th[2]]
        };
        self.q = normalised(mul(&self.q, &dq));
        self.q
    }

    /// "Still": every rate of `w` (rad/s) and the specific force's magnitude `accel_norm` (m/s²)
    /// within the thresholds.
    fn still(&self, w: &[f64; 3], accel_norm: f64) -> bool {
        let c = &self.cfg;
        w.iter().all(|r| r.abs() < c.still_rate_rad_s) && (accel_norm - GRAVITY).abs() < c.still_accel_m_s2
    }

    /// While still, move the bias estimate toward the measured rate (`w`: gyro less bias).
    fn track_bias(&mut self, w: &[f64; 3], accel_norm: f64, dt: f64) {
        let c = self.cfg;
        if c.bias_tau_s <= 0.0 || !self.still(w, accel_norm) {
            return;
        }
        let a = (dt / c.bias_tau_s).min(1.0);
        for (b, r) in self.bias.iter_mut().zip(w) {
            *b = (*b + a * r).clamp(-c.max_bias_rad_s, c.max_bias_rad_s);
        }
    }

    /// Feed one board reading (see [`Attitude::update`]) and return it as the loop's
    /// [`ImuReading`]: this orientation, the board's gyro and accelerometer; `None` until the
    /// filter has started.
    pub fn reading(&mut self, b: &BoardReading, dt: f64) -> Option<ImuReading> {
        let quat = self.update(&b.gyro, &b.accel, dt);
        self.started.then_some(ImuReading { quat, gyro: b.gyro, accel: b.accel })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::feedback::pitch_roll;
    use firmware_bridge::sensors::{rotate, tilt_of, yaw_of};

    const DT: f64 = 0.008;

    /// Specific force in the torso frame for a torso at rest with orientation `q`.
    fn at_rest(q: &[f64; 4]) -> [f64; 3] {
        let conj = [q[0], -q[1], -q[2], -q[3]];
        let u = rotate(&conj, &[0.0, 0.0, GRAVITY]);
        [u[0], u[1], u[2]]
    }

    fn axis_angle(axis: [f64; 3], angle: f64) -> [f64; 4] {
        let (s, c) = (0.5 * angle).sin_cos();
        [c, s * axis[0], s * axis[1], s * axis[2]]
    }

    #[test]
    fn static_tilt_is_recovered_from_the_accelerometer() {
        // Pitched forward (nose down) 0.3 rad, rolled 0.2 rad (left side up).
        for (pitch, roll) in [(0.3, 0.0), (0.0, 0.2), (0.3, -0.2), (-0.4, 0.1)] {
            let truth = mul(&axis_angle([0.0, 1.0, 0.0], pitch), &axis_angle([1.0, 0.0, 0.0], roll));
            let a = at_rest(&truth);
            let mut f = Attitude::new(AttitudeConfig::default());
            let q = f.update(&[0.0; 3], &a, DT);
            let (p, r) = pitch_roll(&q);
            assert!((p - pitch).abs() < 1e-9 && (r - roll).abs() < 1e-9, "{pitch},{roll}: got {p},{r}");
            assert!(yaw_of(&q).abs() < 1e-9);
        }
    }

    #[test]
    fn signs_follow_the_torso_frame() {
        // Nose down: the accelerometer's X sees gravity's reaction backwards (−X); pitch > 0 about
        // +Y (left), the torso X axis points below the horizon in the world.
        let mut f = Attitude::new(AttitudeConfig::default());
        let q = f.update(&[0.0; 3], &[-GRAVITY * 0.3f64.sin(), 0.0, GRAVITY * 0.3f64.cos()], DT);
        assert!(rotate(&q, &[1.0, 0.0, 0.0])[2] < -0.29, "forward axis points down");
        assert!(pitch_roll(&q).0 > 0.29);
        // Right side down (roll > 0 about +X forward): gravity's reaction has a +Y component.
        let mut f = Attitude::new(AttitudeConfig::default());
        let q = f.update(&[0.0; 3], &[0.0, GRAVITY * 0.2f64.sin(), GRAVITY * 0.2f64.cos()], DT);
        assert!(rotate(&q, &[0.0, 1.0, 0.0])[2] > 0.19, "left axis points up");
        // Turning left (+Z rate) increases the yaw.
        let mut f = Attitude::new(AttitudeConfig::default());
        f.update(&[0.0; 3], &[0.0, 0.0, GRAVITY], DT);
        for _ in 0..125 {
            f.update(&[0.0, 0.0, 0.5], &[0.0, 0.0, GRAVITY], DT);
        }
        assert!((yaw_of(&f.quat()) - 0.5).abs() < 1e-9, "{}", yaw_of(&f.quat()));
    }

    #[test]
    fn a_rotation_is_integrated_from_the_gyro() {
        // Pitch forward at 0.5 rad/s for 1 s, gyro and accelerometer sampled at the start of each
        // period (as a board does): the estimate follows.
        let mut f = Attitude::new(AttitudeConfig::default());
        let mut truth = [1.0, 0.0, 0.0, 0.0];
        f.update(&[0.0; 3], &at_rest(&truth), DT);
        for _ in 0..125 {
            f.update(&[0.0, 0.5, 0.0], &at_rest(&truth), DT);
            truth = normalised(mul(&truth, &axis_angle([0.0, 1.0, 0.0], 0.5 * DT)));
        }
        let (p, _) = pitch_roll(&f.quat());
        assert!((p - 0.5).abs() < 1e-3, "pitch {p}");
        // A 90° yaw about world Z while pitched: yaw follows the gyro, tilt stays.
        let mut f = Attitude::new(AttitudeConfig::default());
        let tilted = axis_angle([0.0, 1.0, 0.0], 0.2);
        f.update(&[0.0; 3], &at_rest(&tilted), DT);
        let mut truth = tilted;
        let rate = std::f64::consts::FRAC_PI_2 / 2.0;
        for _ in 0..250 {
            // World-frame yaw rate seen in the torso frame.
            let conj = [truth[0], -truth[1], -truth[2], -truth[3]];
            let w = rotate(&conj, &[0.0, 0.0, rate]);
            f.update(&w, &at_rest(&truth), DT);
            truth = normalised(mul(&axis_angle([0.0, 0.0, 1.0], rate * DT), &truth));
        }
        let q = f.quat();
        assert!((yaw_of(&q) - yaw_of(&truth)).abs() < 1e-3, "{} vs {}", yaw_of(&q), yaw_of(&truth));
        assert!((tilt_of(&q) - 0.2).abs() < 1e-3, "{}", tilt_of(&q));
    }

    #[test]
    fn a_wrong_start_converges_and_shocks_are_ignored() {
        let mut f = Attitude::new(AttitudeConfig { kp: 1.0, ..AttitudeConfig::default() });
        f.update(&[0.0; 3], &[0.0, 0.0, GRAVITY], DT);
        // Tilted 0.3 rad about X while the gyro said nothing (e.g. the robot was tipped slowly).
        let truth = axis_angle([1.0, 0.0, 0.0], 0.3);
        for _ in 0..(5.0 / DT) as usize {
            f.update(&[0.0; 3], &at_rest(&truth), DT);
        }
        let (_, r) = pitch_roll(&f.quat());
        assert!((r - 0.3).abs() < 0.3 * (-4.0f64).exp(), "roll {r} after 5 s at kp 1/s");
        // A 5 g impact is above max_accel_g: no correction from it.
        let before = f.quat();
        f.update(&[0.0; 3], &[5.0 * GRAVITY, 0.0, 0.0], DT);
        assert!(f.quat().iter().zip(&before).all(|(a, b)| (a - b).abs() < 1e-12));
        let before = f.quat();
        // Non-finite readings are skipped.
        f.update(&[f64::NAN, 0.0, 0.0], &[0.0, 0.0, GRAVITY], DT);
        assert_eq!(f.quat(), before);
    }

    #[test]
    fn zero_mean_accelerations_of_a_walk_leave_the_tilt_level() {
        // Upright, not rotating, a fore-aft acceleration of zero mean over each 0.4 s cycle:
        // +0.2 g for 0.32 s, then −0.8 g for 0.08 s (a heel strike's short, hard braking). The
        // specific force averages to gravity over a cycle, so the estimate ripples about level.
        // A correction from the normalised specific force would settle 1.9° off, one from the
        // readings near 1 g only 11° off.
        let mut f = Attitude::new(AttitudeConfig::default());
        f.update(&[0.0; 3], &[0.0, 0.0, GRAVITY], DT);
        let (mut pitch_sum, mut n, mut tilt_max) = (0.0, 0, 0.0f64);
        for k in 0..(20.0 / DT) as usize {
            let ax = if k % 50 < 40 { 0.2 } else { -0.8 } * GRAVITY;
            f.update(&[0.0; 3], &[ax, 0.0, GRAVITY], DT);
            if k >= (10.0 / DT) as usize {
                pitch_sum += pitch_roll(&f.quat()).0;
                n += 1;
                tilt_max = tilt_max.max(tilt_of(&f.quat()));
            }
        }
        let mean = pitch_sum / n as f64;
        assert!(mean.abs() < 0.2f64.to_radians(), "mean pitch {:.3} deg", mean.to_degrees());
        assert!(tilt_max < 1.2f64.to_radians(), "tilt up to {:.3} deg", tilt_max.to_degrees());
    }

    #[test]
    fn gyro_bias_is_learnt_while_still_and_yaw_stops_drifting() {
        let bias = [0.01, -0.02, 0.03];
        let mut f = Attitude::new(AttitudeConfig::default());
        for _ in 0..(20.0 / DT) as usize {
            f.update(&bias, &[0.0, 0.0, GRAVITY], DT);
        }
        for (b, e) in f.bias().iter().zip(bias) {
            assert!((b - e).abs() < 1e-3, "{:?}", f.bias());
        }
        let yaw0 = yaw_of(&f.quat());
        for _ in 0..(10.0 / DT) as usize {
            f.update(&bias, &[0.0, 0.0, GRAVITY], DT);
        }
        assert!((yaw_of(&f.quat()) - yaw0).abs() < 2e-3, "yaw drift after calibration");
        // Without the bias estimate, the same 0.03 rad/s drifts 0.3 rad in 10 s.
        let mut g = Attitude::new(AttitudeConfig { bias_tau_s: 0.0, ..AttitudeConfig::default() });
        for _ in 0..(10.0 / DT) as usize {
            g.update(&bias, &[0.0, 0.0, GRAVITY], DT);
        }
        assert!((yaw_of(&g.quat()) - 0.3).abs() < 0.01, "{}", yaw_of(&g.quat()));
    }

    #[test]
    fn board_readings_become_imu_readings() {
        let mut f = Attitude::new(AttitudeConfig::default());
        let b =
            BoardReading { gyro: [0.1, 0.2, 0.3], accel: [0.0, 0.0, GRAVITY], voltage_v: 12.0, ..Default::default() };
        assert!(f.reading(&b, DT).is_none(), "not still (0.3 rad/s): no estimate yet");
        let still = BoardReading { gyro: [0.0; 3], ..b };
        let r = f.reading(&still, DT).unwrap();
        assert_eq!((r.gyro, r.accel), (still.gyro, still.accel));
        assert!(r.tilt() < 1e-9);
        // Never still: it starts after START_WAIT_S from a reading within the band.
        let mut g = Attitude::new(AttitudeConfig::default());
        let n = (START_WAIT_S / DT).ceil() as usize;
        assert!((0..n - 1).all(|_| g.reading(&b, DT).is_none()));
        assert!(g.reading(&b, DT).is_some());
    }
}

/// The filter against MuJoCo: the simulated IMU's gyro and accelerometer (noise-free, sampled
/// once per control tick) through the filter, against the simulation's own orientation.
#[cfg(all(test, feature = "sim"))]
mod sim_tests {
    use super::*;
    use firmware_bridge::sensors::{tilt_of, wrap_angle, yaw_of};

    /// Angle between the "up" directions (torso frame) of two orientations, rad.
    fn tilt_error(a: &[f64; 4], b: &[f64; 4]) -> f64 {
        let (u, v) = (up_in_body(a), up_in_body(b));
        (u[0] * v[0] + u[1] * v[1] + u[2] * v[2]).clamp(-1.0, 1.0).acos()
    }

    #[test]
    fn tracks_the_simulated_torso_over_20_s_of_walking() {
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("walk.csv");
        let s = crate::scenario::Scenario { duration_s: 20.0, ..Default::default() };
        let r = crate::scenario::Runner::new(&s).telemetry(Some(log.clone())).sim().unwrap();
        assert!(r.summary.robots[0].fall_tick.is_none());
        let text = std::fs::read_to_string(&log).unwrap();
        let mut lines = text.lines();
        let h: Vec<&str> = lines.next().unwrap().split(',').collect();
        let c = |n: &str| h.iter().position(|x| *x == n).unwrap();
        let cols =
            ["imu_qw", "imu_qx", "imu_qy", "imu_qz", "gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z"];
        let idx: Vec<usize> = cols.iter().map(|n| c(n)).collect();
        let rows: Vec<Vec<f64>> = lines
            .map(|l| l.split(',').collect::<Vec<_>>())
            .map(|f| idx.iter().map(|&i| f[i].parse().unwrap()).collect())
            .collect();
        assert_eq!(rows.len(), 2500);
        let dt = 1.0 / 125.0;
        let mut f = Attitude::new(AttitudeConfig::default());
        let yaw0 = yaw_of(&[rows[0][0], rows[0][1], rows[0][2], rows[0][3]]);
        let (mut tilt_max, mut tilt_sq, mut yaw_max, mut max_true_tilt) = (0.0f64, 0.0, 0.0f64, 0.0f64);
        let mut start = None;
        for k in 0..rows.len() - 1 {
            let x = &rows[k];
            f.update(&[x[4], x[5], x[6]], &[x[7], x[8], x[9]], dt);
            // No estimate until the filter has started (the simulated robot settles first).
            if !f.started() {
                continue;
            }
            start.get_or_insert(k);
            // The estimate after reading k is the orientation at tick k + 1.
            let y = &rows[k + 1];
            let truth = [y[0], y[1], y[2], y[3]];
            let e = tilt_error(&f.quat(), &truth);
            let yaw_e = wrap_angle(yaw_of(&f.quat()) - (yaw_of(&truth) - yaw0)).abs();
            tilt_max = tilt_max.max(e);
            tilt_sq += e * e;
            yaw_max = yaw_max.max(yaw_e);
            max_true_tilt = max_true_tilt.max(tilt_of(&truth));
        }
        let start = start.expect("the filter started");
        assert!(start < 125, "started at tick {start}: the robot is still within 1 s");
        let rms = (tilt_sq / (rows.len() - 1 - start) as f64).sqrt();
        let deg = 180.0 / std::f64::consts::PI;
        // Measured (kp 0.5 /s): tilt error max 1.5°, rms 0.6–0.7°; heading error max 0.3–1.6°
        // (gait cycles of 0.43 s and 0.405 s).
        println!(
            "attitude vs MuJoCo, 20 s walk from tick {start}: tilt error max {:.2} deg, rms {:.2} deg; heading error max {:.2} deg; true tilt up to {:.1} deg",
            tilt_max * deg,
            rms * deg,
            yaw_max * deg,
            max_true_tilt * deg
        );
        assert!(tilt_max < 3.0 / deg, "tilt error up to {:.2} deg", tilt_max * deg);
        assert!(rms < 1.5 / deg, "tilt error rms {:.2} deg", rms * deg);
        assert!(yaw_max < 3.0 / deg, "heading error up to {:.2} deg", yaw_max * deg);
    }
}
