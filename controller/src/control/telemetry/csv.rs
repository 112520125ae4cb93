//! Per-tick telemetry as CSV through a buffered writer: one row per robot per tick with time,
//! mode, oscillator states, style (morph) weights, targets, measured joints, IMU, foot contacts
//! and base pose. Formatting writes into the buffer; nothing is allocated per row.
//!
//! Columns: `t,robot,tick,mode,` then `osc<u>_y,osc<u>_v` per oscillator unit, `beta_<style>`
//! per style, `target_<joint>` and `q_<joint>` per bus joint, `imu_qw..imu_qz`,
//! `gyro_x..gyro_z`, `contact_l,contact_r,fz_l,fz_r`, `base_x,base_y,base_z,base_qw..base_qz`,
//! then the servos' and the board's readings: `dq_<joint>` (present velocity, rad/s),
//! `effort_<joint>` (N·m, or the motor current in A where the bus reports current),
//! `temp_<joint>` (°C), `hwerr_<joint>` (the servo's hardware-error bits) per bus joint, and
//! `accel_x..accel_z` (IMU specific force, m/s², torso frame) and `voltage_v` (the board's
//! supply), and last the velocity command the robot follows: `cmd_vx` (forward, m/s), `cmd_vy`
//! (sideways, m/s, + = left), `cmd_wz` (turn rate, rad/s, + = left). Missing readings (hardware
//! has no ground truth; no board; no command) are written as `nan`.
//!
//! The file holds only whole lines, and it is flushed at least once per second of run time and
//! when the run ends, so a killed run loses at most the last second.
//!
//! The units of every column are in the sidecar `FILE.csv.units` ([`write_units`]): a CSV
//! `column,unit,description`, one line per column of the telemetry file.
//!
//! `mode` is the safety filter's mode (`idle`, `ramp`, `run`, `fall`, `fault`, `shutdown`); on
//! hardware, while the filter runs, the run's phase instead (`stand_up`, `ready`, `walk`,
//! `fade_out`, `sit`).

use std::io::Write;

use super::safety_mode_name;
use super::Row;

/// Largest stretch of run time between two flushes of the telemetry file, s.
pub const FLUSH_INTERVAL_S: f64 = 1.0;

/// `,x` with `prec` decimals; a missing value (NaN) as `nan`, the one spelling the file uses.
fn num(o: &mut Vec<u8>, x: f64, prec: usize) -> std::io::Result<()> {
    if x.is_nan() {
        o.extend_from_slice(b",nan");
        Ok(())
    } else {
        write!(o, ",{x:.prec$}")
    }
}

/// One column of the file: name, unit (`1` for a plain number, `-` for text) and meaning.
pub type Column = (String, &'static str, String);

/// The file's columns, in order, for `units` oscillators, `styles` and bus `joints`.
pub fn columns(units: usize, styles: &[String], joints: &[String]) -> Vec<Column> {
    let mut c: Vec<Column> = vec![
        ("t".into(), "s", "loop time (simulated time in simulation)".into()),
        ("robot".into(), "1", "robot index".into()),
        ("tick".into(), "1", "control tick index".into()),
        ("mode".into(), "-", "safety mode (idle, ramp, run, fall, fault, shutdown) or hardware phase".into()),
    ];
    for u in 0..units {
        c.push((format!("osc{u}_y"), "1", format!("oscillator {u} state y")));
        c.push((format!("osc{u}_v"), "1/s", format!("oscillator {u} state dy/dt")));
    }
    for s in styles {
        c.push((format!("beta_{s}"), "1", format!("morph weight of style {s}")));
    }
    for j in joints {
        c.push((format!("target_{j}"), "rad", format!("target written to {j}")));
    }
    for j in joints {
        c.push((format!("q_{j}"), "rad", format!("present position of {j}")));
    }
    for (k, d) in [("qw", "w"), ("qx", "x"), ("qy", "y"), ("qz", "z")] {
        c.push((format!("imu_{k}"), "1", format!("IMU orientation quaternion {d}, world frame")));
    }
    for a in ["x", "y", "z"] {
        c.push((format!("gyro_{a}"), "rad/s", format!("IMU angular velocity {a}, IMU frame")));
    }
    c.push(("contact_l".into(), "bool", "left foot in contact (1/0)".into()));
    c.push(("contact_r".into(), "bool", "right foot in contact (1/0)".into()));
    c.push(("fz_l".into(), "N", "left foot contact force z, world frame".into()));
    c.push(("fz_r".into(), "N", "right foot contact force z, world frame".into()));
    for a in ["x", "y", "z"] {
        c.push((format!("base_{a}"), "m", format!("base position {a}, world frame (simulation)")));
    }
    for (k, d) in [("qw", "w"), ("qx", "x"), ("qy", "y"), ("qz", "z")] {
        c.push((format!("base_{k}"), "1", format!("base orientation quaternion {d}, world frame (simulation)")));
    }
    for j in joints {
        c.push((format!("dq_{j}"), "rad/s", format!("present velocity of {j}")));
    }
    for j in joints {
        c.push((
            format!("effort_{j}"),
            "N*m or A",
            format!("effort of {j} (motor current in A where the bus reports current)"),
        ));
    }
    for j in joints {
        c.push((format!("temp_{j}"), "degC", format!("temperature of {j}")));
    }
    for j in joints {
        c.push((format!("hwerr_{j}"), "bits", format!("hardware-error bits of {j}")));
    }
    for a in ["x", "y", "z"] {
        c.push((format!("accel_{a}"), "m/s^2", format!("IMU specific force {a}, torso frame")));
    }
    c.push(("voltage_v".into(), "V", "sensor board supply".into()));
    c.push(("cmd_vx".into(), "m/s", "commanded forward speed".into()));
    c.push(("cmd_vy".into(), "m/s", "commanded sideways speed, + = left".into()));
    c.push(("cmd_wz".into(), "rad/s", "commanded turn rate, + = left".into()));
    c
}

/// The units sidecar of the telemetry CSV `csv`: `FILE.csv` → `FILE.csv.units`.
pub fn units_path(csv: &std::path::Path) -> std::path::PathBuf {
    let mut s = csv.as_os_str().to_os_string();
    s.push(".units");
    s.into()
}

/// Writes the units sidecar `path`: `column,unit,description`, one line per column.
pub fn write_units(path: &std::path::Path, cols: &[Column]) -> std::io::Result<()> {
    let mut o = String::from("column,unit,description\n");
    for (name, unit, desc) in cols {
        o.push_str(&format!("{name},{unit},\"{desc}\"\n"));
    }
    std::fs::write(path, o)
        .map_err(|e| std::io::Error::new(e.kind(), format!("{}: cannot write the units file: {e}", path.display())))
}

/// A CSV telemetry sink.
pub struct Csv {
    out: std::io::BufWriter<Box<dyn Write + Send>>,
    /// The row being formatted (preallocated; reused).
    line: Vec<u8>,
    /// Run time of the last flush, s.
    flushed_t: f64,
    /// Where the units sidecar goes (written with the header).
    units: Option<std::path::PathBuf>,
}

impl Csv {
    /// CSV into `w` (wrapped in a 64 KiB buffer).
    pub fn new(w: Box<dyn Write + Send>) -> Self {
        Self {
            out: std::io::BufWriter::with_capacity(1 << 16, w),
            line: Vec::with_capacity(1 << 14),
            flushed_t: 0.0,
            units: None,
        }
    }

    /// Also write the units sidecar at `path` with the header.
    pub fn set_units_file(&mut self, path: std::path::PathBuf) {
        self.units = Some(path);
    }

    /// Write the header line (and the units sidecar).
    pub fn header(&mut self, units: usize, styles: &[String], joints: &[String]) -> std::io::Result<()> {
        let cols = columns(units, styles, joints);
        if let Some(p) = &self.units {
            write_units(p, &cols)?;
        }
        let names: Vec<&str> = cols.iter().map(|c| c.0.as_str()).collect();
        writeln!(self.out, "{}", names.join(","))
    }

    /// Write one row. The row is formatted whole, then handed to the buffered writer in one
    /// piece, so the file only ever holds whole lines; the buffer is flushed at the start of a
    /// tick (robot 0's row) once [`FLUSH_INTERVAL_S`] of run time have passed since the last
    /// flush, so a killed run loses at most about that much.
    pub fn row(&mut self, r: &Row<'_>) -> std::io::Result<()> {
        if r.robot == 0 && (r.t - self.flushed_t).abs() >= FLUSH_INTERVAL_S {
            self.out.flush()?;
            self.flushed_t = r.t;
        }
        let o = &mut self.line;
        o.clear();
        write!(o, "{:.4},{},{},{}", r.t, r.robot, r.tick, safety_mode_name(r))?;
        for &(y, v) in r.oscillators {
            num(o, y, 6)?;
            num(o, v, 6)?;
        }
        for &b in r.styles {
            num(o, b, 6)?;
        }
        for c in r.targets {
            num(o, c.position, 6)?;
        }
        for s in r.measured {
            num(o, s.position, 6)?;
        }
        let nan = f64::NAN;
        let (q, g) = r.sense.imu.map_or(([nan; 4], [nan; 3]), |i| (i.quat, i.gyro));
        for &x in q.iter().chain(&g) {
            num(o, x, 6)?;
        }
        match r.sense.contacts {
            Some(c) => {
                write!(o, ",{},{}", u8::from(c.left.in_contact), u8::from(c.right.in_contact))?;
                num(o, c.left.force[2], 3)?;
                num(o, c.right.force[2], 3)?;
            }
            None => write!(o, ",nan,nan,nan,nan")?,
        }
        let (p, bq) = r.sense.base.map_or(([nan; 3], [nan; 4]), |b| (b.position, b.quat));
        for &x in p.iter().chain(&bq) {
            num(o, x, 6)?;
        }
        for s in r.measured {
            num(o, s.velocity, 6)?;
        }
        for s in r.measured {
            num(o, s.effort, 4)?;
        }
        for s in r.measured {
            num(o, s.temperature_c, 1)?;
        }
        for s in r.measured {
            write!(o, ",{}", s.hardware_error)?;
        }
        let a = r.sense.imu.map_or([nan; 3], |i| i.accel);
        for &x in &a {
            num(o, x, 4)?;
        }
        num(o, r.sense.board.map_or(nan, |b| b.voltage_v), 2)?;
        let c = r.command.map_or([nan; 3], |c| [c.vx, c.vy, c.wz]);
        for &x in &c {
            num(o, x, 4)?;
        }
        o.push(b'\n');
        self.out.write_all(o)?;
        Ok(())
    }

    /// Flush the buffer.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::command::VelocityCommand;
    use crate::control::safety::Mode;
    use crate::control::sense::Sense;
    use crate::control::telemetry::Telemetry;
    use firmware_bridge::{JointCommand, JointState};
    use std::sync::{Arc, Mutex};

    /// A writer whose bytes the test can read while the telemetry still holds it.
    #[derive(Clone, Default)]
    struct Shared(Arc<Mutex<Vec<u8>>>);

    impl Write for Shared {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0.lock().map_err(|_| std::io::Error::other("poisoned"))?.extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    fn text(s: &Shared) -> String {
        String::from_utf8(s.0.lock().unwrap().clone()).unwrap()
    }

    #[test]
    fn rows_reach_the_file_each_second_whole_and_missing_values_read_nan() {
        let sink = Shared::default();
        let dir = tempfile::tempdir().unwrap();
        let mut tel = Telemetry::new(Box::new(sink.clone()));
        tel.set_units_file(dir.path().join("t.csv.units"));
        let joints = ["a".to_string(), "b".to_string()];
        tel.header(1, 1, &["s".into()], &joints).unwrap();
        let sense = Sense::new(2);
        let targets = [JointCommand::default(); 2];
        let mut measured = [JointState::default(); 2];
        measured[1].velocity = f64::NAN;
        let row = |t: f64, tick: u64| Row {
            t,
            robot: 0,
            tick,
            mode: Mode::Running,
            phase: None,
            oscillators: &[(0.5, -0.5)],
            styles: &[1.0],
            targets: &targets,
            measured: &measured,
            sense: &sense,
            command: tick.is_multiple_of(2).then_some(VelocityCommand { vx: 0.1, vy: -0.02, wz: 0.3 }),
            heading_goal_rad: None,
        };
        // 0.008 s ticks: nothing reaches the file before a second of run time has passed.
        for k in 0..125 {
            tel.row(&row(k as f64 * 0.008, k)).unwrap();
        }
        assert!(text(&sink).is_empty(), "flushed before a second had passed");
        tel.row(&row(1.0, 125)).unwrap();
        let t = text(&sink);
        assert_eq!(t.lines().count(), 126, "the header and the first second's rows");
        assert!(t.ends_with('\n'), "a partial line reached the file");
        let header_cols = t.lines().next().unwrap().split(',').count();
        for l in t.lines() {
            assert_eq!(l.split(',').count(), header_cols, "{l}");
            assert!(!l.contains("NaN"), "{l}");
        }
        assert!(t.lines().nth(1).unwrap().contains(",nan"));
        tel.flush().unwrap();
        assert_eq!(text(&sink).lines().count(), 127);
        // The units sidecar has one line per column, in the header's order, with a unit each.
        let units = std::fs::read_to_string(dir.path().join("t.csv.units")).unwrap();
        let names: Vec<&str> = units.lines().skip(1).map(|l| l.split(',').next().unwrap()).collect();
        assert_eq!(names.join(","), t.lines().next().unwrap());
        assert!(units.contains("\ntarget_a,rad,"), "{units}");
        assert!(units.contains("\ngyro_x,rad/s,"), "{units}");
        // The command's three parts close each row (missing: nan), with their units.
        assert!(t.lines().next().unwrap().ends_with(",cmd_vx,cmd_vy,cmd_wz"));
        assert!(t.lines().nth(1).unwrap().ends_with(",0.1000,-0.0200,0.3000"), "{}", t.lines().nth(1).unwrap());
        assert!(t.lines().nth(2).unwrap().ends_with(",nan,nan,nan"));
        assert!(units.contains("\ncmd_vy,m/s,"), "{units}");
        assert!(units.contains("\ncmd_wz,rad/s,"), "{units}");
    }
}
