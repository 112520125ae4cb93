//! The stability stop (`[feedback.stop]`): when the torso tilts further than `tilt_rad` beyond
//! the gait's nominal (sideways or backwards; sideways `roll_tilt_rad` if set; forwards the bound is `forward_tilt_rad`, since a
//! robot walking forwards catches a forward push by stepping on, and standing would not), or the capture point moves further than `capture_m` (see
//! [`super::capture_point`]), the gait pauses: its weight against the standing pose falls to 0
//! over `stop_s`, the robot stands until the error has stayed under both bounds for `hold_s`,
//! then the gait comes back over `resume_s` (smoothstep; the restart's own transient does not
//! stop it again: a stop needs the gait back at full weight). Counted in the summary
//! (`stability_stops`: count, first and last time, time paused).
//! Units: radians, metres, seconds; fixed-size state.

use serde::{Deserialize, Serialize};

use super::smoothstep;

/// `[feedback.stop]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StopConfig {
    /// On/off.
    pub enabled: bool,
    /// Tilt beyond the nominal (roll either way, or pitch backwards) that stops the gait, rad.
    pub tilt_rad: f64,
    /// Forward pitch beyond the nominal that stops the gait, rad.
    pub forward_tilt_rad: f64,
    /// Roll (either way) beyond the nominal that stops the gait, rad (unset: `tilt_rad`).
    pub roll_tilt_rad: Option<f64>,
    /// Capture-point error (either axis) that stops the gait, m.
    pub capture_m: f64,
    /// Time for the gait to fade out, s.
    pub stop_s: f64,
    /// Time the error must stay under both bounds before the gait resumes, s.
    pub hold_s: f64,
    /// Time for the gait to fade back in, s.
    pub resume_s: f64,
}

impl Default for StopConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            tilt_rad: 0.25,
            forward_tilt_rad: 0.25,
            roll_tilt_rad: None,
            capture_m: 0.08,
            stop_s: 0.1,
            hold_s: 0.5,
            resume_s: 1.0,
        }
    }
}

impl StopConfig {
    /// Range checks: `Err((key, reason))`.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let range = |k: &str, v: f64, lo: f64, hi: f64| super::config::check_range("feedback.stop", k, v, lo, hi);
        range("tilt_rad", self.tilt_rad, 0.01, 1.5)?;
        range("forward_tilt_rad", self.forward_tilt_rad, 0.01, 1.5)?;
        if let Some(r) = self.roll_tilt_rad {
            range("roll_tilt_rad", r, 0.01, 1.5)?;
        }
        range("capture_m", self.capture_m, 0.001, 1.0)?;
        range("stop_s", self.stop_s, 0.0, 5.0)?;
        range("hold_s", self.hold_s, 0.0, 30.0)?;
        range("resume_s", self.resume_s, 0.0, 30.0)
    }
}

/// What the stability stop did over a run.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct StopReport {
    /// Stops.
    pub count: u64,
    /// Loop time of the first stop, s.
    pub first_s: Option<f64>,
    /// Loop time of the last stop, s.
    pub last_s: Option<f64>,
    /// Time the gait was paused (not at full weight because of a stop), s.
    pub paused_s: f64,
}

/// Where the stop is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum State {
    Walking,
    /// Fading out / standing since the stop at this time; the error has been under the bounds
    /// since the second time (if it is).
    Stopped {
        at: f64,
        calm_since: Option<f64>,
    },
    /// Fading back in since this time.
    Resuming {
        at: f64,
    },
}

/// The stability stop's state.
#[derive(Debug, Clone)]
pub struct StabilityStop {
    cfg: StopConfig,
    state: State,
    scale: f64,
    report: StopReport,
}

impl StabilityStop {
    /// A stop as `cfg` says (walking).
    pub fn new(cfg: &StopConfig) -> Self {
        Self { cfg: *cfg, state: State::Walking, scale: 1.0, report: StopReport::default() }
    }

    /// Updates at loop time `t` (s, control period `dt`) with the torso's tilt error beyond the
    /// nominal, `[pitch, roll]` (rad, + = forward / to the right), and the capture-point error
    /// (m, the larger axis); `armed` false (before the gait runs) never stops. Returns the gait's
    /// weight, 0..1.
    pub fn update(&mut self, t: f64, dt: f64, tilt: [f64; 2], capture: f64, armed: bool) -> f64 {
        let q = self.cfg;
        if !q.enabled {
            return 1.0;
        }
        let [pitch, roll] = tilt;
        let over = roll.abs() > q.roll_tilt_rad.unwrap_or(q.tilt_rad)
            || -pitch > q.tilt_rad
            || pitch > q.forward_tilt_rad
            || capture.abs() > q.capture_m;
        self.state = match self.state {
            State::Walking if over && armed => {
                self.report.count += 1;
                self.report.first_s.get_or_insert(t);
                self.report.last_s = Some(t);
                State::Stopped { at: t, calm_since: None }
            }
            State::Stopped { at, calm_since } => match (over, calm_since) {
                (true, _) => State::Stopped { at, calm_since: None },
                (false, None) => State::Stopped { at, calm_since: Some(t) },
                (false, Some(c)) if t - c >= q.hold_s && t - at >= q.stop_s => State::Resuming { at: t },
                (false, c) => State::Stopped { at, calm_since: c },
            },
            State::Resuming { at } if t - at >= q.resume_s => State::Walking,
            s => s,
        };
        let from = self.scale;
        self.scale = match self.state {
            State::Walking => 1.0,
            State::Stopped { .. } => {
                if q.stop_s > 0.0 {
                    (from - dt / q.stop_s).max(0.0)
                } else {
                    0.0
                }
            }
            State::Resuming { at } => {
                if q.resume_s > 0.0 {
                    smoothstep((t - at) / q.resume_s)
                } else {
                    1.0
                }
            }
        };
        if self.scale < 1.0 {
            self.report.paused_s += dt;
        }
        self.scale
    }

    /// The gait's weight from the last update, 0..1.
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// True while stopped or resuming.
    pub fn active(&self) -> bool {
        self.state != State::Walking
    }

    /// What it did so far.
    pub fn report(&self) -> StopReport {
        self.report
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_large_tilt_stops_holds_and_resumes() {
        let cfg =
            StopConfig { enabled: true, tilt_rad: 0.2, stop_s: 0.1, hold_s: 0.5, resume_s: 1.0, ..Default::default() };
        let mut s = StabilityStop::new(&cfg);
        let dt = 0.01;
        let mut t = 0.0;
        let mut step = |s: &mut StabilityStop, tilt: f64, n: usize| {
            for _ in 0..n {
                t += dt;
                s.update(t, dt, [-tilt, 0.0], 0.0, true);
            }
            s.scale()
        };
        assert_eq!(step(&mut s, 0.05, 10), 1.0, "under the bound: walking");
        assert_eq!(step(&mut s, 0.3, 20), 0.0, "over it: faded out within stop_s");
        assert!(s.active());
        assert_eq!(step(&mut s, 0.05, 40), 0.0, "holding for hold_s");
        let mid = step(&mut s, 0.05, 70);
        assert!(mid > 0.0 && mid < 1.0, "resuming: {mid}");
        assert_eq!(step(&mut s, 0.05, 60), 1.0, "walking again");
        let r = s.report();
        assert_eq!(r.count, 1);
        assert!((r.first_s.unwrap() - 0.11).abs() < 1e-9, "{r:?}");
        assert!(r.paused_s > 1.4 && r.paused_s < 1.8, "{r:?}");
    }

    #[test]
    fn a_capture_point_error_stops_only_when_armed_and_on() {
        let cfg = StopConfig { enabled: true, capture_m: 0.05, ..Default::default() };
        let mut s = StabilityStop::new(&cfg);
        assert_eq!(s.update(0.0, 0.01, [0.0; 2], 0.1, false), 1.0, "not armed");
        assert!(s.update(0.01, 0.01, [0.0; 2], 0.1, true) < 1.0, "armed");
        let mut off = StabilityStop::new(&StopConfig::default());
        assert_eq!(off.update(0.0, 0.01, [1.0; 2], 1.0, true), 1.0);
        assert_eq!(off.report().count, 0);
    }

    #[test]
    fn forward_tilts_have_their_own_bound() {
        let cfg = StopConfig { enabled: true, tilt_rad: 0.1, forward_tilt_rad: 0.5, ..Default::default() };
        let mut s = StabilityStop::new(&cfg);
        assert_eq!(s.update(0.0, 0.01, [0.3, 0.0], 0.0, true), 1.0, "0.3 rad forward: under its bound");
        assert!(!s.active());
        assert!(s.update(0.01, 0.01, [0.0, -0.15], 0.0, true) < 1.0, "0.15 rad of roll to the left: stopped");
        let mut b = StabilityStop::new(&cfg);
        assert!(b.update(0.0, 0.01, [-0.15, 0.0], 0.0, true) < 1.0, "0.15 rad backwards: stopped");
        let mut f = StabilityStop::new(&cfg);
        assert!(f.update(0.0, 0.01, [0.6, 0.0], 0.0, true) < 1.0, "0.6 rad forward: stopped");
    }

    #[test]
    fn roll_may_have_its_own_bound() {
        let cfg = StopConfig { enabled: true, tilt_rad: 0.1, roll_tilt_rad: Some(0.5), ..Default::default() };
        let mut s = StabilityStop::new(&cfg);
        assert_eq!(s.update(0.0, 0.01, [0.0, 0.3], 0.0, true), 1.0, "0.3 rad of roll: under its own bound");
        assert!(s.update(0.01, 0.01, [-0.15, 0.0], 0.0, true) < 1.0, "0.15 rad backwards: stopped");
        let mut r = StabilityStop::new(&cfg);
        assert!(r.update(0.0, 0.01, [0.0, -0.6], 0.0, true) < 1.0, "0.6 rad of roll: stopped");
    }

    #[test]
    fn validation_names_the_key() {
        let (k, r) = StopConfig { hold_s: -1.0, ..Default::default() }.validate().unwrap_err();
        assert_eq!(k, "feedback.stop.hold_s");
        assert!(r.contains("-1"), "{r}");
    }
}
