//! The robot's planar pose from its own sensors (leg odometry): joint positions from the bus,
//! the IMU orientation and, where the plant has them, foot contacts. The same code runs in
//! `synergait sim` and `synergait run`; ground truth is used only for the start pose (the
//! scene placement in simulation; on hardware the start pose is the origin) and to measure the
//! estimate's error ([`super::odometry::EstimateCheck`]).
//!
//! Per tick ([`DeadReckoning::update`]):
//!
//! 1. **Leg kinematics.** Each leg's six bus joints (`l_hip_yaw` … `l_ank_roll`, `r_…`, the bus
//!    frame of [`crate::pattern::ik`]) give the ankle point relative to the torso origin, torso
//!    frame: the hip point (`±hip_y_m`, `hip_z_m`) plus [`leg_fk`].
//! 2. **Orientation.** The torso orientation rotates both vectors into world-oriented axes:
//!    its heading from the IMU, its tilt (roll, pitch) from the stance leg, taking the stance
//!    sole as flat on the floor (`tilt = "stance_foot"`, shipped: free of the attitude filter's
//!    tilt error, which made the estimate 2 % short on the hardware twin) or from the IMU
//!    (`tilt = "imu"`). The IMU yaw is offset once, at the first IMU reading, so that the
//!    estimate starts at the start pose's heading (in MuJoCo the offset is 0; on hardware the
//!    attitude filter starts at yaw 0, the start pose's). Without an IMU reading the last
//!    orientation is kept (upright at the start heading before the first one).
//! 3. **Stance foot.** From the contacts if the plant has them (`stance = "auto"` or
//!    `"contacts"`): the stance moves to the other foot once that foot carries more than
//!    `switch_load_share` of the feet's vertical load, or the stance foot has no contact while
//!    the other has. From the kinematics otherwise (`"kinematics"`, and on the OP3's bus, which
//!    has no contact sensors): the stance moves to the other foot once it is more than
//!    `switch_margin_m` lower than the stance foot (along world Z, from the torso), and then
//!    from the tick in which it came down to the stance foot's level (its touch-down): the
//!    hysteresis holds off chatter without delaying the hand-over.
//! 4. **Pose.** The stance foot's ankle point is held fixed on the floor (its world XY, the
//!    *anchor*, is set when the foot becomes the stance foot); the torso origin is the anchor
//!    minus the world-oriented torso→ankle vector's XY part. Over one tick this makes the
//!    torso's planar displacement minus the change of the stance foot's position in the
//!    yaw-levelled torso frame, rotated by the yaw, and it also accounts for turning about the
//!    stance foot. At a change of stance foot the new anchor is taken from the pose of the tick
//!    of the hand-over (kinematics: of the touch-down), so the estimate does not jump (by
//!    kinematics: only by what the lifting foot moved between touch-down and lift-off).
//! 5. **Velocity.** The mean velocity over the last `velocity_window_s` (a boxcar over one gait
//!    cycle cancels the side-to-side sway), world frame, m/s ([`VelocityWindow`]).
//!
//! Frames and units: world frame Z up (X forward at yaw 0, Y left); torso frame X forward, Y
//! left, Z up; metres, radians, seconds. Buffers are sized at set-up; a tick allocates nothing.

use firmware_bridge::sensors::{rotate, wrap_angle, yaw_of, FootContacts, ImuReading};
use firmware_bridge::JointState;
use serde::Deserialize;

use super::odometry::{EstimateCheck, EstimateSummary, OdometrySummary};
use super::pose::Pose2;
use super::sense::Sense;
use crate::pattern::ik::{leg_fk, LegAngles, LegGeometry, Side};

/// What fills [`super::sense::Sense::pose`] (`odometry.source`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PoseSource {
    /// The estimate from the robot's own sensors (this module).
    #[default]
    Estimate,
    /// The simulator's ground-truth base pose (none on hardware: the pose stays unknown).
    GroundTruth,
}

impl PoseSource {
    /// The config value: `estimate` or `ground_truth`.
    pub fn name(self) -> &'static str {
        match self {
            PoseSource::Estimate => "estimate",
            PoseSource::GroundTruth => "ground_truth",
        }
    }
}

/// How the stance foot is found (`odometry.stance`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StanceSource {
    /// The foot contacts where the plant has them (MuJoCo), else the kinematics.
    #[default]
    Auto,
    /// The foot contacts (falls back to the kinematics on a plant without them).
    Contacts,
    /// The lower foot by forward kinematics and the IMU, with hysteresis.
    Kinematics,
}

impl StanceSource {
    /// The config value: `auto`, `contacts` or `kinematics`.
    pub fn name(self) -> &'static str {
        match self {
            StanceSource::Auto => "auto",
            StanceSource::Contacts => "contacts",
            StanceSource::Kinematics => "kinematics",
        }
    }
}

/// Where the torso's tilt (roll and pitch) for the leg vectors comes from (`odometry.tilt`); the
/// heading is always the IMU's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TiltSource {
    /// The IMU orientation (on hardware: the attitude filter's).
    Imu,
    /// The stance leg's kinematics, taking the stance sole as flat on the floor (no IMU tilt
    /// error; the first tick uses the IMU).
    #[default]
    StanceFoot,
}

/// `[odometry]` of the control config: where the loop's pose comes from and how the estimate is
/// made.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OdometryConfig {
    /// What fills the loop's pose: `"estimate"` (default) or `"ground_truth"`.
    pub source: PoseSource,
    /// How the stance foot is found: `"auto"` (default), `"contacts"` or `"kinematics"`.
    pub stance: StanceSource,
    /// Torso tilt for the leg vectors: `"stance_foot"` (default) or `"imu"`.
    pub tilt: TiltSource,
    /// Contacts: the other foot becomes the stance foot once it carries more than this share of
    /// both feet's vertical load (0.5..1; above 0.5 is the hysteresis).
    pub switch_load_share: f64,
    /// Kinematics: the other foot becomes the stance foot once it is this much lower than the
    /// stance foot, m (the hysteresis).
    pub switch_margin_m: f64,
    /// Window of the velocity estimate, s (one gait cycle cancels the sway).
    pub velocity_window_s: f64,
    /// Leg dimensions, m (`[odometry.geometry]`; default: the OP3's, as `config/gaits/`).
    pub geometry: LegGeometry,
}

impl Default for OdometryConfig {
    /// Estimate, stance from contacts where there are any, tilt from the stance foot, load share
    /// 0.6, margin 3 mm,
    /// velocity over 0.6 s (the shipped gait's cycle), the OP3's legs.
    fn default() -> Self {
        Self {
            source: PoseSource::Estimate,
            stance: StanceSource::Auto,
            tilt: TiltSource::StanceFoot,
            switch_load_share: 0.6,
            switch_margin_m: 0.003,
            velocity_window_s: 0.6,
            geometry: LegGeometry::OP3,
        }
    }
}

impl OdometryConfig {
    /// Range checks: `Err((key, reason))` with the key under `odometry.`.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let range = |k: &str, v: f64, lo: f64, hi: f64| super::config::check_range("odometry", k, v, lo, hi);
        range("switch_load_share", self.switch_load_share, 0.5, 1.0)?;
        range("switch_margin_m", self.switch_margin_m, 0.0, 0.05)?;
        range("velocity_window_s", self.velocity_window_s, 0.05, 10.0)?;
        let g = &self.geometry;
        for (k, v) in [("thigh_m", g.thigh_m), ("shin_m", g.shin_m), ("hip_y_m", g.hip_y_m)] {
            if !(v.is_finite() && v > 0.0) {
                return Err((format!("odometry.geometry.{k}"), format!("expected a length > 0 m, found {v}")));
            }
        }
        for (k, v) in [("hip_z_m", g.hip_z_m), ("ankle_height_m", g.ankle_height_m)] {
            if !v.is_finite() {
                return Err((format!("odometry.geometry.{k}"), format!("expected a finite length in m, found {v}")));
            }
        }
        Ok(())
    }
}

/// The bus joints of one leg, in [`LegAngles::named`] order (`hip_yaw`, `hip_roll`,
/// `hip_pitch`, `knee`, `ank_pitch`, `ank_roll`), prefixed `l_` / `r_`.
pub const LEG_JOINTS: [&str; 6] = ["hip_yaw", "hip_roll", "hip_pitch", "knee", "ank_pitch", "ank_roll"];

/// The mean velocity over a sliding window of positions (preallocated ring buffer).
#[derive(Debug, Clone)]
pub struct VelocityWindow {
    buf: Vec<[f64; 2]>,
    head: usize,
    len: usize,
    dt: f64,
}

impl VelocityWindow {
    /// A window of `window_s` seconds at one sample every `dt` seconds (at least 2 samples).
    pub fn new(window_s: f64, dt: f64) -> Self {
        let n = ((window_s / dt).round() as usize).max(1) + 1;
        Self { buf: vec![[0.0; 2]; n], head: 0, len: 0, dt }
    }

    /// Add the position `p` (m, world frame) of this tick.
    pub fn push(&mut self, p: [f64; 2]) {
        self.head = (self.head + 1) % self.buf.len();
        self.buf[self.head] = p;
        self.len = (self.len + 1).min(self.buf.len());
    }

    /// Forget the positions (the next one starts a new window).
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Mean velocity over the window, m/s (`None` before two positions).
    pub fn velocity(&self) -> Option<[f64; 2]> {
        if self.len < 2 {
            return None;
        }
        let n = self.buf.len();
        let old = self.buf[(self.head + n + 1 - self.len) % n];
        let new = self.buf[self.head];
        let t = (self.len - 1) as f64 * self.dt;
        Some([(new[0] - old[0]) / t, (new[1] - old[1]) / t])
    }
}

/// The torso origin → ankle point vector of one leg, torso frame, m: the hip point plus the
/// forward kinematics of the bus-frame angles `q` ([`LEG_JOINTS`] order).
pub fn ankle_in_torso(g: &LegGeometry, side: Side, q: &[f64; 6]) -> [f64; 3] {
    let a = LegAngles { hip_yaw: q[0], hip_roll: q[1], hip_pitch: q[2], knee: q[3], ank_pitch: q[4], ank_roll: q[5] };
    let (_, p) = leg_fk(g, side, &a);
    [p[0], p[1] + side.sign() * g.hip_y_m, p[2] + g.hip_z_m]
}

/// Leg odometry of one robot (see the module docs). Allocation-free per tick.
#[derive(Debug, Clone)]
pub struct DeadReckoning {
    cfg: OdometryConfig,
    /// Bus indices of the left and right legs' joints, [`LEG_JOINTS`] order.
    idx: [[usize; 6]; 2],
    started: bool,
    /// 0 = left, 1 = right.
    stance: usize,
    anchor: [f64; 2],
    pose: Pose2,
    /// World yaw = IMU yaw + this, rad (set at the first IMU reading).
    yaw_offset: Option<f64>,
    /// The last orientation used (torso → world, with the offset), `[w, x, y, z]`.
    quat: [f64; 4],
    stance_changes: u64,
    used: StanceSource,
    /// Kinematics: the other foot's anchor from the tick it came below the stance foot.
    crossed: Option<[f64; 2]>,
    velocity: VelocityWindow,
}

impl DeadReckoning {
    /// The estimator for bus joints `names` at control period `dt` (s). Err: the first leg
    /// joint ([`LEG_JOINTS`], `l_`/`r_`) the bus does not have.
    pub fn new(cfg: &OdometryConfig, names: &[String], dt: f64) -> Result<Self, String> {
        let mut idx = [[0usize; 6]; 2];
        for (s, side) in [Side::Left, Side::Right].into_iter().enumerate() {
            for (j, suffix) in LEG_JOINTS.iter().enumerate() {
                let want = format!("{}{suffix}", side.prefix());
                idx[s][j] = names.iter().position(|n| *n == want).ok_or(want)?;
            }
        }
        Ok(Self {
            cfg: *cfg,
            idx,
            started: false,
            stance: 0,
            anchor: [0.0; 2],
            pose: Pose2::default(),
            yaw_offset: None,
            quat: [1.0, 0.0, 0.0, 0.0],
            stance_changes: 0,
            used: StanceSource::Kinematics,
            crossed: None,
            velocity: VelocityWindow::new(cfg.velocity_window_s, dt),
        })
    }

    /// True once the first tick has set the start pose.
    pub fn started(&self) -> bool {
        self.started
    }

    /// The estimated pose, world frame (the start pose before the first tick).
    pub fn pose(&self) -> Pose2 {
        self.pose
    }

    /// The mean velocity over the window, m/s, world frame.
    pub fn velocity(&self) -> Option<[f64; 2]> {
        self.velocity.velocity()
    }

    /// Changes of stance foot so far.
    pub fn stance_changes(&self) -> u64 {
        self.stance_changes
    }

    /// The stance foot now.
    pub fn stance(&self) -> Side {
        if self.stance == 0 {
            Side::Left
        } else {
            Side::Right
        }
    }

    /// How the stance foot was found in the last tick (`Contacts` or `Kinematics`).
    pub fn stance_source(&self) -> StanceSource {
        self.used
    }

    /// One tick: joint states (bus order), the IMU and contacts where the plant has them, and the
    /// start pose (used by the first tick only; world frame). Returns the estimated pose. A tick
    /// with a non-finite joint position or orientation keeps the last pose.
    pub fn update(
        &mut self,
        joints: &[JointState],
        imu: Option<&ImuReading>,
        contacts: Option<&FootContacts>,
        start: Pose2,
    ) -> Pose2 {
        if !self.started {
            self.pose = start;
            let (s, c) = (0.5 * start.yaw).sin_cos();
            self.quat = [c, 0.0, 0.0, s];
        }
        if let Some(i) = imu.filter(|i| i.quat.iter().all(|v| v.is_finite())) {
            let heading = self.pose.yaw;
            let off = *self.yaw_offset.get_or_insert_with(|| wrap_angle(heading - yaw_of(&i.quat)));
            let (s, c) = (0.5 * off).sin_cos();
            let [w, x, y, z] = i.quat;
            // q_offset (about Z) ⊗ q_imu.
            self.quat = [c * w - s * z, c * x - s * y, c * y + s * x, c * z + s * w];
        }
        let mut qs = [[0.0; 6]; 2];
        for (s, q) in qs.iter_mut().enumerate() {
            for (j, &b) in self.idx[s].iter().enumerate() {
                q[j] = joints.get(b).map_or(f64::NAN, |x| x.position);
            }
            if !q.iter().all(|v| v.is_finite()) {
                return self.pose;
            }
        }
        let orient = match (self.cfg.tilt, self.started) {
            (TiltSource::StanceFoot, true) => {
                let side = if self.stance == 0 { Side::Left } else { Side::Right };
                // Torso relative to a level frame turned with the stance sole, yaw removed,
                // then turned to the IMU heading.
                let m = conj(sole_quat(side, &qs[self.stance]));
                let tilt = qmul(qz(-yaw_of(&m)), m);
                qmul(qz(yaw_of(&self.quat)), tilt)
            }
            _ => self.quat,
        };
        let mut feet = [[0.0; 3]; 2];
        for (s, side) in [Side::Left, Side::Right].into_iter().enumerate() {
            feet[s] = rotate(&orient, &ankle_in_torso(&self.cfg.geometry, side, &qs[s]));
        }
        if !self.started {
            self.stance = self.initial_stance(&feet, contacts);
            self.anchor = [start.x + feet[self.stance][0], start.y + feet[self.stance][1]];
            self.started = true;
        }
        let a = feet[self.stance];
        let (x, y) = (self.anchor[0] - a[0], self.anchor[1] - a[1]);
        if let Some(anchor) = self.next_stance(&feet, contacts, [x, y]) {
            self.stance = 1 - self.stance;
            self.anchor = anchor;
            self.stance_changes += 1;
        }
        let a = feet[self.stance];
        let (x, y) = (self.anchor[0] - a[0], self.anchor[1] - a[1]);
        self.pose = Pose2 { x, y, yaw: yaw_of(&self.quat) };
        self.velocity.push([x, y]);
        self.pose
    }

    fn contacts_used<'a>(&self, contacts: Option<&'a FootContacts>) -> Option<&'a FootContacts> {
        match self.cfg.stance {
            StanceSource::Kinematics => None,
            StanceSource::Auto | StanceSource::Contacts => contacts,
        }
    }

    fn initial_stance(&self, feet: &[[f64; 3]; 2], contacts: Option<&FootContacts>) -> usize {
        if let Some(c) = self.contacts_used(contacts) {
            let l = load(&c.left);
            let r = load(&c.right);
            if l + r > 0.0 {
                return usize::from(r > l);
            }
        }
        usize::from(feet[1][2] < feet[0][2])
    }

    /// The other foot's anchor if the stance moves to it this tick; `xy` is this tick's pose
    /// from the present stance foot.
    fn next_stance(&mut self, feet: &[[f64; 3]; 2], contacts: Option<&FootContacts>, xy: [f64; 2]) -> Option<[f64; 2]> {
        let (cur, other) = (self.stance, 1 - self.stance);
        let here = [xy[0] + feet[other][0], xy[1] + feet[other][1]];
        if let Some(c) = self.contacts_used(contacts) {
            self.used = StanceSource::Contacts;
            self.crossed = None;
            let f = [&c.left, &c.right];
            let l = [load(f[0]), load(f[1])];
            let total = l[0] + l[1];
            let moved = (f[other].in_contact && !f[cur].in_contact)
                || (total > 0.0 && l[other] > self.cfg.switch_load_share * total);
            return moved.then_some(here);
        }
        self.used = StanceSource::Kinematics;
        // The other foot's anchor is taken when it comes down to the stance foot's level (the
        // touch-down); the stance moves to it once it is `switch_margin_m` lower (the stance
        // foot has lifted), from that anchor: the hysteresis without the delay.
        if feet[other][2] >= feet[cur][2] {
            self.crossed = None;
            return None;
        }
        let anchor = *self.crossed.get_or_insert(here);
        if feet[other][2] < feet[cur][2] - self.cfg.switch_margin_m {
            self.crossed = None;
            return Some(anchor);
        }
        None
    }
}

/// What the robot loop holds: the estimator, the pose it fills into [`Sense`] (estimate or
/// ground truth, `odometry.source`) with the velocity over the window, and the estimate's check
/// against ground truth.
#[derive(Debug, Clone)]
pub struct PoseTracker {
    source: PoseSource,
    estimator: Option<DeadReckoning>,
    truth_velocity: VelocityWindow,
    check: EstimateCheck,
}

impl PoseTracker {
    /// For bus joints `names` at control period `dt` (s). With `source = "estimate"` a bus
    /// without the legs' joints is an error (`Err((key, reason))`); with `"ground_truth"` the
    /// estimate then just does not run.
    pub fn new(cfg: &OdometryConfig, names: &[String], dt: f64) -> Result<Self, (String, String)> {
        let estimator = match (DeadReckoning::new(cfg, names, dt), cfg.source) {
            (Ok(e), _) => Some(e),
            (Err(j), PoseSource::Estimate) => {
                return Err((
                    "odometry.source".into(),
                    format!("\"estimate\" needs the leg joints on the bus, and '{j}' is not one of them (set source = \"ground_truth\")"),
                ))
            }
            (Err(_), PoseSource::GroundTruth) => None,
        };
        Ok(Self {
            source: cfg.source,
            estimator,
            truth_velocity: VelocityWindow::new(cfg.velocity_window_s, dt),
            check: EstimateCheck::new(cfg.source.name()),
        })
    }

    /// One tick, after the plant has filled `sense`: runs the estimate (its start pose is the
    /// first ground-truth sample, the scene placement, else the origin) and sets `sense.pose` and
    /// `sense.velocity` from the configured source.
    pub fn update(&mut self, sense: &mut Sense) {
        let truth = sense.base.map(|b| Pose2 { x: b.position[0], y: b.position[1], yaw: yaw_of(&b.quat) });
        if let Some(t) = truth {
            self.truth_velocity.push(t.xy());
        }
        let est = self.estimator.as_mut().map(|e| {
            let p = e.update(&sense.joints, sense.imu.as_ref(), sense.contacts.as_ref(), truth.unwrap_or_default());
            (p, e.velocity(), e.stance_source().name(), e.stance_changes())
        });
        if let Some((p, v, stance, changes)) = est {
            self.check.update(&p, stance, changes, sense.base.as_ref());
            self.check.update_velocity(v, truth.and(self.truth_velocity.velocity()));
        }
        (sense.pose, sense.velocity) = match (self.source, est) {
            (PoseSource::Estimate, Some((p, v, _, _))) => (Some(p), v),
            (PoseSource::Estimate, None) => (None, None),
            (PoseSource::GroundTruth, _) => (truth, truth.and(self.truth_velocity.velocity())),
        };
    }

    /// The estimate against the ground truth summarised in `truth` (the same run's).
    pub fn summary(&self, truth: &OdometrySummary) -> EstimateSummary {
        self.check.summary(truth)
    }
}

/// Quaternion product `a ⊗ b`, `[w, x, y, z]`.
fn qmul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

/// The conjugate (inverse rotation) of a unit quaternion.
fn conj(q: [f64; 4]) -> [f64; 4] {
    [q[0], -q[1], -q[2], -q[3]]
}

/// Rotation by `a` rad about one axis (`k` = 1: X, 2: Y, 3: Z).
fn axis(k: usize, a: f64) -> [f64; 4] {
    let (s, c) = (0.5 * a).sin_cos();
    let mut q = [c, 0.0, 0.0, 0.0];
    q[k] = s;
    q
}

fn qz(a: f64) -> [f64; 4] {
    axis(3, a)
}

/// The sole's orientation in the torso frame (sole → torso) from one leg's bus-frame angles `q`
/// ([`LEG_JOINTS`] order): hip yaw about Z, hip roll about X, the pitch joints about Y, ankle
/// roll about X, with the signs of [`crate::pattern::ik`].
pub fn sole_quat(side: Side, q: &[f64; 6]) -> [f64; 4] {
    let s = side.sign();
    let pitch = s * (q[2] + q[3]) - s * q[4];
    qmul(qmul(qmul(qz(-q[0]), axis(1, -q[1])), axis(2, pitch)), axis(1, q[5]))
}

/// A foot's vertical load, N (0 without contact).
fn load(c: &firmware_bridge::sensors::FootContact) -> f64 {
    if c.in_contact && c.force[2].is_finite() {
        c.force[2].max(0.0)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pattern::ik::{leg_ik, FootTarget};
    use firmware_bridge::sensors::FootContact;

    fn yaw_cs(yaw: f64) -> [f64; 2] {
        let (s, c) = yaw.sin_cos();
        [c, s]
    }

    /// `v` turned by the yaw `[cos, sin]` about Z.
    fn turn(cs: [f64; 2], v: [f64; 3]) -> [f64; 3] {
        [cs[0] * v[0] - cs[1] * v[1], cs[1] * v[0] + cs[0] * v[1], v[2]]
    }

    fn names() -> Vec<String> {
        let mut v = vec!["head_pan".to_string()];
        for p in ["r_", "l_"] {
            for j in LEG_JOINTS {
                v.push(format!("{p}{j}"));
            }
        }
        v
    }

    /// Bus joint states for ankle points `feet` (torso frame, relative to the torso origin, m).
    fn joints(names: &[String], feet: [[f64; 3]; 2]) -> Vec<JointState> {
        let g = LegGeometry::OP3;
        let mut out = vec![JointState::default(); names.len()];
        for (s, side) in [Side::Left, Side::Right].into_iter().enumerate() {
            let f = feet[s];
            let t = FootTarget { ankle: [f[0], f[1] - side.sign() * g.hip_y_m, f[2] - g.hip_z_m], yaw: 0.0 };
            let a = leg_ik(&g, side, &t, 0.0).unwrap();
            for (suffix, v) in a.named() {
                let k = names.iter().position(|n| *n == format!("{}{suffix}", side.prefix())).unwrap();
                out[k].position = v;
            }
        }
        out
    }

    fn imu(yaw: f64) -> ImuReading {
        let (s, c) = (0.5 * yaw).sin_cos();
        ImuReading { quat: [c, 0.0, 0.0, s], ..Default::default() }
    }

    fn contact(fz: f64) -> FootContact {
        FootContact { in_contact: fz > 0.0, points: u32::from(fz > 0.0), force: [0.0, 0.0, fz] }
    }

    #[test]
    fn ankle_in_torso_inverts_the_ik_with_the_hip_offsets() {
        let n = names();
        let feet = [[0.02, 0.05, -0.22], [-0.03, -0.04, -0.21]];
        let q = joints(&n, feet);
        let dr = DeadReckoning::new(&OdometryConfig::default(), &n, 0.008).unwrap();
        for (s, side) in [Side::Left, Side::Right].into_iter().enumerate() {
            let mut a = [0.0; 6];
            for (j, &b) in dr.idx[s].iter().enumerate() {
                a[j] = q[b].position;
            }
            let p = ankle_in_torso(&LegGeometry::OP3, side, &a);
            for k in 0..3 {
                assert!((p[k] - feet[s][k]).abs() < 1e-9, "{side:?}: {p:?} vs {:?}", feet[s]);
            }
        }
    }

    #[test]
    fn a_foot_held_still_gives_the_torso_motion() {
        // The torso walks 0.1 m along its heading (yaw 30°) and 0.02 m to the left over a
        // left foot that stays put on the floor; the right foot swings (lifted, so not stance).
        let n = names();
        let yaw = 30f64.to_radians();
        let start = Pose2 { x: 1.0, y: -2.0, yaw };
        let cs = yaw_cs(yaw);
        let foot_w = {
            let v = turn(cs, [0.05, 0.045, -0.22]);
            [start.x + v[0], start.y + v[1]]
        };
        let mut dr = DeadReckoning::new(&OdometryConfig::default(), &n, 0.008).unwrap();
        let steps = 50;
        for k in 0..=steps {
            let s = k as f64 / steps as f64;
            let body = turn(cs, [0.1 * s, 0.02 * s, 0.0]);
            let torso = [start.x + body[0], start.y + body[1]];
            // The left foot in the torso frame: its world position minus the torso's, rotated back.
            let d = [foot_w[0] - torso[0], foot_w[1] - torso[1]];
            let local = [cs[0] * d[0] + cs[1] * d[1], -cs[1] * d[0] + cs[0] * d[1], -0.22];
            let right = [0.05 * s, -0.045, -0.19];
            let c = FootContacts { left: contact(30.0), right: contact(0.0) };
            let p = dr.update(&joints(&n, [local, right]), Some(&imu(yaw)), Some(&c), start);
            assert!((p.x - torso[0]).abs() < 1e-9 && (p.y - torso[1]).abs() < 1e-9, "tick {k}: {p:?} vs {torso:?}");
            assert!((p.yaw - yaw).abs() < 1e-12);
        }
        assert_eq!((dr.stance(), dr.stance_changes()), (Side::Left, 0));
        // Velocity: 0.1 m forward + 0.02 m left over 50 ticks of 8 ms (all inside the 0.6 s window).
        let v = dr.velocity().unwrap();
        let want = turn(cs, [0.1 / 0.4, 0.02 / 0.4, 0.0]);
        assert!((v[0] - want[0]).abs() < 1e-9 && (v[1] - want[1]).abs() < 1e-9, "{v:?} vs {want:?}");
    }

    /// A walk of `steps` steps on a flat floor, the feet planted in turn: each step the swing
    /// foot lifts, moves to `step / 2` in front of the stance foot and comes down while the
    /// torso advances by `step / 2`. Returns the estimator, the true torso X at the end and the
    /// estimate's error per tick.
    fn walk(cfg: &OdometryConfig, with_contacts: bool, steps: usize, step: f64) -> (DeadReckoning, f64, Vec<f64>) {
        let n = names();
        let mut dr = DeadReckoning::new(cfg, &n, 0.008).unwrap();
        // World X of each foot's ankle point (left, right) and of the torso origin.
        let mut foot = [0.0f64, 0.0f64];
        let mut torso = 0.0;
        let ticks = 40;
        let mut errors = vec![];
        for i in 0..steps {
            let swing = if i % 2 == 0 { 1 } else { 0 };
            let stance = 1 - swing;
            let (from, to, t0) = (foot[swing], foot[stance] + 0.5 * step, torso);
            for k in 1..=ticks {
                let s = k as f64 / ticks as f64;
                torso = t0 + 0.5 * step * s;
                // Lift first, then move forward, then come down.
                let lift = 0.03 * (std::f64::consts::PI * s).sin();
                foot[swing] = from + (to - from) * ((s - 0.2) / 0.6).clamp(0.0, 1.0);
                let mut local = [[0.0; 3]; 2];
                for (f, l) in local.iter_mut().enumerate() {
                    let y = if f == 0 { 0.045 } else { -0.045 };
                    let z = if f == swing { -0.22 + lift } else { -0.22 };
                    *l = [foot[f] - torso, y, z];
                }
                let mut loads = [15.0, 15.0];
                if lift > 1e-3 {
                    loads[stance] = 30.0;
                    loads[swing] = 0.0;
                }
                let c = FootContacts { left: contact(loads[0]), right: contact(loads[1]) };
                // The start pose (used by the first tick only) is the true one.
                let start = Pose2 { x: torso, y: 0.0, yaw: 0.0 };
                let p = dr.update(&joints(&n, local), Some(&imu(0.0)), with_contacts.then_some(&c), start);
                errors.push(p.x - torso);
                assert!(p.y.abs() < 1e-9);
            }
        }
        (dr, torso, errors)
    }

    #[test]
    fn stance_changes_do_not_jump_with_contacts_or_kinematics() {
        for (contacts, stance) in
            [(true, StanceSource::Auto), (false, StanceSource::Auto), (true, StanceSource::Kinematics)]
        {
            let cfg = OdometryConfig { stance, ..OdometryConfig::default() };
            let (dr, torso, errors) = walk(&cfg, contacts, 6, 0.05);
            assert!((torso - 0.15).abs() < 1e-12);
            let worst = errors.iter().fold(0.0f64, |m, e| m.max(e.abs()));
            assert!(worst < 1e-9, "contacts {contacts} {stance:?}: worst error {worst} m");
            assert!(dr.stance_changes() >= 5, "{} changes", dr.stance_changes());
            let used = if contacts && stance != StanceSource::Kinematics {
                StanceSource::Contacts
            } else {
                StanceSource::Kinematics
            };
            assert_eq!(dr.stance_source(), used);
        }
    }

    #[test]
    fn a_turn_on_the_stance_foot_moves_the_torso_around_it() {
        // The torso yaws by up to 0.4 rad about the planted left ankle point, the legs rigid: the
        // torso origin moves on a circle of radius 0.045 m around that ankle point.
        let n = names();
        let mut dr = DeadReckoning::new(&OdometryConfig::default(), &n, 0.008).unwrap();
        let q = joints(&n, [[0.0, 0.045, -0.22], [0.0, -0.045, -0.19]]);
        let c = FootContacts { left: contact(30.0), right: contact(0.0) };
        for k in 0..=20 {
            let yaw = 0.02 * k as f64;
            let p = dr.update(&q, Some(&imu(yaw)), Some(&c), Pose2::default());
            let want = [0.045 * yaw.sin(), 0.045 * (1.0 - yaw.cos())];
            assert!((p.x - want[0]).abs() < 1e-9 && (p.y - want[1]).abs() < 1e-9, "{p:?} vs {want:?}");
            assert!((p.yaw - yaw).abs() < 1e-12);
        }
    }

    #[test]
    fn the_stance_foot_gives_the_torso_tilt_the_imu_gets_wrong() {
        // Both legs solved for level ankle targets with the torso leaning forward by 0.2 rad
        // (soles flat): the stance sole's orientation gives that lean back.
        let g = LegGeometry::OP3;
        let n = names();
        let lean = 0.2;
        let targets = [[0.01, 0.0, -0.2], [-0.01, 0.0, -0.2]];
        let solve = |lean: f64| {
            let mut out = vec![JointState::default(); n.len()];
            for (s, side) in [Side::Left, Side::Right].into_iter().enumerate() {
                let a = leg_ik(&g, side, &FootTarget { ankle: targets[s], yaw: 0.0 }, lean).unwrap();
                for (suffix, v) in a.named() {
                    let k = n.iter().position(|j| *j == format!("{}{suffix}", side.prefix())).unwrap();
                    out[k].position = v;
                }
            }
            out
        };
        let q = solve(lean);
        let leg = |side: Side, q: &[JointState]| {
            let mut a = [0.0; 6];
            for (j, suffix) in LEG_JOINTS.iter().enumerate() {
                a[j] = q[n.iter().position(|x| *x == format!("{}{suffix}", side.prefix())).unwrap()].position;
            }
            a
        };
        let m = conj(sole_quat(Side::Left, &leg(Side::Left, &q)));
        let nose = rotate(&m, &[1.0, 0.0, 0.0]);
        assert!((nose[2] + lean.sin()).abs() < 1e-9 && nose[1].abs() < 1e-9, "{nose:?}");
        // The torso pitches about its hips over the fixed ankles while the IMU stays upright
        // (wrong): with the tilt from the stance foot the torso origin moves by −hip_z·sin(lean).
        for (tilt, want) in [(TiltSource::StanceFoot, -g.hip_z_m * lean.sin()), (TiltSource::Imu, f64::NAN)] {
            let cfg = OdometryConfig { tilt, ..OdometryConfig::default() };
            let mut dr = DeadReckoning::new(&cfg, &n, 0.008).unwrap();
            dr.update(&solve(0.0), Some(&imu(0.0)), None, Pose2::default());
            let p = dr.update(&q, Some(&imu(0.0)), None, Pose2::default());
            if want.is_finite() {
                assert!((p.x - want).abs() < 1e-9 && p.y.abs() < 1e-9, "{tilt:?}: {p:?}, want x = {want}");
            } else {
                assert!((p.x + g.hip_z_m * lean.sin()).abs() > 1e-3, "the upright IMU misses the lean: {p:?}");
            }
        }
    }

    #[test]
    fn the_imu_yaw_is_offset_to_the_start_heading_and_bad_input_keeps_the_pose() {
        let n = names();
        let mut dr = DeadReckoning::new(&OdometryConfig::default(), &n, 0.008).unwrap();
        let q = joints(&n, [[0.0, 0.045, -0.22], [0.0, -0.045, -0.22]]);
        let start = Pose2 { x: 0.5, y: 0.25, yaw: 1.0 };
        // Hardware-like: no IMU in the first tick, then one that starts at yaw 0.
        let p = dr.update(&q, None, None, start);
        assert!((p.yaw - 1.0).abs() < 1e-12 && (p.x - 0.5).abs() < 1e-12, "{p:?}");
        let p = dr.update(&q, Some(&imu(0.0)), None, Pose2::default());
        assert!((p.yaw - 1.0).abs() < 1e-12 && (p.y - 0.25).abs() < 1e-12, "{p:?}");
        let p = dr.update(&q, Some(&imu(0.2)), None, Pose2::default());
        assert!((p.yaw - 1.2).abs() < 1e-12, "{p:?}");
        let mut bad = q.clone();
        bad[3].position = f64::NAN;
        assert_eq!(dr.update(&bad, Some(&imu(0.3)), None, Pose2::default()), p);
        let short = &q[..2];
        assert_eq!(dr.update(short, Some(&imu(0.3)), None, Pose2::default()), p);
    }

    #[test]
    fn a_bus_without_the_leg_joints_is_named_and_the_config_is_range_checked() {
        let mut n = names();
        n.retain(|j| j != "l_knee");
        assert_eq!(DeadReckoning::new(&OdometryConfig::default(), &n, 0.008).unwrap_err(), "l_knee");
        let c = OdometryConfig { switch_load_share: 0.4, ..OdometryConfig::default() };
        assert_eq!(c.validate().unwrap_err().0, "odometry.switch_load_share");
        let mut c = OdometryConfig::default();
        c.geometry.shin_m = 0.0;
        assert_eq!(c.validate().unwrap_err().0, "odometry.geometry.shin_m");
        assert!(OdometryConfig::default().validate().is_ok());
        let c: OdometryConfig =
            toml::from_str("source = \"ground_truth\"\nstance = \"kinematics\"\ntilt = \"imu\"").unwrap();
        assert_eq!(c.tilt, TiltSource::Imu);
        assert_eq!(
            (c.source, c.stance, c.geometry),
            (PoseSource::GroundTruth, StanceSource::Kinematics, LegGeometry::OP3)
        );
        assert!(toml::from_str::<OdometryConfig>("source = \"gps\"").is_err());
    }

    #[test]
    fn the_velocity_window_is_the_mean_over_its_length() {
        let mut w = VelocityWindow::new(0.04, 0.01);
        assert_eq!(w.velocity(), None);
        for k in 0..10 {
            let t = k as f64 * 0.01;
            w.push([t * t, -t]);
        }
        // Last 5 samples: t = 0.05..0.09.
        let v = w.velocity().unwrap();
        assert!(
            (v[0] - (0.09f64.powi(2) - 0.05f64.powi(2)) / 0.04).abs() < 1e-12 && (v[1] + 1.0).abs() < 1e-12,
            "{v:?}"
        );
        w.clear();
        assert_eq!(w.velocity(), None);
    }
}
