//! The walk figure of `synergait sim --plot`: horizontal speed, torso tilt and the gait diagram
//! (left/right foot contact bars over time) of one robot, as SVG, from the telemetry CSV
//! (`controller/src/control/telemetry.rs`), so the control loop itself records nothing extra.
//!
//! - Speed: horizontal speed of the base (torso) in m/s, a centred difference over
//!   [`SPEED_WINDOW_S`] of the ground-truth position (short enough to show the steps, long
//!   enough to smooth the tick-to-tick jitter).
//! - Tilt: angle between the torso (IMU; base if there is no IMU) Z axis and world Z, degrees.
//! - Gait diagram: a bar per foot while it has a contact (`contact_l`, `contact_r`).

use std::path::Path;

use plotters::prelude::*;

use super::fig1::PlotError;

/// Size of the figure in SVG pixels (width, height).
pub const GAIT_SIZE: (u32, u32) = (960, 760);

/// Window of the centred difference for the speed, s.
pub const SPEED_WINDOW_S: f64 = 0.5;

/// One robot's time series read from a telemetry CSV.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GaitTrace {
    /// Time, s.
    pub t: Vec<f64>,
    /// Base position x, m, world frame.
    pub x: Vec<f64>,
    /// Base position y, m, world frame.
    pub y: Vec<f64>,
    /// Torso tilt from vertical, rad.
    pub tilt: Vec<f64>,
    /// Left foot in contact.
    pub left: Vec<bool>,
    /// Right foot in contact.
    pub right: Vec<bool>,
}

fn tilt_of(q: [f64; 4]) -> f64 {
    let [w, x, y, z] = q;
    let n2 = w * w + x * x + y * y + z * z;
    (1.0 - 2.0 * (x * x + y * y) / n2).clamp(-1.0, 1.0).acos()
}

impl GaitTrace {
    /// Reads robot `robot`'s rows of the telemetry CSV `csv`. Errors name the file and the
    /// missing column or bad line.
    pub fn read(csv: &Path, robot: usize) -> Result<Self, PlotError> {
        let bad = |reason: String| PlotError::InvalidData { path: csv.to_path_buf(), reason };
        let text = std::fs::read_to_string(csv).map_err(|source| PlotError::Io { path: csv.to_path_buf(), source })?;
        let mut lines = text.lines();
        let header: Vec<&str> =
            lines.next().ok_or_else(|| bad("the telemetry file is empty".into()))?.split(',').collect();
        let col = |name: &str| {
            header
                .iter()
                .position(|h| *h == name)
                .ok_or_else(|| bad(format!("no column '{name}' (not a synergait telemetry file?)")))
        };
        let names = [
            "t",
            "robot",
            "base_x",
            "base_y",
            "imu_qw",
            "imu_qx",
            "imu_qy",
            "imu_qz",
            "base_qw",
            "base_qx",
            "base_qy",
            "base_qz",
            "contact_l",
            "contact_r",
        ];
        let mut c = [0usize; 14];
        for (k, n) in names.iter().enumerate() {
            c[k] = col(n)?;
        }
        let mut tr = GaitTrace::default();
        for (i, line) in lines.enumerate() {
            let f: Vec<&str> = line.split(',').collect();
            let num = |k: usize| -> Result<f64, PlotError> {
                let s = f
                    .get(c[k])
                    .ok_or_else(|| bad(format!("line {}: {} fields, expected {}", i + 2, f.len(), header.len())))?;
                s.trim()
                    .parse::<f64>()
                    .map_err(|_| bad(format!("line {}: column '{}': '{s}' is not a number", i + 2, names[k])))
            };
            if num(1)? as usize != robot {
                continue;
            }
            let imu = [num(4)?, num(5)?, num(6)?, num(7)?];
            let q = if imu[0].is_nan() { [num(8)?, num(9)?, num(10)?, num(11)?] } else { imu };
            tr.t.push(num(0)?);
            tr.x.push(num(2)?);
            tr.y.push(num(3)?);
            tr.tilt.push(tilt_of(q));
            tr.left.push(num(12)? > 0.5);
            tr.right.push(num(13)? > 0.5);
        }
        if tr.t.len() < 2 {
            return Err(bad(format!("robot {robot} has {} rows; at least 2 are needed", tr.t.len())));
        }
        Ok(tr)
    }

    /// Horizontal speed per sample, m/s (centred difference over [`SPEED_WINDOW_S`], one-sided
    /// at the ends).
    pub fn speed(&self) -> Vec<f64> {
        let n = self.t.len();
        let dt = if n > 1 { (self.t[n - 1] - self.t[0]) / (n - 1) as f64 } else { 1.0 };
        let h = ((0.5 * SPEED_WINDOW_S / dt).round() as usize).max(1);
        (0..n)
            .map(|i| {
                let (a, b) = (i.saturating_sub(h), (i + h).min(n - 1));
                let d = self.t[b] - self.t[a];
                if d > 0.0 {
                    (self.x[b] - self.x[a]).hypot(self.y[b] - self.y[a]) / d
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// Fraction of the samples with the left / right foot in contact.
    pub fn duty(&self) -> (f64, f64) {
        let n = self.t.len().max(1) as f64;
        (self.left.iter().filter(|&&c| c).count() as f64 / n, self.right.iter().filter(|&&c| c).count() as f64 / n)
    }
}

/// Contact intervals `[t_start, t_end)` of one foot.
fn intervals(t: &[f64], c: &[bool]) -> Vec<(f64, f64)> {
    let dt = if t.len() > 1 { t[1] - t[0] } else { 0.0 };
    let mut v = Vec::new();
    let mut start: Option<f64> = None;
    for (i, &on) in c.iter().enumerate() {
        match (on, start) {
            (true, None) => start = Some(t[i]),
            (false, Some(s)) => {
                v.push((s, t[i]));
                start = None;
            }
            _ => {}
        }
    }
    if let (Some(s), Some(&last)) = (start, t.last()) {
        v.push((s, last + dt));
    }
    v
}

/// Draws `trace` (speed, tilt, gait diagram) to the SVG file `path`, titled `title`. Written
/// only after drawing succeeded.
pub fn draw_gait(path: &Path, title: &str, trace: &GaitTrace) -> Result<(), PlotError> {
    if trace.t.len() < 2 || trace.t.iter().chain(&trace.x).chain(&trace.y).any(|v| !v.is_finite()) {
        return Err(PlotError::InvalidData {
            path: path.to_path_buf(),
            reason: "needs at least 2 samples with finite time and base position (simulation telemetry)".into(),
        });
    }
    let mut svg = String::new();
    render(&mut svg, title, trace).map_err(|message| PlotError::Draw { path: path.to_path_buf(), message })?;
    crate::files::write_atomic(path, svg.as_bytes())
        .map_err(|source| PlotError::Io { path: path.to_path_buf(), source })
}

fn render(svg: &mut String, title: &str, tr: &GaitTrace) -> Result<(), String> {
    let e = |err: DrawingAreaErrorKind<_>| err.to_string();
    let blue = RGBColor(0, 114, 178);
    let red = RGBColor(213, 94, 0);
    let green = RGBColor(0, 158, 115);
    let (t0, t1) = (tr.t[0], *tr.t.last().unwrap_or(&1.0));
    let t1 = if t1 > t0 { t1 } else { t0 + 1.0 };
    let root = SVGBackend::with_string(svg, GAIT_SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(e)?;
    let root = root.titled(title, ("sans-serif", 22)).map_err(e)?;
    let (top, rest) = root.split_vertically(GAIT_SIZE.1 * 36 / 100);
    let (mid, bottom) = rest.split_vertically(GAIT_SIZE.1 * 30 / 100);

    let speed = tr.speed();
    let vmax = speed.iter().cloned().fold(0.1, f64::max) * 1.1;
    let mut c = ChartBuilder::on(&top)
        .margin(10)
        .margin_right(28)
        .x_label_area_size(30)
        .y_label_area_size(64)
        .build_cartesian_2d(t0..t1, 0.0..vmax)
        .map_err(e)?;
    c.configure_mesh().y_desc("speed, m/s").x_desc("").light_line_style(WHITE).draw().map_err(e)?;
    c.draw_series(LineSeries::new(tr.t.iter().zip(&speed).map(|(&t, &v)| (t, v)), blue.stroke_width(2)))
        .map_err(e)?
        .label("horizontal speed (0.5 s centred difference)")
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], blue.stroke_width(2)));
    c.configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(e)?;

    let tilt_deg: Vec<f64> = tr.tilt.iter().map(|a| a.to_degrees()).collect();
    let tmax = tilt_deg.iter().cloned().filter(|v| v.is_finite()).fold(5.0, f64::max) * 1.1;
    let mut c = ChartBuilder::on(&mid)
        .margin(10)
        .margin_right(28)
        .x_label_area_size(30)
        .y_label_area_size(64)
        .build_cartesian_2d(t0..t1, 0.0..tmax)
        .map_err(e)?;
    c.configure_mesh().y_desc("torso tilt, deg").light_line_style(WHITE).draw().map_err(e)?;
    c.draw_series(LineSeries::new(
        tr.t.iter().zip(&tilt_deg).filter(|(_, v)| v.is_finite()).map(|(&t, &v)| (t, v)),
        red.stroke_width(2),
    ))
    .map_err(e)?;

    let mut c = ChartBuilder::on(&bottom)
        .margin(10)
        .margin_right(28)
        .x_label_area_size(40)
        .y_label_area_size(64)
        .build_cartesian_2d(t0..t1, 0.0..2.0)
        .map_err(e)?;
    let (dl, dr) = tr.duty();
    c.configure_mesh()
        .x_desc("time, s")
        .y_desc("foot contact")
        .y_labels(5)
        .y_label_formatter(&|y: &f64| {
            if (*y - 0.5).abs() < 0.26 {
                "right".into()
            } else if (*y - 1.5).abs() < 0.26 {
                "left".into()
            } else {
                String::new()
            }
        })
        .light_line_style(WHITE)
        .draw()
        .map_err(e)?;
    for (row, c_row, colour) in [(1.0, &tr.left, green), (0.0, &tr.right, blue)] {
        let bars = intervals(&tr.t, c_row);
        c.draw_series(
            bars.into_iter().map(|(a, b)| Rectangle::new([(a, row + 0.15), (b, row + 0.85)], colour.filled())),
        )
        .map_err(e)?;
    }
    bottom
        .draw(&Text::new(
            format!("contact: left {:.0} %, right {:.0} % of the time", 100.0 * dl, 100.0 * dr),
            (80, 8),
            ("sans-serif", 14),
        ))
        .map_err(e)?;
    root.present().map_err(e)?;
    Ok(())
}
