//! Behaviour on top of the gait (`[behaviour]` and `[[schedule]]` of the control config, and a
//! robot's own task): style changes at given times, and what steers the robot by morphing
//! between the straight gait and the curved ones. One of three drives steers at a time:
//!
//! - **heading hold** (`[behaviour.heading]`, the start): with the IMU yaw ψ and goal ψ*, the
//!   turn blend is u = clamp(`gain` · wrap(ψ* − ψ), −`max_blend`, `max_blend`).
//! - **goals** ([`super::navigation`], `[behaviour.navigation]`): waypoints with avoidance of
//!   the other robots and the obstacles (eq. 13–16), or following another robot (eq. 17: the
//!   goal is the leader's position, ω₀ from the distance error); at the last waypoint the gait
//!   fades out and the robot stands.
//! - **velocity command** ([`super::command`], `[behaviour.command]`): forward speed → the
//!   slow/straight/fast blend, sideways speed → the side_left/side_right blend, turn rate → the
//!   left/right blend; a zero command stands.
//!
//! The morph target is (1 − |u|) · the running style + |u| · (left style if u > 0 else right
//! style), where the running style is the scheduled one (or the command's speed blend, or a
//! task's style by distance: [`super::task`]). A task's dance `partner` scales the phase
//! coupling from the partner by their distance and sets ω₀ from the progress difference.
//!
//! - `[[schedule]]`: `{ at_s, style }` morphs to a style at loop time `at_s` (over the CPG
//!   config's morph time constant); `{ at_s, heading_deg }` sets the heading goal (degrees
//!   relative to the heading at the start of the gait, + = left) and holds it; `{ at_s, goal =
//!   [x, y] }` walks to a goal (m, world frame) and stands there; `{ at_s, cmd = [vx, vy, wz] }`
//!   (or `[vx, wz]`) walks at a velocity command (m/s, rad/s).
//!
//! Stopping and starting again fade the gait against the standing pose over
//! `startup.gait_fade_s`. Units: seconds, radians (degrees where named `_deg`), metres. IMU yaw:
//! torso-to-world quaternion; goals and avoidance use the estimated pose (`Sense::pose`).

use serde::Deserialize;

use firmware_bridge::sensors::{wrap_angle, yaw_of};

use super::command::{CommandConfig, VelocityCommand};
use super::command_hold::CommandHold;
use super::navigation::{period_of, NavigationConfig, Navigator, Surroundings};
use super::pose::{Agent, Obstacle, VelocityEstimate};
use super::sense::Sense;
use super::task::{near_weight, RobotTask, DEFAULT_NEAR_M, DEFAULT_WIDTH_M};
use crate::cpg::coupling::DistanceFrequency;
use crate::generator::Generator;

/// One `[[schedule]]` entry.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ScheduleEvent {
    /// Loop time, s.
    pub at_s: f64,
    /// Morph to this model style.
    #[serde(default)]
    pub style: Option<String>,
    /// New heading goal, degrees relative to the start heading (+ = left).
    #[serde(default)]
    pub heading_deg: Option<f64>,
    /// Walk to this goal, `[x, y]` m, world frame, and stand there (every robot).
    #[serde(default)]
    pub goal: Option<[f64; 2]>,
    /// Walk at this velocity command, `[vx, vy, wz]` or `[vx, wz]`: forward m/s, sideways m/s
    /// (+ = left), turn rad/s (+ = left).
    #[serde(default)]
    pub cmd: Option<Vec<f64>>,
}

/// `[behaviour.heading]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HeadingConfig {
    /// On/off.
    pub enabled: bool,
    /// Turn blend per rad of heading error.
    pub gain: f64,
    /// Largest turn blend, 0..=1.
    pub max_blend: f64,
    /// Model style turning left.
    pub left_style: String,
    /// Model style turning right.
    pub right_style: String,
}

impl Default for HeadingConfig {
    fn default() -> Self {
        Self { enabled: false, gain: 2.0, max_blend: 1.0, left_style: "left".into(), right_style: "right".into() }
    }
}

/// `[behaviour]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct BehaviourConfig {
    /// Heading dynamics.
    pub heading: HeadingConfig,
    /// Goals with avoidance.
    pub navigation: NavigationConfig,
    /// Velocity commands.
    pub command: CommandConfig,
}

impl BehaviourConfig {
    /// Range checks of `self` and `schedule`: `Err((key, reason))`.
    pub fn validate(&self, schedule: &[ScheduleEvent]) -> Result<(), (String, String)> {
        let h = &self.heading;
        if !(h.gain.is_finite() && h.gain >= 0.0) {
            return Err(("behaviour.heading.gain".into(), format!("expected a finite number >= 0, found {}", h.gain)));
        }
        if !(h.max_blend.is_finite() && (0.0..=1.0).contains(&h.max_blend)) {
            return Err(("behaviour.heading.max_blend".into(), format!("expected 0..=1, found {}", h.max_blend)));
        }
        self.navigation.validate()?;
        self.command.validate()?;
        for (i, e) in schedule.iter().enumerate() {
            if !(e.at_s.is_finite() && e.at_s >= 0.0) {
                return Err((format!("schedule[{i}].at_s"), format!("expected seconds >= 0, found {}", e.at_s)));
            }
            if i > 0 && e.at_s < schedule[i - 1].at_s {
                return Err((format!("schedule[{i}].at_s"), "events must be in time order".into()));
            }
            if e.style.is_none() && e.heading_deg.is_none() && e.goal.is_none() && e.cmd.is_none() {
                return Err((format!("schedule[{i}]"), "expected `style`, `heading_deg`, `goal` or `cmd`".into()));
            }
            let drives = [e.heading_deg.is_some(), e.goal.is_some(), e.cmd.is_some()];
            if drives.iter().filter(|d| **d).count() > 1 {
                return Err((
                    format!("schedule[{i}]"),
                    "expected one of `heading_deg`, `goal`, `cmd`, not several".into(),
                ));
            }
            if let Some(g) = e.goal {
                if !g.iter().all(|v| v.is_finite()) {
                    return Err((format!("schedule[{i}].goal"), format!("expected [x, y] in metres, found {g:?}")));
                }
            }
            if let Some(v) = &e.cmd {
                let key = format!("schedule[{i}].cmd");
                self.command.check(&key, schedule_command(&key, v)?)?;
            }
            if let Some(h) = e.heading_deg {
                if !h.is_finite() {
                    return Err((format!("schedule[{i}].heading_deg"), "must be finite".into()));
                }
            }
        }
        Ok(())
    }
}

/// A schedule entry's `cmd` numbers (`[vx, wz]` or `[vx, vy, wz]`) as a command; the error
/// names `key`.
fn schedule_command(key: &str, v: &[f64]) -> Result<VelocityCommand, (String, String)> {
    VelocityCommand::from_slice(v).ok_or_else(|| {
        (key.to_string(), format!("expected [vx, wz] or [vx, vy, wz] (m/s, m/s, rad/s), found {} numbers", v.len()))
    })
}

/// One resolved schedule event.
#[derive(Debug, Clone, Copy)]
struct Event {
    at_s: f64,
    style: Option<usize>,
    heading_rad: Option<f64>,
    goal: Option<[f64; 2]>,
    cmd: Option<VelocityCommand>,
}

/// Style indices a [`Behaviour`] needs, resolved against the model (`None`: the model has no
/// such style; an error once something needs it).
#[derive(Debug, Clone)]
struct Resolved {
    events: Vec<Event>,
    left: usize,
    right: usize,
    nav_left: Option<usize>,
    nav_right: Option<usize>,
    slow: Option<usize>,
    straight: Option<usize>,
    fast: Option<usize>,
    side_left: Option<usize>,
    side_right: Option<usize>,
    spot_left: Option<usize>,
    spot_right: Option<usize>,
}

/// What steers the robot now (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Drive {
    Heading,
    Navigate,
    Command(VelocityCommand),
}

/// Following another robot (eq. 17).
#[derive(Debug, Clone, Copy)]
struct Follow {
    leader: usize,
    law: DistanceFrequency,
    /// `follow_distance_m` of the task, else the CPG config's `distance.d_ref_m`.
    d_ref: Option<f64>,
    /// Standing: closer than the distance less `arrive_m` (the leader stopped), until the
    /// leader is further than the distance again.
    standing: bool,
}

/// Style by distance (a task's `near_style`, `far_style`): resolved indices and widths.
#[derive(Debug, Clone, Copy)]
struct NearFar {
    near: usize,
    far: usize,
    near_m: f64,
    width_m: f64,
}

/// A dance partner (a task's `partner`).
#[derive(Debug, Clone, Copy)]
struct Partner {
    robot: usize,
    mirror_y_m: f64,
    /// The coupling edge partner → this robot and its full strength, 1/s.
    edge: Option<(usize, f64)>,
    law: DistanceFrequency,
    near_m: f64,
    width_m: f64,
}

/// What a robot's behaviour did (for the summary).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct BehaviourReport {
    /// Waypoints reached.
    pub goals_reached: u32,
    /// Loop time at which the last waypoint was reached, s.
    pub arrived_s: Option<f64>,
    /// Velocity commands clamped into `[behaviour.command]`'s limits.
    pub commands_clamped: u64,
    /// Smallest distance from the robot's estimated position to an obstacle's edge over the run,
    /// m (NaN without obstacles).
    pub min_obstacle_clearance_m: f64,
    /// Smallest distance to another walking robot over the run, centre to centre, m (NaN with
    /// no other robot).
    pub min_robot_distance_m: f64,
}

/// One robot's behaviour state (preallocated).
#[derive(Debug, Clone)]
pub struct Behaviour {
    heading: HeadingConfig,
    command: CommandConfig,
    hold: CommandHold,
    plan: Resolved,
    next: usize,
    base_style: usize,
    goal_rad: f64,
    /// The heading counts from the first IMU reading with the gait on.
    started: bool,
    yaw_prev: f64,
    yaw_unwrapped: f64,
    weights: Vec<f64>,
    drive: Drive,
    nav: Navigator,
    follow: Option<Follow>,
    near_far: Option<NearFar>,
    partner: Option<Partner>,
    obstacles: Vec<Obstacle>,
    others: Vec<Agent>,
    velocity: VelocityEstimate,
    walk: bool,
    walk_level: f64,
    fade_s: f64,
    clamped: u64,
    command_seq: u64,
    min_obstacle: f64,
    min_robot: f64,
}

impl Behaviour {
    /// The behaviour of robot `me` of `robots`, starting in style `start`, as `cfg`'s
    /// `[behaviour]` and `[[schedule]]` say (stops and restarts fade over `fade_s`, s); names
    /// are resolved against the generator's model (an unknown style is an error naming the key).
    pub fn new(
        cfg: &BehaviourConfig,
        schedule: &[ScheduleEvent],
        generator: &Generator,
        start: usize,
        robots: usize,
        fade_s: f64,
    ) -> Result<Behaviour, (String, String)> {
        let find = |key: String, name: &str| {
            generator.style_index(name).ok_or_else(|| (key, format!("the model has no style '{name}'")))
        };
        let mut events = Vec::with_capacity(schedule.len());
        for (i, e) in schedule.iter().enumerate() {
            let s = match &e.style {
                Some(n) => Some(find(format!("schedule[{i}].style"), n)?),
                None => None,
            };
            events.push(Event {
                at_s: e.at_s,
                style: s,
                heading_rad: e.heading_deg.map(f64::to_radians),
                goal: e.goal,
                cmd: match &e.cmd {
                    Some(v) => Some(schedule_command(&format!("schedule[{i}].cmd"), v)?),
                    None => None,
                },
            });
        }
        let (left, right) = if cfg.heading.enabled {
            (
                find("behaviour.heading.left_style".into(), &cfg.heading.left_style)?,
                find("behaviour.heading.right_style".into(), &cfg.heading.right_style)?,
            )
        } else {
            (start, start)
        };
        let c = &cfg.command;
        let plan = Resolved {
            events,
            left,
            right,
            nav_left: generator.style_index(&cfg.navigation.left_style),
            nav_right: generator.style_index(&cfg.navigation.right_style),
            slow: generator.style_index(&c.slow_style),
            straight: generator.style_index(&c.straight_style),
            fast: generator.style_index(&c.fast_style),
            side_left: generator.style_index(&c.side_left_style),
            side_right: generator.style_index(&c.side_right_style),
            spot_left: generator.style_index(&c.spot_left_style),
            spot_right: generator.style_index(&c.spot_right_style),
        };
        let n = generator.style_omega0().len();
        let waypoints = schedule.iter().filter(|e| e.goal.is_some()).count();
        let b = Behaviour {
            heading: cfg.heading.clone(),
            command: cfg.command.clone(),
            hold: CommandHold::new(&cfg.command.hold),
            plan,
            next: 0,
            base_style: start,
            goal_rad: 0.0,
            started: false,
            yaw_prev: 0.0,
            yaw_unwrapped: 0.0,
            weights: vec![0.0; n],
            drive: Drive::Heading,
            nav: Navigator::new(&cfg.navigation, waypoints.max(8)),
            follow: None,
            near_far: None,
            partner: None,
            obstacles: Vec::new(),
            others: vec![Agent::default(); robots],
            velocity: VelocityEstimate::new(period_of(generator.omega0(0))),
            walk: true,
            walk_level: 1.0,
            fade_s: fade_s.max(0.0),
            clamped: 0,
            command_seq: 0,
            min_obstacle: f64::NAN,
            min_robot: f64::NAN,
        };
        for (i, e) in b.plan.events.iter().enumerate() {
            if e.goal.is_some() {
                b.need_turn_styles(&format!("schedule[{i}].goal"))?;
            }
            if let Some(c) = e.cmd {
                b.need_command_styles(&format!("schedule[{i}].cmd"))?;
                if c.vy != 0.0 {
                    b.need_lateral_styles(&format!("schedule[{i}].cmd"))?;
                }
            }
        }
        Ok(b)
    }

    /// The left/right styles of `[behaviour.navigation]` exist (`why`: what needs them).
    fn need_turn_styles(&self, why: &str) -> Result<(), (String, String)> {
        let c = self.nav.config();
        for (k, s, name) in
            [("left_style", self.plan.nav_left, &c.left_style), ("right_style", self.plan.nav_right, &c.right_style)]
        {
            if s.is_none() {
                return Err((
                    format!("behaviour.navigation.{k}"),
                    format!("the model has no style '{name}' ({why} needs it)"),
                ));
            }
        }
        Ok(())
    }

    /// The styles velocity commands use exist (`why`: what needs them).
    pub fn need_command_styles(&self, why: &str) -> Result<(), (String, String)> {
        self.need_turn_styles(why)?;
        let c = &self.command;
        for (k, s, name) in [
            ("slow_style", self.plan.slow, &c.slow_style),
            ("straight_style", self.plan.straight, &c.straight_style),
            ("fast_style", self.plan.fast, &c.fast_style),
        ] {
            if s.is_none() {
                return Err((
                    format!("behaviour.command.{k}"),
                    format!("the model has no style '{name}' ({why} needs it)"),
                ));
            }
        }
        Ok(())
    }

    /// The sideways styles velocity commands use exist (`why`: what needs them).
    pub fn need_lateral_styles(&self, why: &str) -> Result<(), (String, String)> {
        let c = &self.command;
        for (k, s, name) in [
            ("side_left_style", self.plan.side_left, &c.side_left_style),
            ("side_right_style", self.plan.side_right, &c.side_right_style),
        ] {
            if s.is_none() {
                return Err((
                    format!("behaviour.command.{k}"),
                    format!("the model has no style '{name}' ({why} needs it)"),
                ));
            }
        }
        Ok(())
    }

    /// Gives robot `r` its task: start style (set on `generator` at once), waypoints, follow;
    /// and the scene's `obstacles`. Errors name the key under `robot[r].task` (or the config
    /// key the task needs). Allocates (set-up only).
    pub fn set_task(
        &mut self,
        r: usize,
        task: &RobotTask,
        obstacles: &[Obstacle],
        law: DistanceFrequency,
        generator: &mut Generator,
    ) -> Result<(), (String, String)> {
        let key = |k: &str| format!("robot[{r}].task.{k}");
        if let Some(name) = &task.style {
            let s = generator
                .style_index(name)
                .ok_or_else(|| (key("style"), format!("the model has no style '{name}'")))?;
            generator.start_in_style(r, s).map_err(|e| (key("style"), e.to_string()))?;
            self.base_style = s;
        }
        for (i, g) in task.goals.iter().enumerate() {
            if !g.iter().all(|v| v.is_finite()) {
                return Err((format!("robot[{r}].task.goals[{i}]"), format!("expected [x, y] in metres, found {g:?}")));
            }
        }
        if let Some(d) = task.follow_distance_m {
            if !(d.is_finite() && d > 0.0) {
                return Err((key("follow_distance_m"), format!("expected metres > 0, found {d}")));
            }
            if task.follow.is_none() {
                return Err((key("follow_distance_m"), "needs `follow` (the robot to follow)".into()));
            }
        }
        if let Some(l) = task.follow {
            if l == r || l >= self.others.len() {
                return Err((
                    key("follow"),
                    format!(
                        "expected the index of another robot of the scene (0..{}, not {r}), found {l}",
                        self.others.len()
                    ),
                ));
            }
            if !task.goals.is_empty() {
                return Err((key("follow"), "a robot follows another or walks to `goals`, not both".into()));
            }
            self.need_turn_styles(&key("follow"))?;
            self.follow = Some(Follow { leader: l, law, d_ref: task.follow_distance_m, standing: false });
            self.drive = Drive::Navigate;
        }
        if task.laps == Some(0) {
            return Err((key("laps"), "expected a number of laps >= 1, found 0".into()));
        }
        if !task.goals.is_empty() {
            self.need_turn_styles(&key("goals"))?;
            let w = task.waypoints();
            self.nav = Navigator::new(self.nav.config(), w.len().max(8));
            self.nav.set_goals(&w);
            self.drive = Drive::Navigate;
        }
        self.set_near_far(r, task, generator)?;
        self.set_partner(r, task, law, generator)?;
        self.obstacles = obstacles.to_vec();
        Ok(())
    }

    /// The task's style by distance (`near_style`, `far_style`, `near_m`, `width_m`); the robot
    /// starts in the far style unless the task names a `style`.
    fn set_near_far(&mut self, r: usize, task: &RobotTask, generator: &mut Generator) -> Result<(), (String, String)> {
        let key = |k: &str| format!("robot[{r}].task.{k}");
        let (near_m, width_m) = (task.near_m.unwrap_or(DEFAULT_NEAR_M), task.width_m.unwrap_or(DEFAULT_WIDTH_M));
        for (k, v, min) in [("near_m", near_m, 0.0), ("width_m", width_m, 0.0)] {
            if !(v.is_finite() && v > min) {
                return Err((key(k), format!("expected metres > 0, found {v}")));
            }
        }
        let find = |k: &str, name: &Option<String>| -> Result<Option<usize>, (String, String)> {
            match name {
                None => Ok(None),
                Some(n) => {
                    generator.style_index(n).map(Some).ok_or_else(|| (key(k), format!("the model has no style '{n}'")))
                }
            }
        };
        let near = find("near_style", &task.near_style)?;
        let far = find("far_style", &task.far_style)?;
        let nf = match (near, far) {
            (Some(near), Some(far)) => NearFar { near, far, near_m, width_m },
            (None, None) => {
                for (k, v) in [("near_m", task.near_m), ("width_m", task.width_m)] {
                    if v.is_some() && task.partner.is_none() {
                        return Err((key(k), "needs `near_style` and `far_style` (or a `partner`)".into()));
                    }
                }
                return Ok(());
            }
            (Some(_), None) => return Err((key("near_style"), "needs `far_style` too".into())),
            (None, Some(_)) => return Err((key("far_style"), "needs `near_style` too".into())),
        };
        if task.style.is_none() {
            // A dance partner keeps its seeded phase (the partners start out of step); another
            // robot starts at phase 0 of its style, as with a task's `style`.
            let phi = generator.phase(r, 0);
            generator.start_in_style(r, nf.far).map_err(|e| (key("far_style"), e.to_string()))?;
            if task.partner.is_some() {
                generator.set_phase(r, phi);
            }
            self.base_style = nf.far;
        }
        self.near_far = Some(nf);
        Ok(())
    }

    /// The task's dance partner: the coupling edge from it (if the generator has one) and the
    /// progress law (the CPG config's `[distance]` γ and band).
    fn set_partner(
        &mut self,
        r: usize,
        task: &RobotTask,
        law: DistanceFrequency,
        generator: &Generator,
    ) -> Result<(), (String, String)> {
        let key = |k: &str| format!("robot[{r}].task.{k}");
        let Some(p) = task.partner else {
            if task.mirror_y_m.is_some() {
                return Err((key("mirror_y_m"), "needs `partner`".into()));
            }
            return Ok(());
        };
        let n = self.others.len();
        if p == r || p >= n {
            return Err((
                key("partner"),
                format!("expected the index of another robot of the scene (0..{n}, not {r}), found {p}"),
            ));
        }
        if task.follow.is_some() {
            return Err((key("partner"), "a robot follows another or dances with a partner, not both".into()));
        }
        let mirror_y_m = task.mirror_y_m.unwrap_or(0.0);
        if !mirror_y_m.is_finite() {
            return Err((key("mirror_y_m"), format!("expected metres, found {mirror_y_m}")));
        }
        let net = generator.network();
        let edge = (0..net.edge_count())
            .find(|&i| net.edge_robots(i) == Some((p, r)))
            .and_then(|i| net.edge_strength(i).map(|k| (i, k)));
        self.partner = Some(Partner {
            robot: p,
            mirror_y_m,
            edge,
            law,
            near_m: task.near_m.unwrap_or(DEFAULT_NEAR_M),
            width_m: task.width_m.unwrap_or(DEFAULT_WIDTH_M),
        });
        Ok(())
    }

    /// The distance the style by distance and the partner coupling use: to the partner if any,
    /// else to the nearest other walking robot, m (∞: nobody).
    fn reference_distance(&self, r: usize, pose: super::pose::Pose2) -> f64 {
        if let Some(p) = &self.partner {
            return self.others.get(p.robot).map_or(f64::INFINITY, |a| pose.distance_to(a.pose.xy()));
        }
        self.others
            .iter()
            .enumerate()
            .filter(|(j, a)| *j != r && a.walking)
            .map(|(_, a)| pose.distance_to(a.pose.xy()))
            .fold(f64::INFINITY, f64::min)
    }

    /// The partner's coupling (scaled by the near weight λ) and this robot's ω₀ from the
    /// progress difference (eq. 17, signed; weighted by 1 − λ): the mirrored partner ahead →
    /// faster.
    fn dance(&mut self, r: usize, pose: super::pose::Pose2, generator: &mut Generator) {
        let Some(p) = self.partner else { return };
        let Some(a) = self.others.get(p.robot).filter(|a| a.walking) else { return };
        let q = a.pose.xy();
        let d = pose.distance_to(q);
        if let Some((edge, k)) = p.edge {
            generator.network_mut().set_edge_strength(edge, k * near_weight(d, p.near_m, p.width_m));
        }
        let mirrored = [q[0], 2.0 * p.mirror_y_m - q[1]];
        let ahead = (mirrored[0] - pose.x) * pose.yaw.cos() + (mirrored[1] - pose.y) * pose.yaw.sin();
        let own: f64 = generator.morph(r).weights().iter().zip(generator.style_omega0()).map(|(b, w)| b * w).sum();
        // Near the partner the phase coupling holds the two together; the progress law acts
        // while they are apart.
        let law = DistanceFrequency { d_ref_m: 0.0, ..p.law };
        let lam = near_weight(d, p.near_m, p.width_m);
        generator.set_omega0(r, Some(lam * own + (1.0 - lam) * law.omega0(ahead, own)));
    }

    /// The distance → frequency law of eq. 17 a follower uses (the CPG config's `[distance]`).
    pub fn set_distance_law(&mut self, law: DistanceFrequency) {
        if let Some(f) = &mut self.follow {
            f.law = law;
        }
    }

    /// The scene's robots as estimated in the previous tick (copied into the preallocated
    /// buffer; entries beyond its length are ignored).
    pub fn see(&mut self, agents: &[Agent]) {
        for (o, a) in self.others.iter_mut().zip(agents) {
            *o = *a;
        }
    }

    /// A velocity command from outside the schedule (the keyboard) with its sequence number:
    /// taken when the number changes; clamped into the limits (and counted).
    pub fn command(&mut self, seq: u64, c: VelocityCommand) {
        if seq == self.command_seq {
            return;
        }
        self.command_seq = seq;
        self.set_command(c);
    }

    fn set_command(&mut self, c: VelocityCommand) {
        let (mut c, mut clamped) = self.command.clamp(c);
        // A sideways part the model has no styles for (keyboard; files and flags are refused
        // before the run) is dropped and counted with the clamped commands.
        if c.vy != 0.0 && (self.plan.side_left.is_none() || self.plan.side_right.is_none()) {
            c.vy = 0.0;
            clamped = true;
        }
        if clamped {
            self.clamped += 1;
        }
        self.drive = Drive::Command(c);
    }

    /// This robot as the others see it: its estimated pose and velocity (the odometry's, else the
    /// pose differenced over a gait cycle; `walking` false before the first pose).
    pub fn agent(&self, sense: &Sense) -> Agent {
        match sense.pose {
            Some(pose) => Agent { pose, velocity: sense.velocity.unwrap_or(self.velocity.velocity()), walking: true },
            None => Agent::default(),
        }
    }

    /// The gait's weight against the standing pose this robot's behaviour asks for, 0..=1 (1
    /// while walking; fades to 0 after a stop).
    pub fn gait_weight(&self) -> f64 {
        super::smoothstep(self.walk_level)
    }

    /// What the robot is told to do now: the velocity command it follows (forward m/s, turn
    /// rad/s) if it drives by one, and the heading goal (rad from the start heading, + = left)
    /// if it holds a heading.
    pub fn commanded(&self) -> (Option<VelocityCommand>, Option<f64>) {
        match self.drive {
            Drive::Command(c) => (Some(c), None),
            Drive::Heading => (None, Some(self.goal_rad)),
            Drive::Navigate => (None, None),
        }
    }

    /// What it did so far.
    pub fn report(&self) -> BehaviourReport {
        BehaviourReport {
            goals_reached: self.nav.reached(),
            arrived_s: self.nav.arrived_at(),
            commands_clamped: self.clamped,
            min_obstacle_clearance_m: self.min_obstacle,
            min_robot_distance_m: self.min_robot,
        }
    }

    /// Apply due schedule events and the drive for robot `r` at loop time `t` (s), period `dt`
    /// (s); `gait_on` is false during the start-up ramp (heading starts counting when it turns
    /// true, goals and commands steer from then on).
    pub fn step(&mut self, r: usize, t: f64, dt: f64, gait_on: bool, sense: &Sense, generator: &mut Generator) {
        self.apply_events(r, t, generator);
        let mut near = None;
        if let Some(p) = sense.pose {
            self.velocity.update(t, p.xy());
            self.note_clearances(r, p);
            if let Some(nf) = self.near_far {
                near = Some((nf, near_weight(self.reference_distance(r, p), nf.near_m, nf.width_m)));
            }
            self.dance(r, p, generator);
        }
        let drive = self.drive;
        let mut held = None;
        let u = match drive {
            Drive::Heading => self.heading_turn(sense, gait_on),
            Drive::Navigate => self.navigate(r, t, dt, gait_on, sense, generator),
            Drive::Command(c) => {
                let (u, c) = self.command_turn(c, dt, gait_on, sense, generator.omega0(r));
                held = Some(c);
                Some(u)
            }
        };
        if held.is_none() {
            self.hold.reset();
        }
        if dt > 0.0 {
            let step = if self.fade_s > 0.0 { dt / self.fade_s } else { 1.0 };
            let target = if self.walk { 1.0 } else { 0.0 };
            self.walk_level += (target - self.walk_level).clamp(-step, step);
        }
        let Some(u) = u else {
            return;
        };
        match held {
            Some(c) => self.command_weights(c),
            _ => {
                self.weights.iter_mut().for_each(|w| *w = 0.0);
                match near {
                    Some((nf, lam)) => {
                        self.weights[nf.near] += lam;
                        self.weights[nf.far] += 1.0 - lam;
                    }
                    None => self.weights[self.base_style] = 1.0,
                }
            }
        }
        let scale = 1.0 - u.abs();
        self.weights.iter_mut().for_each(|w| *w *= scale);
        let (left, right) = match drive {
            Drive::Heading => (self.plan.left, self.plan.right),
            _ => (self.plan.nav_left.unwrap_or(self.base_style), self.plan.nav_right.unwrap_or(self.base_style)),
        };
        let turn = if u > 0.0 { left } else { right };
        // A command without forward speed turns on the spot (if the model has those styles).
        let spot = match held {
            Some(c) => {
                let s = if u > 0.0 { self.plan.spot_left } else { self.plan.spot_right };
                s.map(|s| (s, self.command.spot_share(c.vx)))
            }
            _ => None,
        };
        match spot {
            Some((s, share)) => {
                self.weights[turn] += u.abs() * (1.0 - share);
                self.weights[s] += u.abs() * share;
            }
            None => self.weights[turn] += u.abs(),
        }
        let _ = generator.morph_mut(r).set_target_barycentric(&self.weights);
    }

    /// Keeps the smallest distances to the obstacles' edges and to the other walking robots.
    fn note_clearances(&mut self, r: usize, p: super::pose::Pose2) {
        let min = |m: f64, d: f64| if m.is_nan() { d } else { m.min(d) };
        for o in &self.obstacles {
            self.min_obstacle = min(self.min_obstacle, p.distance_to([o.x, o.y]) - o.radius);
        }
        for (j, a) in self.others.iter().enumerate() {
            if j != r && a.walking {
                self.min_robot = min(self.min_robot, p.distance_to(a.pose.xy()));
            }
        }
    }

    fn apply_events(&mut self, r: usize, t: f64, generator: &mut Generator) {
        while let Some(&e) = self.plan.events.get(self.next) {
            if e.at_s > t {
                break;
            }
            if let Some(s) = e.style {
                self.base_style = s;
            }
            if let Some(g) = e.heading_rad {
                self.goal_rad = g;
                self.drive = Drive::Heading;
                self.walk = true;
            }
            if let Some(g) = e.goal {
                self.nav.set_goals(&[g]);
                self.drive = Drive::Navigate;
            }
            if let Some(c) = e.cmd {
                self.set_command(c);
            }
            if let (Some(s), Drive::Heading, false) = (e.style, self.drive, self.heading.enabled) {
                // Nothing else sets the morph target then.
                let _ = generator.morph_mut(r).set_target_style(s);
            }
            self.next += 1;
        }
    }

    /// Heading hold: the turn blend, or `None` when it does not steer (then a scheduled style
    /// is the morph target as it is).
    fn heading_turn(&mut self, sense: &Sense, gait_on: bool) -> Option<f64> {
        self.walk = true;
        let imu = sense.imu.as_ref()?;
        let yaw = yaw_of(&imu.quat);
        if self.started {
            self.yaw_unwrapped += wrap_angle(yaw - self.yaw_prev);
        } else if gait_on {
            self.started = true;
        } else {
            return None;
        }
        self.yaw_prev = yaw;
        if !self.heading.enabled {
            return None;
        }
        Some(
            (self.heading.gain * (self.goal_rad - self.yaw_unwrapped))
                .clamp(-self.heading.max_blend, self.heading.max_blend),
        )
    }

    /// Goals (or following): the navigator's turn blend; stops at the last waypoint.
    fn navigate(
        &mut self,
        r: usize,
        t: f64,
        dt: f64,
        gait_on: bool,
        sense: &Sense,
        generator: &mut Generator,
    ) -> Option<f64> {
        let pose = sense.pose?;
        if !gait_on {
            return Some(0.0);
        }
        let period = period_of(generator.omega0(r));
        let arrive = self.nav.config().arrive_m;
        let (goal, ignore) = match self.follow.as_mut() {
            Some(f) => {
                let leader = self.others[f.leader];
                let lp = leader.pose.xy();
                let d = pose.distance_to(lp);
                let bearing = (lp[1] - pose.y).atan2(lp[0] - pose.x);
                let ahead = if wrap_angle(bearing - pose.yaw).cos() >= 0.0 { d } else { -d };
                let d_ref = f.d_ref.unwrap_or(f.law.d_ref_m);
                let law = DistanceFrequency { d_ref_m: d_ref, ..f.law };
                let w = law.omega0(ahead, generator.omega0(f.leader));
                generator.set_omega0(r, Some(w));
                if d < d_ref - arrive {
                    f.standing = true;
                } else if d > d_ref {
                    f.standing = false;
                }
                if f.standing {
                    self.walk = false;
                    return Some(0.0);
                }
                (Some(lp), Some(f.leader))
            }
            None => (None, None),
        };
        let partner = self.partner.map(|p| p.robot);
        let around = Surroundings { others: &self.others, me: r, ignore, partner, obstacles: &self.obstacles };
        let steer = self.nav.step(t, dt, period, pose, self.velocity.velocity(), goal, &around);
        self.walk = steer.walk;
        Some(steer.turn)
    }

    /// A velocity command's turn blend (and walk or stand), and the command the style blend is
    /// set for: `c` with the hold's forward speed ([`super::command_hold`]; the heading hold adds
    /// to the turn blend). The heading is the loop's pose estimate, else the IMU yaw.
    fn command_turn(
        &mut self,
        c: VelocityCommand,
        dt: f64,
        gait_on: bool,
        sense: &Sense,
        omega0: f64,
    ) -> (f64, VelocityCommand) {
        self.walk = !self.command.stands(c);
        let yaw = sense.pose.map(|p| p.yaw).or_else(|| sense.imu.as_ref().map(|i| yaw_of(&i.quat)));
        let walking = gait_on && self.walk;
        let h = self.hold.step(dt, c, self.command.max_forward_mps, walking, yaw, sense.velocity);
        let w = self.nav.omega_max(period_of(omega0));
        let max = self.nav.config().max_blend;
        ((c.wz / w + h.turn).clamp(-max, max), VelocityCommand { vx: h.vx, ..c })
    }

    /// The blend for command `c` before the turn: the straight styles for the forward speed,
    /// and a share of the sideways style for the sideways speed, into `self.weights`.
    fn command_weights(&mut self, c: VelocityCommand) {
        self.speed_weights(c.vx);
        let Some((left, lam)) = self.command.lateral_blend(c.vy) else {
            return;
        };
        let Some(side) = (if left { self.plan.side_left } else { self.plan.side_right }) else {
            return;
        };
        self.weights.iter_mut().for_each(|w| *w *= 1.0 - lam);
        self.weights[side] += lam;
    }

    /// The straight-style blend for forward speed `vx` into `self.weights`.
    fn speed_weights(&mut self, vx: f64) {
        self.weights.iter_mut().for_each(|w| *w = 0.0);
        let (Some(slow), Some(mid), Some(fast)) = (self.plan.slow, self.plan.straight, self.plan.fast) else {
            self.weights[self.base_style] = 1.0;
            return;
        };
        let u = self.command.speed_path(vx);
        if let (true, Some(l), Some(r)) = (u == 0.0, self.plan.spot_left, self.plan.spot_right) {
            // Below the slow style's speed: the rest is stepping in place (the two on-the-spot
            // styles in equal parts: their turns cancel).
            let share = self.command.spot_share(vx);
            self.weights[slow] += 1.0 - share;
            self.weights[l] += 0.5 * share;
            self.weights[r] += 0.5 * share;
            return;
        }
        let (a, b, f) = if u <= 1.0 { (slow, mid, u) } else { (mid, fast, u - 1.0) };
        self.weights[a] += 1.0 - f;
        self.weights[b] += f;
    }
}
