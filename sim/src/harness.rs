//! The simulated servo bus: a MuJoCo scene with N robots, stepped in lock-step with the control
//! loop, each robot exposed as a [`firmware_bridge::ServoBus`].
//!
//! Timing: one control tick ([`World::tick`]) = `control_dt / physics_dt` physics steps
//! (default 8 ms / 2 ms = 4). The control loop reads states, writes targets, then calls `tick`.
//! Targets act after the servo's bus latency (default one tick, see [`crate::servo`]). States
//! read between ticks are the state at the end of the last tick (`age_s = 0`). Stepping is
//! single-threaded and deterministic: the same config and inputs give bit-identical states.
//!
//! Units: radians, rad/s, N·m, seconds; world frame Z up.

use std::time::Duration;

use firmware_bridge::{bus, BusError, JointCommand, JointState, ServoBus};
use mujoco_rs::prelude::*;

use crate::config::{RobotConfig, SceneConfig};
use crate::error::{Result, SimError};
use crate::model::RobotMap;
use crate::perturb::ImuNoise;
use crate::scene::scene_mjcf;
use crate::sensors::{self, BaseState, FootContacts, GeomOwner, ImuReading};
use crate::servo::{MotorParams, ServoChain, ServoModel};
use crate::soles::{self, SoleClearance};

/// Clearance between the lowest collision geom and the floor at reset, metres.
const RESET_CLEARANCE: f64 = 0.0005;

#[derive(Debug)]
pub(crate) struct Robot {
    pub(crate) map: RobotMap,
    pub(crate) servo: ServoChain,
    /// Position gain, damping gain and force range per joint as configured (restored on torque on).
    pub(crate) gains: Vec<[f64; 3]>,
    /// Torque on, per joint (bus order): off means the actuator's gains are zero (limp).
    torque: Vec<bool>,
    /// Placement (x, y, yaw) for reset.
    placement: [f64; 3],
    /// Collision geoms of this robot (for placing it on the floor at reset).
    collision_geoms: Vec<usize>,
    /// The motor of the realistic servo model (`None`: the flat model).
    pub(crate) motor: Option<MotorParams>,
    /// Per joint (bus order), the `Position P Gain` register of the realistic model (the
    /// motor's, or the joint's own); unused by the flat model.
    pub(crate) p_gain: Vec<f64>,
    /// Joint angles at the start of the physics step (MJCF frame), for the realistic model.
    q: Vec<f64>,
    /// IMU noise and bias added to the readings (`None`: exact readings).
    pub(crate) imu_noise: Option<ImuNoise>,
    /// Collision geoms of the left and the right foot bodies (the soles).
    soles: [Vec<usize>; 2],
    /// Their clearance since the last reset.
    sole_clearance: SoleClearance,
}

/// A MuJoCo scene with one or more robots. Owns the model and data.
pub struct World {
    pub(crate) data: MjData<Box<MjModel>>,
    pub(crate) robots: Vec<Robot>,
    owners: Vec<GeomOwner>,
    feet: Vec<FootContacts>,
    substeps: usize,
    physics_dt: f64,
    control_dt: f64,
    ticks: u64,
    mjcf: String,
    /// Per geom: the robot index, `robots + k` for obstacle `k`, or -1 (see [`crate::contacts`]).
    geom_entity: Vec<i32>,
    obstacles: usize,
    /// This thread's MuJoCo warning count before the scene was built (see [`crate::mujoco_log`]).
    warnings_before: u64,
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World")
            .field("robots", &self.robots.len())
            .field("substeps", &self.substeps)
            .field("ticks", &self.ticks)
            .finish()
    }
}

impl World {
    /// Builds the scene of `cfg` (see [`crate::scene`]), resolves every robot's joint map, applies
    /// the servo parameters and resets all robots to their standing pose on the floor.
    pub fn new(cfg: &SceneConfig) -> Result<Self> {
        let substeps = cfg.substeps()?;
        if cfg.robots.is_empty() {
            return Err(SimError::Scene("the scene has no robot".into()));
        }
        let mjcf = scene_mjcf(cfg);
        let robots_list = || {
            let mut v: Vec<String> = cfg.robots.iter().map(|p| p.robot.path.display().to_string()).collect();
            v.dedup();
            v.join(", ")
        };
        crate::mujoco_log::install();
        let warnings_before = crate::mujoco_log::warnings();
        crate::mujoco_log::set_context(format!("{} robot(s) of {}", cfg.robots.len(), robots_list()));
        let mut model = MjModel::from_xml_string(&mjcf)
            .map_err(|e| SimError::Load { robots: robots_list(), message: e.to_string() })?;

        let mut maps = Vec::with_capacity(cfg.robots.len());
        for (i, p) in cfg.robots.iter().enumerate() {
            maps.push(RobotMap::resolve(&model, i, &p.robot)?);
        }
        // Servo parameters into the actuators.
        let mut all_gains = Vec::with_capacity(maps.len());
        for (map, p) in maps.iter().zip(&cfg.robots) {
            let s = &p.robot.servo;
            let mut gains = Vec::with_capacity(map.joints.len());
            for (j, jc) in map.joints.iter().zip(&p.robot.joints) {
                let a = j.actuator;
                let g = match s.model {
                    ServoModel::Xm430(m) => {
                        let m = with_p_gain(xm430_capped(m, s.torque_limit), jc.position_p_gain);
                        [m.kp(), m.kv(), m.torque_limit_now()]
                    }
                    ServoModel::Flat => {
                        let kp = s.kp.unwrap_or(model.actuator_gainprm()[a][0]);
                        let kv = s.kv.unwrap_or(-model.actuator_biasprm()[a][2]);
                        let tl = s.torque_limit.unwrap_or_else(|| {
                            if model.actuator_forcelimited()[a] {
                                model.actuator_forcerange()[a][1]
                            } else {
                                f64::INFINITY
                            }
                        });
                        [kp, kv, tl]
                    }
                };
                gains.push(g);
            }
            all_gains.push(gains);
        }
        for ((map, gains), p) in maps.iter().zip(&all_gains).zip(&cfg.robots) {
            let s = &p.robot.servo;
            for (j, g) in map.joints.iter().zip(gains) {
                set_actuator(&mut model, j.actuator, g[0], g[1], g[2]);
                set_dof(&mut model, j.dof_adr, s.damping, s.armature, s.friction_loss);
            }
        }
        let owners = sensors::geom_owners(&model, &maps);
        let nbody_root: Vec<usize> = model.body_rootid().iter().map(|&r| r as usize).collect();
        let geom_body: Vec<usize> = model.geom_bodyid().iter().map(|&b| b as usize).collect();
        let mut robots = Vec::with_capacity(maps.len());
        for ((map, gains), p) in maps.into_iter().zip(all_gains).zip(&cfg.robots) {
            let ranges: Vec<[f64; 2]> = map.joints.iter().map(|j| j.range).collect();
            let stand: Vec<f64> = map.joints.iter().zip(&map.stand).map(|(j, &q)| j.to_mjcf(q)).collect();
            let mut servo = ServoChain::new(
                &ranges,
                &stand,
                p.robot.servo.latency_ticks,
                p.robot.servo.velocity_limit,
                cfg.physics_dt,
            );
            let motor = match p.robot.servo.model {
                ServoModel::Xm430(m) => Some(xm430_capped(m, p.robot.servo.torque_limit)),
                ServoModel::Flat => None,
            };
            let p_gain: Vec<f64> = p
                .robot
                .joints
                .iter()
                .map(|jc| jc.position_p_gain.or(motor.map(|m| m.position_p_gain)).unwrap_or(0.0))
                .collect();
            if let Some(m) = motor {
                for (i, &pg) in p_gain.iter().enumerate() {
                    servo.set_joint_saturation_error(i, with_p_gain(m, Some(pg)).saturation_error());
                }
            }
            let q = stand.clone();
            let root = map.root_body;
            let collision_geoms: Vec<usize> = (0..geom_body.len())
                .filter(|&g| {
                    nbody_root[geom_body[g]] == root
                        && (model.geom_contype()[g] != 0 || model.geom_conaffinity()[g] != 0)
                })
                .collect();
            let torque = vec![true; map.joints.len()];
            let of_feet = |feet: &[usize]| -> Vec<usize> {
                collision_geoms.iter().copied().filter(|&g| feet.contains(&geom_body[g])).collect()
            };
            let soles = [of_feet(&map.left_foot), of_feet(&map.right_foot)];
            robots.push(Robot {
                map,
                servo,
                gains,
                torque,
                placement: [p.x, p.y, p.yaw],
                collision_geoms,
                motor,
                p_gain,
                q,
                imu_noise: None,
                soles,
                sole_clearance: SoleClearance::default(),
            });
        }
        let n = robots.len();
        let geom_entity = geom_entities(&mut model, &robots, cfg);
        let mut world = World {
            data: MjData::new(Box::new(model)),
            robots,
            owners,
            feet: vec![FootContacts::default(); n],
            substeps,
            physics_dt: cfg.physics_dt,
            control_dt: cfg.control_dt,
            ticks: 0,
            mjcf,
            geom_entity,
            obstacles: cfg.obstacles.len(),
            warnings_before,
        };
        world.reset();
        Ok(world)
    }

    /// A world with the one robot of `robot` at the origin and the default periods (2 ms physics,
    /// 8 ms control): [`World::new`] of [`SceneConfig::single`].
    pub fn single(robot: RobotConfig) -> Result<Self> {
        Self::new(&SceneConfig::single(robot))
    }

    /// Resets time to 0 and every robot to its standing pose, at rest, feet on the floor, torque on.
    pub fn reset(&mut self) {
        self.data.reset();
        self.ticks = 0;
        for r in &mut self.robots {
            r.sole_clearance = SoleClearance::default();
        }
        for r in 0..self.robots.len() {
            let robot = &self.robots[r];
            let [x, y, yaw] = robot.placement;
            let (p, d) = (robot.map.free_qpos, robot.map.free_dof);
            let stand: Vec<f64> = robot.map.joints.iter().zip(&robot.map.stand).map(|(j, &q)| j.to_mjcf(q)).collect();
            {
                let qpos = self.data.qpos_mut();
                qpos[p] = x;
                qpos[p + 1] = y;
                qpos[p + 2] = 1.0;
                let (s, c) = (0.5 * yaw).sin_cos();
                qpos[p + 3..p + 7].copy_from_slice(&[c, 0.0, 0.0, s]);
                for (j, &q) in robot.map.joints.iter().zip(&stand) {
                    qpos[j.qpos_adr] = q.max(j.range[0]).min(j.range[1]);
                }
            }
            self.data.qvel_mut()[d..d + 6].fill(0.0);
            self.robots[r].servo.hold(&stand);
            self.robots[r].servo.reset_counts();
            self.set_torque_of(r, true);
        }
        // Put each robot's lowest collision point on the floor.
        self.data.kinematics();
        for r in 0..self.robots.len() {
            let low = self.lowest_point(r);
            let p = self.robots[r].map.free_qpos;
            if low.is_finite() {
                self.data.qpos_mut()[p + 2] += RESET_CLEARANCE - low;
            }
        }
        for r in 0..self.robots.len() {
            self.apply_setpoints(r);
        }
        self.data.forward();
        sensors::accumulate_foot_contacts(&self.data, &self.owners, &mut self.feet);
    }

    fn lowest_point(&self, r: usize) -> f64 {
        let m = self.data.model();
        let aabb = m.geom_aabb();
        let xpos = self.data.geom_xpos();
        let xmat = self.data.geom_xmat();
        let mut low = f64::INFINITY;
        for &g in &self.robots[r].collision_geoms {
            let (c, h) = (&aabb[g][0..3], &aabb[g][3..6]);
            let row = &xmat[g][6..9];
            let z = xpos[g][2] + (0..3).map(|k| row[k] * c[k] - row[k].abs() * h[k]).sum::<f64>();
            low = low.min(z);
        }
        low
    }

    fn apply_setpoints(&mut self, r: usize) {
        let robot = &self.robots[r];
        let ctrl = self.data.ctrl_mut();
        for (j, &s) in robot.map.joints.iter().zip(robot.servo.setpoints()) {
            ctrl[j.actuator] = s;
        }
    }

    pub(crate) fn set_torque_of(&mut self, r: usize, on: bool) {
        for j in 0..self.robots[r].torque.len() {
            self.set_joint_torque_of(r, j, on);
        }
    }

    /// Joint `j` of robot `r` (both checked): its actuator's configured gains, or none (limp).
    fn set_joint_torque_of(&mut self, r: usize, j: usize, on: bool) {
        let robot = &mut self.robots[r];
        robot.torque[j] = on;
        let (a, g) = (robot.map.joints[j].actuator, robot.gains[j]);
        // SAFETY: only actuator parameters change; no size, index or address table does.
        let model = unsafe { self.data.model_mut() };
        if on {
            set_actuator(model, a, g[0], g[1], g[2]);
        } else {
            set_actuator(model, a, 0.0, 0.0, g[2]);
        }
    }

    /// Switches the torque of one joint of robot `index` (`joint`: bus order, as
    /// [`World::joint_names`]) on or off, as one servo's Torque Enable: off, its actuator has no
    /// gain (it exerts no force from the next physics step: the joint is limp) while the others
    /// keep theirs; on, the configured gains return (it pulls towards its servo setpoint, so set
    /// that first, e.g. to the present position, to avoid a jump). No allocation.
    pub fn set_joint_torque(&mut self, index: usize, joint: usize, on: bool) -> Result<()> {
        self.check(index)?;
        let n = self.robots[index].torque.len();
        if joint >= n {
            return Err(SimError::Scene(format!("torque: robot {index} has {n} joints, no joint {joint}")));
        }
        self.set_joint_torque_of(index, joint, on);
        Ok(())
    }

    /// Torque on, per joint of robot `index` (bus order), as set by [`World::set_joint_torque`]
    /// or the robot's bus (`set_torque`, `safe_state`); `None` for an unknown robot.
    pub fn joint_torque(&self, index: usize) -> Option<&[bool]> {
        self.robots.get(index).map(|r| r.torque.as_slice())
    }

    /// The force of each actuator of robot `index` after the last physics step (bus order,
    /// bus frame, N·m; 0 for a limp joint): `out` must hold one value per joint. No allocation.
    pub fn actuator_forces(&self, index: usize, out: &mut [f64]) -> Result<()> {
        self.check(index)?;
        let robot = &self.robots[index];
        let force = self.data.actuator_force();
        for (j, o) in robot.map.joints.iter().zip(out.iter_mut()) {
            *o = j.sign * force[j.force_adr];
        }
        Ok(())
    }

    /// Advances one control tick: every robot's pending targets enter its latency line, then
    /// `substeps` physics steps run, each with rate-limited servo setpoints. No allocation.
    pub fn tick(&mut self) {
        for r in &mut self.robots {
            r.servo.begin_tick();
        }
        for s in 0..self.substeps {
            for r in 0..self.robots.len() {
                let robot = &mut self.robots[r];
                if robot.motor.is_some() {
                    let qpos = self.data.qpos();
                    for (q, j) in robot.q.iter_mut().zip(&robot.map.joints) {
                        *q = qpos[j.qpos_adr];
                    }
                }
                let sp = robot.servo.step(&robot.q);
                let ctrl = self.data.ctrl_mut();
                for (j, &v) in robot.map.joints.iter().zip(sp) {
                    ctrl[j.actuator] = v;
                }
            }
            // Split step: forward pass (step1) of this state was done at the end of the
            // previous step or by reset, so only actuation/acceleration/integration remain.
            self.data.step2();
            if s + 1 == self.substeps {
                // Contacts and constraint forces are consistent right after step2.
                sensors::accumulate_foot_contacts(&self.data, &self.owners, &mut self.feet);
            }
            self.data.step1();
        }
        for r in &mut self.robots {
            r.servo.end_tick();
            if !r.soles[0].is_empty() && !r.soles[1].is_empty() {
                r.sole_clearance.add(soles::distance(&mut self.data, &r.soles[0], &r.soles[1]));
            }
        }
        self.ticks += 1;
        crate::mujoco_log::note_time(self.time());
    }

    /// MuJoCo warnings raised while this world was built and stepped (printed on stderr as they
    /// came, see [`crate::mujoco_log`]; counted on the world's thread).
    pub fn mujoco_warnings(&self) -> u64 {
        crate::mujoco_log::warnings().saturating_sub(self.warnings_before)
    }

    /// Runs `n` ticks with the present targets.
    pub fn run_ticks(&mut self, n: u64) {
        for _ in 0..n {
            self.tick();
        }
    }

    /// Number of robots.
    pub fn robot_count(&self) -> usize {
        self.robots.len()
    }

    /// Number of static obstacles in the scene (`[[obstacle]]`).
    pub fn obstacle_count(&self) -> usize {
        self.obstacles
    }

    /// Per geom: the robot index, `robot_count + k` for obstacle `k`, or -1.
    pub(crate) fn geom_entities(&self) -> &[i32] {
        &self.geom_entity
    }

    /// The servo bus of robot `index` (borrows the world until dropped).
    pub fn bus(&mut self, index: usize) -> Result<RobotBus<'_>> {
        self.check(index)?;
        Ok(RobotBus { world: self, index })
    }

    fn check(&self, index: usize) -> Result<()> {
        if index < self.robots.len() {
            Ok(())
        } else {
            Err(SimError::NoSuchRobot { index, count: self.robots.len() })
        }
    }

    /// Bus joint names of robot `index` (bus order), or `None` for an unknown robot.
    pub fn joint_names(&self, index: usize) -> Option<&[String]> {
        self.robots.get(index).map(|r| r.map.joint_names.as_slice())
    }

    /// Standing pose of robot `index`, bus order, radians (bus frame).
    pub fn stand_pose(&self, index: usize) -> Option<&[f64]> {
        self.robots.get(index).map(|r| r.map.stand.as_slice())
    }

    /// Simulated time, seconds since reset.
    pub fn time(&self) -> f64 {
        self.data.time()
    }

    /// Control ticks since reset.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// Physics step, seconds.
    pub fn physics_dt(&self) -> f64 {
        self.physics_dt
    }

    /// Control period, seconds.
    pub fn control_dt(&self) -> f64 {
        self.control_dt
    }

    /// Physics steps per control tick.
    pub fn substeps(&self) -> usize {
        self.substeps
    }

    /// IMU of robot `index` at the end of the last tick, with its noise and bias if set (see
    /// [`crate::perturb::ImuNoise`]; the noise is drawn from its seed and the tick count, so a
    /// reading repeated within one tick is the same).
    pub fn imu(&self, index: usize) -> Result<ImuReading> {
        self.check(index)?;
        let r = &self.robots[index];
        let exact = sensors::read_imu(&self.data, &r.map);
        Ok(match &r.imu_noise {
            Some(n) => n.apply(exact, self.ticks),
            None => exact,
        })
    }

    /// The servo model of robot `index`'s joints: [`ServoModel::Xm430`] with its motor as
    /// running now (after [`World::apply_variation`]), or [`ServoModel::Flat`].
    pub fn servo_model(&self, index: usize) -> Result<ServoModel> {
        self.check(index)?;
        Ok(self.robots[index].motor.map_or(ServoModel::Flat, ServoModel::Xm430))
    }

    /// Robot `index`'s servo gains per joint (bus order) as configured (and varied): position
    /// gain kp (N·m/rad), damping gain kv (N·m·s/rad) and torque limit (N·m), the actuator's
    /// values while its torque is on.
    pub fn servo_gains(&self, index: usize) -> Result<&[[f64; 3]]> {
        self.check(index)?;
        Ok(&self.robots[index].gains)
    }

    /// Joint `joint` (bus order) of robot `index`: its MJCF damping (N·m·s/rad), armature
    /// (kg·m²) and friction loss (N·m); `None` for an unknown joint.
    pub fn joint_dynamics(&self, index: usize, joint: usize) -> Option<[f64; 3]> {
        let d = self.robots.get(index)?.map.joints.get(joint)?.dof_adr;
        let m = self.data.model();
        Some([m.dof_damping()[d], m.dof_armature()[d], m.dof_frictionloss()[d]])
    }

    /// Robot `index`'s servo saturation since the last reset: per joint (bus order) the control
    /// ticks in which the servo was saturated in at least one physics step (the velocity limit
    /// held the setpoint back, or with the xm430 model the PWM duty was at ±100 %: the joint was
    /// at the motor's torque–speed curve), and the ticks counted. See [`crate::servo`].
    pub fn servo_saturation(&self, index: usize) -> Result<(&[u64], u64)> {
        self.check(index)?;
        let s = &self.robots[index].servo;
        Ok((s.saturated_ticks(), s.counted_ticks()))
    }

    /// The clearance between robot `index`'s two feet (its foot bodies' collision geoms) at the
    /// end of each control tick since the last reset (see [`crate::soles`]); no ticks counted
    /// where a foot has no collision geom.
    pub fn sole_clearance(&self, index: usize) -> Result<SoleClearance> {
        self.check(index)?;
        Ok(self.robots[index].sole_clearance)
    }

    /// Foot contacts of robot `index` during the last physics step of the last tick.
    pub fn foot_contacts(&self, index: usize) -> Result<FootContacts> {
        self.check(index)?;
        Ok(self.feet[index])
    }

    /// Ground-truth base pose and velocity of robot `index` (world frame), for tests.
    pub fn base_state(&self, index: usize) -> Result<BaseState> {
        self.check(index)?;
        Ok(sensors::read_base(&self.data, &self.robots[index].map))
    }

    /// Total mass of the scene's bodies, kg.
    pub fn total_mass(&self) -> f64 {
        self.data.model().body_mass().iter().sum()
    }

    /// The generated scene MJCF text (absolute paths inside).
    pub fn scene_mjcf(&self) -> &str {
        &self.mjcf
    }

    /// The MuJoCo model (read-only).
    pub fn model(&self) -> &MjModel {
        self.data.model()
    }

    /// The MuJoCo data (read-only).
    pub fn data(&self) -> &MjData<Box<MjModel>> {
        &self.data
    }

    /// Shows the present state in a passive MuJoCo viewer (feature `viewer`); create it with
    /// `mujoco_rs::viewer::MjViewer::launch_passive(world.model(), 0)`.
    #[cfg(feature = "viewer")]
    pub fn sync_viewer(&mut self, viewer: &mut mujoco_rs::viewer::MjViewer) {
        viewer.sync_data(&mut self.data);
    }

    /// The MuJoCo data, mutable, for the offscreen renderer's scene update (which reads the
    /// state and does not step or change the physics).
    #[cfg(feature = "render")]
    pub(crate) fn data_for_render(&mut self) -> &mut MjData<Box<MjModel>> {
        &mut self.data
    }

    /// Copies the full physics state (time, qpos, qvel, act, ctrl, ...) into `out`, for
    /// determinism checks; returns the number of values. `out` must hold
    /// [`World::state_len`] values (extra entries are left alone).
    pub fn read_physics_state(&self, out: &mut [f64]) -> usize {
        self.data.read_state_into(FULL_PHYSICS, out)
    }

    /// Length of the state vector of [`World::read_physics_state`].
    pub fn state_len(&self) -> usize {
        self.data.model().state_size(FULL_PHYSICS)
    }

    /// Sets the external force on robot `index`'s root (torso) body, N, world frame, acting at
    /// the body's centre of mass (MuJoCo `xfrc_applied`; no torque). It stays until set again
    /// (`[0.0; 3]` removes it). See [`crate::perturb`]. No allocation.
    pub fn set_base_force(&mut self, index: usize, force: [f64; 3]) -> Result<()> {
        self.check(index)?;
        let b = self.robots[index].map.root_body;
        let x = &mut self.data.xfrc_applied_mut()[b];
        x[..3].copy_from_slice(&force);
        x[3..].fill(0.0);
        Ok(())
    }

    /// The external force on robot `index`'s root body set by [`World::set_base_force`], N,
    /// world frame.
    pub fn base_force(&self, index: usize) -> Result<[f64; 3]> {
        self.check(index)?;
        let x = &self.data.xfrc_applied()[self.robots[index].map.root_body];
        Ok([x[0], x[1], x[2]])
    }

    /// Mass of robot `index` (its root body's subtree), kg.
    pub fn robot_mass(&self, index: usize) -> Result<f64> {
        self.check(index)?;
        Ok(self.data.model().body_subtreemass()[self.robots[index].map.root_body])
    }

    fn floor_geom(&self) -> Option<usize> {
        self.data.model().name_to_id(MjtObjBase::mjOBJ_GEOM, "floor")
    }

    /// Sliding friction coefficient of the floor geom (`floor`), or `None` without one.
    pub fn floor_friction(&self) -> Option<f64> {
        self.floor_geom().map(|g| self.data.model().geom_friction()[g][0])
    }

    /// Overrides the floor's sliding friction coefficient (> 0). MuJoCo mixes two geoms'
    /// friction by taking the larger, so the floor also gets a contact priority above every
    /// robot geom: its friction then applies to every floor contact (lower than the feet's too).
    /// So that only the friction changes, the floor takes over the contact solver parameters
    /// (solref, solimp) of robot 0's left foot, which the feet's contacts used before.
    pub fn set_floor_friction(&mut self, mu: f64) -> Result<()> {
        if !(mu.is_finite() && mu > 0.0) {
            return Err(SimError::Scene(format!("floor friction: expected a finite coefficient > 0, found {mu}")));
        }
        let g = self
            .floor_geom()
            .ok_or_else(|| SimError::Scene("floor friction: the scene has no geom named 'floor'".into()))?;
        let m = self.data.model();
        let top = m.geom_priority().iter().copied().max().unwrap_or(0);
        let foot_bodies = &self.robots[0].map.left_foot;
        let foot = self.robots[0]
            .collision_geoms
            .iter()
            .copied()
            .find(|&k| foot_bodies.contains(&(m.geom_bodyid()[k] as usize)));
        let (solref, solimp) = match foot {
            Some(k) => (Some(m.geom_solref()[k]), Some(m.geom_solimp()[k])),
            None => (None, None),
        };
        let nref = mujoco_rs::mujoco_c::mjNREF as usize;
        let nimp = mujoco_rs::mujoco_c::mjNIMP as usize;
        // SAFETY: parameter values only; no size or index changes.
        unsafe {
            let mm = self.data.model_mut().ffi_mut();
            *mm.geom_friction.add(3 * g) = mu;
            *mm.geom_priority.add(g) = top.max(0) + 1;
            if let (Some(r), Some(i)) = (solref, solimp) {
                for (k, v) in r.iter().enumerate().take(nref) {
                    *mm.geom_solref.add(nref * g + k) = *v;
                }
                for (k, v) in i.iter().enumerate().take(nimp) {
                    *mm.geom_solimp.add(nimp * g + k) = *v;
                }
            }
        }
        self.data.forward();
        Ok(())
    }

    /// Moves robot `index`'s initial pose to its standing pose plus `offsets` (rad, bus frame,
    /// bus order), at rest, the servos holding it, lowest point back on the floor. Call right
    /// after [`World::new`] or [`World::reset`]; the control loop then ramps from this pose.
    pub fn offset_initial_pose(&mut self, index: usize, offsets: &[f64]) -> Result<()> {
        self.check(index)?;
        let n = self.robots[index].map.joints.len();
        if offsets.len() != n {
            return Err(SimError::Scene(format!(
                "joint offsets: robot {index} has {n} joints, {} offsets given",
                offsets.len()
            )));
        }
        if let Some(k) = offsets.iter().position(|o| !o.is_finite()) {
            return Err(SimError::Scene(format!("joint offsets: offset {k} is not finite ({})", offsets[k])));
        }
        let robot = &self.robots[index];
        let pose: Vec<f64> = robot
            .map
            .joints
            .iter()
            .zip(&robot.map.stand)
            .zip(offsets)
            .map(|((j, &q), &o)| j.to_mjcf(q + o).max(j.range[0]).min(j.range[1]))
            .collect();
        let (p, d) = (robot.map.free_qpos, robot.map.free_dof);
        {
            let qpos = self.data.qpos_mut();
            for (j, &q) in self.robots[index].map.joints.iter().zip(&pose) {
                qpos[j.qpos_adr] = q;
            }
        }
        {
            let dofs: Vec<usize> = self.robots[index].map.joints.iter().map(|j| j.dof_adr).collect();
            let qvel = self.data.qvel_mut();
            qvel[d..d + 6].fill(0.0);
            for k in dofs {
                qvel[k] = 0.0;
            }
        }
        self.robots[index].servo.hold(&pose);
        self.data.kinematics();
        let low = self.lowest_point(index);
        if low.is_finite() {
            self.data.qpos_mut()[p + 2] += RESET_CLEARANCE - low;
        }
        self.apply_setpoints(index);
        self.data.forward();
        sensors::accumulate_foot_contacts(&self.data, &self.owners, &mut self.feet);
        Ok(())
    }
}

/// `mjSTATE_FULLPHYSICS` (time, qpos, qvel, act, history, plugin state).
const FULL_PHYSICS: u32 = mujoco_rs::mujoco_c::mjtState::mjSTATE_FULLPHYSICS as u32;

/// The geom → robot/obstacle table of [`crate::contacts`]; with `robot_collisions`, also gives
/// every robot's collision geoms its own contact bit and an affinity for the other robots'.
fn geom_entities(model: &mut MjModel, robots: &[Robot], cfg: &SceneConfig) -> Vec<i32> {
    let ngeom = model.ffi().ngeom as usize;
    let mut entity = vec![-1i32; ngeom];
    for (r, robot) in robots.iter().enumerate() {
        for &g in &robot.collision_geoms {
            entity[g] = r as i32;
        }
    }
    for k in 0..cfg.obstacles.len() {
        if let Some(g) = model.name_to_id(MjtObjBase::mjOBJ_GEOM, &crate::scene::obstacle_geom_name(k)) {
            entity[g] = (robots.len() + k) as i32;
        }
    }
    if cfg.robot_collisions && robots.len() > 1 {
        for (r, robot) in robots.iter().enumerate() {
            let (bit, others) = (crate::contacts::robot_bit(r), crate::contacts::other_robot_bits(r, robots.len()));
            for &g in &robot.collision_geoms {
                let b = model.geom_bodyid()[g] as usize;
                // SAFETY: contact bits only; no size, index or address table changes. The
                // bodies' OR of their geoms' bits (the broad phase's filter) follows.
                unsafe {
                    let mm = model.ffi_mut();
                    *mm.geom_contype.add(g) |= bit;
                    *mm.geom_conaffinity.add(g) |= others;
                    *mm.body_contype.add(b) |= bit;
                    *mm.body_conaffinity.add(b) |= others;
                }
            }
        }
    }
    entity
}

/// The xm430 motor `m` with its `Position P Gain` register set to `p` if given.
pub(crate) fn with_p_gain(m: MotorParams, p: Option<f64>) -> MotorParams {
    match p {
        Some(p) => MotorParams { position_p_gain: p, ..m },
        None => m,
    }
}

/// The xm430 motor `m` with its torque limit capped at `cap` N·m if given.
fn xm430_capped(m: MotorParams, cap: Option<f64>) -> MotorParams {
    match cap {
        Some(c) => MotorParams { torque_limit: Some(m.torque_limit_now().min(c)), ..m },
        None => m,
    }
}

/// Sets dof `d`'s damping (N·m·s/rad), armature (kg·m²) and friction loss (N·m) where given.
pub(crate) fn set_dof(
    model: &mut MjModel,
    d: usize,
    damping: Option<f64>,
    armature: Option<f64>,
    friction: Option<f64>,
) {
    // SAFETY: changes parameter values only, never sizes or indices.
    unsafe {
        let m = model.ffi_mut();
        if let Some(v) = damping {
            *m.dof_damping.add(d) = v;
        }
        if let Some(v) = armature {
            *m.dof_armature.add(d) = v;
        }
        if let Some(v) = friction {
            *m.dof_frictionloss.add(d) = v;
        }
    }
}

pub(crate) fn set_actuator(model: &mut MjModel, a: usize, kp: f64, kv: f64, torque_limit: f64) {
    // SAFETY: changes parameter values only, never sizes or indices.
    unsafe {
        let m = model.ffi_mut();
        let gain = m.actuator_gainprm.add(a * mujoco_rs::mujoco_c::mjNGAIN as usize);
        *gain = kp;
        let bias = m.actuator_biasprm.add(a * mujoco_rs::mujoco_c::mjNBIAS as usize);
        *bias.add(1) = -kp;
        *bias.add(2) = -kv;
        if torque_limit.is_finite() {
            *m.actuator_forcelimited.add(a) = true;
            *m.actuator_forcerange.add(2 * a) = -torque_limit;
            *m.actuator_forcerange.add(2 * a + 1) = torque_limit;
        }
    }
}

/// The servo bus of one robot in a [`World`]. Writing targets does not advance time; call
/// [`World::tick`] for that. Keeps the [`ServoBus`] contract: a slice of
/// the wrong length is [`BusError::Length`]; a NaN or infinite target refuses the whole write
/// with [`BusError::NonFiniteTarget`] and no servo's goal changes; finite targets are clamped to
/// the joint ranges. The simulator has no devices to discover.
pub struct RobotBus<'w> {
    world: &'w mut World,
    index: usize,
}

impl RobotBus<'_> {
    /// The robot index in the world.
    pub fn index(&self) -> usize {
        self.index
    }
}

fn write_targets(world: &mut World, r: usize, targets: &[JointCommand]) {
    let robot = &mut world.robots[r];
    // Length and finiteness are checked by the caller (the `ServoBus` contract).
    for (i, (j, t)) in robot.map.joints.iter().zip(targets).enumerate() {
        let q = j.to_mjcf(t.position);
        robot.servo.write(i, q);
    }
}

fn read_states(world: &World, r: usize, out: &mut [JointState]) {
    let robot = &world.robots[r];
    let qpos = world.data.qpos();
    let qvel = world.data.qvel();
    let force = world.data.actuator_force();
    for (j, s) in robot.map.joints.iter().zip(out.iter_mut()) {
        *s = JointState {
            position: j.to_bus(qpos[j.qpos_adr]),
            velocity: j.sign * qvel[j.dof_adr],
            effort: j.sign * force[j.force_adr],
            effort_is_current: false,
            temperature_c: f64::NAN,
            hardware_error: 0,
            age_s: 0.0,
        };
    }
}

fn safe_state(world: &mut World, r: usize) {
    let robot = &mut world.robots[r];
    let qpos = world.data.qpos();
    let n = robot.map.joints.len();
    // Hold the present pose: no allocation, go through the chain one joint at a time.
    for i in 0..n {
        let q = qpos[robot.map.joints[i].qpos_adr];
        robot.servo.write(i, q);
    }
    for _ in 0..=robot.servo.latency_ticks() {
        robot.servo.begin_tick();
    }
    world.set_torque_of(r, true);
}

fn cycle(world: &World) -> Duration {
    Duration::from_secs_f64(world.control_dt)
}

impl ServoBus for RobotBus<'_> {
    fn joint_names(&self) -> &[String] {
        &self.world.robots[self.index].map.joint_names
    }
    fn set_torque(&mut self, enabled: bool) -> std::result::Result<(), BusError> {
        self.world.set_torque_of(self.index, enabled);
        Ok(())
    }
    fn write_targets(&mut self, targets: &[JointCommand]) -> std::result::Result<(), BusError> {
        bus::check_len(self.joint_names().len(), targets.len())?;
        bus::check_finite(self.joint_names(), targets)?;
        write_targets(self.world, self.index, targets);
        Ok(())
    }
    fn read_states(&mut self, out: &mut [JointState]) -> std::result::Result<(), BusError> {
        bus::check_len(self.joint_names().len(), out.len())?;
        read_states(self.world, self.index, out);
        Ok(())
    }
    fn safe_state(&mut self) -> std::result::Result<(), BusError> {
        safe_state(self.world, self.index);
        Ok(())
    }
    fn cycle_time(&self) -> Duration {
        cycle(self.world)
    }
}
