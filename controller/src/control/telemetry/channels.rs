//! The MCAP / Foxglove channels: one topic set per robot (`/robot<r>/<name>`), each message a
//! JSON object described by a JSON Schema, so Foxglove and PlotJuggler show named, typed fields.
//! Every message carries `tick` and `t` (s). Units: rad, rad/s, m, m/s, m/s², N, N·m or A, °C, V.
//! Quaternions are `{x, y, z, w}` and rotate the body frame into the world frame. A value the
//! plant does not have is `null` (NaN numbers too).
//!
//! | topic | fields |
//! |---|---|
//! | `joints` | `name[]`, `target[]` (rad), `position[]` (rad), `velocity[]` (rad/s), `effort[]` (N·m, or A where `effort_is_current[]`), `temperature_c[]`, `hardware_error[]`, `age_s[]` |
//! | `imu` | `orientation` (world frame), `gyro` (rad/s, IMU frame), `accel` (specific force, m/s², IMU frame) |
//! | `contacts` | `left`, `right`: `in_contact`, `points`, `force` (N, world frame) |
//! | `oscillators` | `y[]`, `v[]` (the units' van der Pol states) |
//! | `styles` | `name[]`, `weight[]` (morph weights β) |
//! | `command` | `vx` (m/s), `vy` (m/s, + = left), `wz` (rad/s, + = left), `heading_goal_rad` |
//! | `base_pose` | `position` (m), `orientation`, `linear_velocity` (m/s), `angular_velocity` (rad/s), world frame (simulation only) |
//! | `board` | `gyro`, `accel` (torso frame), `buttons`, `voltage_v`, `age_s` (hardware with a sensor board) |
//! | `loop` | `mode`, `period_s`, `work_s`, `late_s` (the previous tick), `overruns`, `dropped_frames`, `hardware_error_any` |

use serde::ser::{Serialize, SerializeSeq, Serializer};
use serde_json::json;

use super::frame::Frame;

/// The channel names under `/robot<r>/`, in the order [`encode`] writes them.
pub const CHANNELS: [&str; 9] =
    ["joints", "imu", "contacts", "oscillators", "styles", "command", "base_pose", "board", "loop"];

/// The topic of channel `name` of robot `robot`.
pub fn topic(robot: usize, name: &str) -> String {
    format!("/robot{robot}/{name}")
}

/// A slice serialized as the sequence of `f(item)`.
struct Col<'a, T, F>(&'a [T], F);

/// [`Col`] with its closure's types inferred.
fn col<T, V: Serialize, F: Fn(&T) -> V>(items: &[T], f: F) -> Col<'_, T, F> {
    Col(items, f)
}

impl<T, V: Serialize, F: Fn(&T) -> V> Serialize for Col<'_, T, F> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut q = s.serialize_seq(Some(self.0.len()))?;
        for x in self.0 {
            q.serialize_element(&(self.1)(x))?;
        }
        q.end()
    }
}

#[derive(serde::Serialize)]
struct Vec3 {
    x: f64,
    y: f64,
    z: f64,
}

fn v3(a: [f64; 3]) -> Vec3 {
    Vec3 { x: a[0], y: a[1], z: a[2] }
}

#[derive(serde::Serialize)]
struct Quat {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

/// `[w, x, y, z]` as `{x, y, z, w}`.
fn quat(q: [f64; 4]) -> Quat {
    Quat { x: q[1], y: q[2], z: q[3], w: q[0] }
}

/// Writes channel `c`'s message (index into [`CHANNELS`]) for frame `f` into `out` (cleared
/// first); false if the frame has nothing for it (no IMU, no contacts, ...). `joints` and
/// `styles` are the run's names; `dropped` the frames dropped so far.
pub fn encode(
    c: usize,
    f: &Frame,
    joints: &[String],
    styles: &[String],
    dropped: u64,
    out: &mut Vec<u8>,
) -> serde_json::Result<bool> {
    out.clear();
    let (tick, t) = (f.tick, f.t);
    let js = &f.joints[..f.n_joints];
    let w = &mut *out;
    match CHANNELS[c] {
        "joints" => serde_json::to_writer(
            w,
            &json!({
                "tick": tick, "t": t,
                "name": &joints[..f.n_joints.min(joints.len())],
                "target": &f.targets[..f.n_joints],
                "position": col(js, |s| s.position),
                "velocity": col(js, |s| s.velocity),
                "effort": col(js, |s| s.effort),
                "effort_is_current": col(js, |s| s.effort_is_current),
                "temperature_c": col(js, |s| s.temperature_c),
                "hardware_error": col(js, |s| s.hardware_error),
                "age_s": col(js, |s| s.age_s),
            }),
        )?,
        "imu" => {
            let Some(i) = f.imu else { return Ok(false) };
            serde_json::to_writer(
                w,
                &json!({"tick": tick, "t": t, "orientation": quat(i.quat), "gyro": v3(i.gyro), "accel": v3(i.accel)}),
            )?
        }
        "contacts" => {
            let Some(c) = f.contacts else { return Ok(false) };
            let foot = |x: &firmware_bridge::sensors::FootContact| json!({"in_contact": x.in_contact, "points": x.points, "force": v3(x.force)});
            serde_json::to_writer(w, &json!({"tick": tick, "t": t, "left": foot(&c.left), "right": foot(&c.right)}))?
        }
        "oscillators" => {
            let o = &f.osc[..f.n_units];
            serde_json::to_writer(w, &json!({"tick": tick, "t": t, "y": col(o, |p| p.0), "v": col(o, |p| p.1)}))?
        }
        "styles" => serde_json::to_writer(
            w,
            &json!({"tick": tick, "t": t, "name": &styles[..f.n_styles.min(styles.len())], "weight": &f.styles[..f.n_styles]}),
        )?,
        "command" => serde_json::to_writer(
            w,
            &json!({"tick": tick, "t": t, "vx": f.command.map(|c| c[0]), "vy": f.command.map(|c| c[1]),
                    "wz": f.command.map(|c| c[2]), "heading_goal_rad": f.heading_goal_rad}),
        )?,
        "base_pose" => {
            let Some(b) = f.base else { return Ok(false) };
            serde_json::to_writer(
                w,
                &json!({"tick": tick, "t": t, "position": v3(b.position), "orientation": quat(b.quat),
                        "linear_velocity": v3(b.linear_velocity), "angular_velocity": v3(b.angular_velocity)}),
            )?
        }
        "board" => {
            let Some(b) = f.board else { return Ok(false) };
            let k = b.buttons;
            serde_json::to_writer(
                w,
                &json!({"tick": tick, "t": t, "gyro": v3(b.gyro), "accel": v3(b.accel),
                        "buttons": {"mode": k.mode, "start": k.start, "user": k.user, "reset": k.reset},
                        "voltage_v": b.voltage_v, "age_s": b.age_s}),
            )?
        }
        _ => {
            let tm = f.timing;
            serde_json::to_writer(
                w,
                &json!({"tick": tick, "t": t, "mode": f.mode, "period_s": tm.period_s, "work_s": tm.work_s,
                        "late_s": tm.late_s, "overruns": tm.overruns, "dropped_frames": dropped,
                        "hardware_error_any": js.iter().any(|s| s.hardware_error != 0)}),
            )?
        }
    }
    Ok(true)
}

/// A JSON Schema number (or `null` where the plant may not have the value).
fn num(desc: &str) -> serde_json::Value {
    json!({"type": ["number", "null"], "description": desc})
}

fn arr(item: serde_json::Value, desc: &str) -> serde_json::Value {
    json!({"type": "array", "items": item, "description": desc})
}

fn vec3(desc: &str) -> serde_json::Value {
    json!({"type": "object", "description": desc,
           "properties": {"x": num("x"), "y": num("y"), "z": num("z")}})
}

fn quat_schema(desc: &str) -> serde_json::Value {
    json!({"type": "object", "description": desc,
           "properties": {"x": num("x"), "y": num("y"), "z": num("z"), "w": num("w")}})
}

/// The JSON Schema of channel `name` (one of [`CHANNELS`]).
pub fn schema(name: &str) -> serde_json::Value {
    let mut p = serde_json::Map::new();
    p.insert("tick".into(), json!({"type": "integer", "description": "control tick index"}));
    p.insert("t".into(), num("loop time, s (simulated time in simulation)"));
    let mut add = |k: &str, v: serde_json::Value| {
        p.insert(k.into(), v);
    };
    match name {
        "joints" => {
            add("name", arr(json!({"type": "string"}), "joint names, bus order"));
            add("target", arr(num("rad"), "targets written, rad"));
            add("position", arr(num("rad"), "present position, rad"));
            add("velocity", arr(num("rad/s"), "present velocity, rad/s"));
            add("effort", arr(num("N·m or A"), "effort: N·m, or the motor current in A where effort_is_current"));
            add("effort_is_current", arr(json!({"type": "boolean"}), "true where effort is a current, A"));
            add("temperature_c", arr(num("°C"), "servo temperature, °C"));
            add("hardware_error", arr(json!({"type": "integer"}), "the servo's hardware-error bits"));
            add("age_s", arr(num("s"), "age of the reading, s"));
        }
        "imu" => {
            add("orientation", quat_schema("IMU orientation, world frame"));
            add("gyro", vec3("angular velocity, rad/s, IMU frame"));
            add("accel", vec3("specific force, m/s², IMU frame"));
        }
        "contacts" => {
            let foot = json!({"type": "object", "properties": {
                "in_contact": {"type": "boolean"}, "points": {"type": "integer"},
                "force": vec3("contact force, N, world frame")}});
            add("left", foot.clone());
            add("right", foot);
        }
        "oscillators" => {
            add("y", arr(num("state y"), "van der Pol states y per unit"));
            add("v", arr(num("state ẏ, 1/s"), "van der Pol states ẏ per unit"));
        }
        "styles" => {
            add("name", arr(json!({"type": "string"}), "style names"));
            add("weight", arr(num("weight"), "morph weights β"));
        }
        "command" => {
            add("vx", num("commanded forward speed, m/s"));
            add("vy", num("commanded sideways speed, m/s, + = left"));
            add("wz", num("commanded turn rate, rad/s, + = left"));
            add("heading_goal_rad", num("heading goal, rad from the start heading, + = left"));
        }
        "base_pose" => {
            add("position", vec3("root body position, m, world frame"));
            add("orientation", quat_schema("root body orientation, world frame"));
            add("linear_velocity", vec3("m/s, world frame"));
            add("angular_velocity", vec3("rad/s, world frame"));
        }
        "board" => {
            add("gyro", vec3("angular velocity, rad/s, torso frame"));
            add("accel", vec3("specific force, m/s², torso frame"));
            add(
                "buttons",
                json!({"type": "object", "properties": {"mode": {"type": "boolean"}, "start": {"type": "boolean"},
                       "user": {"type": "boolean"}, "reset": {"type": "boolean"}}}),
            );
            add("voltage_v", num("supply voltage, V"));
            add("age_s", num("age of the reading, s"));
        }
        _ => {
            add("mode", json!({"type": "string", "description": "safety mode or hardware phase"}));
            add("period_s", num("previous tick's wake-up to wake-up, s"));
            add("work_s", num("previous tick's work, s"));
            add("late_s", num("previous tick's wake-up after its deadline, s"));
            add("overruns", json!({"type": "integer", "description": "ticks over their deadline so far"}));
            add("dropped_frames", json!({"type": "integer", "description": "telemetry frames dropped so far"}));
            add("hardware_error_any", json!({"type": "boolean", "description": "a servo reports a hardware error"}));
        }
    }
    json!({"title": format!("synergait.{name}"), "type": "object", "properties": p})
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_command_channel_carries_all_three_parts_with_units() {
        let f = Frame { command: Some([0.1, -0.02, 0.3]), heading_goal_rad: None, ..Frame::default() };
        let c = CHANNELS.iter().position(|&n| n == "command").unwrap();
        let mut out = Vec::new();
        assert!(encode(c, &f, &[], &[], 0, &mut out).unwrap());
        let v: serde_json::Value = serde_json::from_slice(&out).unwrap();
        assert_eq!((v["vx"].as_f64(), v["vy"].as_f64(), v["wz"].as_f64()), (Some(0.1), Some(-0.02), Some(0.3)));
        // No command: the parts are null.
        let none = Frame::default();
        assert!(encode(c, &none, &[], &[], 0, &mut out).unwrap());
        let v: serde_json::Value = serde_json::from_slice(&out).unwrap();
        assert!(v["vy"].is_null(), "{v}");
        let schema = schema("command");
        let vy = schema["properties"]["vy"]["description"].as_str().unwrap();
        assert!(vy.contains("m/s") && vy.contains("sideways"), "{vy}");
    }
}
