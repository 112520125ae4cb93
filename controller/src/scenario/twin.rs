//! A hardware-in-the-loop twin (feature `sim`; `synergait emulate --physics`): the emulated
//! XM430-W350 chain and the emulated OpenCR of [`firmware_bridge::emulator`] on a
//! pseudo-terminal, backed by the MuJoCo OP3 and paced to real time. Any Protocol 2.0 client —
//! `synergait run`, `synergait bus`, the library's Dynamixel backend — drives the simulated robot
//! through the real serial path and real timing, and the twin reports the ground truth (distance,
//! tilt, falls) at the end.
//!
//! **One tick** ([`Twin::step`], one physics step of the scene, `physics_dt` = 2 ms; the
//! scene's `control_dt` is the host's period, not the twin's: a real servo updates its present
//! values and takes a new goal continuously, so the twin exchanges with the chain every physics
//! step and the bus, not the twin's tick, is what delays the host):
//! 1. Under the chain's lock, the state at the end of the last physics tick is published —
//!    Present Position / Velocity / Current of every servo in its own units (ticks, 0.229 rev/min,
//!    2.69 mA: the conversions of [`firmware_bridge::dynamixel::control_table`], through the
//!    robot file's `direction` and `zero_offset`), and the OpenCR's gyro, accelerometer and
//!    voltage from the simulated IMU through [`firmware_bridge::opencr::CycleBlock::encode`]
//!    (the IMU frame is the torso frame; the buttons are left as they are) — and every servo's
//!    Goal Position and Torque Enable are read.
//! 2. The goals drive the simulated servos: ticks → servo angle → joint angle (robot file) →
//!    the sim's bus frame (the scene's robot file maps names onto the MJCF). A servo without
//!    torque (torque off, a hardware error, or servo power off) is limp: its MuJoCo actuator
//!    loses its gains ([`World::set_joint_torque`]), exerts no force, and the joint moves only
//!    under gravity and contact, while the servos with torque hold. When its torque comes back
//!    it holds where it is, then follows its goal.
//! 3. The world steps one physics step (with the `--push-at` hook), and the ground truth is
//!    taken: odometry of the torso ([`crate::control::odometry::Odometry`]), IMU tilt, falls
//!    (tilt above the control config's `safety.max_tilt_rad` without a break for as long as
//!    the host needs to see it in `safety.fall_ticks` consecutive readings at its own period:
//!    `(fall_ticks − 1)` control periods plus one physics step),
//!    and whether the servos are in a safe state ([`SafeSeen`]): every servo's torque off, or
//!    every servo with torque holding still — its goal equal to a present position the twin
//!    published in the last [`HOLD_HISTORY_S`] seconds, as the Dynamixel backend's hold writes it,
//!    and unchanged since. A servo whose torque a write switched off since the last exchange is
//!    first judged as it was just before, with torque and the goal it held then
//!    ([`firmware_bridge::emulator::Servo::take_goal_at_torque_off`]): a hold followed by torque
//!    off within one physics step (a host that holds and then exits) is seen as the hold it was.
//!
//! **A simulation gone unstable** (MuJoCo's `Nan, Inf or huge value in QACC … The simulation
//! is unstable` warning during step 3, after which MuJoCo has reset the world's state): the
//! twin no longer has a robot to report, so in that same physics tick it stops the physics,
//! keeps publishing the last values from before the warning, and puts the chain in the control
//! config's `safety.on_bus_fault` state — `hold`: every servo with torque keeps it, its goal
//! set to the present position it last published; `torque_off`: every servo's torque off — and
//! keeps it there against the host's writes on every later exchange ([`Twin::unstable`]).
//! [`Twin::run`] ends then with [`StopReason::SimulationUnstable`] (`emulate --physics` exits
//! with status 8), `fault_tick` and `safe_state_tick` being that physics tick.
//!
//! The values published in step 1 belong to the wall-clock time of that tick, so a client sees
//! the robot as it is now, and a goal written during a tick acts from the next one: the bus
//! itself is the servo latency (the scene's `servo.latency_ticks` is set to 0 for the twin).
//!
//! **Start.** As the real OP3: the servos are unpowered (they answer nothing) until the host
//! writes 1 to the OpenCR's power register (24); the robot stands on the floor in the control
//! config's `[stand]` pose (or its `[sit]` pose, if it has one), held there — the world does not
//! step — until the host first turns a servo's torque on. From then on physics runs every tick.
//! Without an OpenCR on the chain (`ChainOptions::opencr` false) the servos are powered from the
//! start.
//!
//! **Pacing** ([`Twin::run`]): ticks on absolute wall-clock deadlines, one physics step apart
//! ([`crate::control::clock::LoopClock`]); a tick whose work runs past its deadline is an
//! overrun (`loop.overruns` of the report). [`Twin::step`] alone runs lock-step (tests).
//!
//! **Report** ([`Twin::report`]): the same [`Report`] as `synergait sim` (its JSON through
//! [`Report::to_json`]), built from the twin's own ground truth: `ticks` and `duration_s` are
//! physics ticks and time since the physics started, `wall_time_s` the wall time since then.
//! [`Twin::twin_report`] adds what only the twin sees ([`TwinReport`], the `twin` key of
//! `emulate --physics --json`): each servo's Torque Enable and actuator force at the end, and
//! how long after the ground-truth fall criterion was met the safe state reached the servos.
//!
//! Units at this API: seconds, radians, metres; ticks and register units only inside the chain.

use std::path::{Path, PathBuf};
use std::sync::MutexGuard;
use std::time::{Duration, Instant};

use firmware_bridge::config::JointConfig;
use firmware_bridge::dynamixel::control_table::{self as ct, addr};
use firmware_bridge::emulator::{Chain, ChainOptions, ChainStats, Dynamics, Emulator, PtyError, TimeMode};
use firmware_bridge::opencr::CycleBlock;
use firmware_bridge::robot::RobotBackendConfig;
use firmware_bridge::sensors::{rotate, BoardReading};
use firmware_bridge::{JointCommand, JointState, ServoBus};
use synergait_sim::hook::Hooks;
use synergait_sim::perturb::{Push, Pushes};
use synergait_sim::{SceneConfig, SimError, World};

use super::sim::PushSpec;
use super::{build, Report, ScenarioError};
use crate::control::clock::{LoopClock, TimingStats};
use crate::control::odometry::Odometry;
use crate::control::stall_watch::{MachineStalls, StallWatch};
use crate::control::{ControlConfig, RobotSummary, RunSummary, SafePolicy, StopReason};

/// Supply voltage the twin reports (OpenCR voltage register; the servos' Present Input
/// Voltage stays at their 12.0 V default), V.
pub const SUPPLY_V: f64 = 12.0;

/// XM430-W350 torque constant used to turn the simulated joint torque into Present Current:
/// stall torque over stall current at 12 V (4.1 N·m / 2.3 A), N·m per ampere.
pub const XM430_NM_PER_AMPERE: f64 = 4.1 / 2.3;

/// Gravity of the MuJoCo scenes (MuJoCo's default), m/s²: what the IMU measures while the robot
/// is held at rest before the physics starts.
pub const HELD_GRAVITY_M_S2: f64 = 9.81;

/// Time before each deadline that the paced loop spins instead of sleeping, s.
const SPIN_S: f64 = 100e-6;

/// How far back a hold's goals are compared with the published present positions, s: the host
/// writes the positions it read, published a few milliseconds before the twin sees its goals on
/// an idle machine, and several control periods on a loaded one (a walking gait's goals never
/// equal a present position exactly, so a longer history does not mistake the walk for a hold).
pub const HOLD_HISTORY_S: f64 = 0.096;

/// Errors building or running a twin; each names the file, key or flag at fault.
#[derive(Debug, thiserror::Error)]
pub enum TwinError {
    /// The control config, the scene or a flag value is wrong (see [`ScenarioError`]).
    #[error(transparent)]
    Setup(Box<ScenarioError>),
    /// The robot file cannot be used for the twin (not found, not Dynamixel, joints that do not
    /// match the scene's robot).
    #[error("{path}: {message}")]
    Robot {
        /// The robot file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The pseudo-terminal cannot be created.
    #[error(transparent)]
    Pty(#[from] PtyError),
    /// The simulation failed while running (a hook, the simulated bus).
    #[error("the simulation failed: {0}")]
    Sim(String),
}

impl From<ScenarioError> for TwinError {
    fn from(e: ScenarioError) -> Self {
        TwinError::Setup(Box::new(e))
    }
}

impl From<SimError> for TwinError {
    fn from(e: SimError) -> Self {
        TwinError::Setup(Box::new(e.into()))
    }
}

fn invalid(message: String) -> TwinError {
    TwinError::Setup(Box::new(ScenarioError::Invalid(message)))
}

/// What a twin simulates and serves.
#[derive(Debug, Clone, Default)]
pub struct TwinOptions {
    /// Control config: its `robot` and `scene`, `safety.max_tilt_rad` and `safety.fall_ticks`
    /// (falls), `startup` (the mean-speed window), `[stand]` / `[sit]` (the start pose); `None`:
    /// the shipped `config/control/default.toml`.
    pub control: Option<PathBuf>,
    /// MuJoCo scene with exactly one robot; `None`: the control config's `scene`.
    pub scene: Option<PathBuf>,
    /// Dynamixel robot file (IDs, `direction`, `zero_offset` per joint); `None`: the control
    /// config's `robot`.
    pub robot: Option<PathBuf>,
    /// The emulated chain: fault injection, Fast Sync Read, the OpenCR. The twin sets the IDs
    /// (from the robot file), the initial positions, the clock (wall time) and the dynamics
    /// (external: the simulation moves the servos).
    pub chain: ChainOptions,
    /// A push on the torso, at physics time (seconds since the physics started).
    pub push: Option<PushSpec>,
    /// The SCHED_FIFO priority the paced twin runs at (`emulate --rt-priority`), for the
    /// bystander that tells the machine's stalls from its overruns ([`crate::control::stall_watch`]).
    pub loop_priority: Option<i32>,
}

/// One servo of the chain and the joint it drives.
#[derive(Debug, Clone)]
struct Link {
    id: u8,
    joint: JointConfig,
}

/// Raw present values of one servo: position (ticks), velocity (0.229 rev/min), current (2.69 mA).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct Present {
    ticks: i32,
    velocity: i32,
    current: i16,
}

/// What safe state the servos are in, as the twin sees them (see the module docs, step 3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SafeKind {
    /// Every servo's torque is off (or its power is).
    TorqueOff,
    /// Every servo with torque holds the position it was last read at (at least one has torque).
    Hold,
}

/// Since when the servos have been in a safe state without a break.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct SafeSeen {
    /// The state when it began (a hold that ends in torque off keeps its start).
    pub kind: SafeKind,
    /// Physics tick (of [`World::ticks`]) whose goals first showed it.
    pub tick: u64,
}

/// One servo at the end of the twin's run.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TwinJoint {
    /// Joint name (robot file).
    pub name: String,
    /// Servo ID.
    pub id: u8,
    /// Torque Enable as the chain holds it (and servo power on).
    pub torque_enable: bool,
    /// Force of its simulated actuator in the last physics step, N·m (0: limp).
    pub actuator_force_nm: f64,
}

/// The simulation became unstable (see the module docs): when, what MuJoCo said, and the safe
/// state the twin put the chain in.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Unstable {
    /// Physics tick (of [`World::ticks`]) whose step raised the warning; the physics stopped
    /// there.
    pub tick: u64,
    /// Simulated time of that tick, s since the physics started.
    pub time_s: f64,
    /// MuJoCo's warning.
    pub warning: String,
    /// The safe state the chain was put in (the control config's `safety.on_bus_fault`).
    pub safe_state: SafePolicy,
}

/// What only the twin sees (the `twin` key of `emulate --physics --json`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TwinReport {
    /// The simulation became unstable and the twin stopped it (`null`: it did not).
    pub sim_unstable: Option<Unstable>,
    /// The ground-truth fall criterion (`safety.max_tilt_rad` exceeded for as long as the host
    /// needs to see it in `safety.fall_ticks` consecutive readings; see the module docs) was
    /// first met in this physics tick.
    pub fall_criterion_tick: Option<u64>,
    /// The safe state the servos have been in, without a break, up to the end, and since when.
    pub safe_state: Option<SafeSeen>,
    /// `(safe_state.tick − fall_criterion_tick)` physics steps, in seconds, when both happened.
    /// The state at the end of physics tick `j` is published by the next exchange (the first
    /// moment a host can read the fall); goals seen at tick `p`'s watch arrived during the
    /// physics step before it. So a value `d` means the safe state reached the servos between
    /// `d − physics_dt` and `d` after the fall became readable on the bus (0 or less: the host's
    /// own estimate crossed first).
    pub safe_state_after_fall_s: Option<f64>,
    /// The same in the host's control periods (`safe_state_after_fall_s / control period`):
    /// at most 2 is "the safe state within 2 cycles of the fall".
    pub safe_state_after_fall_periods: Option<f64>,
    /// Joints whose servo has torque off and whose actuator exerts no force.
    pub limp_joints: usize,
    /// Every servo, bus order.
    pub joints: Vec<TwinJoint>,
}

/// The twin: a MuJoCo world, the emulated chain serving it on a pty, and the ground truth.
pub struct Twin {
    world: World,
    hooks: Hooks,
    emulator: Emulator,
    links: Vec<Link>,
    robot_path: PathBuf,
    states: Vec<JointState>,
    targets: Vec<JointCommand>,
    torque: Vec<bool>,
    goals: Vec<i32>,
    present: Vec<Present>,
    board: BoardReading,
    sim_torque: Vec<bool>,
    /// Present positions published in the last `hold_history` exchanges (one ring of that
    /// length per servo, flat, ticks).
    published: Vec<i32>,
    hold_history: usize,
    published_n: usize,
    safe_seen: Option<SafeSeen>,
    /// The goals a hold began with.
    held_goals: Vec<i32>,
    /// Per servo: the goal it held when a write switched its torque off since the last
    /// exchange (ticks).
    goals_at_off: Vec<Option<i32>>,
    /// Scratch copies of `torque` and `goals` (no allocation per step).
    spare_torque: Vec<bool>,
    spare_goals: Vec<i32>,
    forces: Vec<f64>,
    physics_start: Option<Instant>,
    exchanges: u64,
    odometry: Odometry,
    robot: RobotSummary,
    over_tilt: u32,
    max_tilt_rad: f64,
    /// Physics steps of continuous over-tilt that make the ground-truth fall (module docs).
    fall_ticks: u32,
    /// The host's control period, s.
    host_dt: f64,
    disconnected_at_s: Option<f64>,
    timing: Option<TimingStats>,
    wall_s: Option<f64>,
    loop_priority: Option<i32>,
    machine: Option<MachineStalls>,
    /// The control config's `safety.on_bus_fault`: the chain's state if the simulation goes
    /// unstable.
    on_fault: SafePolicy,
    /// The simulation went unstable: the physics has stopped (module docs).
    unstable: Option<Unstable>,
}

impl std::fmt::Debug for Twin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Twin")
            .field("port", &self.emulator.path())
            .field("world", &self.world)
            .field("running", &self.physics_start.is_some())
            .finish_non_exhaustive()
    }
}

/// The pose the robot starts in: the control config's `[sit]` table if it has a non-empty one
/// (read from the file: joint name → rad, bus frame; joints it leaves out stand), else its
/// `[stand]`.
fn start_pose(cfg: &ControlConfig) -> Result<std::collections::BTreeMap<String, f64>, TwinError> {
    let text = std::fs::read_to_string(&cfg.path)
        .map_err(|e| invalid(format!("{}: cannot read the control config: {e}", cfg.path.display())))?;
    let table: toml::Table = toml::from_str(&text).map_err(|e| invalid(format!("{}: {e}", cfg.path.display())))?;
    let Some(sit) = table.get("sit") else { return Ok(cfg.stand.clone()) };
    let Some(sit) = sit.as_table() else {
        return Err(invalid(format!("{}: key `sit`: expected a table of joint = radians", cfg.path.display())));
    };
    if sit.is_empty() {
        return Ok(cfg.stand.clone());
    }
    let mut pose = cfg.stand.clone();
    for (name, v) in sit {
        let q = v.as_float().or_else(|| v.as_integer().map(|i| i as f64)).filter(|q| q.is_finite());
        let Some(q) = q else {
            return Err(invalid(format!(
                "{}: key `sit.{name}`: expected a finite angle in radians",
                cfg.path.display()
            )));
        };
        pose.insert(name.clone(), q);
    }
    Ok(pose)
}

impl Twin {
    /// Builds the world of `opts` (the robot in its start pose, held), maps its joints onto the
    /// robot file's servos and starts serving the chain on a new pty ([`Twin::port`]). Nothing
    /// steps until [`Twin::step`] or [`Twin::run`].
    pub fn new(opts: TwinOptions) -> Result<Self, TwinError> {
        let cfg = build::load_control(opts.control.as_deref())?;
        let scene_path = opts.scene.clone().unwrap_or_else(|| cfg.scene.clone());
        let mut scene = SceneConfig::load(&scene_path)?;
        if scene.robots.len() != 1 {
            return Err(invalid(format!(
                "--scene {}: the twin serves one robot, the scene has {}",
                scene_path.display(),
                scene.robots.len()
            )));
        }
        // The bus supplies the latency, and the twin exchanges every physics step (see the
        // module docs).
        scene.robots[0].robot.servo.latency_ticks = 0;
        scene.control_dt = scene.physics_dt;
        let twin_dt = scene.physics_dt;
        let host_dt = cfg.control_dt();
        let fall_ticks =
            (((cfg.safety.fall_ticks.max(1) - 1) as f64 * host_dt + twin_dt) / twin_dt).round().max(1.0) as u32;
        let hold_history = (HOLD_HISTORY_S / twin_dt).ceil().max(1.0) as usize;
        let mut world = World::new(&scene)?;
        let names: Vec<String> = world.joint_names(0).unwrap_or(&[]).to_vec();
        let pose = start_pose(&cfg)?;
        let stand = world.stand_pose(0).unwrap_or(&[]).to_vec();
        let offsets: Vec<f64> = names.iter().zip(&stand).map(|(n, &s)| pose.get(n).map_or(0.0, |&q| q - s)).collect();
        if offsets.iter().any(|&o| o != 0.0) {
            world.offset_initial_pose(0, &offsets)?;
        }

        let robot_path = opts.robot.clone().unwrap_or_else(|| cfg.robot.clone());
        let robot_err = |message: String| TwinError::Robot { path: robot_path.clone(), message };
        let rc = match RobotBackendConfig::load(&robot_path) {
            Ok(RobotBackendConfig::Dynamixel(rc)) => rc,
            Ok(RobotBackendConfig::Can(_)) => {
                return Err(robot_err(
                    "the twin emulates Dynamixel servos; this robot file describes MIT-mode CAN actuators".into(),
                ))
            }
            Err(e) => return Err(robot_err(e.to_string())),
        };
        let mut links = Vec::with_capacity(names.len());
        for n in &names {
            let j = rc.joint.iter().find(|j| &j.name == n).ok_or_else(|| {
                robot_err(format!("no [[joint]] named '{n}' (the robot of {} has it)", scene_path.display()))
            })?;
            links.push(Link { id: j.id, joint: j.clone() });
        }
        if let Some(j) = rc.joint.iter().find(|j| !names.contains(&j.name)) {
            return Err(robot_err(format!(
                "[[joint]] '{}' (ID {}) is not a joint of the robot of {}",
                j.name,
                j.id,
                scene_path.display()
            )));
        }

        let n = links.len();
        let mut states = vec![JointState::default(); n];
        world.bus(0)?.read_states(&mut states).map_err(|e| TwinError::Sim(e.to_string()))?;
        let present: Vec<Present> = links.iter().zip(&states).map(|(l, s)| present_of(&l.joint, s)).collect();
        let mut chain = opts.chain.clone();
        chain.ids = links.iter().map(|l| l.id).collect();
        chain.initial_ticks = present.iter().map(|p| p.ticks).collect();
        chain.time = TimeMode::Wall;
        chain.dynamics = Dynamics::External;

        let mut pushes = Vec::new();
        if let Some(p) = &opts.push {
            pushes.push(push_of(p)?);
        }
        let mut hooks = Hooks::new();
        hooks.push(Box::new(Pushes::new(pushes).map_err(|e| invalid(e.to_string()))?));

        let emulator = Emulator::spawn(chain)?;
        let board = BoardReading { voltage_v: SUPPLY_V, ..BoardReading::default() };
        let mut twin = Twin {
            world,
            hooks,
            emulator,
            links,
            robot_path,
            states,
            targets: vec![JointCommand::default(); n],
            torque: vec![false; n],
            goals: present.iter().map(|p| p.ticks).collect(),
            present,
            board,
            sim_torque: vec![true; n],
            published: vec![i32::MIN; n * hold_history],
            hold_history,
            published_n: 0,
            safe_seen: None,
            held_goals: vec![0; n],
            goals_at_off: vec![None; n],
            spare_torque: vec![false; n],
            spare_goals: vec![0; n],
            forces: vec![0.0; n],
            physics_start: None,
            exchanges: 0,
            odometry: Odometry::new(cfg.startup.ramp_s + cfg.startup.gait_fade_s),
            robot: RobotSummary::new(),
            over_tilt: 0,
            max_tilt_rad: cfg.safety.max_tilt_rad,
            fall_ticks,
            host_dt,
            disconnected_at_s: None,
            timing: None,
            wall_s: None,
            loop_priority: opts.loop_priority,
            machine: None,
            on_fault: cfg.safety.on_bus_fault,
            unstable: None,
        };
        twin.sense();
        // Held until the host turns torque on: limp in the sim is irrelevant while frozen, but
        // keep the actuators' state in line with the servos.
        for i in 0..n {
            twin.set_sim_torque(i, false)?;
        }
        twin.exchange();
        Ok(twin)
    }

    /// The pseudo-terminal to open as the robot's serial port, e.g. `/dev/pts/3`.
    pub fn port(&self) -> &Path {
        self.emulator.path()
    }

    /// The robot file whose IDs, directions and zero offsets the chain uses.
    pub fn robot_file(&self) -> &Path {
        &self.robot_path
    }

    /// The simulated world (ground truth for tests: `base_state(0)`, `imu(0)`, `time()`).
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The simulated joints at the end of the last physics tick (sim bus order =
    /// [`World::joint_names`]; rad, rad/s, N·m, in the joint frame of the robot file).
    pub fn joint_states(&self) -> &[JointState] {
        &self.states
    }

    /// Locks the emulated chain (inspect servos and the OpenCR, inject faults, press buttons).
    /// Keep the lock short: the pty thread answers the host under the same lock.
    pub fn chain(&self) -> MutexGuard<'_, Chain> {
        self.emulator.chain()
    }

    /// Waits (up to 2 s) until the pty server has read and answered every byte the client
    /// wrote, so a lock-step caller sees an instruction without a reply (a broadcast, a Sync
    /// Write) in the next [`Twin::step`].
    pub fn settle(&self) {
        self.emulator.settle();
    }

    /// The chain's counters (packets, bad CRCs, replies, dropped and corrupted replies).
    pub fn chain_stats(&self) -> ChainStats {
        self.emulator.chain().stats
    }

    /// True once the physics runs (the host turned a servo's torque on).
    pub fn running(&self) -> bool {
        self.physics_start.is_some()
    }

    /// Ticks done by [`Twin::step`] (exchanges with the chain), whether the physics ran or not.
    pub fn exchanges(&self) -> u64 {
        self.exchanges
    }

    /// One control period, without waiting (see the module docs): publish the present values
    /// and the board, read the goals and torque, then — once the physics runs — drive the
    /// simulated servos and step the world. Lock-step when called in a loop; [`Twin::run`] paces it.
    pub fn step(&mut self) -> Result<(), TwinError> {
        self.exchange();
        self.exchanges += 1;
        if self.unstable.is_some() {
            // The physics stopped: the chain stays in its safe state whatever the host writes.
            self.hold_safe_state();
            return Ok(());
        }
        let any = self.torque.iter().any(|&t| t);
        if self.physics_start.is_none() {
            if !any {
                return Ok(());
            }
            self.physics_start = Some(Instant::now());
            if let Ok(b) = self.world.base_state(0) {
                self.odometry.update(0.0, &b);
            }
        }
        for i in 0..self.links.len() {
            if self.torque[i] != self.sim_torque[i] {
                self.set_sim_torque(i, self.torque[i])?;
            }
        }
        if self.goals_at_off.iter().any(Option::is_some) {
            self.watch_before_torque_off();
        }
        self.watch_safe_state(any);
        for i in 0..self.links.len() {
            let q = if self.torque[i] {
                self.links[i].joint.joint_from_servo(ct::ticks_to_rad(self.goals[i]))
            } else {
                self.states[i].position
            };
            self.targets[i] = JointCommand { position: q };
        }
        self.world.bus(0)?.write_targets(&self.targets).map_err(|e| TwinError::Sim(e.to_string()))?;
        let unstable_before = synergait_sim::mujoco_log::instabilities();
        self.hooks.tick(&mut self.world).map_err(|e| TwinError::Sim(e.to_string()))?;
        if synergait_sim::mujoco_log::instabilities() > unstable_before {
            self.go_unstable();
            return Ok(());
        }
        self.sense();
        self.ground_truth();
        Ok(())
    }

    /// The simulation became unstable in the physics step just done (see the module docs):
    /// nothing of that step is published, and the chain enters `safety.on_bus_fault` now.
    fn go_unstable(&mut self) {
        // MuJoCo's reset has set the world's clock back; physics ticks still count.
        let tick = self.world.ticks();
        self.unstable = Some(Unstable {
            tick,
            time_s: tick as f64 * self.world.control_dt(),
            warning: synergait_sim::mujoco_log::last_instability(),
            safe_state: self.on_fault,
        });
        self.hold_safe_state();
        self.safe_seen = Some(SafeSeen {
            kind: match self.on_fault {
                SafePolicy::Hold => SafeKind::Hold,
                SafePolicy::TorqueOff => SafeKind::TorqueOff,
            },
            tick,
        });
    }

    /// The chain in the safe state of an unstable simulation: `hold` sets every servo's goal
    /// to the present position it last published (servos without torque stay so), `torque_off`
    /// switches every servo's torque off. One short lock; no allocation.
    fn hold_safe_state(&mut self) {
        let mut chain = self.emulator.chain();
        for (l, p) in self.links.iter().zip(&self.present) {
            let Some(s) = chain.servo_mut(l.id) else { continue };
            match self.on_fault {
                SafePolicy::Hold => s.apply_write(addr::GOAL_POSITION, &p.ticks.to_le_bytes()),
                SafePolicy::TorqueOff => s.apply_write(addr::TORQUE_ENABLE, &[0]),
            }
        }
    }

    /// The simulation became unstable and the twin stopped it (see the module docs); `None`
    /// while the physics is sound.
    pub fn unstable(&self) -> Option<&Unstable> {
        self.unstable.as_ref()
    }

    /// Runs [`Twin::step`] on absolute wall-clock deadlines, one control period apart, until
    /// `duration_s` of wall time (counted in ticks from the call) or until `stop()` is true
    /// (polled every tick; e.g. [`firmware_bridge::fault::stop_requested`]), and returns the
    /// report. A disconnect scheduled on the chain closes the pty; the simulation goes on.
    pub fn run(&mut self, duration_s: Option<f64>, stop: &dyn Fn() -> bool) -> Result<Report, TwinError> {
        let dt = self.world.control_dt();
        if let Some(d) = duration_s {
            if !(d.is_finite() && d >= 0.0) {
                return Err(invalid(format!("--duration: expected seconds >= 0, found {d}")));
            }
        }
        let limit = duration_s.map(|d| (d / dt).round() as u64);
        let mut clock =
            LoopClock::new(Duration::from_secs_f64(dt), true, Duration::from_secs_f64(SPIN_S.min(dt / 4.0)));
        // A stall of the machine longer than the host's half period is one the host feels too.
        let watch = StallWatch::start(Duration::from_secs_f64(self.host_dt / 2.0), self.loop_priority).ok();
        clock.start();
        let mut k = 0u64;
        let reason = loop {
            if stop() {
                break StopReason::StopRequested;
            }
            if limit.is_some_and(|n| k >= n) {
                break StopReason::Duration;
            }
            self.step()?;
            k += 1;
            if let Some(u) = &self.unstable {
                break StopReason::SimulationUnstable(format!(
                    "{} (MuJoCo reset the simulation's state; the twin stopped the physics and put the servos in \
                     safety.on_bus_fault = {})",
                    u.warning,
                    u.safe_state.name()
                ));
            }
            clock.wait();
        };
        self.timing = Some(clock.stats());
        self.machine = watch.map(StallWatch::finish);
        self.wall_s = self.physics_start.map(|t| t.elapsed().as_secs_f64());
        Ok(self.report(reason))
    }

    /// The ground truth so far as a [`Report`] that ended for `stop`: robot 0's odometry (up to
    /// a fall, as in `synergait sim`), largest tilt (over the whole run), fall, final tilt and
    /// height; physics ticks and time; the wall time since the physics started; the pacing of
    /// the last [`Twin::run`] (default timing without one). The limiter counts are 0 (they
    /// belong to the host). Notes say when the physics never started or the bus disconnected.
    pub fn report(&self, stop: StopReason) -> Report {
        let dt = self.world.control_dt();
        let mut robot = self.robot;
        robot.odometry = self.odometry.summary();
        robot.final_tilt_rad = self.world.imu(0).map_or(f64::NAN, |i| i.tilt());
        robot.final_height_m = self.world.base_state(0).map_or(f64::NAN, |b| b.height());
        let wall = self.wall_s.or_else(|| self.physics_start.map(|t| t.elapsed().as_secs_f64())).unwrap_or(0.0);
        let summary = RunSummary {
            ticks: self.world.ticks(),
            dt_s: dt,
            time_s: self.world.time(),
            wall_time_s: wall,
            fault_tick: self.unstable.as_ref().map(|u| u.tick),
            safe_state_tick: self.unstable.as_ref().map(|u| u.tick),
            stop,
            cpg: Default::default(),
            safe_state_failures: Vec::new(),
            robots: vec![robot],
            paced: self.timing.is_some(),
            timing: self.timing.unwrap_or(TimingStats { period_s: dt, ..TimingStats::default() }),
            // Ground truth of the simulated robot (its IMU is the simulator's); the host's own
            // run reports where its IMU came from.
            imu: crate::control::plant::ImuSource::Sim,
            hardware: None,
        };
        let mut notes = Vec::new();
        if self.physics_start.is_none() {
            notes.push(
                "twin: the physics never started (the host did not power the servos and turn their torque on)"
                    .to_string(),
            );
        }
        if let (Some(m), Some(t)) = (&self.machine, &self.timing) {
            notes.push(format!("twin {}", super::bus::machine_note(m, t)));
        }
        if let Some(t) = self.disconnected_at_s {
            notes.push(format!("twin: the emulated bus disconnected at {t:.3} s of chain time; the robot went on"));
        }
        Report {
            summary,
            bus: None,
            notes,
            machine: self.machine.clone(),
            mujoco_warnings: self.world.mujoco_warnings(),
            servo_saturation: None,
            sole_clearance: None,
        }
    }

    /// Publish the present values and the board; read goals and torque (one short lock).
    fn exchange(&mut self) {
        let mut chain = self.emulator.chain();
        let powered = chain.servos_powered();
        let slot = self.published_n % self.hold_history;
        self.published_n += 1;
        let published = self.links.iter().zip(&self.present).zip(self.published.chunks_mut(self.hold_history));
        let read = self.goals.iter_mut().zip(self.torque.iter_mut()).zip(self.goals_at_off.iter_mut());
        for (((l, p), ring), ((goal, torque), at_off)) in published.zip(read) {
            ring[slot] = p.ticks;
            if let Some(s) = chain.servo_mut(l.id) {
                s.set_present(p.ticks, p.velocity, p.current);
                *goal = s.get(addr::GOAL_POSITION, 4) as i32;
                *torque = powered && s.torque_on();
                *at_off = s.take_goal_at_torque_off();
            } else {
                *torque = false;
                *at_off = None;
            }
        }
        if let Some(o) = chain.opencr_mut() {
            let mut block = CycleBlock::encode(&self.board);
            block.buttons = o.cycle_block().buttons;
            o.set_cycle_block(&block);
        }
        if self.disconnected_at_s.is_none() && chain.is_disconnected() {
            self.disconnected_at_s = Some(chain.now_s());
        }
    }

    /// Read the simulated joints and IMU into the values the next exchange publishes. While the
    /// robot is held (no physics yet) the IMU reads what it would at rest: no rotation, gravity's
    /// reaction (MuJoCo's reset pose hovers just above the floor, where the simulated
    /// accelerometer would read free fall).
    fn sense(&mut self) {
        if let Ok(mut bus) = self.world.bus(0) {
            let _ = bus.read_states(&mut self.states);
        }
        for ((p, l), s) in self.present.iter_mut().zip(&self.links).zip(&self.states) {
            *p = present_of(&l.joint, s);
        }
        if let Ok(imu) = self.world.imu(0) {
            if self.physics_start.is_some() {
                self.board.gyro = imu.gyro;
                self.board.accel = imu.accel;
            } else {
                let [w, x, y, z] = imu.quat;
                self.board.gyro = [0.0; 3];
                self.board.accel = rotate(&[w, -x, -y, -z], &[0.0, 0.0, HELD_GRAVITY_M_S2]);
            }
        }
    }

    /// Odometry, tilt and falls after a physics tick (odometry stops at a fall, as in `sim`).
    fn ground_truth(&mut self) {
        let tilt = self.world.imu(0).map_or(f64::NAN, |i| i.tilt());
        let m = &mut self.robot.max_tilt_rad;
        if !tilt.is_nan() {
            *m = if m.is_nan() { tilt } else { m.max(tilt) };
        }
        if tilt.is_nan() || tilt > self.max_tilt_rad {
            self.over_tilt += 1;
        } else {
            self.over_tilt = 0;
        }
        if self.robot.fall_tick.is_none() && self.over_tilt >= self.fall_ticks.max(1) {
            self.robot.fall_tick = Some(self.world.ticks());
        }
        if self.robot.fall_tick.is_none() {
            if let Ok(b) = self.world.base_state(0) {
                self.odometry.update(self.world.time(), &b);
            }
        }
    }

    /// Servo `i`'s torque onto its simulated joint.
    fn set_sim_torque(&mut self, i: usize, on: bool) -> Result<(), TwinError> {
        self.world.set_joint_torque(0, i, on)?;
        self.sim_torque[i] = on;
        Ok(())
    }

    /// After an exchange with the physics running: are the servos in a safe state (see the
    /// module docs, step 3)? `any`: some servo has torque. Keeps the start of an unbroken one.
    fn watch_safe_state(&mut self, any: bool) {
        let held = self.safe_seen.is_some_and(|s| s.kind == SafeKind::Hold);
        // A hold begins with goals at recently published positions, and lasts while they stay.
        let hold = any
            && self
                .torque
                .iter()
                .zip(&self.goals)
                .zip(self.published.chunks(self.hold_history))
                .zip(&self.held_goals)
                .all(|(((&t, g), p), h)| !t || if held { g == h } else { p.contains(g) });
        if hold && !held {
            self.held_goals.copy_from_slice(&self.goals);
        }
        let now = match (any, hold) {
            (false, _) => Some(SafeKind::TorqueOff),
            (true, true) => Some(SafeKind::Hold),
            (true, false) => None,
        };
        match now {
            None => self.safe_seen = None,
            Some(kind) if self.safe_seen.is_none() => {
                self.safe_seen = Some(SafeSeen { kind, tick: self.world.ticks() });
            }
            Some(_) => {}
        }
    }

    /// Some servo's torque was switched off since the last exchange: watch the state just
    /// before, those servos with torque and the goal they held (module docs, step 3).
    fn watch_before_torque_off(&mut self) {
        self.spare_torque.copy_from_slice(&self.torque);
        self.spare_goals.copy_from_slice(&self.goals);
        for ((t, g), off) in self.torque.iter_mut().zip(self.goals.iter_mut()).zip(&self.goals_at_off) {
            if let Some(goal) = *off {
                *t = true;
                *g = goal;
            }
        }
        let any = self.torque.iter().any(|&t| t);
        self.watch_safe_state(any);
        std::mem::swap(&mut self.torque, &mut self.spare_torque);
        std::mem::swap(&mut self.goals, &mut self.spare_goals);
    }

    /// What only the twin sees, now (see [`TwinReport`]).
    pub fn twin_report(&self) -> TwinReport {
        let chain = self.emulator.chain();
        let powered = chain.servos_powered();
        let mut forces = self.forces.clone();
        let _ = self.world.actuator_forces(0, &mut forces);
        let joints: Vec<TwinJoint> = self
            .links
            .iter()
            .zip(&forces)
            .map(|(l, &f)| TwinJoint {
                name: l.joint.name.clone(),
                id: l.id,
                torque_enable: powered && chain.servo(l.id).is_some_and(|s| s.torque_on()),
                actuator_force_nm: f,
            })
            .collect();
        drop(chain);
        let fall = self.robot.fall_tick;
        let after_s = match (fall, self.safe_seen) {
            (Some(f), Some(s)) => Some((s.tick as i64 - f as i64) as f64 * self.world.control_dt()),
            _ => None,
        };
        TwinReport {
            sim_unstable: self.unstable.clone(),
            fall_criterion_tick: fall,
            safe_state: self.safe_seen,
            safe_state_after_fall_s: after_s,
            safe_state_after_fall_periods: after_s.map(|d| d / self.host_dt),
            limp_joints: joints.iter().filter(|j| !j.torque_enable && j.actuator_force_nm == 0.0).count(),
            joints,
        }
    }
}

/// A push of `p` on the twin's robot, its values checked and named by flag.
fn push_of(p: &PushSpec) -> Result<Push, TwinError> {
    if !(p.at_s.is_finite() && p.at_s >= 0.0) {
        return Err(invalid(format!("--push-at: expected seconds >= 0, found {}", p.at_s)));
    }
    if !(p.impulse_ns.is_finite() && p.impulse_ns >= 0.0) {
        return Err(invalid(format!("--push-ns: expected an impulse in N·s >= 0, found {}", p.impulse_ns)));
    }
    if !(p.window_s.is_finite() && p.window_s > 0.0) {
        return Err(invalid(format!("--push-window: expected seconds > 0, found {}", p.window_s)));
    }
    Ok(Push { robot: 0, at_s: p.at_s, impulse_ns: p.impulse_ns, direction: p.direction, window_s: p.window_s })
}

/// The raw present values of joint `j` in state `s` (sim bus frame = the robot file's joint
/// frame): position ticks, velocity units, current units (clamped to the XM430's Current Limit).
fn present_of(j: &JointConfig, s: &JointState) -> Present {
    let ticks = ct::rad_to_ticks(j.direction * s.position + j.zero_offset);
    let vel = j.direction * s.velocity / ct::RAD_S_PER_VELOCITY_UNIT;
    let amps = j.direction * s.effort / XM430_NM_PER_AMPERE;
    let lim = f64::from(CURRENT_LIMIT_UNITS);
    let cur = (amps / ct::AMPERE_PER_CURRENT_UNIT).clamp(-lim, lim);
    let round = |x: f64| if x.is_finite() { x.round() as i32 } else { 0 };
    Present { ticks, velocity: round(vel), current: round(cur) as i16 }
}

/// The XM430-W350's Current Limit (factory default and maximum), current units.
const CURRENT_LIMIT_UNITS: i16 = 1193;
