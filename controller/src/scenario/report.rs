//! The outcome of a scenario run: the loop's [`RunSummary`], the bus health (hardware), and
//! what the run's outputs produced. Serialises (serde) to the `--json` summary: robot 0's walk
//! keys at the top level, every robot in `robots`, loop timing in `loop`, `imu` (`sim`,
//! `opencr` or `none`); NaN is `null`. A hardware run has `run_time_s` instead of `duration_s`,
//! no ground-truth keys (odometry, height) and no tilt without an IMU, and adds `sequence`
//! (the start and stop phases) and `joints` (per-joint limiter counts and first step). Every run
//! has `loop.fault_tick` and `loop.safe_state_tick` (`null`: none) and `cpg` (the oscillator
//! resets and held outputs, see [`crate::control::summary::CpgCounters`]).

use serde::ser::Serialize;

use crate::control::{HardwareSummary, RobotSummary, RunSummary, StopReason};

/// What a scenario run did.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    /// The control loop's summary.
    pub summary: RunSummary,
    /// Counters of the servo bus (hardware runs).
    pub bus: Option<firmware_bridge::BusHealth>,
    /// Lines about the run's outputs (e.g. where the recorded frames are).
    pub notes: Vec<String>,
    /// What a bystander thread saw of the machine during a paced run (see
    /// [`crate::control::stall_watch`]); `None` where none watched.
    pub machine: Option<crate::control::stall_watch::MachineStalls>,
    /// MuJoCo warnings raised while the world was built and stepped (each printed on stderr as
    /// it came); 0 on hardware.
    pub mujoco_warnings: u64,
    /// Robot 0's servo saturation in simulation (`servo_saturation` in `--json`: the servo
    /// model and, per joint group, the share of control ticks in which a servo of the group was
    /// saturated, averaged over the group's joints; see `synergait_sim::servo`); `None` on
    /// hardware.
    pub servo_saturation: Option<serde_json::Value>,
    /// Robot 0's sole clearance in simulation (`sole_clearance` in `--json`: the smallest
    /// distance between its two feet, m, and the share of control ticks in which they touched;
    /// see `synergait_sim::soles`); `None` on hardware.
    pub sole_clearance: Option<serde_json::Value>,
}

impl Report {
    /// The report of `summary` alone: no bus counters, notes, machine stalls, MuJoCo warnings or
    /// simulation figures.
    pub fn of(summary: RunSummary) -> Self {
        Self {
            summary,
            bus: None,
            notes: Vec::new(),
            machine: None,
            mujoco_warnings: 0,
            servo_saturation: None,
            sole_clearance: None,
        }
    }

    /// Why the run ended.
    pub fn stop(&self) -> &StopReason {
        &self.summary.stop
    }

    /// One robot's walk as JSON: the odometry keys (`distance_m`, `mean_speed_mps`,
    /// `lateral_drift_m`, `heading_change_deg`, …), `falls` (0 or 1: a fallen robot stops),
    /// `fall_time_s` (`null` if none), tilt, height, the limiter counts,
    /// `oscillators_diverged` (see [`Report::divergence_json`]) and
    /// `odometry_estimate` (the pose estimate from the robot's own sensors and its error against
    /// the ground truth: `end_error_m`, `end_error_pct_of_distance`, `max_error_m`,
    /// `heading_error_deg`, …).
    pub fn robot_json(r: &RobotSummary, dt_s: f64) -> serde_json::Value {
        let mut v = serde_json::to_value(r.odometry).unwrap_or_default();
        if let Some(m) = v.as_object_mut() {
            m.insert("path_speed_mps".into(), Self::path_speed(r).into());
            m.insert("falls".into(), u8::from(r.fall_tick.is_some()).into());
            m.insert("fall_time_s".into(), r.fall_tick.map(|k| k as f64 * dt_s).into());
            m.insert("max_tilt_rad".into(), r.max_tilt_rad.into());
            m.insert("final_height_m".into(), r.final_height_m.into());
            m.insert("clamped".into(), r.clamped.into());
            m.insert("rate_limited".into(), r.rate_limited.into());
            m.insert("phase_resets".into(), r.phase_resets.into());
            m.insert("stability_stops".into(), serde_json::to_value(r.stability_stops).unwrap_or_default());
            m.insert("lean_trim".into(), serde_json::to_value(r.lean_trim).unwrap_or_default());
            m.insert("sway_watch".into(), serde_json::to_value(r.sway_watch).unwrap_or_default());
            m.insert("push_recoveries".into(), r.push_recoveries.into());
            m.insert("goals_reached".into(), r.behaviour.goals_reached.into());
            m.insert("arrived_s".into(), r.behaviour.arrived_s.into());
            m.insert("commands_clamped".into(), r.behaviour.commands_clamped.into());
            m.insert("min_obstacle_clearance_m".into(), r.behaviour.min_obstacle_clearance_m.into());
            m.insert("min_robot_distance_m".into(), r.behaviour.min_robot_distance_m.into());
            m.insert("odometry_estimate".into(), Self::estimate_json(r));
            m.insert("oscillators_diverged".into(), Self::divergence_json(r, dt_s));
        }
        v
    }

    /// A robot's oscillators diverging while others ran on, as JSON: `tick`, `time_s` (control
    /// time, s) and `what` (the generator's finding); `null` if they did not.
    pub fn divergence_json(r: &RobotSummary, dt_s: f64) -> serde_json::Value {
        match r.diverged {
            None => serde_json::Value::Null,
            Some(d) => serde_json::json!({
                "tick": d.tick,
                "time_s": d.tick as f64 * dt_s,
                "what": d.fault.to_string(),
            }),
        }
    }

    /// The robot's pose estimate and its error as JSON (`null` if nothing was estimated, e.g.
    /// the twin's own ground-truth report).
    pub fn estimate_json(r: &RobotSummary) -> serde_json::Value {
        match r.estimate.samples {
            0 => serde_json::Value::Null,
            _ => serde_json::to_value(r.estimate).unwrap_or_default(),
        }
    }

    /// One robot on hardware as JSON: `falls`, `fall_time_s`, with an IMU `max_tilt_rad` and
    /// `final_tilt_rad`, the limiter counts and `odometry_estimate` (the estimated walk; its
    /// error fields `null`: there is no ground truth).
    pub fn hardware_robot_json(r: &RobotSummary, s: &RunSummary) -> serde_json::Value {
        let mut m = serde_json::Map::new();
        m.insert("falls".into(), u8::from(r.fall_tick.is_some()).into());
        m.insert("fall_time_s".into(), r.fall_tick.map(|k| s.tick_s(k)).into());
        if s.imu != crate::control::ImuSource::None {
            m.insert("max_tilt_rad".into(), r.max_tilt_rad.into());
            m.insert("final_tilt_rad".into(), r.final_tilt_rad.into());
        }
        m.insert("clamped".into(), r.clamped.into());
        m.insert("rate_limited".into(), r.rate_limited.into());
        m.insert("lean_trim".into(), serde_json::to_value(r.lean_trim).unwrap_or_default());
        m.insert("sway_watch".into(), serde_json::to_value(r.sway_watch).unwrap_or_default());
        m.insert("odometry_estimate".into(), Self::estimate_json(r));
        m.into()
    }

    /// The hardware sequence as JSON: phase times (s, `null` if not reached), what confirmed
    /// the start, the final state and what the stop did.
    pub fn sequence_json(h: &HardwareSummary, s: &RunSummary) -> serde_json::Value {
        let q = &h.sequence;
        let at = |k: Option<u64>| k.map(|k| s.tick_s(k));
        serde_json::json!({
            "stood_up_s": at(q.stood_up_tick),
            "confirmed_s": at(q.confirmed.map(|c| c.0)),
            "confirmed_by": q.confirmed.map(|c| c.1.name()),
            "stop_s": at(q.stop_tick),
            "stop_gain": q.stop_gain,
            "sat_s": at(q.sat_tick),
            "last_phase": q.last_phase.name(),
            "final_state": h.final_state.name(),
            "stop_sequence": s.stop_sequence(),
            "low_battery_s": at(q.low_battery.map(|l| l.0)),
            "low_battery_v": q.low_battery.map(|l| l.1),
            "dry_run": h.dry_run,
        })
    }

    /// The report as one JSON object: robot 0's walk keys at the top level (see
    /// [`Report::robot_json`]; `duration_s` is the controlled time run), `robots` (every robot,
    /// same keys), `robots_fallen`, `ticks`, `ended_by` (text) and `stop` (`kind`, `detail`),
    /// `safe_state_failures`, `real_time_factor`, `wall_time_s`, `loop` (period/jitter/work in
    /// ms, overruns, skipped, fault tick; the jitter `null` unless the loop was paced), `imu` and, on hardware, `bus` (health counters),
    /// `sequence` and `joints` (see the module docs).
    pub fn to_json(&self) -> serde_json::Value {
        let s = &self.summary;
        let robots: Vec<serde_json::Value> = match s.is_hardware() {
            true => s.robots.iter().map(|r| Self::hardware_robot_json(r, s)).collect(),
            false => s.robots.iter().map(|r| Self::robot_json(r, s.dt_s)).collect(),
        };
        let mut top = robots.first().cloned().unwrap_or_else(|| serde_json::json!({}));
        let t = &s.timing;
        if let Some(m) = top.as_object_mut() {
            let time_key = if s.is_hardware() { "run_time_s" } else { "duration_s" };
            m.insert(time_key.into(), s.time_s.into());
            m.insert("imu".into(), s.imu.name().into());
            if let Some(h) = &s.hardware {
                m.insert("sequence".into(), Self::sequence_json(h, s));
                m.insert("joints".into(), serde_json::to_value(&h.joints).unwrap_or_default());
            }
            m.insert("ticks".into(), s.ticks.into());
            m.insert("ended_by".into(), s.stop.to_string().into());
            m.insert("stop".into(), serde_json::to_value(&s.stop).unwrap_or_default());
            m.insert("safe_state_failures".into(), serde_json::to_value(&s.safe_state_failures).unwrap_or_default());
            m.insert("robots_fallen".into(), s.robots.iter().filter(|r| r.fall_tick.is_some()).count().into());
            m.insert("robots_diverged".into(), s.robots.iter().filter(|r| r.diverged.is_some()).count().into());
            m.insert("cpg".into(), serde_json::to_value(s.cpg).unwrap_or_default());
            m.insert("real_time_factor".into(), s.real_time_factor().into());
            if !s.is_hardware() {
                m.insert("mujoco_warnings".into(), self.mujoco_warnings.into());
            }
            if let Some(v) = &self.servo_saturation {
                m.insert("servo_saturation".into(), v.clone());
            }
            if let Some(v) = &self.sole_clearance {
                m.insert("sole_clearance".into(), v.clone());
            }
            m.insert("wall_time_s".into(), s.wall_time_s.into());
            m.insert(
                "loop".into(),
                serde_json::json!({
                    "paced": s.paced,
                    "period_ms_p50": t.period_p50_s * 1e3,
                    "period_ms_p99": t.period_p99_s * 1e3,
                    "period_ms_max": t.period_max_s * 1e3,
                    "jitter_ms_p99": s.paced.then_some(t.jitter_p99_s * 1e3),
                    "jitter_ms_max": s.paced.then_some(t.jitter_max_s * 1e3),
                    "work_ms_p50": t.work_p50_s * 1e3,
                    "work_ms_max": t.work_max_s * 1e3,
                    "overruns": t.overruns,
                    "skipped": t.skipped,
                    "fault_tick": s.fault_tick,
                    "safe_state_tick": s.safe_state_tick,
                }),
            );
            if let Some(h) = &self.bus {
                m.insert(
                    "bus".into(),
                    serde_json::json!({
                        "mode": format!("{:?}", h.mode),
                        "cycles": h.cycles,
                        "crc_errors": h.crc_errors,
                        "missed_replies": h.missed_replies,
                        "alerts": h.alerts,
                        "reboots": h.reboots,
                    }),
                );
            }
            m.insert("robots".into(), robots.into());
        }
        top
    }

    /// [`Report::to_json`] with the `scene` object of a scene run (`synergait sim --scene`;
    /// see `scenario::scene::SceneResult`) added, when there is one.
    pub fn to_json_with_scene(&self, scene: Option<serde_json::Value>) -> serde_json::Value {
        let mut v = self.to_json();
        if let (Some(m), Some(s)) = (v.as_object_mut(), scene) {
            m.insert("scene".into(), s);
        }
        v
    }

    /// The human-readable walk lines: per robot, a straight walk's forward distance, mean
    /// speed and lateral drift, or (the heading left the start heading by [`STRAIGHT_MAX_DEG`]
    /// or more at some time) the path length, path speed, net displacement and turning radius;
    /// then the heading change and the fall; and where the pose was estimated, the estimate's
    /// error against the ground truth. No NaN: what is undefined is left out.
    ///
    /// [`STRAIGHT_MAX_DEG`]: crate::control::odometry::STRAIGHT_MAX_DEG
    pub fn walk_lines(&self) -> Vec<String> {
        let s = &self.summary;
        let mut out = Vec::with_capacity(2 * s.robots.len());
        for (i, r) in s.robots.iter().enumerate() {
            out.push(Self::walk_line(i, r, s));
            if let Some(line) = Self::estimate_line(i, r) {
                out.push(line);
            }
        }
        out
    }

    /// The walking speed along the path, m/s (see [`RobotSummary::path_speed_mps`]).
    pub fn path_speed(r: &RobotSummary) -> f64 {
        r.path_speed_mps()
    }

    /// Robot `i`'s walk line (see [`Report::walk_lines`]).
    pub fn walk_line(i: usize, r: &RobotSummary, s: &RunSummary) -> String {
        use crate::control::summary::num;
        let o = &r.odometry;
        let mut fall =
            r.fall_tick.map_or_else(|| "no fall".to_string(), |k| format!("FELL at {:.2} s", k as f64 * s.dt_s));
        if let Some(d) = r.diverged {
            fall = format!(
                "{fall}, oscillators DIVERGED at {:.2} s (held in safety.on_bus_fault, the others went on)",
                d.tick as f64 * s.dt_s
            );
        }
        if let Some(at) = r.behaviour.arrived_s {
            let [x, y] = o.end_xy_m;
            fall = format!("{fall}, arrived at {at:.1} s, ends at ({x:.2}, {y:.2}) m");
        }
        let from = o.duration_s - o.speed_window_s;
        let walk = if o.straight {
            let ratio =
                if o.drift_ratio.is_finite() { format!(" ({:.1} %)", 100.0 * o.drift_ratio) } else { String::new() };
            format!(
                "{} m forward in {:.1} s, mean speed {} m/s (from {from:.1} s), lateral drift {}{ratio}",
                num(o.distance_m, 2),
                s.time_s,
                num(o.mean_speed_mps, 3),
                if o.lateral_drift_m.is_finite() { format!("{:+.3} m", o.lateral_drift_m) } else { "n/a".into() },
            )
        } else {
            let radius = if o.turning_radius_m.is_finite() {
                format!(", turning radius {:.2} m", o.turning_radius_m)
            } else {
                String::new()
            };
            let until = match r.behaviour.arrived_s {
                Some(at) if at > from => format!("{at:.1} s"),
                _ => "the end".into(),
            };
            format!(
                "path {} m in {:.1} s, path speed {} m/s (from {from:.1} s to {until}), net displacement {} m{radius} \
                 (it turned up to {:.0} deg: no straight-line drift)",
                num(o.path_length_m, 2),
                s.time_s,
                num(Self::path_speed(r), 3),
                num(o.displacement_m, 2),
                o.max_heading_change_deg
            )
        };
        let turn =
            if o.heading_change_deg.is_finite() { format!("{:+.1} deg", o.heading_change_deg) } else { "n/a".into() };
        format!("walk robot {i}: {walk}, heading change {turn}, {fall}")
    }

    /// Robot `i`'s odometry-estimate line (`None` if nothing was estimated): the estimated
    /// distance and heading change, and against the ground truth the end error (m and % of the
    /// path), the largest error and the end heading error.
    pub fn estimate_line(i: usize, r: &RobotSummary) -> Option<String> {
        let e = &r.estimate;
        if e.samples == 0 {
            return None;
        }
        let mut t = format!(
            "odometry estimate robot {i} (stance from {}): {:.2} m forward, heading change {:+.1} deg",
            e.stance, e.distance_m, e.heading_change_deg
        );
        if e.end_error_m.is_finite() {
            t.push_str(&format!(
                "; error at the end {:.3} m ({:.1} % of {:.2} m walked), at most {:.3} m, heading {:+.2} deg",
                e.end_error_m,
                e.end_error_pct_of_distance,
                r.odometry.path_length_m,
                e.max_error_m,
                e.heading_error_deg
            ));
        }
        Some(t)
    }
}

impl Serialize for Report {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.to_json().serialize(s)
    }
}

impl std::fmt::Display for Report {
    /// The loop summary, then the MuJoCo warnings (simulation) or the bus counters (hardware).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.summary)?;
        if !self.summary.is_hardware() {
            writeln!(f, "mujoco_warnings {}", self.mujoco_warnings)?;
        }
        if let Some(m) = self.servo_saturation.as_ref().and_then(|v| v.as_object()) {
            let model = m.get("model").and_then(|v| v.as_str()).unwrap_or("?");
            let shares: Vec<String> =
                m.iter().filter_map(|(k, v)| v.as_f64().map(|x| format!("{k} {:.1} %", 100.0 * x))).collect();
            writeln!(f, "servo_saturation ({model}, share of ticks) {}", shares.join(", "))?;
        }
        if let Some(m) = self.sole_clearance.as_ref().and_then(|v| v.as_object()) {
            if let (Some(d), Some(t)) =
                (m.get("min_m").and_then(|v| v.as_f64()), m.get("touching_share").and_then(|v| v.as_f64()))
            {
                writeln!(f, "sole_clearance min {:.1} mm, feet touching on {:.1} % of ticks", 1e3 * d, 100.0 * t)?;
            }
        }
        if let Some(h) = &self.bus {
            writeln!(
                f,
                "bus_mode {:?} crc_errors {} missed_replies {} alerts {}",
                h.mode, h.crc_errors, h.missed_replies, h.alerts
            )?;
        }
        Ok(())
    }
}
