//! Robot and scene configuration (TOML). Paths inside a file are relative to that file.
//!
//! A **robot config** maps the bus joints (project names, bus index order) onto an MJCF model:
//! MJCF joint and actuator names, direction sign and zero offset, the standing pose, the IMU, the
//! feet and servo parameters. See `config/robots/op3-sim.toml` and `config/robots/menagerie-op3-sim.toml`.
//!
//! A **servo file** holds one `[servo]` table (the keys of a robot config's); a scene puts it in
//! place of a robot's own with `servo = "…"` in its `[[robot]]` or `[grid]` entry. See
//! `config/robots/servo-xm430.toml` and `config/scenes/op3-xm430.toml`.
//!
//! A **scene config** sets the physics and control periods, places robots (each with an optional
//! `task` table the controller reads, and an optional servo file) and static obstacles, and may carry a `[scene]` table saying
//! what the scene is and measures (also read by the controller). See `config/scenes/op3.toml` and
//! `config/scenes/crowd.toml`.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::{Result, SimError};
use crate::servo::{MotorParams, ServoModel};

/// How the IMU readings are obtained from the MJCF model.
#[derive(Debug, Clone, PartialEq)]
pub enum ImuSource {
    /// The model has these sensors (names without scene prefix): `framequat` (world-frame
    /// orientation), `gyro` (rad/s, IMU frame), `accelerometer` (m/s², IMU frame).
    Sensors {
        /// Name of the `framequat` sensor.
        quat: String,
        /// Name of the `gyro` sensor.
        gyro: String,
        /// Name of the `accelerometer` sensor.
        accel: String,
    },
    /// The harness adds the three sensors at this site (for models without an IMU).
    Site(String),
}

/// Servo model parameters shared by all joints of a robot. `None` keeps the MJCF value.
///
/// `model` picks the servo model (see [`crate::servo`]): `flat` uses `kp`, `kv` and
/// `torque_limit` as given; `xm430` derives kp and kv from the motor ([`MotorParams`]: stall
/// torque and no-load speed at the supply voltage, the firmware's P gain) and refuses `kp` and
/// `kv` in the file; its torque limit is the motor's current-limit torque
/// (`current_limit_torque`), which `torque_limit` caps further if given. `damping`, `armature` and `friction_loss` set every bus joint's
/// MJCF `damping`, `armature` and `frictionloss`; with `xm430` the joint damping defaults to 0,
/// since the motor's back-EMF damping (`kv`) is already the slope of the datasheet's
/// torque–speed curve.
#[derive(Debug, Clone, PartialEq)]
pub struct ServoConfig {
    /// The servo model.
    pub model: ServoModel,
    /// Proportional gain, N·m/rad (position actuator `kp`; flat model).
    pub kp: Option<f64>,
    /// Derivative gain, N·m·s/rad (position actuator `kv`; flat model).
    pub kv: Option<f64>,
    /// Symmetric torque limit, N·m (actuator `forcerange`; the xm430 model: a cap on its
    /// current-limit torque).
    pub torque_limit: Option<f64>,
    /// Maximum setpoint speed, rad/s (the servo's profile velocity); `None` = unlimited.
    pub velocity_limit: Option<f64>,
    /// Bus latency in control ticks: targets written before tick k act from tick k + latency.
    pub latency_ticks: usize,
    /// Joint viscous damping, N·m·s/rad (MJCF `damping`, on top of the actuator's `kv`).
    pub damping: Option<f64>,
    /// Reflected rotor inertia, kg·m² (MJCF `armature`).
    pub armature: Option<f64>,
    /// Dry (Coulomb) friction, N·m (MJCF `frictionloss`).
    pub friction_loss: Option<f64>,
}

impl Default for ServoConfig {
    fn default() -> Self {
        Self {
            model: ServoModel::Flat,
            kp: None,
            kv: None,
            torque_limit: None,
            velocity_limit: None,
            latency_ticks: 1,
            damping: None,
            armature: None,
            friction_loss: None,
        }
    }
}

/// One bus joint and where it lives in the MJCF model.
#[derive(Debug, Clone, PartialEq)]
pub struct JointConfig {
    /// Name on the bus (the project's joint name).
    pub name: String,
    /// MJCF hinge joint name (without scene prefix).
    pub mjcf_joint: String,
    /// MJCF position actuator name (without scene prefix).
    pub actuator: String,
    /// +1 or -1: `q_mjcf = offset + sign * q_bus` (radians).
    pub sign: f64,
    /// Zero offset, radians in the MJCF joint frame.
    pub offset: f64,
    /// Standing-pose target, radians in the bus frame.
    pub stand: f64,
    /// This servo's `Position P Gain` register (Dynamixel units; the xm430 model only) where it
    /// differs from `servo.position_p_gain`, for studies of per-joint gains in sim (the shipped
    /// configs set none: the OP3's servos all run 800). `None`: the `[servo]` table's.
    pub position_p_gain: Option<f64>,
}

/// A robot: its MJCF model and the joint-name map.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotConfig {
    /// The config file this came from (for error messages).
    pub path: PathBuf,
    /// Human-readable name.
    pub name: String,
    /// The MJCF file (robot or scene); resolved, absolute.
    pub mjcf: PathBuf,
    /// The robot's root body (carries the free joint).
    pub root_body: String,
    /// IMU source.
    pub imu: ImuSource,
    /// Bodies whose contacts count as the left foot.
    pub left_foot: Vec<String>,
    /// Bodies whose contacts count as the right foot.
    pub right_foot: Vec<String>,
    /// Servo parameters.
    pub servo: ServoConfig,
    /// Bus joints in bus index order.
    pub joints: Vec<JointConfig>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RobotFile {
    name: Option<String>,
    mjcf: String,
    root_body: String,
    imu: ImuFile,
    feet: FeetFile,
    #[serde(default)]
    servo: ServoFile,
    joint: Vec<JointFile>,
}

/// A servo file: one `[servo]` table.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ServoOnlyFile {
    servo: ServoFile,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ImuFile {
    site: Option<String>,
    quat_sensor: Option<String>,
    gyro_sensor: Option<String>,
    accel_sensor: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FeetFile {
    left: Vec<String>,
    right: Vec<String>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct ServoFile {
    model: Option<String>,
    kp: Option<f64>,
    kv: Option<f64>,
    torque_limit: Option<f64>,
    velocity_limit: Option<f64>,
    latency_ticks: Option<usize>,
    damping: Option<f64>,
    armature: Option<f64>,
    friction_loss: Option<f64>,
    supply_voltage: Option<f64>,
    rated_voltage: Option<f64>,
    stall_torque: Option<f64>,
    no_load_speed: Option<f64>,
    position_p_gain: Option<f64>,
    current_limit_torque: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JointFile {
    name: String,
    mjcf: Option<String>,
    actuator: Option<String>,
    sign: Option<f64>,
    offset: Option<f64>,
    stand: Option<f64>,
    position_p_gain: Option<f64>,
}

/// TOML `text` of the file `path` as `T`: out-of-range integers and TOML errors name the file
/// (and the key).
fn parse_toml<T: serde::de::DeserializeOwned>(text: &str, path: &Path) -> Result<T> {
    if let Some((key, reason)) = firmware_bridge::toml_bounds::first_out_of_range(text) {
        return Err(field(path, key, reason));
    }
    toml::from_str(text).map_err(|source| SimError::Toml { path: path.to_path_buf(), source })
}

fn read(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|source| SimError::Io { path: path.to_path_buf(), source })
}

fn resolve(base_file: &Path, rel: &str) -> PathBuf {
    let p = Path::new(rel);
    let joined = if p.is_absolute() { p.to_path_buf() } else { base_file.parent().unwrap_or(Path::new(".")).join(p) };
    std::fs::canonicalize(&joined).unwrap_or(joined)
}

fn field(path: &Path, field: impl Into<String>, reason: impl Into<String>) -> SimError {
    SimError::Field { path: path.to_path_buf(), field: field.into(), reason: reason.into() }
}

fn positive(path: &Path, name: &str, v: Option<f64>) -> Result<Option<f64>> {
    match v {
        Some(x) if !(x.is_finite() && x > 0.0) => {
            Err(field(path, name, format!("must be a positive finite number, got {x}")))
        }
        _ => Ok(v),
    }
}

fn non_negative(path: &Path, name: &str, v: Option<f64>) -> Result<Option<f64>> {
    match v {
        Some(x) if !(x.is_finite() && x >= 0.0) => Err(field(path, name, format!("must be >= 0, got {x}"))),
        _ => Ok(v),
    }
}

/// The `[servo]` table of the robot config `path`, checked.
fn servo_config(path: &Path, f: &ServoFile) -> Result<ServoConfig> {
    let motor_keys = [
        ("supply_voltage", f.supply_voltage),
        ("rated_voltage", f.rated_voltage),
        ("stall_torque", f.stall_torque),
        ("no_load_speed", f.no_load_speed),
        ("position_p_gain", f.position_p_gain),
        ("current_limit_torque", f.current_limit_torque),
    ];
    let model = match f.model.as_deref().unwrap_or("flat") {
        "flat" => {
            if let Some((k, _)) = motor_keys.iter().find(|(_, v)| v.is_some()) {
                return Err(field(path, format!("servo.{k}"), "is a key of `model = \"xm430\"`; this servo is `flat`"));
            }
            ServoModel::Flat
        }
        "xm430" => {
            for (k, v) in [("kp", f.kp), ("kv", f.kv)] {
                if v.is_some() {
                    return Err(field(
                        path,
                        format!("servo.{k}"),
                        "is a key of `model = \"flat\"`; the xm430 model derives it from the motor (see `position_p_gain`, `stall_torque`, `no_load_speed`)",
                    ));
                }
            }
            for (k, v) in motor_keys {
                positive(path, &format!("servo.{k}"), v)?;
            }
            let d = MotorParams::xm430_w350();
            let m = MotorParams {
                supply_voltage: f.supply_voltage.unwrap_or(d.supply_voltage),
                rated_voltage: f.rated_voltage.unwrap_or(d.rated_voltage),
                stall_torque: f.stall_torque.unwrap_or(d.stall_torque),
                no_load_speed: f.no_load_speed.unwrap_or(d.no_load_speed),
                position_p_gain: f.position_p_gain.unwrap_or(d.position_p_gain),
                torque_limit: f.current_limit_torque,
            };
            ServoModel::Xm430(m)
        }
        other => return Err(field(path, "servo.model", format!("expected \"flat\" or \"xm430\", found \"{other}\""))),
    };
    let damping = non_negative(path, "servo.damping", f.damping)?;
    let latency_ticks = f.latency_ticks.unwrap_or(1);
    if latency_ticks > 64 {
        return Err(field(path, "servo.latency_ticks", "must be at most 64"));
    }
    Ok(ServoConfig {
        model,
        kp: positive(path, "servo.kp", f.kp)?,
        kv: non_negative(path, "servo.kv", f.kv)?,
        torque_limit: positive(path, "servo.torque_limit", f.torque_limit)?,
        velocity_limit: positive(path, "servo.velocity_limit", f.velocity_limit)?,
        latency_ticks,
        damping: match model {
            ServoModel::Xm430(_) => Some(damping.unwrap_or(0.0)),
            ServoModel::Flat => damping,
        },
        armature: non_negative(path, "servo.armature", f.armature)?,
        friction_loss: non_negative(path, "servo.friction_loss", f.friction_loss)?,
    })
}

impl ServoConfig {
    /// Loads a servo file: a TOML file with one `[servo]` table, the keys of a robot config's
    /// (see [`crate::servo`]), checked as there; errors name `path` and the key.
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = read(path)?;
        Self::parse(&text, path)
    }

    /// Parses servo-file TOML `text` as if read from `path`.
    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let f: ServoOnlyFile = parse_toml(text, path)?;
        servo_config(path, &f.servo)
    }
}

impl RobotConfig {
    /// This robot with `servo` (from the servo file `servo_path`) in place of its own `[servo]`
    /// table. A flat servo is refused where a joint sets `position_p_gain` (an xm430 key).
    pub fn with_servo(mut self, servo: ServoConfig, servo_path: &Path) -> Result<Self> {
        if servo.model == ServoModel::Flat {
            if let Some(j) = self.joints.iter().find(|j| j.position_p_gain.is_some()) {
                return Err(field(
                    servo_path,
                    "servo.model",
                    format!(
                        "is \"flat\", but joint '{}' of {} sets `position_p_gain`, a key of `model = \"xm430\"`",
                        j.name,
                        self.path.display()
                    ),
                ));
            }
        }
        self.servo = servo;
        Ok(self)
    }

    /// Loads a robot config from a TOML file. The MJCF path is resolved relative to the file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = read(path)?;
        Self::parse(&text, path)
    }

    /// Parses robot-config TOML `text` as if read from `path` (relative paths resolve from it).
    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let f: RobotFile = parse_toml(text, path)?;
        let mjcf = resolve(path, &f.mjcf);
        if !mjcf.is_file() {
            return Err(field(path, "mjcf", format!("MJCF file {} does not exist", mjcf.display())));
        }
        let imu = match (f.imu.site, f.imu.quat_sensor, f.imu.gyro_sensor, f.imu.accel_sensor) {
            (Some(site), None, None, None) => ImuSource::Site(site),
            (None, Some(quat), Some(gyro), Some(accel)) => ImuSource::Sensors { quat, gyro, accel },
            _ => {
                return Err(field(
                    path,
                    "imu",
                    "give either `site` alone, or all of `quat_sensor`, `gyro_sensor`, `accel_sensor`",
                ))
            }
        };
        if f.feet.left.is_empty() || f.feet.right.is_empty() {
            return Err(field(path, "feet", "`left` and `right` must each name at least one body"));
        }
        let servo = servo_config(path, &f.servo)?;
        if f.joint.is_empty() {
            return Err(field(path, "joint", "at least one [[joint]] is needed"));
        }
        let mut joints = Vec::with_capacity(f.joint.len());
        for (i, j) in f.joint.into_iter().enumerate() {
            if joints.iter().any(|k: &JointConfig| k.name == j.name) {
                return Err(field(path, format!("joint[{i}].name"), format!("duplicate joint '{}'", j.name)));
            }
            let sign = j.sign.unwrap_or(1.0);
            if sign != 1.0 && sign != -1.0 {
                return Err(field(path, format!("joint[{i}].sign"), format!("must be 1 or -1, got {sign}")));
            }
            let offset = j.offset.unwrap_or(0.0);
            let stand = j.stand.unwrap_or(0.0);
            for (n, v) in [("offset", offset), ("stand", stand)] {
                if !v.is_finite() {
                    return Err(field(path, format!("joint[{i}].{n}"), "must be finite"));
                }
            }
            let mjcf_joint = j.mjcf.unwrap_or_else(|| j.name.clone());
            let actuator = j.actuator.unwrap_or_else(|| format!("{mjcf_joint}_act"));
            let key = format!("joint[{i}].position_p_gain");
            let position_p_gain = positive(path, &key, j.position_p_gain)?;
            if position_p_gain.is_some() && servo.model == ServoModel::Flat {
                return Err(field(path, key, "is a key of `model = \"xm430\"`; this servo is `flat`"));
            }
            joints.push(JointConfig { name: j.name, mjcf_joint, actuator, sign, offset, stand, position_p_gain });
        }
        Ok(Self {
            path: path.to_path_buf(),
            name: f
                .name
                .unwrap_or_else(|| path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()),
            mjcf,
            root_body: f.root_body,
            imu,
            left_foot: f.feet.left,
            right_foot: f.feet.right,
            servo,
            joints,
        })
    }

    /// Standing pose in bus order, radians (bus frame).
    pub fn stand_pose(&self) -> Vec<f64> {
        self.joints.iter().map(|j| j.stand).collect()
    }
}

/// MuJoCo integrator for the scene (those that support split `mj_step1`/`mj_step2` stepping).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Integrator {
    /// Semi-implicit Euler.
    Euler,
    /// Implicit in velocity.
    Implicit,
    /// Implicit in velocity, without the Coriolis terms (MuJoCo's recommended default).
    Implicitfast,
}

impl Integrator {
    /// The MJCF attribute value.
    pub fn mjcf_name(self) -> &'static str {
        match self {
            Integrator::Euler => "Euler",
            Integrator::Implicit => "implicit",
            Integrator::Implicitfast => "implicitfast",
        }
    }
}

/// Where one robot stands in the world (world frame, Z up). The height is chosen automatically
/// so that the lowest collision geom touches the floor at z = 0.
#[derive(Debug, Clone, PartialEq)]
pub struct Placement {
    /// The robot.
    pub robot: RobotConfig,
    /// X position of the root body, metres.
    pub x: f64,
    /// Y position of the root body, metres.
    pub y: f64,
    /// Heading about world Z, radians.
    pub yaw: f64,
    /// The robot's `task` table, as written (the controller parses it); `None`: no task.
    pub task: Option<toml::Value>,
}

/// The shape of a static obstacle (metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ObstacleShape {
    /// An upright cylinder standing on the floor.
    Cylinder {
        /// Radius, m.
        radius: f64,
        /// Height, m.
        height: f64,
    },
    /// A box standing on the floor, `size` = full edge lengths along its own x, y, z, m.
    Box {
        /// Edge lengths, m.
        size: [f64; 3],
    },
}

/// A static obstacle on the floor: built into the scene as a collision geom of the world body
/// (it collides with the robots, like the floor). World frame, metres and radians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObstacleConfig {
    /// Shape and size.
    pub shape: ObstacleShape,
    /// Centre X, m.
    pub x: f64,
    /// Centre Y, m.
    pub y: f64,
    /// Rotation about world Z, rad.
    pub yaw: f64,
}

impl ObstacleConfig {
    /// Radius of the circle on the floor that holds the obstacle's footprint, m (a cylinder's
    /// radius, a box's half diagonal in the floor plane).
    pub fn footprint_radius(&self) -> f64 {
        match self.shape {
            ObstacleShape::Cylinder { radius, .. } => radius,
            ObstacleShape::Box { size } => 0.5 * size[0].hypot(size[1]),
        }
    }

    /// Height, m.
    pub fn height(&self) -> f64 {
        match self.shape {
            ObstacleShape::Cylinder { height, .. } => height,
            ObstacleShape::Box { size } => size[2],
        }
    }
}

/// A scene: periods, integrator, robots, obstacles.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneConfig {
    /// Physics time step, seconds (default 0.002).
    pub physics_dt: f64,
    /// Control period (one bus cycle), seconds (default 0.008); an integer multiple of `physics_dt`.
    pub control_dt: f64,
    /// Integrator (default implicitfast).
    pub integrator: Integrator,
    /// The robots, index = robot index in the harness.
    pub robots: Vec<Placement>,
    /// Static obstacles (world-body collision geoms named `obstacle{k}`).
    pub obstacles: Vec<ObstacleConfig>,
    /// Robots collide with each other (robot `i`'s collision geoms get contact bit `2 + i mod 30`,
    /// see [`crate::contacts`]); false (the default): robots pass through each other and only
    /// touch the floor and the obstacles.
    pub robot_collisions: bool,
    /// The `[scene]` table as written (what the scene is and measures; the controller parses
    /// it); `None`: the file has none.
    pub scene: Option<toml::Value>,
    /// The file this scene was loaded from (`None`: built in code).
    pub path: Option<PathBuf>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    physics_dt: Option<f64>,
    control_dt: Option<f64>,
    integrator: Option<Integrator>,
    #[serde(default)]
    robot: Vec<PlacementFile>,
    grid: Option<GridFile>,
    #[serde(default)]
    obstacle: Vec<ObstacleFile>,
    robot_collisions: Option<bool>,
    scene: Option<toml::Value>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ObstacleFile {
    shape: String,
    radius: Option<f64>,
    height: Option<f64>,
    // A Vec, not [f64; 3]: serde would take the first three of a longer array silently.
    size: Option<Vec<f64>>,
    x: f64,
    y: f64,
    #[serde(default)]
    yaw: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PlacementFile {
    config: String,
    servo: Option<String>,
    #[serde(default)]
    x: f64,
    #[serde(default)]
    y: f64,
    #[serde(default)]
    yaw: f64,
    task: Option<toml::Value>,
}

/// Most robots a scene's `[grid]` places.
pub const MAX_GRID_ROBOTS: usize = 64;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct GridFile {
    config: String,
    servo: Option<String>,
    count: usize,
    spacing: f64,
}

/// The robot config `config` placed by entry `entry` (`robot[i]`, `grid`) of the scene file
/// `scene`, with the servo file `servo` in place of its `[servo]` table if given (both paths
/// relative to the scene file).
fn placed_robot(scene: &Path, entry: &str, config: &str, servo: Option<&str>) -> Result<RobotConfig> {
    let robot = RobotConfig::load(resolve(scene, config))
        .map_err(|e| field(scene, format!("{entry}.config"), e.to_string()))?;
    let Some(servo) = servo else { return Ok(robot) };
    let servo_path = resolve(scene, servo);
    ServoConfig::load(&servo_path)
        .and_then(|s| robot.with_servo(s, &servo_path))
        .map_err(|e| field(scene, format!("{entry}.servo"), e.to_string()))
}

/// Checks and converts `[[obstacle]]` entry `k` of the scene file `path`.
fn obstacle(path: &Path, k: usize, o: &ObstacleFile) -> Result<ObstacleConfig> {
    let key = |n: &str| format!("obstacle[{k}].{n}");
    let size_ok = |v: f64| v.is_finite() && v > 0.0;
    for (n, v) in [("x", o.x), ("y", o.y), ("yaw", o.yaw)] {
        if !v.is_finite() {
            return Err(field(path, key(n), "must be finite"));
        }
    }
    let shape = match o.shape.as_str() {
        "cylinder" => {
            if o.size.is_some() {
                return Err(field(path, key("size"), "a cylinder has `radius` and `height`, not `size`"));
            }
            let radius = o.radius.ok_or_else(|| field(path, key("radius"), "a cylinder needs `radius` (m)"))?;
            let height = o.height.ok_or_else(|| field(path, key("height"), "a cylinder needs `height` (m)"))?;
            for (n, v) in [("radius", radius), ("height", height)] {
                if !size_ok(v) {
                    return Err(field(path, key(n), format!("expected metres > 0, found {v}")));
                }
            }
            ObstacleShape::Cylinder { radius, height }
        }
        "box" => {
            for (n, v) in [("radius", o.radius), ("height", o.height)] {
                if v.is_some() {
                    return Err(field(path, key(n), "a box has `size = [sx, sy, sz]`, not `radius` or `height`"));
                }
            }
            let size =
                o.size.as_deref().ok_or_else(|| field(path, key("size"), "a box needs `size = [sx, sy, sz]` (m)"))?;
            let Ok(size) = <[f64; 3]>::try_from(size) else {
                return Err(field(
                    path,
                    key("size"),
                    format!("expected 3 edge lengths [sx, sy, sz], found {}", size.len()),
                ));
            };
            if let Some(v) = size.iter().find(|v| !size_ok(**v)) {
                return Err(field(path, key("size"), format!("expected edge lengths in metres > 0, found {v}")));
            }
            ObstacleShape::Box { size }
        }
        other => return Err(field(path, key("shape"), format!("expected \"cylinder\" or \"box\", found \"{other}\""))),
    };
    Ok(ObstacleConfig { shape, x: o.x, y: o.y, yaw: o.yaw })
}

/// Default physics step, seconds.
pub const DEFAULT_PHYSICS_DT: f64 = 0.002;
/// Default control period, seconds.
pub const DEFAULT_CONTROL_DT: f64 = 0.008;

impl SceneConfig {
    /// This scene with the servo file `path` (one `[servo]` table, see [`ServoConfig::load`]) in
    /// place of every robot's servo model, e.g. `config/robots/servo-xm430.toml`, the realistic
    /// XM430 model, on any scene. Errors name the servo file and the key.
    pub fn with_servo_file(mut self, path: &Path) -> Result<Self> {
        let servo = ServoConfig::load(path)?;
        for p in &mut self.robots {
            p.robot = p.robot.clone().with_servo(servo.clone(), path)?;
        }
        Ok(self)
    }

    /// One robot at the origin, default periods (2 ms physics, 8 ms control).
    pub fn single(robot: RobotConfig) -> Self {
        Self::grid(robot, 1, 1.0)
    }

    /// `count` copies of `robot` on a square grid with `spacing` metres between neighbours.
    pub fn grid(robot: RobotConfig, count: usize, spacing: f64) -> Self {
        let side = (count as f64).sqrt().ceil().max(1.0) as usize;
        let robots = (0..count)
            .map(|i| Placement {
                robot: robot.clone(),
                x: (i % side) as f64 * spacing,
                y: (i / side) as f64 * spacing,
                yaw: 0.0,
                task: None,
            })
            .collect();
        Self {
            physics_dt: DEFAULT_PHYSICS_DT,
            control_dt: DEFAULT_CONTROL_DT,
            integrator: Integrator::Implicitfast,
            robots,
            obstacles: Vec::new(),
            robot_collisions: false,
            scene: None,
            path: None,
        }
    }

    /// Loads a scene config; robot config paths resolve relative to the scene file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = read(path)?;
        let f: SceneFile = parse_toml(&text, path)?;
        let mut robots = Vec::new();
        for (i, p) in f.robot.into_iter().enumerate() {
            let robot = placed_robot(path, &format!("robot[{i}]"), &p.config, p.servo.as_deref())?;
            for (n, v) in [("x", p.x), ("y", p.y), ("yaw", p.yaw)] {
                if !v.is_finite() {
                    return Err(field(path, format!("robot[{i}].{n}"), "must be finite"));
                }
            }
            if let Some(t) = &p.task {
                if !t.is_table() {
                    return Err(field(
                        path,
                        format!("robot[{i}].task"),
                        "expected a table, e.g. `task = { goals = [[4.0, 0.0]] }`",
                    ));
                }
            }
            robots.push(Placement { robot, x: p.x, y: p.y, yaw: p.yaw, task: p.task });
        }
        let mut obstacles = Vec::with_capacity(f.obstacle.len());
        for (k, o) in f.obstacle.iter().enumerate() {
            obstacles.push(obstacle(path, k, o)?);
        }
        if let Some(s) = &f.scene {
            if !s.is_table() {
                return Err(field(path, "scene", "expected a table `[scene]`"));
            }
        }
        if let Some(g) = &f.grid {
            if !(g.spacing.is_finite() && g.spacing > 0.0) {
                return Err(field(path, "grid.spacing", "must be a positive number of metres"));
            }
            if !(1..=MAX_GRID_ROBOTS).contains(&g.count) {
                return Err(field(
                    path,
                    "grid.count",
                    format!("expected 1..={MAX_GRID_ROBOTS} robots, found {}", g.count),
                ));
            }
            let robot = placed_robot(path, "grid", &g.config, g.servo.as_deref())?;
            robots.extend(Self::grid(robot, g.count, g.spacing).robots);
        }
        if robots.is_empty() {
            return Err(field(path, "robot", "the scene places no robot (add [[robot]] or [grid])"));
        }
        let cfg = Self {
            physics_dt: f.physics_dt.unwrap_or(DEFAULT_PHYSICS_DT),
            control_dt: f.control_dt.unwrap_or(DEFAULT_CONTROL_DT),
            integrator: f.integrator.unwrap_or(Integrator::Implicitfast),
            robots,
            obstacles,
            robot_collisions: f.robot_collisions.unwrap_or(false),
            scene: f.scene,
            path: Some(path.to_path_buf()),
        };
        cfg.substeps().map_err(|e| field(path, "control_dt", e.to_string()))?;
        Ok(cfg)
    }

    /// Physics steps per control tick: `control_dt / physics_dt`, which must be a whole number ≥ 1.
    pub fn substeps(&self) -> Result<usize> {
        let (p, c) = (self.physics_dt, self.control_dt);
        if !(p.is_finite() && p > 0.0 && c.is_finite() && c > 0.0) {
            return Err(SimError::Rates(format!("physics_dt ({p} s) and control_dt ({c} s) must be positive")));
        }
        let n = (c / p).round();
        if n < 1.0 || ((n * p) - c).abs() > 1e-9 * c.max(1e-3) {
            return Err(SimError::Rates(format!(
                "control_dt ({c} s) must be a whole multiple (>= 1) of physics_dt ({p} s)"
            )));
        }
        Ok(n as usize)
    }
}
