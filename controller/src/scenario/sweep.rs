//! The robustness protocol in MuJoCo (`synergait sweep`; feature `sim`).
//!
//! - **Walk trials** (`--trials`, 20): seeds `seed, seed+1, …`; each draws its floor friction
//!   uniformly from `[--friction-min, --friction-max]` (0.6–1.2) and its initial joint offsets
//!   uniformly from ±`--joint-noise` (0.05 rad), both from the trial seed, which also sets the
//!   initial oscillator phase. A trial *walks* if it runs `--duration` (60 s) without a fall.
//! - **Push trials** (`--push-trials`, 10): seeds `seed+1000, …`, nominal floor and pose; a push
//!   of `--push-ns` (0.5 N·s) over 0.1 s on the torso at `--push-at` (default mid-run), toward
//!   `--push-dir` of the robot's heading: `sideways` (the default: left and right alternately),
//!   `left`, `right`, `forward`, `backward`, or `any` (an angle drawn uniformly per trial from
//!   its seed, recorded). *Survived* = no fall to the end.
//! - **Randomised** (`--randomize`): every trial (walk and push) also draws, from its seed, the
//!   sim-to-real variation of [`RandomRanges`] (servo kp, damping and armature factors, link
//!   masses, a torso payload and centre-of-mass offset, floor friction, bus latency, supply
//!   voltage, IMU noise and bias; ranges from `--ranges FILE`'s `[randomize]` table, else the
//!   defaults), recorded in the trial's `variation` and `friction`.
//!
//! Trials run in parallel on the machine's threads (`--threads`), each with its own world and
//! generator, and are deterministic per seed. A trial is a [`Scenario`] run by a [`Runner`]. The
//! report prints as a table (kind, seed, friction, noise, push,
//! survived, distance, speed, drift, fall time) and the totals, or `--json`.

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use std::path::Path;

use synergait_sim::perturb::{uniform, ImuNoise, PushDirection, Variation};

use super::{Perturbations, PushSpec, Runner, Scenario, ScenarioError};
use crate::control::StopReason;

/// The protocol's settings; [`SweepSettings::default`] holds the defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepSettings {
    /// Control config; `None`: the shipped default.
    pub config: Option<PathBuf>,
    /// Synergy model; `None`: the control config's.
    pub model: Option<PathBuf>,
    /// A scene file replacing the control config's `scene` in every trial (e.g.
    /// `config/scenes/op3-xm430.toml`, the realistic servo model); `None`: the config's.
    pub scene: Option<PathBuf>,
    /// A servo file put in place of every robot's servo model in every trial (e.g.
    /// `config/robots/servo-xm430.toml`); `None`: the robots' own.
    pub servo: Option<PathBuf>,
    /// Walk trials (random friction and joint offsets).
    pub trials: usize,
    /// Push trials (sideways push mid-walk, alternating left/right).
    pub push_trials: usize,
    /// Simulated seconds per trial.
    pub duration: f64,
    /// First seed (walk trials use seed.., push trials seed+1000..).
    pub seed: u64,
    /// Lowest floor friction coefficient of the walk trials.
    pub friction_min: f64,
    /// Highest floor friction coefficient of the walk trials.
    pub friction_max: f64,
    /// Initial joint offsets of the walk trials, uniform in ±this, rad.
    pub joint_noise: f64,
    /// Push impulse, N·s.
    pub push_ns: f64,
    /// Push time, s; `None`: half the duration.
    pub push_at: Option<f64>,
    /// Worker threads; `None`: the machine's.
    pub threads: Option<usize>,
    /// Push direction of the push trials.
    pub push_dir: PushDir,
    /// Draw a sim-to-real variation per trial from these ranges (`None`: no randomisation).
    pub randomize: Option<RandomRanges>,
}

/// Push direction of the push trials, relative to the robot's heading when the push starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PushDir {
    /// Left and right alternately (trial 0 left).
    #[default]
    Sideways,
    /// Toward the robot's left.
    Left,
    /// Toward the robot's right.
    Right,
    /// Along the heading (a push from behind).
    Forward,
    /// Against the heading (a push from the front).
    Backward,
    /// An angle drawn uniformly in [−180°, 180°) per trial from its seed.
    Any,
}

impl std::str::FromStr for PushDir {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Ok(match s.trim().to_ascii_lowercase().as_str() {
            "sideways" => Self::Sideways,
            "left" => Self::Left,
            "right" => Self::Right,
            "forward" => Self::Forward,
            "backward" => Self::Backward,
            "any" => Self::Any,
            _ => return Err(format!("push direction '{s}': expected sideways, left, right, forward, backward or any")),
        })
    }
}

/// The ranges `--randomize` draws from, per trial, uniformly ([`RandomRanges::default`]: the
/// robustness targets' suite). Factors are `1 ± x`; pairs are `[lo, hi]`. In a TOML file
/// (`--ranges FILE`) they are the `[randomize]` table, every key optional.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RandomRanges {
    /// Servo position gain factor 1 ± this (0.3).
    pub kp: f64,
    /// Damping factor 1 ± this (0.3): the servo's `kv` and the joint damping.
    pub damping: f64,
    /// Joint armature factor 1 ± this (0.3).
    pub armature: f64,
    /// Every link's mass factor 1 ± this (0.1), each drawn on its own.
    pub link_mass: f64,
    /// Torso payload, kg ([0, 0.3]).
    pub payload_kg: [f64; 2],
    /// Torso centre-of-mass offset, x and y each uniform in ± this, m (0.01).
    pub com_offset_m: f64,
    /// Floor friction coefficient ([0.4, 1.2]).
    pub friction: [f64; 2],
    /// Bus latency, control ticks, inclusive ([1, 3]).
    pub latency_ticks: [usize; 2],
    /// Servo supply voltage, V ([10.5, 12.5]; the flat servo model ignores it).
    pub supply_voltage: [f64; 2],
    /// Gyro white noise, rad/s standard deviation per axis (0.01).
    pub gyro_noise_rad_s: f64,
    /// Gyro bias, rad/s, each axis uniform in ± this (0.02).
    pub gyro_bias_rad_s: f64,
    /// Accelerometer white noise, m/s² standard deviation per axis (0.05).
    pub accel_noise_m_s2: f64,
    /// Accelerometer bias, m/s², each axis uniform in ± this (0.1).
    pub accel_bias_m_s2: f64,
    /// Orientation bias (IMU mounting tilt), roll and pitch each uniform in ± this, rad (0.01).
    pub tilt_bias_rad: f64,
}

impl Default for RandomRanges {
    fn default() -> Self {
        Self {
            kp: 0.3,
            damping: 0.3,
            armature: 0.3,
            link_mass: 0.1,
            payload_kg: [0.0, 0.3],
            com_offset_m: 0.01,
            friction: [0.4, 1.2],
            latency_ticks: [1, 3],
            supply_voltage: [10.5, 12.5],
            gyro_noise_rad_s: 0.01,
            gyro_bias_rad_s: 0.02,
            accel_noise_m_s2: 0.05,
            accel_bias_m_s2: 0.1,
            tilt_bias_rad: 0.01,
        }
    }
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct RangesFile {
    randomize: RandomRanges,
}

impl RandomRanges {
    /// Reads the `[randomize]` table of the TOML file `path` (keys left out keep their
    /// defaults) and checks it. Errors name the file and the key.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ScenarioError::Invalid(format!("--ranges {}: {e}", path.display())))?;
        let f: RangesFile =
            toml::from_str(&text).map_err(|e| ScenarioError::Invalid(format!("--ranges {}: {e}", path.display())))?;
        f.randomize.check().map_err(|e| ScenarioError::Invalid(format!("--ranges {}: {e}", path.display())))?;
        Ok(f.randomize)
    }

    /// Checks every range; the error names the key and what is allowed.
    pub fn check(&self) -> Result<(), String> {
        for (k, v) in
            [("kp", self.kp), ("damping", self.damping), ("armature", self.armature), ("link_mass", self.link_mass)]
        {
            if !(v.is_finite() && (0.0..0.9).contains(&v)) {
                return Err(format!("randomize.{k}: expected a fraction in [0, 0.9), found {v}"));
            }
        }
        let pair = |k: &str, p: [f64; 2], lo: f64, hi: f64| {
            if p.iter().all(|v| v.is_finite() && (lo..=hi).contains(v)) && p[0] <= p[1] {
                Ok(())
            } else {
                Err(format!("randomize.{k}: expected [lo, hi] with {lo} <= lo <= hi <= {hi}, found {p:?}"))
            }
        };
        pair("payload_kg", self.payload_kg, 0.0, 2.0)?;
        let (flo, fhi) = super::sim::FRICTION_RANGE;
        pair("friction", self.friction, flo, fhi)?;
        pair("supply_voltage", self.supply_voltage, 1.0, 30.0)?;
        let [l0, l1] = self.latency_ticks;
        if !(l0 <= l1 && l1 <= 64) {
            return Err(format!("randomize.latency_ticks: expected [lo, hi] with lo <= hi <= 64, found [{l0}, {l1}]"));
        }
        for (k, v, hi) in [
            ("com_offset_m", self.com_offset_m, 0.1),
            ("gyro_noise_rad_s", self.gyro_noise_rad_s, 10.0),
            ("gyro_bias_rad_s", self.gyro_bias_rad_s, 10.0),
            ("accel_noise_m_s2", self.accel_noise_m_s2, 100.0),
            ("accel_bias_m_s2", self.accel_bias_m_s2, 100.0),
            ("tilt_bias_rad", self.tilt_bias_rad, 0.5),
        ] {
            if !(v.is_finite() && (0.0..=hi).contains(&v)) {
                return Err(format!("randomize.{k}: expected a value in [0, {hi}], found {v}"));
            }
        }
        Ok(())
    }

    /// The variation and floor friction of the trial with `seed` (deterministic).
    pub fn draw(&self, seed: u64) -> (Variation, f64) {
        let mut st = seed.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ 0x005E_ED0F_7121;
        let mut u = |lo: f64, hi: f64| lo + (hi - lo) * next(&mut st);
        let pm = |u: &mut dyn FnMut(f64, f64) -> f64, a: f64| u(-a, a);
        let kp_scale = 1.0 + pm(&mut u, self.kp);
        let damping_scale = 1.0 + pm(&mut u, self.damping);
        let armature_scale = 1.0 + pm(&mut u, self.armature);
        let payload_kg = u(self.payload_kg[0], self.payload_kg[1]);
        let com_offset_m = [pm(&mut u, self.com_offset_m), pm(&mut u, self.com_offset_m)];
        let friction = u(self.friction[0], self.friction[1]);
        let [l0, l1] = self.latency_ticks;
        let latency = (l0 + (u(0.0, 1.0) * (l1 - l0 + 1) as f64) as usize).min(l1);
        let supply_voltage = u(self.supply_voltage[0], self.supply_voltage[1]);
        let (g, a) = (self.gyro_bias_rad_s, self.accel_bias_m_s2);
        let imu = ImuNoise {
            seed: seed ^ 0x01A0_5EED,
            gyro_noise_rad_s: self.gyro_noise_rad_s,
            gyro_bias_rad_s: [pm(&mut u, g), pm(&mut u, g), pm(&mut u, g)],
            accel_noise_m_s2: self.accel_noise_m_s2,
            accel_bias_m_s2: [pm(&mut u, a), pm(&mut u, a), pm(&mut u, a)],
            tilt_bias_rad: [pm(&mut u, self.tilt_bias_rad), pm(&mut u, self.tilt_bias_rad)],
        };
        let v = Variation {
            seed,
            kp_scale,
            damping_scale,
            armature_scale,
            link_mass_spread: self.link_mass,
            payload_kg,
            com_offset_m,
            latency_ticks: Some(latency),
            supply_voltage: Some(supply_voltage),
            imu: Some(imu),
        };
        (v, friction)
    }
}

/// splitmix64 step → uniform in [0, 1).
fn next(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

impl Default for SweepSettings {
    /// 20 walk trials (friction 0.6–1.2, joint noise ±0.05 rad) and 10 push trials (0.5 N·s at
    /// mid-run) of 60 s from seed 1.
    fn default() -> Self {
        Self {
            config: None,
            model: None,
            scene: None,
            servo: None,
            trials: 20,
            push_trials: 10,
            duration: super::DEFAULT_DURATION_S,
            seed: super::DEFAULT_SEED,
            friction_min: 0.6,
            friction_max: 1.2,
            joint_noise: 0.05,
            push_ns: super::sim::DEFAULT_PUSH_NS,
            push_at: None,
            threads: None,
            push_dir: PushDir::Sideways,
            randomize: None,
        }
    }
}

/// One trial's set-up and outcome.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Trial {
    /// `walk` or `push`.
    pub kind: &'static str,
    /// Seed (oscillator phase, friction and joint offsets).
    pub seed: u64,
    /// Floor friction coefficient (`null`: the scene's).
    pub friction: Option<f64>,
    /// Joint offset amplitude, rad.
    pub joint_noise_rad: f64,
    /// Push direction (`left`/`right`/`forward`/`backward`/`any`), `null` for walk trials.
    pub push: Option<&'static str>,
    /// Push direction from the heading, degrees counter-clockwise (0 = forward, 90 = left);
    /// `null` for walk trials.
    pub push_dir_deg: Option<f64>,
    /// The drawn sim-to-real variation (`--randomize`), `null` without.
    pub variation: Option<Variation>,
    /// No fall for the whole duration.
    pub survived: bool,
    /// Forward progress along the initial heading, m.
    pub distance_m: f64,
    /// Mean forward speed after the start-up, m/s.
    pub mean_speed_mps: f64,
    /// Lateral drift at the end (+ = left), m.
    pub lateral_drift_m: f64,
    /// Heading change, degrees.
    pub heading_change_deg: f64,
    /// Time of the fall, s (`null` if none).
    pub fall_time_s: Option<f64>,
}

/// The sweep's outcome.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SweepReport {
    /// Simulated seconds per trial.
    pub duration_s: f64,
    /// Push impulse, N·s.
    pub push_ns: f64,
    /// Push time, s.
    pub push_at_s: f64,
    /// The ranges of `--randomize` (`null`: not randomised).
    pub randomize: Option<RandomRanges>,
    /// Every trial, walk trials first.
    pub trials: Vec<Trial>,
    /// Walk trials that walked the whole duration.
    pub walked: usize,
    /// Walk trials.
    pub walk_trials: usize,
    /// Push trials survived.
    pub pushes_survived: usize,
    /// Push trials.
    pub push_trials: usize,
}

fn check(a: &SweepSettings) -> Result<f64, ScenarioError> {
    if !(a.duration.is_finite() && a.duration > 0.0) {
        return Err(ScenarioError::Invalid(format!("--duration: expected seconds > 0, found {}", a.duration)));
    }
    if a.trials + a.push_trials == 0 {
        return Err(ScenarioError::Invalid(
            "--trials/--push-trials: expected at least one trial, found 0 and 0".into(),
        ));
    }
    let f_ok = |f: f64| f.is_finite() && f > 0.0;
    if !(f_ok(a.friction_min)) {
        return Err(ScenarioError::Invalid(format!(
            "--friction-min: expected a friction coefficient > 0, found {}",
            a.friction_min
        )));
    }
    if !(f_ok(a.friction_max) && a.friction_max >= a.friction_min) {
        return Err(ScenarioError::Invalid(format!(
            "--friction-max: expected a coefficient >= --friction-min ({}), found {}",
            a.friction_min, a.friction_max
        )));
    }
    if !(a.joint_noise.is_finite() && (0.0..=0.5).contains(&a.joint_noise)) {
        return Err(ScenarioError::Invalid(format!(
            "--joint-noise: expected radians in [0, 0.5], found {}",
            a.joint_noise
        )));
    }
    if !(a.push_ns.is_finite() && a.push_ns >= 0.0) {
        return Err(ScenarioError::Invalid(format!("--push-ns: expected an impulse in N·s >= 0, found {}", a.push_ns)));
    }
    if let Some(t) = a.threads {
        if t == 0 {
            return Err(ScenarioError::Invalid("--threads: expected at least 1, found 0".into()));
        }
    }
    if let Some(r) = &a.randomize {
        r.check().map_err(|e| ScenarioError::Invalid(format!("--randomize: {e}")))?;
    }
    let at = a.push_at.unwrap_or(0.5 * a.duration);
    if !(at.is_finite() && at >= 0.0 && at < a.duration) {
        return Err(ScenarioError::Invalid(format!(
            "--push-at: expected seconds in [0, --duration = {}), found {at}",
            a.duration
        )));
    }
    Ok(at)
}

/// The trials' simulation arguments and variations, walk trials first.
fn plan(a: &SweepSettings, push_at: f64) -> Vec<(Trial, Scenario)> {
    let base = Scenario {
        control: a.config.clone(),
        model: a.model.clone(),
        scene: a.scene.clone(),
        servo: a.servo.clone(),
        duration_s: a.duration,
        ..Scenario::default()
    };
    let blank = |kind, seed| Trial {
        kind,
        seed,
        friction: None,
        joint_noise_rad: 0.0,
        push: None,
        push_dir_deg: None,
        variation: None,
        survived: false,
        distance_m: f64::NAN,
        mean_speed_mps: f64::NAN,
        lateral_drift_m: f64::NAN,
        heading_change_deg: f64::NAN,
        fall_time_s: None,
    };
    // With --randomize: the trial's variation and its friction (which replaces the walk trials'
    // friction range).
    let draw = |seed: u64| a.randomize.as_ref().map(|r| r.draw(seed));
    let mut v = Vec::with_capacity(a.trials + a.push_trials);
    for i in 0..a.trials {
        let seed = a.seed + i as u64;
        let drawn = draw(seed);
        let mu = drawn.map_or_else(|| uniform(seed, a.friction_min, a.friction_max), |d| d.1);
        let t = Trial {
            friction: Some(mu),
            joint_noise_rad: a.joint_noise,
            variation: drawn.map(|d| d.0),
            ..blank("walk", seed)
        };
        let perturbations = Perturbations { friction: Some(mu), joint_noise_rad: a.joint_noise, push: None };
        v.push((t, Scenario { seed, perturbations, ..base.clone() }));
    }
    for i in 0..a.push_trials {
        let seed = a.seed + 1000 + i as u64;
        let (name, deg) = match a.push_dir {
            PushDir::Sideways if i % 2 == 0 => ("left", 90.0),
            PushDir::Sideways | PushDir::Right => ("right", -90.0),
            PushDir::Left => ("left", 90.0),
            PushDir::Forward => ("forward", 0.0),
            PushDir::Backward => ("backward", 180.0),
            PushDir::Any => ("any", uniform(seed ^ 0x00D1_4EC7, -180.0, 180.0)),
        };
        let dir = match name {
            "left" => PushDirection::Left,
            "right" => PushDirection::Right,
            "forward" => PushDirection::Forward,
            "backward" => PushDirection::Backward,
            _ => PushDirection::Heading(deg.to_radians()),
        };
        let drawn = draw(seed);
        let friction = drawn.map(|d| d.1);
        let t = Trial {
            push: Some(name),
            push_dir_deg: Some(deg),
            friction,
            variation: drawn.map(|d| d.0),
            ..blank("push", seed)
        };
        let perturbations =
            Perturbations { friction, push: Some(PushSpec::new(push_at, a.push_ns, dir)), ..Perturbations::default() };
        v.push((t, Scenario { seed, perturbations, ..base.clone() }));
    }
    v
}

/// Runs the sweep (see the module docs).
pub fn sweep(a: &SweepSettings) -> Result<SweepReport, ScenarioError> {
    sweep_with_progress(a, &|_, _| {})
}

/// [`sweep`], calling `done(finished, total)` from the worker threads after each trial.
pub fn sweep_with_progress(
    a: &SweepSettings,
    done: &(dyn Fn(usize, usize) + Sync),
) -> Result<SweepReport, ScenarioError> {
    let push_at = check(a)?;
    let jobs = plan(a, push_at);
    let threads =
        a.threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).min(jobs.len()).max(1);
    let next = AtomicUsize::new(0);
    let finished = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<Trial, ScenarioError>>>> = Mutex::new((0..jobs.len()).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                let Some((t, args)) = jobs.get(i) else { break };
                if firmware_bridge::fault::stop_requested() {
                    break;
                }
                let stop = firmware_bridge::fault::stop_requested;
                let run = Runner::new(args).stop_when(&stop).variation(t.variation).sim();
                let r = run.map_err(|e| ScenarioError::Invalid(format!("{} trial seed {}: {e}", t.kind, t.seed))).map(
                    |rep| {
                        let s = &rep.summary;
                        let r = s.robots.first().copied().unwrap_or_default();
                        let o = r.odometry;
                        Trial {
                            // A trial ends early only by a fall ("all robots safe") or a stop.
                            survived: r.fall_tick.is_none() && s.stop == StopReason::Duration,
                            distance_m: o.distance_m,
                            mean_speed_mps: o.mean_speed_mps,
                            lateral_drift_m: o.lateral_drift_m,
                            heading_change_deg: o.heading_change_deg,
                            fall_time_s: r.fall_tick.map(|k| k as f64 * s.dt_s),
                            ..t.clone()
                        }
                    },
                );
                if let Ok(mut g) = results.lock() {
                    g[i] = Some(r);
                }
                done(finished.fetch_add(1, Ordering::SeqCst) + 1, jobs.len());
            });
        }
    });
    let results = results.into_inner().map_err(|_| ScenarioError::Invalid("a sweep worker panicked".into()))?;
    if firmware_bridge::fault::stop_requested() {
        return Err(ScenarioError::Invalid("sweep: stopped (Ctrl-C) before all trials finished".into()));
    }
    let mut trials = Vec::with_capacity(results.len());
    for r in results {
        trials.push(r.ok_or_else(|| ScenarioError::Invalid("a sweep trial did not run".into()))??);
    }
    let count = |kind: &str| trials.iter().filter(|t| t.kind == kind).count();
    let ok = |kind: &str| trials.iter().filter(|t| t.kind == kind && t.survived).count();
    Ok(SweepReport {
        duration_s: a.duration,
        push_ns: a.push_ns,
        push_at_s: push_at,
        randomize: a.randomize.clone(),
        walked: ok("walk"),
        walk_trials: count("walk"),
        pushes_survived: ok("push"),
        push_trials: count("push"),
        trials,
    })
}

fn opt(x: Option<f64>, prec: usize) -> String {
    x.map_or_else(|| "-".to_string(), |v| format!("{v:.prec$}"))
}

impl std::fmt::Display for SweepReport {
    /// The table and the totals; with `--randomize` the drawn variation in compact columns
    /// (kp, damping and armature factors, payload kg, CoM offset x/y mm, latency ticks, supply
    /// volts) and, for pushes, the direction from the heading in degrees.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let random = self.randomize.is_some();
        write!(
            f,
            "{:<5} {:>5} {:>8} {:>9} {:>8} {:>8} {:>10} {:>9} {:>8} {:>8} {:>7}",
            "kind",
            "seed",
            "friction",
            "noise_rad",
            "push",
            "survived",
            "distance_m",
            "speed_mps",
            "drift_m",
            "turn_deg",
            "fall_s"
        )?;
        if random {
            write!(
                f,
                "  {:>5} {:>5} {:>5} {:>6} {:>11} {:>3} {:>5}",
                "kp", "damp", "arm", "load", "com_mm", "lat", "volt"
            )?;
        }
        writeln!(f)?;
        for t in &self.trials {
            let push = match (t.push, t.push_dir_deg) {
                (Some("any"), Some(d)) => format!("{d:+.0}°"),
                (Some(p), _) => p.to_string(),
                _ => "-".into(),
            };
            write!(
                f,
                "{:<5} {:>5} {:>8} {:>9.3} {:>8} {:>8} {:>10.3} {:>9.3} {:>8.3} {:>8.1} {:>7}",
                t.kind,
                t.seed,
                opt(t.friction, 3),
                t.joint_noise_rad,
                push,
                if t.survived { "yes" } else { "NO" },
                t.distance_m,
                t.mean_speed_mps,
                t.lateral_drift_m,
                t.heading_change_deg,
                opt(t.fall_time_s, 2)
            )?;
            if let Some(v) = &t.variation {
                let com = format!("{:+.0}/{:+.0}", 1e3 * v.com_offset_m[0], 1e3 * v.com_offset_m[1]);
                write!(
                    f,
                    "  {:>5.2} {:>5.2} {:>5.2} {:>6.3} {:>11} {:>3} {:>5}",
                    v.kp_scale,
                    v.damping_scale,
                    v.armature_scale,
                    v.payload_kg,
                    com,
                    v.latency_ticks.map_or_else(|| "-".into(), |l| l.to_string()),
                    opt(v.supply_voltage, 2)
                )?;
            }
            writeln!(f)?;
        }
        if self.walk_trials > 0 {
            writeln!(f, "walked {}/{} ({} s without a fall)", self.walked, self.walk_trials, self.duration_s)?;
        }
        if self.push_trials > 0 {
            writeln!(
                f,
                "pushes survived {}/{} ({} N·s at {} s)",
                self.pushes_survived, self.push_trials, self.push_ns, self.push_at_s
            )?;
        }
        Ok(())
    }
}
