//! One robot's part of a control tick, in the order it runs:
//! [`super::sense`] (read the bus) → [`super::odometry`] → fall check ([`super::safety`]) →
//! [`super::behaviour`] (schedule, heading) → [`super::feedback`] (phase reset; the torso against
//! the gait's nominal, [`super::torso`]; the stability stop, [`super::stability_stop`]; the sway
//! watch, [`super::sway_watch`]) → the
//! generator's targets through the [`super::joint_plan`] → the balance corrections (gyro
//! [`super::balance`], posture, step adjustment [`super::capture_point`]) → the lean trim
//! ([`super::lean_trim`]) → the safety filter (the lean trim measures the standing lean against
//! its output) → write the targets → a [`super::telemetry`] row. Buffers are sized at set-up; the tick
//! allocates nothing.

use firmware_bridge::sensors::BoardReading;
use firmware_bridge::{BusError, JointCommand};

use super::behaviour::Behaviour;
use super::config::{ControlConfig, ControlConfigError, SafePolicy};
use super::dead_reckoning::PoseTracker;
use super::feedback::Feedback;
use super::joint_plan::JointPlan;
use super::lean_trim::LeanTrim;
use super::motion::PoseMove;
use super::odometry::Odometry;
use super::plant::Plant;
use super::safety::{Mode, SafeReason, SafetyFilter};
use super::sense::Sense;
use super::sequence::{Goal, Phase, PoseCmd};
use super::summary::{JointReport, RobotSummary, SafeStateFailure};
use super::telemetry::{Row, Telemetry};
use super::ControlError;
use crate::generator::Generator;

/// What every robot's tick shares: times and the gait's fade-in.
#[derive(Debug, Clone, Copy)]
pub struct TickContext {
    /// Tick index.
    pub k: u64,
    /// Loop time, s.
    pub t: f64,
    /// Control period, s.
    pub dt: f64,
    /// The gait's weight against the standing pose, 0..1 (start-up ramp, fade-in, `--stand`).
    pub gain: f64,
    /// True once the start-up ramp is over and the gait may run.
    pub gait_on: bool,
    /// Phase resetting starts at this loop time, s (after the ramp and the fade-in).
    pub gait_from_s: f64,
    /// Hold the standing pose: no behaviour, no phase resets.
    pub stand_only: bool,
    /// A detected fall enters the safe state (`feedback.fall.enabled`).
    pub fall_detector: bool,
    /// The safe state after a fall.
    pub on_fall: SafePolicy,
    /// The pose: the gait around the standing pose, or a whole-pose move (hardware).
    pub pose: PoseCmd,
    /// The hardware run's phase (`None` in simulation), for telemetry.
    pub phase: Option<Phase>,
}

/// One robot's loop state: its joint plan, safety filter, sensor and command buffers, sensory
/// feedback, behaviour, odometry and what it has done so far.
#[derive(Debug)]
pub struct RobotLoop {
    pub(crate) plan: JointPlan,
    pub(crate) filter: SafetyFilter,
    sense: Sense,
    cmd: Vec<f64>,
    out: Vec<JointCommand>,
    feedback: Feedback,
    lean: LeanTrim,
    behaviour: Behaviour,
    odometry: Odometry,
    pose: PoseTracker,
    summary: RobotSummary,
    failure: Option<SafeStateFailure>,
    motion: PoseMove,
    first_step: Vec<f64>,
    from_stand: Vec<f64>,
    first_done: bool,
}

impl RobotLoop {
    /// Robot `r` with bus joints `names`, driven by `generator` as `cfg` says.
    pub fn new(r: usize, cfg: &ControlConfig, names: &[String], generator: &Generator) -> Result<Self, ControlError> {
        let (plan, lim) = JointPlan::resolve(cfg, names, generator.channels())?;
        let setup = |(k, why): (String, String)| {
            ControlError::Config(ControlConfigError::Key { path: cfg.path.clone(), key: k, reason: why })
        };
        let feedback = Feedback::new(&cfg.feedback, names).map_err(|why| {
            let key = why.split_whitespace().next().unwrap_or("feedback").to_string();
            setup((key, why))
        })?;
        let lean = LeanTrim::new(&cfg.feedback.lean, names).map_err(|why| setup(("feedback.lean".into(), why)))?;
        let start = generator
            .morph(r)
            .weights()
            .iter()
            .enumerate()
            .fold((0, f64::MIN), |b, (i, &w)| if w > b.1 { (i, w) } else { b })
            .0;
        let behaviour = Behaviour::new(
            &cfg.behaviour,
            &cfg.schedule,
            generator,
            start,
            generator.robots(),
            cfg.startup.gait_fade_s,
        )
        .map_err(setup)?;
        Ok(RobotLoop {
            plan,
            filter: SafetyFilter::new(lim),
            sense: Sense::new(names.len()),
            cmd: vec![0.0; names.len()],
            out: vec![JointCommand::default(); names.len()],
            feedback,
            lean,
            behaviour,
            // Mean speed from the end of the start-up ramp + gait fade on.
            odometry: Odometry::new(cfg.startup.ramp_s + cfg.startup.gait_fade_s),
            pose: PoseTracker::new(&cfg.odometry, names, cfg.control_dt()).map_err(setup)?,
            summary: RobotSummary::new(),
            failure: None,
            motion: PoseMove::new(names.len()),
            first_step: vec![0.0; names.len()],
            from_stand: vec![0.0; names.len()],
            first_done: false,
        })
    }

    /// The robot's behaviour, read-only.
    pub fn behaviour_ref(&self) -> &Behaviour {
        &self.behaviour
    }

    /// The robot's behaviour (tasks, commands, what the others are doing).
    pub fn behaviour_mut(&mut self) -> &mut Behaviour {
        &mut self.behaviour
    }

    /// This robot as the others see it after its last tick: its estimated pose and velocity;
    /// `walking` false once it is in its safe state.
    pub fn agent(&self) -> super::pose::Agent {
        let mut a = self.behaviour.agent(&self.sense);
        a.walking &= !self.is_safe();
        a
    }

    /// Torso tilt from vertical at the last tick, rad (`None` without an IMU).
    pub fn tilt(&self) -> Option<f64> {
        self.sense.tilt()
    }

    /// True once the robot is in its safe state (it is skipped from then on).
    pub fn is_safe(&self) -> bool {
        self.filter.is_safe()
    }

    /// The safety filter's mode.
    pub fn mode(&self) -> Mode {
        self.filter.mode()
    }

    /// Robot `r`'s tick (see the module docs). A bus error ends the tick at once and is returned;
    /// the caller decides the safe state of every robot.
    pub fn tick(
        &mut self,
        r: usize,
        c: &TickContext,
        plant: &mut dyn Plant,
        generator: &mut Generator,
    ) -> Result<(), BusError> {
        plant.sense(r, &mut self.sense)?;
        if let Some(b) = &self.sense.base {
            self.odometry.update(c.t, b);
        }
        self.pose.update(&mut self.sense);
        if self.filter.mode() == Mode::Idle {
            for (q, s) in self.cmd.iter_mut().zip(&self.sense.joints) {
                *q = s.position;
            }
            self.filter.begin(&self.cmd);
        }
        let tilt = self.sense.tilt();
        if let Some(x) = tilt {
            let m = &mut self.summary.max_tilt_rad;
            *m = if m.is_nan() { x } else { m.max(x) };
        }
        // The fall criterion is always evaluated (and a fall recorded); the detector
        // (`feedback.fall.enabled`) decides whether it puts the robot into the safe state.
        let fell = self.filter.check_fall(tilt);
        if fell && self.summary.fall_tick.is_none() {
            self.summary.fall_tick = Some(c.k);
        }
        if fell && c.fall_detector {
            self.enter_safe(r, c.k, SafeReason::Fall, Some(c.on_fall), plant);
            return Ok(());
        }
        if !c.stand_only {
            self.behaviour.step(r, c.t, c.dt, c.gait_on, &self.sense, generator);
            self.feedback.phase_reset(r, c.t, c.gait_from_s, &self.sense, generator);
        }
        // The behaviour's own stop (a goal reached, a zero command) and the stability stop fade
        // the gait out.
        let stop = self.observe_balance(r, c, generator);
        let gain = c.gain * self.behaviour.gait_weight() * stop;
        self.plan.command(gain, generator.targets(r), &mut self.cmd);
        self.apply_pose(c);
        self.feedback.correct(c.dt, gain, &mut self.cmd);
        self.lean.apply(c.gain, &mut self.cmd);
        self.filter.filter(c.t, c.dt, &self.cmd, &mut self.out);
        self.lean.observe(c.dt, c.gait_on, &self.sense.joints, &self.out);
        self.record_first_step();
        plant.actuate(r, &self.out)
    }

    /// The torso against the gait's nominal and the stability stop (armed once the gait has
    /// faded in); the sway watch (from the end of the start-up ramp); the step adjustment's
    /// phase advance. Returns the stop's gait weight, 0..1.
    fn observe_balance(&mut self, r: usize, c: &TickContext, generator: &mut Generator) -> f64 {
        let armed = c.gait_on && !c.stand_only && c.t >= c.gait_from_s;
        let w = self.feedback.observe(c.t, c.dt, generator.phase(r, 0), self.sense.imu.as_ref(), armed);
        self.feedback.watch_sway(c.t, c.dt, c.gait_on && !c.stand_only, self.sense.imu.as_ref());
        if armed {
            self.feedback.advance_phase(r, c.dt, generator);
        }
        w
    }

    /// A whole-pose move (hardware) replaces the commanded pose: started from the last
    /// filtered targets, toward `[stand]` or `[sit]`.
    fn apply_pose(&mut self, c: &TickContext) {
        match c.pose {
            PoseCmd::Gait => return,
            PoseCmd::Start(goal, nominal_s) => {
                let to = match goal {
                    Goal::Stand => &self.plan.stand,
                    Goal::Sit => &self.plan.sit,
                };
                let vmax = self.filter.limits().max_velocity;
                self.motion.start(c.t, self.filter.last(), to, nominal_s, vmax);
            }
            PoseCmd::Continue => {}
        }
        self.motion.pose(c.t, &mut self.cmd);
    }

    /// The first tick's step between the present pose and the first target, and the present
    /// pose's distance from `[stand]`, per joint.
    fn record_first_step(&mut self) {
        if std::mem::replace(&mut self.first_done, true) {
            return;
        }
        for (j, s) in self.sense.joints.iter().enumerate() {
            self.first_step[j] = (self.out[j].position - s.position).abs();
            self.from_stand[j] = (self.plan.stand[j] - s.position).abs();
        }
    }

    /// True once the whole-pose move has reached its goal at loop time `t`, s (also when none
    /// was started).
    pub fn move_done(&self, t: f64) -> bool {
        self.motion.done(t)
    }

    /// The sensor board's latest reading (hardware with a board).
    pub fn board(&self) -> Option<&BoardReading> {
        self.sense.board.as_ref()
    }

    /// Per joint `names` (bus order): the limiter counts and the first step.
    pub fn joint_reports(&self, names: &[String]) -> Vec<JointReport> {
        let (clamped, limited) = self.filter.joint_counters();
        names
            .iter()
            .enumerate()
            .map(|(j, n)| JointReport {
                name: n.clone(),
                clamped: clamped[j],
                rate_limited: limited[j],
                first_step_rad: self.first_step[j],
                from_stand_rad: self.from_stand[j],
            })
            .collect()
    }

    /// Enter the safe state for `reason`; with a `policy`, command it on the plant (without one,
    /// the backend has entered its own). A plant that does not confirm it is recorded.
    pub fn enter_safe(
        &mut self,
        r: usize,
        k: u64,
        reason: SafeReason,
        policy: Option<SafePolicy>,
        plant: &mut dyn Plant,
    ) {
        self.filter.enter_safe(reason);
        if let Some(p) = policy {
            if let Err(e) = plant.safe_state(r, p) {
                if self.failure.is_none() {
                    self.failure = Some(SafeStateFailure { robot: r, tick: k, reason, error: e.to_string() });
                }
            }
        }
    }

    /// Records that this robot's oscillators diverged in tick `k` (`fault`, as the generator
    /// found it) while other robots ran on; its safe state is entered by the caller.
    pub fn note_divergence(&mut self, k: u64, fault: crate::cpg::network::Fault) {
        self.summary.diverged.get_or_insert(super::summary::Divergence { tick: k, fault });
    }

    /// Robot `r`'s telemetry row for this tick: oscillator states (into `osc`, one per unit),
    /// style weights, targets, measured joints and sensors.
    pub fn log(
        &self,
        r: usize,
        c: &TickContext,
        generator: &Generator,
        osc: &mut [(f64, f64)],
        tel: &mut Telemetry,
    ) -> std::io::Result<()> {
        for (u, o) in osc.iter_mut().enumerate() {
            let s = generator.network().state(r, u);
            *o = (s.y, s.v);
        }
        tel.row(&Row {
            t: c.t,
            robot: r,
            tick: c.k,
            mode: self.filter.mode(),
            phase: c.phase,
            oscillators: osc,
            styles: generator.morph(r).weights(),
            targets: &self.out,
            measured: &self.sense.joints,
            sense: &self.sense,
            command: self.behaviour.commanded().0,
            heading_goal_rad: self.behaviour.commanded().1,
        })
    }

    /// What the robot did, and a safe state the plant did not confirm (if any).
    pub fn finish(&self) -> (RobotSummary, Option<SafeStateFailure>) {
        let mut s = self.summary;
        let (clamped, limited, _) = self.filter.counters();
        s.clamped = clamped;
        s.rate_limited = limited;
        s.final_tilt_rad = self.sense.tilt().unwrap_or(f64::NAN);
        s.final_height_m = self.sense.base.map_or(f64::NAN, |b| b.height());
        s.odometry = self.odometry.summary();
        s.estimate = self.pose.summary(&s.odometry);
        s.phase_resets = self.feedback.resets();
        s.stability_stops = self.feedback.stops();
        s.sway_watch = self.feedback.sway();
        s.lean_trim = self.lean.report();
        s.push_recoveries = self.feedback.recoveries();
        s.behaviour = self.behaviour.report();
        (s, self.failure.clone())
    }
}
