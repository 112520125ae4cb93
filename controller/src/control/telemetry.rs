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
//! supply). Missing readings (hardware has no ground truth; no board) are written as `nan`.
//!
//! The file holds only whole lines, and it is flushed at least once per second of run time and
//! when the run ends, so a killed run loses at most the last second.
//!
//! `mode` is the safety filter's mode (`idle`, `ramp`, `run`, `fall`, `fault`, `shutdown`); on
//! hardware, while the filter runs, the run's phase instead (`stand_up`, `ready`, `walk`,
//! `fade_out`, `sit`).

use std::io::Write;

use firmware_bridge::{JointCommand, JointState};

use super::safety::Mode;
use super::sense::Sense;
use super::sequence::Phase;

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

/// A CSV telemetry sink.
pub struct Telemetry {
    out: std::io::BufWriter<Box<dyn Write + Send>>,
    /// The row being formatted (preallocated; reused).
    line: Vec<u8>,
    /// Run time of the last flush, s.
    flushed_t: f64,
    rows: u64,
}

impl std::fmt::Debug for Telemetry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Telemetry").field("rows", &self.rows).finish()
    }
}

/// One row's borrowed contents.
#[derive(Debug, Clone, Copy)]
pub struct Row<'a> {
    /// Time since start, s (simulated time in sim mode).
    pub t: f64,
    /// Robot index.
    pub robot: usize,
    /// Tick index.
    pub tick: u64,
    /// Safety-filter mode.
    pub mode: Mode,
    /// The hardware run's phase (`None` in simulation).
    pub phase: Option<Phase>,
    /// Oscillator states `(y, ẏ)` of this robot's units.
    pub oscillators: &'a [(f64, f64)],
    /// Style weights β.
    pub styles: &'a [f64],
    /// Targets written, rad (bus order).
    pub targets: &'a [JointCommand],
    /// Measured joints (bus order).
    pub measured: &'a [JointState],
    /// Other sensors.
    pub sense: &'a Sense,
}

impl Telemetry {
    /// Telemetry into `w` (wrapped in a 64 KiB buffer).
    pub fn new(w: Box<dyn Write + Send>) -> Self {
        Self {
            out: std::io::BufWriter::with_capacity(1 << 16, w),
            line: Vec::with_capacity(1 << 14),
            flushed_t: 0.0,
            rows: 0,
        }
    }

    /// Telemetry into a new file at `path`.
    pub fn create(path: &std::path::Path) -> std::io::Result<Self> {
        Ok(Self::new(Box::new(std::fs::File::create(path)?)))
    }

    /// Write the header line.
    pub fn header(&mut self, units: usize, styles: &[String], joints: &[String]) -> std::io::Result<()> {
        let o = &mut self.out;
        write!(o, "t,robot,tick,mode")?;
        for u in 0..units {
            write!(o, ",osc{u}_y,osc{u}_v")?;
        }
        for s in styles {
            write!(o, ",beta_{s}")?;
        }
        for j in joints {
            write!(o, ",target_{j}")?;
        }
        for j in joints {
            write!(o, ",q_{j}")?;
        }
        write!(o, ",imu_qw,imu_qx,imu_qy,imu_qz,gyro_x,gyro_y,gyro_z,contact_l,contact_r,fz_l,fz_r,base_x,base_y,base_z,base_qw,base_qx,base_qy,base_qz")?;
        for p in ["dq", "effort", "temp", "hwerr"] {
            for j in joints {
                write!(o, ",{p}_{j}")?;
            }
        }
        writeln!(o, ",accel_x,accel_y,accel_z,voltage_v")
    }

    /// The mode column: the phase while the filter runs (hardware), else the filter's mode.
    fn mode_name(r: &Row<'_>) -> &'static str {
        match (r.phase, r.mode) {
            (Some(p), Mode::Ramping | Mode::Running) => p.name(),
            (_, m) => m.name(),
        }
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
        write!(o, "{:.4},{},{},{}", r.t, r.robot, r.tick, Self::mode_name(r))?;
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
        o.push(b'\n');
        self.out.write_all(o)?;
        self.rows += 1;
        Ok(())
    }

    /// Rows written.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Flush the buffer.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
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
        let mut tel = Telemetry::new(Box::new(sink.clone()));
        let joints = ["a".to_string(), "b".to_string()];
        tel.header(1, &["s".into()], &joints).unwrap();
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
    }
}
