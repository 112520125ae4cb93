//! Live reload of the gait parameters (`--watch`): the control config and the CPG config it
//! points at are re-read when they change, validated, and handed to the running loop, which
//! blends them in at tick boundaries without a jump in the targets.
//!
//! Live keys (everything else needs a restart; an edit to another key is rejected by name):
//! - control config: `joints[i].scale`, `joints[i].offset` (gait amplitude and offset; the
//!   `robot`/`channel` of a mapping must stay), `startup.gait_fade_s` (the blend time), the
//!   safety limits `safety.max_velocity_rad_s`, `safety.max_tilt_rad` and the values of
//!   `limits.<joint>` (the set of joints must stay);
//! - CPG config: `oscillator.alpha` (applied at once: it changes accelerations, not states),
//!   `oscillator.omega0_rad_s.<running style>` (the frequency; blended) and
//!   `coupling.strength` (the strength of every edge between robots; blended; the topology,
//!   unit and start time must stay).
//!
//! An edit of `oscillator.alpha` or ω₀ is checked by the generator's build-time step check
//! ([`crate::generator::StepCheck`]) and refused with its message when the oscillators' RK4
//! sub-step could no longer follow them.
//!
//! Scale, offset, ω₀ and the coupling strength are blended from their present values to the new
//! ones with a smoothstep over `startup.gait_fade_s` of the new config (at least
//! [`MIN_BLEND_S`]). The safety limits apply at the tick boundary where the update is taken
//! ([`super::safety::SafetyFilter::set_limits`]): a tightened joint limit that leaves the
//! present target outside moves in at the velocity limit, so the target does not jump.
//!
//! A [`ConfigSource`] is what the loop asks, at most every [`CHECK_PERIOD_S`] of loop time,
//! whether a validated update is ready. Two sources are provided:
//! - [`FileWatcher`]: a helper thread polls the files' mtimes, reads, parses and validates, and
//!   hands the result over through a bounded channel (`try_recv` in the tick: no lock, no
//!   blocking, no allocation); it prints one line per applied or rejected reload to stderr. Used
//!   by the CLI (`synergait sim --watch`, `synergait run --watch`).
//! - [`FilePoller`]: the same checks done synchronously when the loop asks (file I/O on the loop
//!   thread every check period). For lock-step simulation and tests, where it makes reloads
//!   deterministic in loop time.

use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TryRecvError};
use std::time::{Duration, SystemTime};

use crate::config::cpg::{CpgConfig, CpgConfigError};

use super::config::{ControlConfig, ControlConfigError};

/// How often the loop asks its [`ConfigSource`], s of loop time (and how often
/// [`FileWatcher`] looks at the files' mtimes, s of wall time).
pub const CHECK_PERIOD_S: f64 = 0.25;

/// Shortest blend of a reload, s (used when `startup.gait_fade_s` is shorter).
pub const MIN_BLEND_S: f64 = 0.5;

/// A rejected reload: the file and key, and why.
#[derive(Debug, thiserror::Error)]
pub enum WatchError {
    /// The control config does not load or validate.
    #[error(transparent)]
    Control(#[from] ControlConfigError),
    /// The CPG config does not load or validate.
    #[error(transparent)]
    Cpg(#[from] CpgConfigError),
    /// The edited oscillator parameters fail the generator's build-time step check (the
    /// integration would diverge); the message is that check's.
    #[error("{path}: {message}")]
    Oscillator {
        /// The CPG config file.
        path: PathBuf,
        /// The step check's message.
        message: String,
    },
    /// A key that cannot change while running was edited.
    #[error("{path}: `{key}`: cannot change while running ({reason}); restart to apply it")]
    NotLive {
        /// The file.
        path: PathBuf,
        /// The key (dotted path or section).
        key: String,
        /// What is live instead.
        reason: String,
    },
}

/// A validated set of live parameters, resolved against the loop's joints.
#[derive(Debug, Clone, PartialEq)]
pub struct LiveParams {
    /// Per bus joint (robot 0's bus order): `(generator channel, scale, offset)` or `None`
    /// (holds the standing pose).
    pub map: Vec<Option<(usize, f64, f64)>>,
    /// ω₀ override of the running style, rad/s (`None`: the model's calibrated ω₀).
    pub omega0: Option<f64>,
    /// Internal coupling α, 1/s.
    pub alpha: f64,
    /// Strength of every coupling edge between robots, 1/s (`coupling.strength`).
    pub coupling_strength: f64,
    /// Lower joint limits per bus joint (robot 0's bus order), rad.
    pub min: Vec<f64>,
    /// Upper joint limits per bus joint (robot 0's bus order), rad.
    pub max: Vec<f64>,
    /// Target speed limit, rad/s (`safety.max_velocity_rad_s`).
    pub max_velocity: f64,
    /// Fall detection tilt, rad (`safety.max_tilt_rad`).
    pub max_tilt: f64,
    /// Blend time, s (`startup.gait_fade_s`, at least [`MIN_BLEND_S`]).
    pub blend_s: f64,
    /// Which file(s) changed, for the report line.
    pub changed: String,
}

/// What the loop asks for updates. Every method is called on the loop thread, between ticks'
/// work, and must not block.
pub trait ConfigSource {
    /// A validated update, if one is ready (`tick`: the loop's tick index).
    fn poll(&mut self, tick: u64) -> Option<LiveParams>;
    /// `params` took effect at tick `tick` (its blend starts there). The source gets the value
    /// back so that it can drop it off the loop thread.
    fn applied(&mut self, tick: u64, params: LiveParams);
}

/// What a reload is checked and resolved against: the start-up configs and the loop's joints.
#[derive(Debug, Clone)]
pub struct WatchBase {
    /// The control config the run started with.
    pub control: ControlConfig,
    /// The CPG config the run started with.
    pub cpg: CpgConfig,
    /// Robot 0's bus joint names.
    pub joints: Vec<String>,
    /// The generator's channel names.
    pub channels: Vec<String>,
    /// The running style's name.
    pub style: String,
    /// The generator's build-time step check, which an edit of `oscillator.alpha` or of the
    /// running style's ω₀ must pass too.
    pub step: crate::generator::StepCheck,
}

fn stamp(p: &Path) -> Option<(SystemTime, u64)> {
    let m = std::fs::metadata(p).ok()?;
    Some((m.modified().ok()?, m.len()))
}

impl WatchBase {
    /// The live parameters of the start-up configs.
    pub fn initial(&self) -> Result<LiveParams, WatchError> {
        self.resolve(&self.control, &self.cpg, String::new())
    }

    fn resolve(&self, c: &ControlConfig, cpg: &CpgConfig, changed: String) -> Result<LiveParams, WatchError> {
        let mut map = vec![None; self.joints.len()];
        for (i, m) in c.joints.iter().enumerate() {
            let key = |k: &str, reason: String| ControlConfigError::Key {
                path: c.path.clone(),
                key: format!("joints[{i}].{k}"),
                reason,
            };
            let j = self
                .joints
                .iter()
                .position(|n| *n == m.robot)
                .ok_or_else(|| key("robot", format!("'{}' is not a joint of the bus", m.robot)))?;
            let ch = self
                .channels
                .iter()
                .position(|n| *n == m.channel)
                .ok_or_else(|| key("channel", format!("'{}' is not a channel of the model", m.channel)))?;
            map[j] = Some((ch, m.scale, m.offset));
        }
        let (mut min, mut max) = (Vec::with_capacity(self.joints.len()), Vec::with_capacity(self.joints.len()));
        for n in &self.joints {
            let &[lo, hi] = c.limits.get(n).ok_or_else(|| ControlConfigError::Key {
                path: c.path.clone(),
                key: format!("limits.{n}"),
                reason: format!("bus joint '{n}' has no limits"),
            })?;
            min.push(lo);
            max.push(hi);
        }
        Ok(LiveParams {
            map,
            omega0: cpg.oscillator.omega0_rad_s.get(&self.style).copied(),
            alpha: cpg.oscillator.alpha,
            coupling_strength: cpg.coupling.strength,
            min,
            max,
            max_velocity: c.safety.max_velocity_rad_s,
            max_tilt: c.safety.max_tilt_rad,
            blend_s: c.startup.gait_fade_s.max(MIN_BLEND_S),
            changed,
        })
    }

    /// Load, validate and resolve the files; reject edits to keys that are not live.
    pub fn check(&self, changed: String) -> Result<LiveParams, WatchError> {
        let c = ControlConfig::load(&self.control.path)?;
        let cpath = c.cpg.clone();
        let cpg = match &cpath {
            Some(p) => CpgConfig::load(p)?,
            None => CpgConfig::default(),
        };
        self.not_live_control(&c)?;
        let path = cpath.as_deref().unwrap_or(Path::new("<built-in>"));
        self.not_live_cpg(&cpg, path)?;
        self.step
            .check(&cpg.oscillator, &self.style)
            .map_err(|e| WatchError::Oscillator { path: path.into(), message: e.to_string() })?;
        self.resolve(&c, &cpg, changed)
    }

    fn not_live_control(&self, c: &ControlConfig) -> Result<(), WatchError> {
        let o = &self.control;
        let err = |key: &str| {
            WatchError::NotLive {
            path: c.path.clone(),
            key: key.into(),
            reason: "live: joints[i].scale, joints[i].offset, startup.gait_fade_s, safety.max_velocity_rad_s, safety.max_tilt_rad, limits.<joint>".into(),
        }
        };
        let (s, os) = (&c.safety, &o.safety);
        let same = [
            ("model", c.model == o.model),
            ("cpg", c.cpg == o.cpg),
            ("style", c.style == o.style),
            ("scene", c.scene == o.scene),
            ("robot", c.robot == o.robot),
            ("rates", c.rates == o.rates),
            ("startup.ramp_s", c.startup.ramp_s == o.startup.ramp_s),
            ("startup.max_start_error_rad", c.startup.max_start_error_rad == o.startup.max_start_error_rad),
            ("startup.sit_s", c.startup.sit_s == o.startup.sit_s),
            ("safety.fall_ticks", s.fall_ticks == os.fall_ticks),
            ("safety.fall_lead_s", s.fall_lead_s == os.fall_lead_s),
            ("safety.on_fall", s.on_fall == os.on_fall),
            ("safety.on_bus_fault", s.on_bus_fault == os.on_bus_fault),
            ("safety.shutdown", s.shutdown == os.shutdown),
            ("stand", c.stand == o.stand),
            ("sit", c.sit == o.sit),
            ("limits (the set of joints)", c.limits.keys().eq(o.limits.keys())),
            ("joints", c.joints.len() == o.joints.len()),
        ];
        if let Some((k, _)) = same.iter().find(|(_, s)| !s) {
            return Err(err(k));
        }
        for (i, (a, b)) in c.joints.iter().zip(&o.joints).enumerate() {
            if a.robot != b.robot {
                return Err(err(&format!("joints[{i}].robot")));
            }
            if a.channel != b.channel {
                return Err(err(&format!("joints[{i}].channel")));
            }
        }
        Ok(())
    }

    fn not_live_cpg(&self, c: &CpgConfig, path: &Path) -> Result<(), WatchError> {
        let o = &self.cpg;
        let err = |key: &str| WatchError::NotLive {
            path: path.into(),
            key: key.into(),
            reason: format!("live: oscillator.alpha, oscillator.omega0_rad_s.{}, coupling.strength", self.style),
        };
        let (a, b) = (&c.oscillator, &o.oscillator);
        let others = |m: &std::collections::BTreeMap<String, f64>| {
            m.iter().filter(|(k, _)| **k != self.style).map(|(k, v)| (k.clone(), *v)).collect::<Vec<_>>()
        };
        let same = [
            ("oscillator.lambda", a.lambda == b.lambda),
            ("oscillator.k", a.k == b.k),
            ("oscillator.max_step_s", a.max_step_s == b.max_step_s),
            ("oscillator.omega0_rad_s (other styles)", others(&a.omega0_rad_s) == others(&b.omega0_rad_s)),
            ("observer", c.observer == o.observer),
            ("morph", c.morph == o.morph),
            ("coupling.topology", c.coupling.topology == o.coupling.topology),
            ("coupling.unit", c.coupling.unit == o.coupling.unit),
            ("coupling.start_s", c.coupling.start_s == o.coupling.start_s),
            ("distance", c.distance == o.distance),
        ];
        match same.iter().find(|(_, s)| !s) {
            Some((k, _)) => Err(err(k)),
            None => Ok(()),
        }
    }

    /// The files to watch: the control config and its CPG config.
    pub fn files(&self) -> Vec<PathBuf> {
        let mut v = vec![self.control.path.clone()];
        v.extend(self.control.cpg.clone());
        v
    }
}

/// The watched files' (mtime, length) stamps; `changed` reports which differ since last time.
#[derive(Debug, Clone)]
struct Stamps {
    files: Vec<PathBuf>,
    last: Vec<Option<(SystemTime, u64)>>,
}

impl Stamps {
    fn new(files: Vec<PathBuf>) -> Self {
        let last = files.iter().map(|f| stamp(f)).collect();
        Self { files, last }
    }
    fn changed(&mut self) -> Option<String> {
        let mut names = Vec::new();
        for (f, l) in self.files.iter().zip(self.last.iter_mut()) {
            let s = stamp(f);
            if s != *l {
                *l = s;
                names.push(f.display().to_string());
            }
        }
        if names.is_empty() {
            None
        } else {
            Some(names.join(", "))
        }
    }
}

/// One reload outcome, as recorded by [`FilePoller`].
#[derive(Debug)]
pub enum WatchEvent {
    /// Applied at this tick.
    Applied {
        /// The tick the blend started.
        tick: u64,
        /// The parameters.
        params: LiveParams,
    },
    /// Rejected when checked at this tick.
    Rejected {
        /// The tick of the check.
        tick: u64,
        /// Why.
        error: WatchError,
    },
}

/// A synchronous [`ConfigSource`]: when asked, compares the files' mtimes and, if they changed,
/// reads and checks them on the calling thread. Deterministic in loop time (lock-step sim,
/// tests); prints one line per reload to stderr and records it in [`FilePoller::events`].
#[derive(Debug)]
pub struct FilePoller {
    base: WatchBase,
    stamps: Stamps,
    /// Every applied or rejected reload so far.
    pub events: Vec<WatchEvent>,
}

impl FilePoller {
    /// Watch `base.files()` from their present state.
    pub fn new(base: WatchBase) -> Self {
        let stamps = Stamps::new(base.files());
        Self { base, stamps, events: Vec::new() }
    }
}

impl ConfigSource for FilePoller {
    fn poll(&mut self, tick: u64) -> Option<LiveParams> {
        let changed = self.stamps.changed()?;
        match self.base.check(changed) {
            Ok(p) => Some(p),
            Err(error) => {
                eprintln!("watch: reload rejected at tick {tick} (keeping the last good config): {error}");
                self.events.push(WatchEvent::Rejected { tick, error });
                None
            }
        }
    }
    fn applied(&mut self, tick: u64, params: LiveParams) {
        eprintln!("watch: reload applied at tick {tick} ({}), blending over {:.2} s", params.changed, params.blend_s);
        self.events.push(WatchEvent::Applied { tick, params });
    }
}

/// The CLI's [`ConfigSource`]: a helper thread polls the files every [`CHECK_PERIOD_S`] (wall
/// time), checks them and offers the result through a one-slot channel; the loop takes it with
/// `try_recv` and sends it back once applied (the helper prints the report line and drops it).
/// The thread ends when the watcher is dropped.
#[derive(Debug)]
pub struct FileWatcher {
    ready: Receiver<LiveParams>,
    done: SyncSender<(u64, LiveParams)>,
    _thread: std::thread::JoinHandle<()>,
}

impl FileWatcher {
    /// Start watching `base.files()`.
    pub fn spawn(base: WatchBase) -> std::io::Result<Self> {
        let (tx, ready) = sync_channel::<LiveParams>(1);
        let (done, rx_done) = sync_channel::<(u64, LiveParams)>(4);
        let thread = std::thread::Builder::new().name("synergait-watch".into()).spawn(move || {
            let mut stamps = Stamps::new(base.files());
            let mut pending: Option<LiveParams> = None;
            loop {
                loop {
                    match rx_done.try_recv() {
                        Ok((tick, p)) => eprintln!(
                            "watch: reload applied at tick {tick} ({}), blending over {:.2} s",
                            p.changed, p.blend_s
                        ),
                        Err(TryRecvError::Empty) => break,
                        Err(TryRecvError::Disconnected) => return,
                    }
                }
                if let Some(changed) = stamps.changed() {
                    match base.check(changed) {
                        Ok(p) => pending = Some(p),
                        Err(e) => eprintln!("watch: reload rejected (keeping the last good config): {e}"),
                    }
                }
                if let Some(p) = pending.take() {
                    match tx.try_send(p) {
                        Ok(()) => {}
                        // The loop has not taken the previous one yet: offer this one later.
                        Err(std::sync::mpsc::TrySendError::Full(p)) => pending = Some(p),
                        Err(std::sync::mpsc::TrySendError::Disconnected(_)) => return,
                    }
                }
                std::thread::sleep(Duration::from_secs_f64(CHECK_PERIOD_S));
            }
        })?;
        Ok(Self { ready, done, _thread: thread })
    }
}

impl ConfigSource for FileWatcher {
    fn poll(&mut self, _tick: u64) -> Option<LiveParams> {
        self.ready.try_recv().ok()
    }
    fn applied(&mut self, tick: u64, params: LiveParams) {
        // Full (helper behind): the value is dropped here; rare and only after a reload.
        let _ = self.done.try_send((tick, params));
    }
}

/// A source that never has an update (runs without `--watch`).
#[derive(Debug, Clone, Copy, Default)]
pub struct NoWatch;

impl ConfigSource for NoWatch {
    fn poll(&mut self, _tick: u64) -> Option<LiveParams> {
        None
    }
    fn applied(&mut self, _tick: u64, _params: LiveParams) {}
}
