//! What a run of the control loop did: why it stopped ([`StopReason`]), per robot
//! ([`RobotSummary`]: falls, tilt, limiter counts, odometry) and for the whole run
//! ([`RunSummary`]: ticks, times, faults, safe-state failures, loop timing, where the IMU came
//! from and, on hardware, the start/stop sequence and per-joint limiter counts in
//! [`HardwareSummary`]). Units: seconds, radians, metres.
//!
//! The text form ([`RunSummary`]'s `Display`) labels the controlled time `sim_time_s` in
//! simulation and `run_time_s` on hardware, and leaves out on hardware what it cannot measure
//! (ground-truth odometry and height; tilt without an IMU) instead of printing NaN.

use super::clock::TimingStats;
use super::config::FinalState;
use super::odometry::{EstimateSummary, OdometrySummary};
use super::plant::ImuSource;
use super::safety::SafeReason;
use super::sequence::SequenceReport;

/// Why a run ended.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
#[serde(tag = "kind", content = "detail", rename_all = "snake_case")]
pub enum StopReason {
    /// The planned number of ticks ran (`--duration`).
    Duration,
    /// A stop was requested from outside (Ctrl-C, SIGTERM, SIGHUP, SIGQUIT, a closed stdout).
    StopRequested,
    /// The board's Mode button was pressed (hardware).
    ModeButton,
    /// Writing the telemetry failed (hardware: the run stopped safely instead of aborting); the
    /// text is the error.
    TelemetryFailed(String),
    /// Every robot is in its safe state (after falls).
    AllRobotsSafe,
    /// The bus (or the simulator standing in for it) failed; the text is the error.
    BusFault(String),
    /// The plant ended the run (e.g. the viewer window was closed); the text says why.
    PlantStopped(String),
    /// Sim-only work around the physics step failed (e.g. writing a recorded frame).
    PlantFailed(String),
    /// The oscillators diverged (or became non-finite): the generator reset them, and every
    /// robot was put in its safe state; the text names the robot, the oscillator and the time.
    OscillatorsDiverged(String),
    /// The physics simulation became unstable (MuJoCo's "Nan, Inf or huge value" warning, after
    /// which it resets its state); the text is MuJoCo's message.
    SimulationUnstable(String),
}

impl StopReason {
    /// True for a fault of the bus, the plant, the oscillators or the simulation (the run did
    /// not end as planned).
    pub fn is_fault(&self) -> bool {
        matches!(
            self,
            StopReason::BusFault(_)
                | StopReason::PlantFailed(_)
                | StopReason::OscillatorsDiverged(_)
                | StopReason::SimulationUnstable(_)
        )
    }
}

impl StopReason {
    /// Short name without the detail: `duration`, `stop requested`, `mode button`, `telemetry
    /// failed`, `all robots safe`, `bus fault`, `plant stopped`, `plant failed`, `oscillators
    /// diverged`, `simulation unstable`.
    pub fn name(&self) -> &'static str {
        match self {
            StopReason::Duration => "duration",
            StopReason::StopRequested => "stop requested",
            StopReason::ModeButton => "mode button",
            StopReason::TelemetryFailed(_) => "telemetry failed",
            StopReason::AllRobotsSafe => "all robots safe",
            StopReason::BusFault(_) => "bus fault",
            StopReason::PlantStopped(_) => "plant stopped",
            StopReason::PlantFailed(_) => "plant failed",
            StopReason::OscillatorsDiverged(_) => "oscillators diverged",
            StopReason::SimulationUnstable(_) => "simulation unstable",
        }
    }
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StopReason::Duration => f.write_str("duration"),
            StopReason::StopRequested => f.write_str("stop requested"),
            StopReason::ModeButton => f.write_str("mode button"),
            StopReason::TelemetryFailed(e) => write!(f, "telemetry failed: {e}"),
            StopReason::AllRobotsSafe => f.write_str("all robots safe"),
            StopReason::BusFault(e) => write!(f, "bus fault: {e}"),
            StopReason::PlantStopped(why) => f.write_str(why),
            StopReason::PlantFailed(e) => write!(f, "plant failed: {e}"),
            StopReason::OscillatorsDiverged(e) => write!(f, "oscillators diverged: {e}"),
            StopReason::SimulationUnstable(e) => write!(f, "simulation unstable: {e}"),
        }
    }
}

/// A safe state that was commanded and not confirmed by the plant: the robot may not be in the
/// state the config asks for.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SafeStateFailure {
    /// Robot index.
    pub robot: usize,
    /// Tick in which the safe state was commanded.
    pub tick: u64,
    /// Why it was commanded.
    #[serde(serialize_with = "reason_name")]
    pub reason: SafeReason,
    /// What the plant answered.
    pub error: String,
}

fn reason_name<S: serde::Serializer>(r: &SafeReason, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(r.name())
}

/// Per-robot outcome.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RobotSummary {
    /// Tick at which a fall was detected (safe state entered in the same tick).
    pub fall_tick: Option<u64>,
    /// Largest torso (IMU) tilt seen, rad (NaN without an IMU).
    pub max_tilt_rad: f64,
    /// Tilt at the end, rad (NaN without an IMU).
    pub final_tilt_rad: f64,
    /// Base height at the end, m (NaN without ground truth).
    pub final_height_m: f64,
    /// Targets clamped to joint limits.
    pub clamped: u64,
    /// Targets speed-limited.
    pub rate_limited: u64,
    /// Oscillator phase resets by foot contact (`feedback.phase_reset`).
    pub phase_resets: u64,
    /// The stability stop's pauses (`feedback.stop`).
    pub stability_stops: super::stability_stop::StopReport,
    /// Whether and when the sway watch switched the gyro balance on (`[feedback.sway]`).
    pub sway_watch: super::sway_watch::SwayReport,
    /// What the lean trim measured and applied (`[feedback.lean]`).
    pub lean_trim: super::lean_trim::LeanReport,
    /// Push recoveries started (`[feedback.recover]`).
    pub push_recoveries: u64,
    /// Ground-truth odometry up to the end or the fall (see [`super::odometry`]; all NaN
    /// without ground truth, e.g. on hardware).
    pub odometry: OdometrySummary,
    /// Goals reached and commands clamped (see [`super::behaviour`]).
    pub behaviour: super::behaviour::BehaviourReport,
    /// The pose estimate from the robot's own sensors against that ground truth (see
    /// [`super::dead_reckoning`]; the error fields NaN without ground truth).
    pub estimate: EstimateSummary,
    /// This robot's oscillators diverged while others ran on: it entered `safety.on_bus_fault`
    /// in that tick and the others went on (`None`: no divergence, or it ended the whole run,
    /// see [`StopReason::OscillatorsDiverged`]).
    pub diverged: Option<Divergence>,
}

/// One robot's oscillators diverging in a run with other robots still running.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Divergence {
    /// Control tick of the fault (the robot's safe state was commanded in the same tick).
    pub tick: u64,
    /// What the generator found and reset (robot, oscillator, network time in seconds).
    pub fault: crate::cpg::network::Fault,
}

impl RobotSummary {
    /// The walking speed along the path, m/s: the path covered from the end of the start-up
    /// (the odometry's speed window) to the end of the run, or to the arrival at the last goal
    /// (the robot stands after it), over that time (NaN if no time is covered).
    pub fn path_speed_mps(&self) -> f64 {
        let o = &self.odometry;
        let from = o.duration_s - o.speed_window_s;
        let covered = o.path_speed_mps * o.speed_window_s;
        match self.behaviour.arrived_s {
            Some(at) if at > from => covered / (at - from),
            _ => o.path_speed_mps,
        }
    }

    /// The start values: no fall, nothing counted, tilt and height unknown (NaN).
    pub fn new() -> Self {
        Self { max_tilt_rad: f64::NAN, final_tilt_rad: f64::NAN, final_height_m: f64::NAN, ..Default::default() }
    }
}

/// One joint's limiter counts and first step (hardware; `--dry-run` reports them).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct JointReport {
    /// Bus joint name.
    pub name: String,
    /// Targets clamped to the joint limits.
    pub clamped: u64,
    /// Targets speed-limited.
    pub rate_limited: u64,
    /// Step between the present position and the first target, rad.
    pub first_step_rad: f64,
    /// Distance of the present position at start from `[stand]`, rad.
    pub from_stand_rad: f64,
}

/// What a hardware run's start/stop sequence did (see [`super::sequence`]).
#[derive(Debug, Clone, PartialEq)]
pub struct HardwareSummary {
    /// Phases reached, by tick.
    pub sequence: SequenceReport,
    /// The configured final state (`safety.shutdown`).
    pub final_state: FinalState,
    /// Nothing was powered (`--dry-run`): targets were computed and filtered, not sent.
    pub dry_run: bool,
    /// Robot 0's joints, bus order.
    pub joints: Vec<JointReport>,
}

impl HardwareSummary {
    /// The joint with the largest first step, if any.
    pub fn largest_first_step(&self) -> Option<&JointReport> {
        self.joints.iter().max_by(|a, b| a.first_step_rad.total_cmp(&b.first_step_rad))
    }
}

/// What the oscillators' guard and the generator repaired during a run (see
/// [`crate::generator::FaultReport`]). Any oscillator reset ends the run as
/// [`StopReason::OscillatorsDiverged`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct CpgCounters {
    /// Robots whose oscillators were reset onto their limit cycle (a state non-finite or beyond
    /// the divergence bound).
    pub oscillator_resets: u64,
    /// Ticks on which some robot held its last finite targets (a non-finite observer output).
    pub output_holds: u64,
}

/// What a run did.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// Ticks completed.
    pub ticks: u64,
    /// Control period, s.
    pub dt_s: f64,
    /// Controlled time (ticks × dt), s: simulated time in simulation, run time on hardware.
    pub time_s: f64,
    /// Wall time, s.
    pub wall_time_s: f64,
    /// Why the run ended.
    pub stop: StopReason,
    /// Tick of the first fault: the bus, the plant, the oscillators or the simulation.
    pub fault_tick: Option<u64>,
    /// Tick in which the last robot still running was put in its safe state after that fault
    /// or after falls (`None`: the run ended otherwise, and the shutdown policy ran).
    pub safe_state_tick: Option<u64>,
    /// What the oscillators' guard and the generator repaired.
    pub cpg: CpgCounters,
    /// Safe states commanded (after a fall, a fault, or at shutdown) that the plant did not
    /// confirm. Empty when every robot reached its configured state.
    pub safe_state_failures: Vec<SafeStateFailure>,
    /// Per robot.
    pub robots: Vec<RobotSummary>,
    /// True if the loop waited for wall-clock deadlines (else period/jitter are lock-step
    /// compute times, not pacing quality).
    pub paced: bool,
    /// Loop timing.
    pub timing: TimingStats,
    /// Where the IMU readings came from.
    pub imu: ImuSource,
    /// The start/stop sequence of a hardware run (`None` in simulation).
    pub hardware: Option<HardwareSummary>,
}

impl RunSummary {
    /// Controlled time over wall time.
    pub fn real_time_factor(&self) -> f64 {
        if self.wall_time_s > 0.0 {
            self.time_s / self.wall_time_s
        } else {
            f64::INFINITY
        }
    }

    /// Why the run ended, as text (`duration`, `stop requested`, `bus fault: …`, …).
    pub fn ended_by(&self) -> String {
        self.stop.to_string()
    }

    /// True for a hardware run (the time is run time, there is no ground truth).
    pub fn is_hardware(&self) -> bool {
        self.hardware.is_some()
    }

    /// True if any robot fell.
    pub fn fell(&self) -> bool {
        self.robots.iter().any(|r| r.fall_tick.is_some())
    }

    /// Loop time of tick `k`, s.
    pub fn tick_s(&self, k: u64) -> f64 {
        k as f64 * self.dt_s
    }

    /// How the run ended for the robots, in words: the stop sequence (fade-out, sit, final
    /// state) or the safe state entered at once after a fall or a bus fault.
    pub fn stop_sequence(&self) -> String {
        let Some(h) = &self.hardware else {
            return "none (simulation)".into();
        };
        if let Some(k) = self.robots.iter().find_map(|r| r.fall_tick) {
            return format!("fall at {:.2} s: straight to the safe state (safety.on_fall), no sit", self.tick_s(k));
        }
        if let Some(k) = self.fault_tick {
            let what = match &self.stop {
                StopReason::OscillatorsDiverged(_) => "oscillator fault",
                StopReason::SimulationUnstable(_) => "simulation fault",
                _ => "bus fault",
            };
            return format!("{what} at {:.2} s: straight to the safe state, no sit", self.tick_s(k));
        }
        let s = &h.sequence;
        let Some(k0) = s.stop_tick else {
            return format!("final state {} without a stop sequence", h.final_state.name());
        };
        let mut t = match s.stop_gain > 0.0 {
            true => format!("stop at {:.2} s: gait faded out from weight {:.2}", self.tick_s(k0), s.stop_gain),
            false => format!("stop at {:.2} s: no gait to fade out", self.tick_s(k0)),
        };
        if let Some(k) = s.sat_tick {
            t.push_str(&format!(", sat at {:.2} s", self.tick_s(k)));
        }
        let last = if h.dry_run { "nothing powered (dry run)" } else { h.final_state.policy_name() };
        t.push_str(&format!(", then {last}"));
        t
    }
}

/// `v` with `decimals` decimals, or `n/a` when it is not finite: the text form never prints NaN.
pub fn num(v: f64, decimals: usize) -> String {
    if v.is_finite() {
        format!("{v:.decimals$}")
    } else {
        "n/a".to_string()
    }
}

fn opt(t: Option<u64>) -> String {
    t.map_or_else(|| "none".to_string(), |t| t.to_string())
}

impl std::fmt::Display for RunSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let t = &self.timing;
        writeln!(f, "ticks {}", self.ticks)?;
        writeln!(f, "ended_by {}", self.stop)?;
        let time_key = if self.is_hardware() { "run_time_s" } else { "sim_time_s" };
        writeln!(f, "{time_key} {:.3}", self.time_s)?;
        writeln!(f, "wall_time_s {:.3}", self.wall_time_s)?;
        writeln!(f, "real_time_factor {:.2}", self.real_time_factor())?;
        writeln!(f, "paced {}", self.paced)?;
        writeln!(f, "imu {}", self.imu.name())?;
        writeln!(f, "fault_tick {}", opt(self.fault_tick))?;
        writeln!(f, "safe_state_tick {}", opt(self.safe_state_tick))?;
        writeln!(f, "cpg oscillator_resets {} output_holds {}", self.cpg.oscillator_resets, self.cpg.output_holds)?;
        for s in &self.safe_state_failures {
            writeln!(f, "safe_state_failed robot {} tick {} after {}: {}", s.robot, s.tick, s.reason.name(), s.error)?;
        }
        writeln!(
            f,
            "period_ms p50 {:.3} p99 {:.3} max {:.3}",
            t.period_p50_s * 1e3,
            t.period_p99_s * 1e3,
            t.period_max_s * 1e3
        )?;
        if self.paced {
            writeln!(f, "jitter_ms p99 {:.3} max {:.3}", t.jitter_p99_s * 1e3, t.jitter_max_s * 1e3)?;
        } else {
            writeln!(f, "jitter_ms n/a (lock-step, not paced: pass --realtime to measure it)")?;
        }
        writeln!(f, "work_ms p50 {:.3} max {:.3}", t.work_p50_s * 1e3, t.work_max_s * 1e3)?;
        writeln!(f, "overruns {} skipped {}", t.overruns, t.skipped)?;
        if let Some(h) = &self.hardware {
            return self.fmt_hardware(f, h);
        }
        for (i, r) in self.robots.iter().enumerate() {
            writeln!(
                f,
                "robot {i} fall_tick {} max_tilt_rad {} final_tilt_rad {} final_height_m {} clamped {} rate_limited {} phase_resets {}",
                opt(r.fall_tick),
                num(r.max_tilt_rad, 4),
                num(r.final_tilt_rad, 4),
                num(r.final_height_m, 4),
                r.clamped,
                r.rate_limited,
                r.phase_resets
            )?;
        }
        for (i, r) in self.robots.iter().enumerate() {
            let o = &r.odometry;
            writeln!(
                f,
                "robot {i} distance_m {} mean_speed_mps {} lateral_drift_m {} max_lateral_m {} heading_change_deg {} path_length_m {} path_speed_mps {} displacement_m {} straight {} turning_radius_m {} falls {}",
                num(o.distance_m, 3),
                num(o.mean_speed_mps, 3),
                num(o.lateral_drift_m, 3),
                num(o.max_lateral_m, 3),
                num(o.heading_change_deg, 1),
                num(o.path_length_m, 3),
                num(r.path_speed_mps(), 3),
                num(o.displacement_m, 3),
                o.straight,
                num(o.turning_radius_m, 2),
                u8::from(r.fall_tick.is_some())
            )?;
        }
        for (i, r) in self.robots.iter().enumerate() {
            let e = &r.estimate;
            if e.samples > 0 {
                writeln!(
                    f,
                    "robot {i} estimate source {} stance {} forward_m {} end_error_m {} end_error_pct {} max_error_m {} heading_error_deg {} velocity_error_mps {}",
                    e.source,
                    e.stance,
                    num(e.distance_m, 3),
                    num(e.end_error_m, 3),
                    num(e.end_error_pct_of_distance, 2),
                    num(e.max_error_m, 3),
                    num(e.heading_error_deg, 2),
                    num(e.velocity_error_mps, 3)
                )?;
            }
        }
        Ok(())
    }
}

impl RunSummary {
    /// The hardware part of the text form: per-robot counts without the quantities hardware has
    /// no sensor for, the sequence and, for a dry run, the per-joint report.
    fn fmt_hardware(&self, f: &mut std::fmt::Formatter<'_>, h: &HardwareSummary) -> std::fmt::Result {
        for (i, r) in self.robots.iter().enumerate() {
            write!(f, "robot {i} fall_tick {}", opt(r.fall_tick))?;
            if self.imu != ImuSource::None {
                write!(
                    f,
                    " max_tilt_rad {} final_tilt_rad {} (IMU estimate)",
                    num(r.max_tilt_rad, 4),
                    num(r.final_tilt_rad, 4)
                )?;
            }
            writeln!(f, " clamped {} rate_limited {}", r.clamped, r.rate_limited)?;
        }
        for (i, r) in self.robots.iter().enumerate() {
            let e = &r.estimate;
            if e.samples > 0 {
                writeln!(
                    f,
                    "robot {i} estimate (odometry from the joints and the IMU) source {} stance {} forward_m {} end_xy_m {} {} heading_change_deg {}",
                    e.source,
                    e.stance,
                    num(e.distance_m, 3),
                    num(e.end_xy_m[0], 3),
                    num(e.end_xy_m[1], 3),
                    num(e.heading_change_deg, 1)
                )?;
            }
        }
        let s = &h.sequence;
        let at = |k: Option<u64>| k.map_or_else(|| "none".to_string(), |k| format!("{:.3}", self.tick_s(k)));
        writeln!(f, "stood_up_s {}", at(s.stood_up_tick))?;
        match s.confirmed {
            Some((k, c)) => writeln!(f, "confirmed_s {:.3} by {}", self.tick_s(k), c.name())?,
            None => writeln!(f, "confirmed_s none")?,
        }
        writeln!(f, "stop_s {}", at(s.stop_tick))?;
        writeln!(f, "sat_s {}", at(s.sat_tick))?;
        writeln!(f, "last_phase {}", s.last_phase.name())?;
        writeln!(f, "final_state {}", h.final_state.name())?;
        writeln!(f, "stop_sequence {}", self.stop_sequence())?;
        if let Some((k, v)) = s.low_battery {
            writeln!(f, "low_battery_s {:.3} voltage_v {v:.2}", self.tick_s(k))?;
        }
        if h.dry_run {
            writeln!(f, "dry_run true (torque stayed off; nothing was sent)")?;
            for j in &h.joints {
                writeln!(
                    f,
                    "dry_run joint {} clamped {} rate_limited {} first_step_rad {:.4} from_stand_rad {:.4}",
                    j.name, j.clamped, j.rate_limited, j.first_step_rad, j.from_stand_rad
                )?;
            }
            if let Some(j) = h.largest_first_step() {
                writeln!(f, "dry_run largest_first_step_rad {:.4} joint {}", j.first_step_rad, j.name)?;
            }
        }
        Ok(())
    }
}
