//! Writes the synthetic OP3 stepping-in-place demonstration that `config/models/op3-stepping.toml`
//! is learned from: a gentle periodic pattern of hip/knee/ankle pitch and roll around the OP3
//! standing pose (`config/sim/op3.toml`), 1 s period, small amplitudes, one CSV column per OP3
//! joint name (radians), so the learned model's channels are the scalar joint names.
//!
//! Regenerate the shipped model (from the repository root):
//!
//! ```sh
//! cargo run --release -p synergait --example make_stepping_demo -- /tmp/op3-stepping.csv
//! cargo run --release -p synergait -- learn --style stepping=/tmp/op3-stepping.csv \
//!     --sources 2 -o config/models/op3-stepping.toml
//! ```
//!
//! Pattern (t in seconds, φ = 2πt/T, T = 1 s): the right leg lifts during the first half cycle,
//! the left during the second; lift(φ) = A·max(0, ±sin φ)², A = 0.12 rad. A lift flexes the hip
//! by 0.5·lift, the knee by 1.0·lift and the ankle by 0.5·lift (signs follow the OP3's mirrored
//! axes: right hip pitch +, knee −, ankle −; left the opposite). A lateral sway of ±0.04 rad
//! (hip roll and the opposite ankle roll, both legs) shifts the weight towards the stance leg.

use std::f64::consts::PI;
use std::io::Write;

/// Standing pose of the leg joints (rad), as in `config/sim/op3.toml`.
const STAND: [(&str, f64); 10] = [
    ("r_hip_roll", 0.0),
    ("l_hip_roll", 0.0),
    ("r_hip_pitch", 0.3),
    ("l_hip_pitch", -0.3),
    ("r_knee", -0.6),
    ("l_knee", 0.6),
    ("r_ank_pitch", -0.3),
    ("l_ank_pitch", 0.3),
    ("r_ank_roll", 0.0),
    ("l_ank_roll", 0.0),
];
/// Gait period, s.
const PERIOD_S: f64 = 1.0;
/// Lift amplitude, rad.
const LIFT: f64 = 0.12;
/// Lateral sway amplitude, rad.
const SWAY: f64 = 0.04;
/// Sample rate, Hz, and clip length, s.
const RATE_HZ: f64 = 120.0;
const SECONDS: f64 = 20.0;

/// Joint angles at time `t` (s), in [`STAND`] order, radians.
fn pose(t: f64) -> [f64; 10] {
    let phi = 2.0 * PI * t / PERIOD_S;
    let s = phi.sin();
    let lr = LIFT * s.max(0.0).powi(2);
    let ll = LIFT * (-s).max(0.0).powi(2);
    let sway = SWAY * s;
    let mut q = [0.0; 10];
    for (k, (_, st)) in STAND.iter().enumerate() {
        q[k] = *st;
    }
    q[0] += sway;
    q[1] += sway;
    q[2] += 0.5 * lr;
    q[3] -= 0.5 * ll;
    q[4] -= lr;
    q[5] += ll;
    q[6] -= 0.5 * lr;
    q[7] += 0.5 * ll;
    q[8] -= sway;
    q[9] -= sway;
    q
}

fn main() -> std::io::Result<()> {
    let path = std::env::args().nth(1).unwrap_or_else(|| "op3-stepping.csv".to_string());
    let mut out = std::io::BufWriter::new(std::fs::File::create(&path)?);
    write!(out, "time")?;
    for (name, _) in STAND {
        write!(out, ",{name}")?;
    }
    writeln!(out)?;
    let n = (SECONDS * RATE_HZ).round() as usize;
    for k in 0..=n {
        let t = k as f64 / RATE_HZ;
        write!(out, "{t:.6}")?;
        for v in pose(t) {
            write!(out, ",{v:.6}")?;
        }
        writeln!(out)?;
    }
    out.flush()?;
    eprintln!("wrote {} samples of {} joints to {path}", n + 1, STAND.len());
    Ok(())
}
