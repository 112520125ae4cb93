//! What a hardware run (`synergait run`) does around the gait, as phases of the control loop
//! ([`super::ControlLoop::with_sequence`]); simulation runs have no sequence and keep their timed
//! start-up ramp.
//!
//! [`Phase::StandUp`]: a minimum-jerk move from the present pose to `[stand]`
//! (`startup.ramp_s`, see [`super::motion`]) → [`Phase::Ready`]: hold the stand, indicator
//! `Ready`, wait for the confirmation (Enter on the terminal, the board's Start button, or
//! automatically with `--yes` / `--dry-run`) → [`Phase::Walking`]: the gait fades in over
//! `startup.gait_fade_s`, indicator `Walking`. A stop (the end of `--duration`, a stop request —
//! Ctrl-C, SIGTERM, SIGHUP, SIGQUIT, a closed stdout —, the Mode button, a failed telemetry
//! write) in any of these phases begins the stop sequence: [`Phase::FadeOut`] (the gait fades out
//! from its present weight over that weight × `startup.gait_fade_s`), then, for
//! `safety.shutdown = sit_then_torque_off`, [`Phase::Sit`] (a minimum-jerk move to `[sit]` over
//! `startup.sit_s`, then [`SETTLE_S`] holding it) → [`Phase::Done`]: the loop ends and
//! [`super::ControlLoop::finish`] commands the final state. Requests during the stop sequence
//! change nothing. A fall or a bus fault skips the sequence: the safe state at once.
//!
//! The sequence also watches the board: a Mode button press stops the run; a supply voltage below
//! the robot's warning level ([`SequenceConfig::low_voltage_v`]) for
//! [`SequenceConfig::low_voltage_s`] sends one [`LoopEvent::LowBattery`] and the `LowBattery`
//! indicator. Events for the operator go through a bounded channel without blocking
//! ([`Sequence::with_events`]). Allocation-free per tick. Units: s, rad, V.

use std::sync::mpsc::SyncSender;

use firmware_bridge::sensors::{BoardReading, Buttons, Indicator};

use super::config::FinalState;
use super::safety::SafeReason;
use super::smoothstep;
use super::summary::StopReason;

/// Holding `[sit]` after the sit move before the final state, s (the servos catch up).
pub const SETTLE_S: f64 = 0.5;

/// A phase of the hardware run (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// Moving from the present pose to `[stand]`.
    StandUp,
    /// Standing, waiting for the confirmation (with `--stand`: until stopped).
    Ready,
    /// The gait fades in and runs.
    Walking,
    /// Stopping: the gait fades out.
    FadeOut,
    /// Stopping: moving to `[sit]` and holding it.
    Sit,
    /// The sequence is over; the final state follows.
    Done,
}

impl Phase {
    /// Name for telemetry's mode column: `stand_up`, `ready`, `walk`, `fade_out`, `sit`, `done`.
    pub fn name(self) -> &'static str {
        match self {
            Phase::StandUp => "stand_up",
            Phase::Ready => "ready",
            Phase::Walking => "walk",
            Phase::FadeOut => "fade_out",
            Phase::Sit => "sit",
            Phase::Done => "done",
        }
    }
}

/// What started the gait.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Confirmation {
    /// `--yes`.
    Yes,
    /// Enter on the terminal.
    Enter,
    /// The board's Start button.
    StartButton,
    /// `--dry-run` (nothing moves).
    DryRun,
}

impl Confirmation {
    /// `yes`, `enter`, `start_button`, `dry_run`.
    pub fn name(self) -> &'static str {
        match self {
            Confirmation::Yes => "yes",
            Confirmation::Enter => "enter",
            Confirmation::StartButton => "start_button",
            Confirmation::DryRun => "dry_run",
        }
    }
}

/// A whole-pose move goal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Goal {
    /// `[stand]`.
    Stand,
    /// `[sit]`.
    Sit,
}

/// What a robot's tick does with its pose this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PoseCmd {
    /// The standing pose plus the weighted gait (the generator's targets).
    Gait,
    /// Start a move to the goal from the last commanded pose, over at least `nominal_s`.
    Start(Goal, f64),
    /// Go on with the move started earlier.
    Continue,
}

/// How a hardware run waits for the start.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StartGate {
    /// Walk as soon as standing, recorded as this confirmation.
    Auto(Confirmation),
    /// Wait for Enter (when a terminal counts the presses) or the Start button.
    Wait,
}

/// Settings of a [`Sequence`] (plain data).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SequenceConfig {
    /// Nominal stand-up move, s (`startup.ramp_s`).
    pub stand_s: f64,
    /// Nominal sit move, s (`startup.sit_s`).
    pub sit_s: f64,
    /// Gait fade-in, and fade-out from full weight, s (`startup.gait_fade_s`).
    pub fade_s: f64,
    /// What a normal end leaves the robot in (`safety.shutdown`).
    pub final_state: FinalState,
    /// How the start is confirmed.
    pub gate: StartGate,
    /// Stand only (`--stand`): no gait, no confirmation.
    pub stand_only: bool,
    /// Supply warning level, V (`None`: no warning; the OP3: `opencr.low_voltage_v`).
    pub low_voltage_v: Option<f64>,
    /// The supply must stay below the warning level this long to warn, s
    /// (`opencr.low_voltage_s`).
    pub low_voltage_s: f64,
    /// Nothing is powered (`--dry-run`; the plant drops every write).
    pub dry_run: bool,
}

/// What the sequence did (ticks), for the summary.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SequenceReport {
    /// Tick at which the robot stood (the stand-up move ended).
    pub stood_up_tick: Option<u64>,
    /// Tick at which the gait was started, and by what.
    pub confirmed: Option<(u64, Confirmation)>,
    /// Tick at which the stop sequence began.
    pub stop_tick: Option<u64>,
    /// Gait weight when the stop sequence began (0..1).
    pub stop_gain: f64,
    /// Tick at which the sit pose was reached and held ([`SETTLE_S`]).
    pub sat_tick: Option<u64>,
    /// First low-supply warning: tick and voltage, V.
    pub low_battery: Option<(u64, f64)>,
    /// The phase the run ended in.
    pub last_phase: Phase,
}

/// A message for the operator (sent without blocking; see [`Sequence::with_events`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LoopEvent {
    /// The robot stands; `waiting`: it waits for the confirmation.
    Standing {
        /// True if Enter or the Start button is needed to walk.
        waiting: bool,
    },
    /// The gait starts.
    Walking(Confirmation),
    /// The stop sequence begins; the text says why (see [`StopReason::name`]).
    Stopping(&'static str),
    /// The robot sits down.
    Sitting,
    /// The supply is below the warning level, V.
    LowBattery(f64),
    /// A robot entered its safe state at once (fall, bus fault).
    SafeState(SafeReason),
}

/// The hardware run's phases (see the module docs).
pub struct Sequence<'a> {
    cfg: SequenceConfig,
    enter: Option<&'a (dyn Fn() -> u64 + Sync)>,
    phase: Phase,
    since: f64,
    moving: bool,
    settle_from: Option<f64>,
    walk_t0: f64,
    gain: f64,
    enter0: u64,
    buttons: Buttons,
    start_pressed: bool,
    low_since: Option<f64>,
    indicator: Option<Indicator>,
    pending: Option<StopReason>,
    report: SequenceReport,
    events: Option<SyncSender<LoopEvent>>,
}

impl std::fmt::Debug for Sequence<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sequence").field("cfg", &self.cfg).field("phase", &self.phase).finish_non_exhaustive()
    }
}

impl<'a> Sequence<'a> {
    /// A sequence with `cfg`; with [`StartGate::Wait`], `enter` (if given) counts the Enter
    /// presses on the operator's terminal so far.
    pub fn new(cfg: SequenceConfig, enter: Option<&'a (dyn Fn() -> u64 + Sync)>) -> Self {
        let report = SequenceReport {
            stood_up_tick: None,
            confirmed: None,
            stop_tick: None,
            stop_gain: 0.0,
            sat_tick: None,
            low_battery: None,
            last_phase: Phase::StandUp,
        };
        Sequence {
            cfg,
            enter,
            phase: Phase::StandUp,
            since: 0.0,
            moving: false,
            settle_from: None,
            walk_t0: f64::INFINITY,
            gain: 0.0,
            enter0: 0,
            buttons: Buttons::default(),
            start_pressed: false,
            low_since: None,
            indicator: None,
            pending: None,
            report,
            events: None,
        }
    }

    /// Sends [`LoopEvent`]s into `tx` with `try_send` (a full channel drops the event; the
    /// receiver should poll with `try_recv`, so the loop never takes a lock).
    pub fn with_events(mut self, tx: SyncSender<LoopEvent>) -> Self {
        self.events = Some(tx);
        self
    }

    /// The settings.
    pub fn config(&self) -> &SequenceConfig {
        &self.cfg
    }

    /// The phase now.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// True once the stop sequence has begun.
    pub fn stopping(&self) -> bool {
        matches!(self.phase, Phase::FadeOut | Phase::Sit | Phase::Done)
    }

    /// What happened so far.
    pub fn report(&self) -> SequenceReport {
        SequenceReport { last_phase: self.phase, ..self.report }
    }

    /// Sends `e` to the operator, if anyone listens (never blocks).
    pub fn emit(&self, e: LoopEvent) {
        if let Some(tx) = &self.events {
            let _ = tx.try_send(e);
        }
    }

    fn enter_phase(&mut self, p: Phase, t: f64) {
        self.phase = p;
        self.since = t;
        self.moving = false;
        self.settle_from = None;
    }

    /// Begin the stop sequence at tick `k`, time `t` (s) for `why`; ignored once stopping.
    pub fn request_stop(&mut self, k: u64, t: f64, why: StopReason) {
        if self.stopping() {
            return;
        }
        self.emit(LoopEvent::Stopping(why.name()));
        self.pending = Some(why);
        self.report.stop_tick = Some(k);
        self.report.stop_gain = self.gain;
        self.enter_phase(Phase::FadeOut, t);
    }

    /// The reason the run ends with, once [`Phase::Done`].
    pub fn take_pending(&mut self) -> Option<StopReason> {
        self.pending.take()
    }

    /// An indicator to show, once, after a phase change or a warning.
    pub fn take_indicator(&mut self) -> Option<Indicator> {
        self.indicator.take()
    }

    /// Watch the board at tick `k`, time `t`: a Start press is kept for [`Phase::Ready`], a Mode
    /// press returns [`StopReason::ModeButton`], a low supply warns once.
    pub fn observe(&mut self, k: u64, t: f64, board: Option<&BoardReading>) -> Option<StopReason> {
        let b = board?;
        let (now, before) = (b.buttons, self.buttons);
        self.buttons = now;
        if now.start && !before.start && self.phase == Phase::Ready {
            self.start_pressed = true;
        }
        if let Some(level) = self.cfg.low_voltage_v {
            let low = b.voltage_v.is_finite() && b.voltage_v > 0.0 && b.voltage_v < level;
            let since = *self.low_since.get_or_insert(t);
            if !low {
                self.low_since = None;
            } else if t - since >= self.cfg.low_voltage_s - 1e-9 && self.report.low_battery.is_none() {
                self.report.low_battery = Some((k, b.voltage_v));
                self.indicator = Some(Indicator::LowBattery);
                self.emit(LoopEvent::LowBattery(b.voltage_v));
            }
        }
        (now.mode && !before.mode && !self.stopping()).then_some(StopReason::ModeButton)
    }

    /// The confirmation, if one has arrived while [`Phase::Ready`].
    fn confirmation(&mut self) -> Option<Confirmation> {
        if self.cfg.stand_only {
            return None;
        }
        if let StartGate::Auto(c) = self.cfg.gate {
            return Some(c);
        }
        if std::mem::take(&mut self.start_pressed) {
            return Some(Confirmation::StartButton);
        }
        let presses = self.enter.map_or(0, |f| f());
        (presses > self.enter0).then_some(Confirmation::Enter)
    }

    /// Phase changes at tick `k`, time `t` (s); `moves_done`: every robot has finished its pose
    /// move. Several may happen in one tick (e.g. a zero-length fade-out straight into the sit).
    pub fn advance(&mut self, k: u64, t: f64, moves_done: bool) {
        loop {
            match self.phase {
                Phase::StandUp if self.moving && moves_done => {
                    self.report.stood_up_tick = Some(k);
                    self.enter_phase(Phase::Ready, t);
                    self.enter0 = self.enter.map_or(0, |f| f());
                    self.start_pressed = false;
                    self.indicator = Some(Indicator::Ready);
                    let waiting = !self.cfg.stand_only && self.cfg.gate == StartGate::Wait;
                    self.emit(LoopEvent::Standing { waiting });
                }
                Phase::Ready => match self.confirmation() {
                    Some(c) => {
                        self.report.confirmed = Some((k, c));
                        self.enter_phase(Phase::Walking, t);
                        self.walk_t0 = t;
                        self.indicator = Some(Indicator::Walking);
                        self.emit(LoopEvent::Walking(c));
                    }
                    None => return,
                },
                Phase::FadeOut if t >= self.since + self.fade_out_s() - 1e-9 => {
                    if self.cfg.final_state.sits() {
                        self.enter_phase(Phase::Sit, t);
                        self.emit(LoopEvent::Sitting);
                    } else {
                        self.enter_phase(Phase::Done, t);
                    }
                }
                Phase::Sit if self.moving && moves_done => {
                    let reached = *self.settle_from.get_or_insert(t);
                    if t < reached + SETTLE_S - 1e-9 {
                        return;
                    }
                    self.report.sat_tick = Some(k);
                    self.enter_phase(Phase::Done, t);
                }
                _ => return,
            }
        }
    }

    fn fade_out_s(&self) -> f64 {
        self.cfg.fade_s * self.report.stop_gain
    }

    /// This tick's gait weight, whether the gait (behaviour, phase resets) runs, the time phase
    /// resetting may start (s) and the pose command, at time `t` (s).
    pub fn context(&mut self, t: f64) -> (f64, bool, f64, PoseCmd) {
        let fade = self.cfg.fade_s;
        let (gain, gait_on, pose) = match self.phase {
            Phase::StandUp => (0.0, false, self.pose(Goal::Stand, self.cfg.stand_s)),
            Phase::Ready | Phase::Done => (0.0, false, PoseCmd::Gait),
            Phase::Walking => {
                let g = if fade > 0.0 { smoothstep((t - self.walk_t0) / fade) } else { 1.0 };
                (g, true, PoseCmd::Gait)
            }
            Phase::FadeOut => {
                let len = self.fade_out_s();
                let g =
                    if len > 0.0 { self.report.stop_gain * (1.0 - smoothstep((t - self.since) / len)) } else { 0.0 };
                (g, true, PoseCmd::Gait)
            }
            Phase::Sit => (0.0, false, self.pose(Goal::Sit, self.cfg.sit_s)),
        };
        self.gain = gain;
        (gain, gait_on, self.walk_t0 + fade, pose)
    }

    fn pose(&mut self, goal: Goal, nominal_s: f64) -> PoseCmd {
        if std::mem::replace(&mut self.moving, true) {
            PoseCmd::Continue
        } else {
            PoseCmd::Start(goal, nominal_s)
        }
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;
    use std::io::Write;
    use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
    use std::sync::{Arc, Mutex};

    use super::*;
    use crate::control::config::ControlConfig;
    use crate::control::telemetry::Telemetry;
    use crate::control::test_bus::{FakeBus, Unpaced};
    use crate::control::{BusPlant, ControlLoop, LoopOptions, RunSummary};

    const DT: f64 = 0.008;

    #[derive(Clone, Default)]
    struct Shared(Arc<Mutex<Vec<u8>>>, Option<usize>);

    impl Write for Shared {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            let mut v = self.0.lock().map_err(|_| std::io::Error::other("poisoned"))?;
            if self.1.is_some_and(|max| v.len() + b.len() > max) {
                return Err(std::io::Error::other("disk full"));
            }
            v.extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    struct Row {
        mode: String,
        targets: Vec<f64>,
    }

    struct Run {
        summary: RunSummary,
        bus: FakeBus,
        rows: Vec<Row>,
    }

    fn cfg() -> ControlConfig {
        crate::scenario::build::load_control(None).unwrap()
    }

    fn seq_cfg(cfg: &ControlConfig, gate: StartGate) -> SequenceConfig {
        SequenceConfig {
            stand_s: cfg.startup.ramp_s,
            sit_s: cfg.startup.sit_s,
            fade_s: cfg.startup.gait_fade_s,
            final_state: cfg.safety.shutdown,
            gate,
            stand_only: false,
            low_voltage_v: None,
            low_voltage_s: 0.5,
            dry_run: false,
        }
    }

    /// Runs the loop with `seq` on a fake bus starting in `start`, `ticks` ticks of duration,
    /// `each` called before every tick's sense (with the stop flag to set).
    fn run(
        cfg: &ControlConfig,
        seq: Sequence<'_>,
        plant: BusPlant<FakeBus>,
        ticks: u64,
        mut each: impl FnMut(&mut BusPlant<FakeBus>, u64, &AtomicBool),
        max_bytes: Option<usize>,
    ) -> Run {
        let mut built = crate::scenario::build::generator(cfg, None, 1).unwrap();
        let styles = built.styles();
        let flag = AtomicBool::new(false);
        let stop = || flag.load(Ordering::SeqCst);
        let opts =
            LoopOptions { ticks, paced: false, seed: 1, stand_only: seq.cfg.stand_only, stop: &stop, styles: &styles };
        let buf = Shared(Arc::default(), max_bytes);
        let mut tel = Telemetry::new(Box::new(buf.clone()));
        let mut p = Unpaced::new(plant);
        p.each_tick = Box::new(|pl, k| each(pl, k, &flag));
        let mut l = ControlLoop::new(&mut p, cfg, &mut built.generator, &opts).unwrap().with_sequence(seq);
        l = l.with_telemetry(&mut tel).unwrap();
        l.run_to_end().unwrap();
        let summary = l.finish().unwrap();
        drop(tel);
        let bus = p.inner.bus.clone();
        let text = String::from_utf8(buf.0.lock().unwrap().clone()).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
        let cols: Vec<usize> =
            bus.names.iter().map(|n| header.iter().position(|h| *h == format!("target_{n}")).unwrap()).collect();
        // A failing writer may leave the last row cut short.
        let rows = lines
            .map(|l| l.split(',').collect::<Vec<&str>>())
            .filter(|f| f.len() == header.len())
            .map(|f| Row { mode: f[3].to_string(), targets: cols.iter().map(|&c| f[c].parse().unwrap()).collect() })
            .collect();
        Run { summary, bus, rows }
    }

    fn pose(cfg: &ControlConfig, m: &BTreeMap<String, f64>) -> Vec<f64> {
        cfg.stand.keys().map(|n| m[n]).collect()
    }

    fn max_step(rows: &[Row]) -> f64 {
        rows.windows(2)
            .flat_map(|w| w[0].targets.iter().zip(&w[1].targets).map(|(a, b)| (a - b).abs()))
            .fold(0.0, f64::max)
    }

    fn modes(rows: &[Row]) -> Vec<String> {
        let mut m: Vec<String> = Vec::new();
        for r in rows {
            if m.last() != Some(&r.mode) {
                m.push(r.mode.clone());
            }
        }
        m
    }

    fn assert_near(a: &[f64], b: &[f64], tol: f64) {
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < tol, "{a:?}\nvs\n{b:?}");
        }
    }

    #[test]
    fn a_run_stands_up_walks_fades_out_sits_and_torques_off() {
        let c = cfg();
        let seq = Sequence::new(seq_cfg(&c, StartGate::Auto(Confirmation::Yes)), None);
        let plant = BusPlant::new(FakeBus::new(&c, &c.sit), DT);
        let r = run(&c, seq, plant, 500, |_, _, _| {}, None);
        let s = &r.summary;
        assert_eq!(s.stop, StopReason::Duration);
        let h = s.hardware.as_ref().unwrap();
        let q = &h.sequence;
        assert_eq!(q.stood_up_tick, Some(250), "2 s minimum-jerk stand-up");
        assert_eq!(q.confirmed, Some((250, Confirmation::Yes)));
        assert_eq!(q.stop_tick, Some(500));
        assert!((q.stop_gain - 1.0).abs() < 1e-3, "the gait's weight in the last tick before the stop");
        assert_eq!(q.sat_tick, Some(1188), "2 s fade-out, 3 s sit, 0.5 s settle");
        assert_eq!(s.ticks, 1188);
        assert_eq!(q.last_phase, Phase::Done);
        assert_eq!(modes(&r.rows), ["stand_up", "walk", "fade_out", "sit"]);
        // No jumps anywhere; the stand-up starts at the present (sitting) pose, the run ends in it.
        assert!(max_step(&r.rows) <= c.safety.max_velocity_rad_s * DT + 1e-9, "{}", max_step(&r.rows));
        assert_near(&r.rows[0].targets, &pose(&c, &c.sit), 1e-9);
        assert_near(&r.rows[249].targets, &pose(&c, &c.stand), 1e-3);
        assert_near(&r.rows.last().unwrap().targets, &pose(&c, &c.sit), 1e-9);
        // Then torque off, once; nothing held; with --yes the robot walks in the tick it stands.
        assert_eq!((r.bus.calls.torque_off, r.bus.calls.holds, r.bus.torque), (1, 0, false));
        assert_eq!(r.bus.calls.indicators, [Indicator::Walking]);
        assert_eq!(s.imu, crate::control::ImuSource::OpenCr);
        assert!(s.stop_sequence().contains("sat at 9.50 s"), "{}", s.stop_sequence());
        assert!(s.to_string().contains("run_time_s 9.504"), "{s}");
        assert!(!s.to_string().contains("NaN"), "{s}");
        let j = crate::scenario::Report::of(s.clone()).to_json();
        assert_eq!((j["imu"].as_str(), j["run_time_s"].as_f64()), (Some("opencr"), Some(9.504)));
        assert!(j.get("duration_s").is_none() && j.get("distance_m").is_none() && j.get("final_height_m").is_none());
        assert_eq!(j["sequence"]["confirmed_by"], "yes");
        assert_eq!(j["sequence"]["final_state"], "sit_then_torque_off");
        assert_eq!(j["joints"].as_array().map(Vec::len), Some(c.stand.len()));
        let nulls: Vec<&String> = j.as_object().unwrap().iter().filter(|(_, v)| v.is_null()).map(|(k, _)| k).collect();
        assert_eq!(nulls, ["fall_time_s"], "no NaN (null) for what hardware cannot measure: {j}");
    }

    #[test]
    fn a_stop_during_the_stand_up_sits_down_from_where_it_is() {
        let c = cfg();
        let seq = Sequence::new(seq_cfg(&c, StartGate::Auto(Confirmation::Yes)), None);
        let plant = BusPlant::new(FakeBus::new(&c, &c.sit), DT);
        // The request arrives during tick 100; the loop sees it at the start of tick 101.
        let r = run(&c, seq, plant, u64::MAX, |_, k, stop| stop.store(k >= 100, Ordering::SeqCst), None);
        let q = r.summary.hardware.as_ref().unwrap().sequence;
        assert_eq!(r.summary.stop, StopReason::StopRequested);
        assert_eq!((q.stood_up_tick, q.confirmed, q.stop_tick), (None, None, Some(101)));
        assert_eq!(q.stop_gain, 0.0);
        assert_eq!(modes(&r.rows), ["stand_up", "sit"], "no gait to fade out");
        assert!(max_step(&r.rows) <= c.safety.max_velocity_rad_s * DT + 1e-9);
        assert_near(&r.rows.last().unwrap().targets, &pose(&c, &c.sit), 1e-9);
        assert_eq!((r.bus.calls.torque_off, r.bus.torque), (1, false));
    }

    #[test]
    fn the_gait_waits_for_enter_after_standing() {
        let c = cfg();
        let presses = AtomicU64::new(0);
        let enter = || presses.load(Ordering::SeqCst);
        let seq = Sequence::new(seq_cfg(&c, StartGate::Wait), Some(&enter));
        let plant = BusPlant::new(FakeBus::new(&c, &c.stand), DT);
        // A press during the stand-up does not count; the one at tick 400 does.
        let r = run(
            &c,
            seq,
            plant,
            700,
            |_, k, _| {
                if k == 50 || k == 400 {
                    presses.fetch_add(1, Ordering::SeqCst);
                }
            },
            None,
        );
        let q = r.summary.hardware.as_ref().unwrap().sequence;
        assert_eq!(q.stood_up_tick, Some(250));
        assert_eq!(q.confirmed, Some((401, Confirmation::Enter)));
        assert_eq!(modes(&r.rows), ["stand_up", "ready", "walk", "fade_out", "sit"]);
        assert!(r.rows[300..400].iter().all(|row| row.mode == "ready"));
        assert_eq!(r.bus.calls.indicators, [Indicator::Ready, Indicator::Walking]);
    }

    #[test]
    fn the_start_button_confirms_and_the_mode_button_stops() {
        let c = cfg();
        let seq = Sequence::new(seq_cfg(&c, StartGate::Wait), None);
        let plant = BusPlant::new(FakeBus::new(&c, &c.stand), DT);
        let r = run(
            &c,
            seq,
            plant,
            u64::MAX,
            |p, k, _| {
                let b = p.bus.board.as_mut().unwrap();
                // Start held from before the robot stood (no edge while ready), released, pressed.
                b.buttons.start = (100..270).contains(&k) || (300..310).contains(&k);
                b.buttons.mode = k >= 800;
            },
            None,
        );
        let q = r.summary.hardware.as_ref().unwrap().sequence;
        assert_eq!(r.summary.stop, StopReason::ModeButton);
        assert_eq!(q.confirmed, Some((301, Confirmation::StartButton)));
        assert_eq!(q.stop_tick, Some(801));
        assert!(q.sat_tick.is_some());
        assert_eq!(r.bus.calls.torque_off, 1);
    }

    #[test]
    fn a_fall_goes_straight_to_the_safe_state_without_sitting() {
        let c = cfg();
        let seq = Sequence::new(seq_cfg(&c, StartGate::Auto(Confirmation::Yes)), None);
        let plant = BusPlant::new(FakeBus::new(&c, &c.stand), DT);
        // From tick 600 the torso pitches forward at 3 rad/s (gyro and accelerometer agree).
        let r = run(
            &c,
            seq,
            plant,
            u64::MAX,
            |p, k, _| {
                let b = p.bus.board.as_mut().unwrap();
                if k >= 600 {
                    let a = (3.0 * (k - 600) as f64 * DT).min(1.5);
                    b.gyro = [0.0, if a < 1.5 { 3.0 } else { 0.0 }, 0.0];
                    b.accel = [-9.81 * a.sin(), 0.0, 9.81 * a.cos()];
                }
            },
            None,
        );
        let s = &r.summary;
        let k = s.robots[0].fall_tick.unwrap();
        assert!((600..700).contains(&k), "fall at tick {k}");
        assert_eq!(s.stop, StopReason::AllRobotsSafe);
        assert_eq!((r.bus.calls.holds, r.bus.calls.torque_off), (1, 0), "safety.on_fall = hold, no sit");
        assert!(!r.rows.iter().any(|row| row.mode == "sit"));
        assert_eq!(r.bus.calls.indicators.last(), Some(&Indicator::Fault));
        assert!(s.stop_sequence().starts_with("fall at"), "{}", s.stop_sequence());
    }

    #[test]
    fn final_state_hold_fades_out_and_holds_standing() {
        let mut c = cfg();
        c.safety.shutdown = FinalState::Hold;
        let seq = Sequence::new(seq_cfg(&c, StartGate::Auto(Confirmation::Yes)), None);
        let plant = BusPlant::new(FakeBus::new(&c, &c.stand), DT);
        let r = run(&c, seq, plant, 500, |_, _, _| {}, None);
        assert_eq!(modes(&r.rows), ["stand_up", "walk", "fade_out"]);
        assert_eq!(r.summary.ticks, 750);
        assert_near(&r.rows.last().unwrap().targets, &pose(&c, &c.stand), 1e-3);
        assert_eq!((r.bus.calls.holds, r.bus.calls.torque_off, r.bus.torque), (1, 0, true));
    }

    #[test]
    fn a_low_supply_warns_once_and_the_run_goes_on() {
        let c = cfg();
        let (tx, rx) = std::sync::mpsc::sync_channel(16);
        let mut sc = seq_cfg(&c, StartGate::Auto(Confirmation::Yes));
        sc.low_voltage_v = Some(11.0);
        let seq = Sequence::new(sc, None).with_events(tx);
        let plant = BusPlant::new(FakeBus::new(&c, &c.stand), DT);
        let r = run(
            &c,
            seq,
            plant,
            400,
            |p, k, _| p.bus.board.as_mut().unwrap().voltage_v = if k >= 100 { 10.5 } else { 12.0 },
            None,
        );
        let q = r.summary.hardware.as_ref().unwrap().sequence;
        let (k, v) = q.low_battery.unwrap();
        assert!((162..=164).contains(&k) && v == 10.5, "{k} {v}");
        assert_eq!(r.bus.calls.indicators.iter().filter(|i| **i == Indicator::LowBattery).count(), 1);
        let events: Vec<LoopEvent> = rx.try_iter().collect();
        assert_eq!(events.iter().filter(|e| matches!(e, LoopEvent::LowBattery(_))).count(), 1);
        assert!(events.contains(&LoopEvent::Walking(Confirmation::Yes)));
        assert!(events.contains(&LoopEvent::Stopping("duration")));
        assert_eq!(r.summary.stop, StopReason::Duration);
    }

    #[test]
    fn a_dry_run_sends_nothing_and_reports_per_joint() {
        let c = cfg();
        let mut sc = seq_cfg(&c, StartGate::Auto(Confirmation::DryRun));
        sc.dry_run = true;
        let mut bus = FakeBus::new(&c, &BTreeMap::new());
        bus.torque = false;
        let r = run(&c, Sequence::new(sc, None), BusPlant::dry_run(bus, DT), 500, |_, _, _| {}, None);
        assert_eq!((r.bus.calls.writes, r.bus.calls.torque_off, r.bus.calls.holds), (0, 0, 0));
        assert!(r.bus.calls.indicators.is_empty());
        let h = r.summary.hardware.as_ref().unwrap();
        assert!(h.dry_run);
        assert_eq!(h.joints.len(), c.stand.len());
        let knee = h.joints.iter().find(|j| j.name == "r_knee").unwrap();
        assert_eq!(knee.first_step_rad, 0.0, "the stand-up starts at the present pose");
        assert!((knee.from_stand_rad - 0.6).abs() < 1e-12);
        assert!(
            h.joints.iter().map(|j| j.rate_limited + j.clamped).sum::<u64>()
                == r.summary.robots[0].clamped + r.summary.robots[0].rate_limited
        );
        let text = r.summary.to_string();
        assert!(text.contains("dry_run joint r_knee clamped"), "{text}");
    }

    #[test]
    fn a_failing_telemetry_write_stops_safely() {
        let c = cfg();
        let seq = Sequence::new(seq_cfg(&c, StartGate::Auto(Confirmation::Yes)), None);
        let plant = BusPlant::new(FakeBus::new(&c, &c.stand), DT);
        // Room for the header and some rows only.
        let r = run(&c, seq, plant, u64::MAX, |_, _, _| {}, Some(400_000));
        assert!(matches!(&r.summary.stop, StopReason::TelemetryFailed(e) if e.contains("disk full")));
        assert!(r.summary.hardware.as_ref().unwrap().sequence.sat_tick.is_some());
        assert_eq!((r.bus.calls.torque_off, r.bus.torque), (1, false));
    }

    /// The whole sequence in MuJoCo: the simulated OP3 stands up, walks, fades out and sits
    /// down in `[sit]` without falling (the sit pose is statically safe).
    #[cfg(feature = "sim")]
    #[test]
    fn in_mujoco_the_robot_walks_then_sits_down_without_falling() {
        use crate::control::SimPlant;
        let c = cfg();
        let mut plant = SimPlant::new(crate::scenario::sim::world(&c, None).unwrap());
        let mut built = crate::scenario::build::generator(&c, None, 1).unwrap();
        let styles = built.styles();
        let never = || false;
        let opts = LoopOptions { ticks: 1000, paced: false, seed: 1, stand_only: false, stop: &never, styles: &styles };
        let seq = Sequence::new(seq_cfg(&c, StartGate::Auto(Confirmation::Yes)), None);
        let mut l = ControlLoop::new(&mut plant, &c, &mut built.generator, &opts).unwrap().with_sequence(seq);
        l.run_to_end().unwrap();
        let s = l.finish().unwrap();
        let r = &s.robots[0];
        let q = s.hardware.as_ref().unwrap().sequence;
        assert_eq!(s.stop, StopReason::Duration);
        assert!(r.fall_tick.is_none(), "fell at {:?}", r.fall_tick);
        assert!(q.sat_tick.is_some() && q.stop_gain > 0.99);
        assert!(r.max_tilt_rad < 0.3 && r.final_tilt_rad < 0.15, "tilt {} / {}", r.max_tilt_rad, r.final_tilt_rad);
        assert!(r.final_height_m > 0.1 && r.final_height_m < 0.24, "sitting torso height {} m", r.final_height_m);
        assert_eq!(s.imu, crate::control::ImuSource::Sim);
        println!(
            "MuJoCo: sat at {:?}, max tilt {:.3} rad, final tilt {:.3} rad, torso height {:.3} m",
            q.sat_tick, r.max_tilt_rad, r.final_tilt_rad, r.final_height_m
        );
    }
}
