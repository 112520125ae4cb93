//! Live figures of a running loop for the operator's status line (`synergait run` prints one
//! per second on stderr): the loop publishes a [`StatusSnapshot`] every tick into a
//! [`LiveStatus`] — a seqlock over atomics, so publishing neither locks nor allocates nor waits
//! for a reader — and another thread reads the latest one whenever it likes.
//!
//! Units: seconds, radians (degrees only in [`StatusSnapshot::line`]), m/s, rad/s.

use std::sync::atomic::{fence, AtomicU64, Ordering};

use super::sequence::Phase;

/// The figures of one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StatusSnapshot {
    /// Loop time, s.
    pub t_s: f64,
    /// The hardware run's phase (`None` without a start/stop sequence).
    pub phase: Option<Phase>,
    /// Robot 0's dominant style (index into the model's styles) and its weight β, 0..=1.
    pub style: Option<(usize, f64)>,
    /// The velocity command `[vx m/s, vy m/s (+ = left), wz rad/s (+ = left)]` (`None` without a
    /// command source).
    pub cmd: Option<[f64; 3]>,
    /// Robot 0's torso tilt from vertical, rad (`None` without an IMU).
    pub tilt_rad: Option<f64>,
    /// Bus errors so far: bad CRCs, missed servo replies and missed board replies.
    pub bus_errors: u64,
    /// Ticks whose work ran past their deadline so far.
    pub overruns: u64,
}

const PHASES: [Phase; 6] = [Phase::StandUp, Phase::Ready, Phase::Walking, Phase::FadeOut, Phase::Sit, Phase::Done];
const NONE: u64 = u64::MAX;

/// The latest [`StatusSnapshot`], shared between the loop (writer) and one or more readers.
#[derive(Debug)]
pub struct LiveStatus {
    /// Seqlock counter: odd while a snapshot is written, 0 before the first.
    seq: AtomicU64,
    fields: [AtomicU64; 10],
}

impl Default for LiveStatus {
    fn default() -> Self {
        Self::new()
    }
}

impl LiveStatus {
    /// Nothing published yet.
    pub fn new() -> Self {
        LiveStatus { seq: AtomicU64::new(0), fields: std::array::from_fn(|_| AtomicU64::new(0)) }
    }

    /// Publishes `s` (one writer at a time: the loop). Never blocks, never allocates.
    pub fn publish(&self, s: &StatusSnapshot) {
        let f64_or = |v: Option<f64>| v.map_or(NONE, f64::to_bits);
        let values = [
            s.t_s.to_bits(),
            s.phase.and_then(|p| PHASES.iter().position(|&q| q == p)).map_or(NONE, |i| i as u64),
            s.style.map_or(NONE, |(i, _)| i as u64),
            f64_or(s.style.map(|(_, w)| w)),
            f64_or(s.cmd.map(|c| c[0])),
            f64_or(s.cmd.map(|c| c[1])),
            f64_or(s.cmd.map(|c| c[2])),
            f64_or(s.tilt_rad),
            s.bus_errors,
            s.overruns,
        ];
        let n = self.seq.load(Ordering::Relaxed);
        self.seq.store(n | 1, Ordering::Relaxed);
        fence(Ordering::Release);
        for (a, v) in self.fields.iter().zip(values) {
            a.store(v, Ordering::Relaxed);
        }
        self.seq.store((n | 1) + 1, Ordering::Release);
    }

    /// The latest published snapshot, `None` before the first. A read that overlaps a write
    /// is retried, so the fields come from one tick.
    pub fn read(&self) -> Option<StatusSnapshot> {
        loop {
            let before = self.seq.load(Ordering::Acquire);
            if before == 0 {
                return None;
            }
            if before % 2 == 1 {
                std::hint::spin_loop();
                continue;
            }
            let v: [u64; 10] = std::array::from_fn(|i| self.fields[i].load(Ordering::Relaxed));
            fence(Ordering::Acquire);
            if self.seq.load(Ordering::Relaxed) != before {
                continue;
            }
            let f = |x: u64| (x != NONE).then(|| f64::from_bits(x));
            return Some(StatusSnapshot {
                t_s: f64::from_bits(v[0]),
                phase: (v[1] != NONE).then(|| PHASES.get(v[1] as usize).copied()).flatten(),
                style: (v[2] != NONE).then(|| (v[2] as usize, f(v[3]).unwrap_or(f64::NAN))),
                cmd: match (f(v[4]), f(v[5]), f(v[6])) {
                    (Some(a), Some(b), Some(c)) => Some([a, b, c]),
                    _ => None,
                },
                tilt_rad: f(v[7]),
                bus_errors: v[8],
                overruns: v[9],
            });
        }
    }
}

impl StatusSnapshot {
    /// The status line, e.g. `t 12.3 s  walk  style straight 1.00  cmd 0.10 m/s +0.02 m/s
    /// +0.30 rad/s  tilt 2.1°  bus errors 0  overruns 0` (the command: forward, sideways + =
    /// left, turn + = left); `styles` names the model's styles.
    pub fn line(&self, styles: &[String]) -> String {
        let mut s = format!("t {:.1} s", self.t_s);
        if let Some(p) = self.phase {
            s += &format!("  {}", p.name());
        }
        if let Some((i, w)) = self.style {
            let name = styles.get(i).map_or_else(|| format!("#{i}"), String::clone);
            s += &format!("  style {name} {w:.2}");
        }
        match self.cmd {
            Some([vx, vy, wz]) => s += &format!("  cmd {vx:.2} m/s {vy:+.2} m/s {wz:+.2} rad/s"),
            None => s += "  cmd -",
        }
        match self.tilt_rad {
            Some(a) => s += &format!("  tilt {:.1}°", a.to_degrees()),
            None => s += "  tilt -",
        }
        s += &format!("  bus errors {}  overruns {}", self.bus_errors, self.overruns);
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn snap(k: u64) -> StatusSnapshot {
        StatusSnapshot {
            t_s: k as f64 * 0.008,
            phase: Some(PHASES[(k % 6) as usize]),
            style: Some(((k % 5) as usize, (k % 100) as f64 / 100.0)),
            cmd: k.is_multiple_of(2).then_some([0.1, (k % 7) as f64 * 0.01, -0.3]),
            tilt_rad: (!k.is_multiple_of(3)).then_some(0.05),
            bus_errors: k / 7,
            overruns: k / 11,
        }
    }

    #[test]
    fn a_snapshot_reads_back_as_published() {
        let st = LiveStatus::new();
        assert_eq!(st.read(), None);
        for k in [0, 1, 2, 3, 7, 1000] {
            st.publish(&snap(k));
            assert_eq!(st.read(), Some(snap(k)));
        }
        let none = StatusSnapshot { phase: None, style: None, cmd: None, tilt_rad: None, ..snap(4) };
        st.publish(&none);
        assert_eq!(st.read(), Some(none));
    }

    #[test]
    fn a_reader_never_sees_a_torn_snapshot() {
        let st = LiveStatus::new();
        std::thread::scope(|s| {
            s.spawn(|| {
                for k in 1..200_000u64 {
                    st.publish(&snap(k));
                }
            });
            let mut seen = 0;
            while seen < 2_000 {
                if let Some(r) = st.read() {
                    let k = (r.t_s / 0.008).round() as u64;
                    assert_eq!(r, snap(k), "fields of one tick");
                    seen += 1;
                }
            }
        });
    }

    #[test]
    fn the_line_names_every_figure() {
        let styles = vec!["straight".to_string(), "left".to_string()];
        let s = StatusSnapshot {
            t_s: 12.34,
            phase: Some(Phase::Walking),
            style: Some((1, 0.5)),
            cmd: Some([0.1, -0.02, 0.3]),
            tilt_rad: Some(2f64.to_radians()),
            bus_errors: 3,
            overruns: 1,
        };
        assert_eq!(
            s.line(&styles),
            "t 12.3 s  walk  style left 0.50  cmd 0.10 m/s -0.02 m/s +0.30 rad/s  tilt 2.0°  bus errors 3  overruns 1"
        );
        let bare = StatusSnapshot { phase: None, style: None, cmd: None, tilt_rad: None, ..s };
        assert_eq!(bare.line(&styles), "t 12.3 s  cmd -  tilt -  bus errors 3  overruns 1");
    }
}
