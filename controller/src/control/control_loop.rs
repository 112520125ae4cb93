//! The fixed-rate control loop shared by simulation and hardware, as an object: a
//! [`ControlLoop`] holds one [`RobotLoop`] per robot and, per [`ControlLoop::step`]: stop check →
//! live reload ([`super::reload`]) → generator advance (CPG, observers, morph) → each robot's
//! tick ([`super::robot_loop`]) → on a bus fault every robot's safe state in the same tick →
//! [`Plant::advance`] (sim: physics) → wait for the next deadline (paced) or go on at once
//! (lock-step). An oscillator the generator had to reset (non-finite, or diverging past its
//! bound) puts its robot in its safe state in that tick while the other robots go on; when no
//! robot is left running the run ends in that tick as a fault, every robot safe; so does
//! [`ControlLoop::end_with_fault`] for faults found outside the loop (the simulation becoming
//! unstable). [`ControlLoop::finish`] runs the shutdown policy and returns the
//! [`RunSummary`]. The step allocates nothing (buffers are sized at set-up; errors allocate their
//! message only when they happen).
//!
//! A hardware run adds a [`Sequence`] ([`ControlLoop::with_sequence`]): stand up, wait for the
//! confirmation, fade the gait in; and instead of ending at once on the end of the duration or a
//! stop request, the stopping phases — fade the gait out, sit down — run before the loop ends
//! and `finish` commands the final state (see [`super::sequence`]). Without one (simulation)
//! the timed start-up ramp and the immediate end are as they always were.
//!
//! Several robots ([`ControlLoop::with_tasks`]): each robot has its own task (goals, start
//! style, follow) and the scene's obstacles; the loop keeps what every robot estimated of
//! itself in the previous tick (pose, velocity: an [`Agent`] each) and hands it to every
//! robot's behaviour, which avoids the others. A [`SharedCommand`] ([`ControlLoop::with_command`])
//! brings velocity commands from another thread (the keyboard) into every robot's behaviour.

use std::time::Duration;

use firmware_bridge::sensors::Indicator;

use super::clock::LoopClock;
use super::command::SharedCommand;
use super::config::ControlConfig;
use super::plant::{backend_entered_safe_state, Advance, Plant, PlantError};
use super::pose::{Agent, Obstacle};
use super::reload::Reload;
use super::robot_loop::{RobotLoop, TickContext};
use super::safety::SafeReason;
use super::sequence::{LoopEvent, Phase, PoseCmd, Sequence};
use super::status::{LiveStatus, StatusSnapshot};
use super::summary::{HardwareSummary, RunSummary, StopReason};
use super::task::RobotTask;
use super::telemetry::Telemetry;
use super::watch::{ConfigSource, NoWatch};
use super::{smoothstep, ControlConfigError, ControlError};
use crate::cpg::coupling::DistanceFrequency;
use crate::generator::Generator;

/// Options of one run.
pub struct LoopOptions<'a> {
    /// Ticks to run (the run may end earlier: stop request, fault, every robot safe).
    pub ticks: u64,
    /// Pace to wall-clock deadlines (always on for a real-time plant).
    pub paced: bool,
    /// Seed: each robot's initial oscillator phase is drawn from it.
    pub seed: u64,
    /// Hold the standing pose (the gait's deviation stays faded out).
    pub stand_only: bool,
    /// Polled every tick; true ends the run (Ctrl-C).
    pub stop: &'a dyn Fn() -> bool,
    /// Style names of the model (telemetry header).
    pub styles: &'a [String],
}

impl std::fmt::Debug for LoopOptions<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LoopOptions")
            .field("ticks", &self.ticks)
            .field("paced", &self.paced)
            .field("seed", &self.seed)
            .field("stand_only", &self.stand_only)
            .finish()
    }
}

/// splitmix64: a tiny, version-stable generator for the seeded initial oscillator phases.
fn splitmix(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

/// A run of the control loop on a plant (see the module docs).
pub struct ControlLoop<'a> {
    plant: &'a mut dyn Plant,
    cfg: &'a ControlConfig,
    generator: &'a mut Generator,
    opts: &'a LoopOptions<'a>,
    telemetry: Option<&'a mut Telemetry>,
    source: Option<&'a mut dyn ConfigSource>,
    robots: Vec<RobotLoop>,
    reload: Reload,
    clock: LoopClock,
    osc: Vec<(f64, f64)>,
    k: u64,
    started: bool,
    stop: Option<StopReason>,
    fault_tick: Option<u64>,
    safe_state_tick: Option<u64>,
    /// Oscillator resets the generator had reported when the loop last looked.
    cpg_resets: u64,
    /// The same per robot.
    robot_resets: Vec<u64>,
    seq: Option<Sequence<'a>>,
    agents: Vec<Agent>,
    command: Option<&'a SharedCommand>,
    status: Option<&'a LiveStatus>,
}

impl<'a> ControlLoop<'a> {
    /// Sets up the loop: one [`RobotLoop`] per plant robot (joint plans resolved against the
    /// bus joints and the generator channels), each robot's initial oscillator phase drawn from
    /// `opts.seed`. `generator` must drive as many robots as `plant` has.
    pub fn new(
        plant: &'a mut dyn Plant,
        cfg: &'a ControlConfig,
        generator: &'a mut Generator,
        opts: &'a LoopOptions<'a>,
    ) -> Result<Self, ControlError> {
        let n = plant.robots();
        if generator.robots() != n {
            return Err(ControlError::Setup(format!(
                "the generator drives {} robots, the plant has {n}",
                generator.robots()
            )));
        }
        let dt = cfg.control_dt();
        let mut robots = Vec::with_capacity(n);
        for r in 0..n {
            let names = plant.joint_names(r).to_vec();
            robots.push(RobotLoop::new(r, cfg, &names, generator)?);
        }
        let mut rng = opts.seed ^ 0x5EED;
        for r in 0..n {
            let phi = splitmix(&mut rng);
            generator.set_phase(r, phi);
        }
        let units = generator.network().units();
        let joints0 = robots.first().map_or(0, |r| r.plan.map.len());
        let paced = opts.paced || plant.real_time();
        let cpg_resets = generator.faults().oscillator_resets;
        let robot_resets = (0..n).map(|r| generator.robot_faults(r).0).collect();
        Ok(ControlLoop {
            plant,
            cfg,
            generator,
            opts,
            telemetry: None,
            source: None,
            robots,
            reload: Reload::new(n, joints0, dt),
            clock: LoopClock::new(Duration::from_secs_f64(dt), paced, Duration::from_micros(300)),
            osc: vec![(0.0, 0.0); units],
            k: 0,
            started: false,
            stop: None,
            fault_tick: None,
            safe_state_tick: None,
            cpg_resets,
            robot_resets,
            seq: None,
            agents: vec![Agent::default(); n],
            command: None,
            status: None,
        })
    }

    /// Gives robot `i` the task `tasks[i]` (robots beyond `tasks` keep none: the control config
    /// alone decides) and every robot the scene's `obstacles` (world frame). A task's start
    /// style is set on the generator at once. Errors name the key, `robot[i].task.<key>`; more
    /// tasks than robots is an error too. Followers use the default `[distance]` law until
    /// [`ControlLoop::with_distance_law`].
    pub fn with_tasks(mut self, tasks: &[RobotTask], obstacles: &[Obstacle]) -> Result<Self, ControlError> {
        let n = self.robots.len();
        let bad = |key: String, reason: String| {
            ControlError::Config(ControlConfigError::Key { path: self.cfg.path.clone(), key, reason })
        };
        if tasks.len() > n {
            return Err(bad(format!("robot[{n}].task"), format!("{} tasks for {n} robots", tasks.len())));
        }
        for (i, o) in obstacles.iter().enumerate() {
            if !(o.x.is_finite() && o.y.is_finite() && o.radius.is_finite() && o.radius > 0.0) {
                return Err(bad(
                    format!("obstacle[{i}]"),
                    format!("expected a finite centre and a radius > 0 m, found {o:?}"),
                ));
            }
        }
        let law = DistanceFrequency::from_config(&crate::config::cpg::DistanceConfig::default());
        let coupled = (0..self.generator.network().edge_count())
            .any(|i| self.generator.network().edge_strength(i).is_some_and(|k| k != 0.0));
        if let Some(i) = tasks.iter().position(|t| t.follow.is_some()).filter(|_| coupled) {
            return Err(bad(
                format!("robot[{i}].task.follow"),
                "a follower's ω₀ follows the distance to its leader (eq. 17), which the phase coupling between the \
                 robots (the CPG config's [coupling]) would fight and break its gait: use a CPG config with \
                 coupling.topology = \"none\" for a scene with followers"
                    .into(),
            ));
        }
        for r in 0..n {
            let none = RobotTask::default();
            let task = tasks.get(r).unwrap_or(&none);
            self.robots[r]
                .behaviour_mut()
                .set_task(r, task, obstacles, law, self.generator)
                .map_err(|(k, why)| bad(k, why))?;
        }
        Ok(self)
    }

    /// The distance → frequency law of eq. 17 for followers (the CPG config's `[distance]`).
    pub fn with_distance_law(mut self, law: DistanceFrequency) -> Self {
        for rl in &mut self.robots {
            rl.behaviour_mut().set_distance_law(law);
        }
        self
    }

    /// Velocity commands from `cmd` (e.g. the keyboard's thread) for every robot, taken when
    /// they change; `cmd`'s quit request ends the run as a stop request. The model needs the
    /// styles `[behaviour.command]` names (an error naming the key otherwise).
    pub fn with_command(mut self, cmd: &'a SharedCommand) -> Result<Self, ControlError> {
        for rl in &self.robots {
            rl.behaviour_ref().need_command_styles("--teleop").map_err(|(key, reason)| {
                ControlError::Config(ControlConfigError::Key { path: self.cfg.path.clone(), key, reason })
            })?;
        }
        self.command = Some(cmd);
        Ok(self)
    }

    /// Publishes the operator's figures ([`StatusSnapshot`]) into `status` every tick (atomics:
    /// no lock, no allocation), for a status line drawn by another thread.
    pub fn with_status(mut self, status: &'a LiveStatus) -> Self {
        self.status = Some(status);
        self
    }

    /// What every robot estimated of itself after the last tick (pose, velocity), robot order.
    pub fn agents(&self) -> &[Agent] {
        &self.agents
    }

    /// Runs the hardware start/stop sequence `seq` around the gait (see the module docs); the
    /// safety filter's own start-up ramp is off (the stand-up move replaces it).
    pub fn with_sequence(mut self, seq: Sequence<'a>) -> Self {
        for rl in &mut self.robots {
            rl.filter.set_ramp_s(0.0);
        }
        self.seq = Some(seq);
        self
    }

    /// The hardware sequence, if any.
    pub fn sequence(&self) -> Option<&Sequence<'a>> {
        self.seq.as_ref()
    }

    /// Writes a per-tick telemetry row per robot into `t` (its header now).
    pub fn with_telemetry(mut self, t: &'a mut Telemetry) -> Result<Self, ControlError> {
        t.header(self.robots.len(), self.osc.len(), self.opts.styles, self.plant.joint_names(0))
            .map_err(ControlError::Telemetry)?;
        self.telemetry = Some(t);
        Ok(self)
    }

    /// Applies live reloads from `source` (see [`super::reload`]).
    pub fn with_source(mut self, source: &'a mut dyn ConfigSource) -> Self {
        self.source = Some(source);
        self
    }

    /// The generator (oscillators, style weights), read between ticks (e.g. a scene's
    /// per-tick measurements).
    pub fn generator(&self) -> &Generator {
        self.generator
    }

    /// True while robot `r` runs (false once it is in its safe state, or out of range).
    pub fn is_running(&self, r: usize) -> bool {
        self.robots.get(r).is_some_and(|rl| !rl.is_safe())
    }

    /// Ticks completed so far.
    pub fn ticks(&self) -> u64 {
        self.k
    }

    /// Why the run ended, once it has.
    pub fn stopped(&self) -> Option<&StopReason> {
        self.stop.as_ref()
    }

    /// One control tick (see the module docs). Returns the stop reason once the run has ended
    /// (then further calls do nothing and return it again).
    pub fn step(&mut self) -> Result<Option<&StopReason>, ControlError> {
        if self.stop.is_some() {
            return Ok(self.stop.as_ref());
        }
        let k = self.k;
        let dt = self.cfg.control_dt();
        let t = k as f64 * dt;
        if k >= self.opts.ticks && !self.begin_stop(k, t, StopReason::Duration) {
            return Ok(self.stop.as_ref());
        }
        if !self.started {
            self.clock.start();
            self.started = true;
        }
        let quit = self.command.is_some_and(SharedCommand::quit_requested);
        if ((self.opts.stop)() || quit) && !self.begin_stop(k, t, StopReason::StopRequested) {
            return Ok(self.stop.as_ref());
        }
        if self.sequence_step(k, t) {
            return Ok(self.stop.as_ref());
        }
        let source: &mut dyn ConfigSource = match self.source.as_deref_mut() {
            Some(s) => s,
            None => &mut NoWatch,
        };
        self.reload.tick(k, t, source, &mut self.robots, self.generator);
        if k > 0 {
            self.generator.advance(dt);
        }
        if self.oscillator_fault(k) {
            return Ok(self.stop.as_ref());
        }
        let ctx = self.context(k, t, dt);
        if self.tick_robots(&ctx)? {
            return Ok(self.stop.as_ref());
        }
        self.publish_status(&ctx);
        self.end_tick(k);
        Ok(self.stop.as_ref())
    }

    /// Without a sequence the run ends now (false); with one the stop sequence begins, or goes
    /// on if it has begun (true).
    fn begin_stop(&mut self, k: u64, t: f64, why: StopReason) -> bool {
        match self.seq.as_mut() {
            Some(s) => {
                s.request_stop(k, t, why);
                true
            }
            None => {
                self.stop = Some(why);
                false
            }
        }
    }

    /// The sequence's part of tick `k` (hardware): the board's buttons and supply, phase changes
    /// and their indicators. True when the sequence is over and the run ends now.
    fn sequence_step(&mut self, k: u64, t: f64) -> bool {
        let Some(seq) = self.seq.as_mut() else {
            return false;
        };
        let board = self.robots.first().and_then(RobotLoop::board);
        if let Some(why) = seq.observe(k, t, board) {
            seq.request_stop(k, t, why);
        }
        let done = self.robots.iter().all(|r| r.is_safe() || r.move_done(t));
        seq.advance(k, t, done);
        if let Some(ind) = seq.take_indicator() {
            for r in 0..self.robots.len() {
                // Best effort: an indicator that cannot be shown changes nothing else.
                let _ = self.plant.indicate(r, ind);
            }
        }
        if seq.phase() == Phase::Done {
            self.stop = Some(seq.take_pending().unwrap_or(StopReason::StopRequested));
            return true;
        }
        false
    }

    /// Every robot's tick and telemetry row. True if a bus fault ended the run in this tick.
    fn tick_robots(&mut self, ctx: &TickContext) -> Result<bool, ControlError> {
        let cmd = self.command.map(SharedCommand::get);
        for r in 0..self.robots.len() {
            let rl = &mut self.robots[r];
            if rl.is_safe() {
                continue;
            }
            rl.behaviour_mut().see(&self.agents);
            if let Some((seq, c)) = cmd {
                rl.behaviour_mut().command(seq, c);
            }
            if let Err(e) = rl.tick(r, ctx, self.plant, self.generator) {
                self.bus_fault(ctx.k, e.to_string(), backend_entered_safe_state(&e));
                return Ok(true);
            }
            if rl.is_safe() {
                self.note_safe(r, SafeReason::Fall);
            }
            let rl = &self.robots[r];
            if let Some(tel) = self.telemetry.as_deref_mut() {
                tel.set_timing(self.clock.last());
                if let Err(e) = rl.log(r, ctx, self.generator, &mut self.osc, tel) {
                    self.telemetry_failed(ctx, e)?;
                }
            }
        }
        // The others see this tick's estimates from the next tick on.
        for (a, rl) in self.agents.iter_mut().zip(&self.robots) {
            *a = rl.agent();
        }
        Ok(false)
    }

    /// The tick's figures into the status, if one is attached.
    fn publish_status(&self, ctx: &TickContext) {
        let Some(st) = self.status else { return };
        let style = if self.generator.robots() > 0 {
            let w = self.generator.morph(0).weights();
            w.iter().copied().enumerate().fold(None, |b: Option<(usize, f64)>, (i, x)| match b {
                Some((_, bw)) if bw >= x => b,
                _ => Some((i, x)),
            })
        } else {
            None
        };
        let h = self.plant.health();
        st.publish(&StatusSnapshot {
            t_s: ctx.t,
            phase: ctx.phase,
            style,
            cmd: self.command.map(|c| {
                let (_, v) = c.get();
                [v.vx, v.vy, v.wz]
            }),
            tilt_rad: self.robots.first().and_then(RobotLoop::tilt),
            bus_errors: h.map_or(0, |h| h.crc_errors + h.missed_replies + h.board_missed),
            overruns: self.clock.overruns(),
        });
    }

    /// A telemetry write failed: without a sequence the run fails; with one (hardware) the
    /// telemetry stops and the stop sequence begins, so the robot is not left standing.
    fn telemetry_failed(&mut self, ctx: &TickContext, e: std::io::Error) -> Result<(), ControlError> {
        let Some(seq) = self.seq.as_mut() else {
            return Err(ControlError::Telemetry(e));
        };
        self.telemetry = None;
        seq.request_stop(ctx.k, ctx.t, StopReason::TelemetryFailed(e.to_string()));
        Ok(())
    }

    /// Robot `r` entered its safe state at once (`why`): the Fault indicator and, on hardware,
    /// the operator's message.
    fn note_safe(&mut self, r: usize, why: SafeReason) {
        // Best effort: on a failing bus the indicator may not get through.
        let _ = self.plant.indicate(r, Indicator::Fault);
        if let Some(s) = &self.seq {
            s.emit(LoopEvent::SafeState(why));
        }
    }

    /// The end of tick `k`: the plant's advance, the run's end conditions, the deadline.
    fn end_tick(&mut self, k: u64) {
        let advanced = self.plant.advance();
        self.k += 1;
        match advanced {
            Ok(Advance::Continue) => {}
            Ok(Advance::Stop(why)) => self.stop = Some(StopReason::PlantStopped(why.to_string())),
            Err(PlantError::Bus(e)) => {
                self.fault_tick = Some(k);
                self.stop = Some(StopReason::BusFault(e.to_string()));
            }
            Err(PlantError::Hook(e)) => {
                self.fault_tick = Some(k);
                self.stop = Some(StopReason::PlantFailed(e));
            }
        }
        if self.stop.is_none() && self.robots.iter().all(RobotLoop::is_safe) {
            self.stop = Some(StopReason::AllRobotsSafe);
            // The last robot still running entered its safe state in this tick (a fall).
            self.safe_state_tick.get_or_insert(k);
        }
        let more = self.k < self.opts.ticks || self.seq.is_some();
        if self.stop.is_none() && more {
            self.clock.wait();
        }
    }

    /// The shared part of tick `k` at time `t`: the gait's fade-in and the switches (with a
    /// sequence: its phase's weight and pose command).
    fn context(&mut self, k: u64, t: f64, dt: f64) -> TickContext {
        let (ramp_s, fade_s) = (self.cfg.startup.ramp_s, self.cfg.startup.gait_fade_s);
        let gain = if self.opts.stand_only || t < ramp_s {
            0.0
        } else if fade_s > 0.0 {
            smoothstep((t - ramp_s) / fade_s)
        } else {
            1.0
        };
        let timed = TickContext {
            k,
            t,
            dt,
            gain,
            gait_on: !self.opts.stand_only && t >= ramp_s,
            gait_from_s: ramp_s + fade_s,
            stand_only: self.opts.stand_only,
            fall_detector: self.cfg.feedback.fall.enabled,
            on_fall: self.cfg.safety.on_fall,
            pose: PoseCmd::Gait,
            phase: None,
        };
        let Some(seq) = self.seq.as_mut() else {
            return timed;
        };
        let (gain, gait_on, gait_from_s, pose) = seq.context(t);
        TickContext { gain, gait_on, gait_from_s, pose, phase: Some(seq.phase()), ..timed }
    }

    /// A bus fault in tick `k`: every robot still running enters its safe state in this tick —
    /// commanded here unless the backend has entered its own inside the failing call.
    fn bus_fault(&mut self, k: u64, error: String, backend_safe: bool) {
        self.fault_tick = Some(k);
        let policy = (!backend_safe).then_some(self.cfg.safety.on_bus_fault);
        for (r, rl) in self.robots.iter_mut().enumerate() {
            if !rl.is_safe() {
                rl.enter_safe(r, k, SafeReason::BusFault, policy, self.plant);
            }
        }
        for r in 0..self.robots.len() {
            self.note_safe(r, SafeReason::BusFault);
        }
        self.safe_state_tick = Some(k);
        self.stop = Some(StopReason::BusFault(error));
        self.k += 1;
    }

    /// The generator reset an oscillator since the loop last looked (a state non-finite or
    /// diverging, see [`crate::cpg::network`]). A robot still running whose oscillators were
    /// reset enters its safe state (`safety.on_bus_fault`) in tick `k` and its summary records
    /// the divergence; the other robots go on. If no robot would be left running, the run ends
    /// in tick `k` as a fault (true then). Resets of robots already safe change nothing.
    fn oscillator_fault(&mut self, k: u64) -> bool {
        let f = self.generator.faults();
        if f.oscillator_resets == self.cpg_resets {
            return false;
        }
        self.cpg_resets = f.oscillator_resets;
        let (mut diverged, mut running) = (0usize, 0usize);
        for (r, rl) in self.robots.iter().enumerate() {
            if rl.is_safe() {
                continue;
            }
            if self.generator.robot_faults(r).0 != self.robot_resets[r] {
                diverged += 1;
            } else {
                running += 1;
            }
        }
        if diverged > 0 && running == 0 {
            for (r, seen) in self.robot_resets.iter_mut().enumerate() {
                *seen = self.generator.robot_faults(r).0;
            }
            let what = f.last.map_or_else(|| "an oscillator was reset".to_string(), |x| x.to_string());
            self.fault_all(
                k,
                StopReason::OscillatorsDiverged(format!("{what} (tick {k}); the robots are in their safe state")),
            );
            self.k += 1;
            return true;
        }
        let policy = Some(self.cfg.safety.on_bus_fault);
        for r in 0..self.robots.len() {
            let (n, last) = self.generator.robot_faults(r);
            let new = n != self.robot_resets[r];
            self.robot_resets[r] = n;
            if !new || self.robots[r].is_safe() {
                continue;
            }
            let rl = &mut self.robots[r];
            rl.enter_safe(r, k, SafeReason::BusFault, policy, self.plant);
            if let Some(fault) = last {
                rl.note_divergence(k, fault);
            }
            self.note_safe(r, SafeReason::BusFault);
            self.fault_tick.get_or_insert(k);
        }
        false
    }

    /// Every robot still running enters its safe state (`safety.on_bus_fault`) in tick `k`, and
    /// the run ends for `why`.
    fn fault_all(&mut self, k: u64, why: StopReason) {
        self.fault_tick.get_or_insert(k);
        let policy = Some(self.cfg.safety.on_bus_fault);
        let mut any = false;
        for (r, rl) in self.robots.iter_mut().enumerate() {
            if !rl.is_safe() {
                rl.enter_safe(r, k, SafeReason::BusFault, policy, self.plant);
                any = true;
            }
        }
        for r in 0..self.robots.len() {
            self.note_safe(r, SafeReason::BusFault);
        }
        if any || self.safe_state_tick.is_none() {
            self.safe_state_tick = Some(k);
        }
        self.stop = Some(why);
    }

    /// Ends the run as a fault found outside the loop in the last completed tick (e.g. the
    /// simulation became unstable, [`StopReason::SimulationUnstable`]): every robot still running
    /// enters its safe state (`safety.on_bus_fault`), the fault and safe-state ticks are that
    /// tick, and `why` replaces any other reason the run had to end.
    pub fn end_with_fault(&mut self, why: StopReason) {
        let k = self.k.saturating_sub(1);
        self.fault_all(k, why);
    }

    /// Runs [`ControlLoop::step`] until the run ends.
    pub fn run_to_end(&mut self) -> Result<(), ControlError> {
        while self.step()?.is_none() {}
        Ok(())
    }

    /// Ends the run: robots still running get the final state (`safety.shutdown`: torque off,
    /// or hold; on hardware after the stop sequence), the telemetry is flushed, and the summary
    /// returned.
    pub fn finish(mut self) -> Result<RunSummary, ControlError> {
        let wall = self.clock.elapsed_s();
        let k = self.k;
        let stop = self.stop.take().unwrap_or(StopReason::StopRequested);
        let mut robots = Vec::with_capacity(self.robots.len());
        let mut failures = Vec::new();
        let policy = self.cfg.safety.shutdown.policy();
        for (r, rl) in self.robots.iter_mut().enumerate() {
            if !rl.is_safe() {
                rl.enter_safe(r, k, SafeReason::Shutdown, Some(policy), self.plant);
            }
            let (s, f) = rl.finish();
            robots.push(s);
            failures.extend(f);
        }
        if let Some(t) = self.telemetry.as_deref_mut() {
            t.flush().map_err(ControlError::Telemetry)?;
        }
        let dt = self.cfg.control_dt();
        let hardware = self.seq.as_ref().map(|s| HardwareSummary {
            sequence: s.report(),
            final_state: self.cfg.safety.shutdown,
            dry_run: s.config().dry_run,
            joints: self.robots.first().map(|rl| rl.joint_reports(self.plant.joint_names(0))).unwrap_or_default(),
        });
        Ok(RunSummary {
            ticks: k,
            dt_s: dt,
            time_s: k as f64 * dt,
            wall_time_s: wall,
            stop,
            fault_tick: self.fault_tick,
            safe_state_tick: self.safe_state_tick,
            cpg: {
                let f = self.generator.faults();
                super::summary::CpgCounters { oscillator_resets: f.oscillator_resets, output_holds: f.output_holds }
            },
            safe_state_failures: failures,
            robots,
            paced: self.opts.paced || self.plant.real_time(),
            timing: self.clock.stats(),
            imu: self.plant.imu_source(),
            hardware,
        })
    }
}

/// Runs the loop on `plant` with `generator` (one generator robot per plant robot) to the end.
pub fn run(
    plant: &mut dyn Plant,
    cfg: &ControlConfig,
    generator: &mut Generator,
    opts: &LoopOptions<'_>,
    telemetry: Option<&mut Telemetry>,
) -> Result<RunSummary, ControlError> {
    run_watched(plant, cfg, generator, opts, telemetry, &mut NoWatch)
}

/// [`run`] with live reloads from `source` (see [`super::reload`]).
pub fn run_watched(
    plant: &mut dyn Plant,
    cfg: &ControlConfig,
    generator: &mut Generator,
    opts: &LoopOptions<'_>,
    telemetry: Option<&mut Telemetry>,
    source: &mut dyn ConfigSource,
) -> Result<RunSummary, ControlError> {
    let mut l = ControlLoop::new(plant, cfg, generator, opts)?.with_source(source);
    if let Some(t) = telemetry {
        l = l.with_telemetry(t)?;
    }
    l.run_to_end()?;
    l.finish()
}
