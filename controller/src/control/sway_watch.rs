//! The sway watch (`[feedback.sway]`): a robot that sways or tips well beyond what the gait
//! does on the robots it was tuned on gets the gyro balance ([`super::balance`],
//! `[feedback.gyro]`'s gains) switched on for the rest of the run.
//!
//! Stiff, lightly damped servos on a slow bus (on the xm430 model, `sweep --randomize` draws
//! with mostly servo kp 1.1–1.3×, back-EMF damping 0.7–0.8× and 2–3 ticks of latency) tip the
//! robot back by more than 0.08 rad beyond its standing tilt as the gait fades in (the nominal
//! robots: at most 0.05 rad), and then the open-loop gait's sideways sway grows from cycle to
//! cycle until the robot falls sideways or backwards, 4–22 s into the walk. With the gyro
//! balance on they walk. The nominal robots stay within the bounds (the shipped walk, its
//! styles, turns, commands, goals and scenes on both servo models), so on them nothing changes.
//!
//! While the robot stands before the gait (the start-up ramp on `synergait sim`, the stand-up
//! and the wait for the start on `synergait run`) each tick low-passes the torso's pitch and roll
//! (IMU, over `measure_s`): the standing tilt, frozen when the gait starts. From then on a tick
//! whose torso tilt differs from it by more than `roll_rad` in roll (either way), `back_rad`
//! leaning back or `forward_rad` leaning forward trips the watch; the gyro balance then fades in
//! over `fade_s` (on top of the gait's own weight) and stays on. The watch judges the robot, not
//! a push: it watches for `watch_s` from the start of the gait and then stops. With
//! `[feedback.gyro]` on, the watch changes nothing (the balance already runs).
//!
//! Frames as [`super::feedback`]: pitch about +Y (+ = forward), roll about +X (+ = to the
//! right). Units: radians, seconds. Fixed-size state: the tick does not allocate.

use serde::Deserialize;

/// `[feedback.sway]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SwayConfig {
    /// On/off.
    pub enabled: bool,
    /// Roll (either way) beyond the standing tilt that trips the watch, rad.
    pub roll_rad: f64,
    /// Backward pitch beyond the standing tilt that trips it, rad.
    pub back_rad: f64,
    /// Forward pitch beyond the standing tilt that trips it, rad.
    pub forward_rad: f64,
    /// Time constant of the standing tilt's low-pass, s.
    pub measure_s: f64,
    /// Once tripped, the gyro balance fades in over this, s (0: at once).
    pub fade_s: f64,
    /// The watch judges the robot over this long from the start of the gait, s, and then
    /// stops watching (0: the whole run).
    pub watch_s: f64,
}

impl Default for SwayConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            roll_rad: 0.15,
            back_rad: 0.08,
            forward_rad: 0.3,
            measure_s: 0.25,
            fade_s: 0.0,
            watch_s: 8.0,
        }
    }
}

impl SwayConfig {
    /// Range checks: `Err((key, reason))`.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let range = |k: &str, v: f64, lo: f64, hi: f64| super::config::check_range("feedback.sway", k, v, lo, hi);
        range("roll_rad", self.roll_rad, 0.01, 1.5)?;
        range("back_rad", self.back_rad, 0.01, 1.5)?;
        range("forward_rad", self.forward_rad, 0.01, 1.5)?;
        range("measure_s", self.measure_s, 0.01, 5.0)?;
        range("fade_s", self.fade_s, 0.0, 10.0)?;
        range("watch_s", self.watch_s, 0.0, 1e6)
    }
}

/// What the sway watch saw.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct SwayReport {
    /// The watch runs: on in the config, on a robot with the leg joints the gyro balance drives
    /// (a robot without them, e.g. a planar leg with pitch joints only, runs without it).
    pub active: bool,
    /// Loop time the watch tripped, s (`None`: it did not, or it is off).
    pub tripped_s: Option<f64>,
    /// The torso's (pitch, roll) beyond the standing tilt in the tick it tripped, rad.
    pub excess_rad: Option<[f64; 2]>,
}

/// One robot's sway watch.
#[derive(Debug, Clone)]
pub struct SwayWatch {
    cfg: SwayConfig,
    /// Low-passed standing (pitch, roll), rad.
    stand: Option<[f64; 2]>,
    /// True once the gait has run: the standing tilt is kept (a sit after the walk does not
    /// measure again).
    frozen: bool,
    /// Loop time the gait started, s.
    started: Option<f64>,
    /// Time it tripped, s, and the excess then.
    tripped: Option<(f64, [f64; 2])>,
    /// Gyro balance weight, 0..1.
    weight: f64,
}

impl SwayWatch {
    /// The watch as `cfg` says.
    pub fn new(cfg: &SwayConfig) -> Self {
        Self { cfg: *cfg, stand: None, frozen: false, started: None, tripped: None, weight: 0.0 }
    }

    /// Updates at loop time `t` (s) over the control period `dt` (s) from the torso's `tilt`
    /// (pitch, roll, rad; `None` without an IMU): measures the standing tilt while `!walking`,
    /// watches once the gait runs.
    pub fn observe(&mut self, t: f64, dt: f64, walking: bool, tilt: Option<(f64, f64)>) {
        if !self.cfg.enabled {
            return;
        }
        if self.tripped.is_none() {
            self.watch(t, dt, walking, tilt);
        }
        if self.tripped.is_some() {
            let step = if self.cfg.fade_s > 0.0 { dt / self.cfg.fade_s } else { 1.0 };
            self.weight = (self.weight + step).min(1.0);
        }
    }

    /// [`SwayWatch::observe`] before it has tripped.
    fn watch(&mut self, t: f64, dt: f64, walking: bool, tilt: Option<(f64, f64)>) {
        let Some((pitch, roll)) = tilt.filter(|(p, r)| p.is_finite() && r.is_finite()) else {
            return;
        };
        if !walking {
            if !self.frozen {
                let a = (dt / self.cfg.measure_s).min(1.0);
                self.stand =
                    Some(self.stand.map_or([pitch, roll], |s| [s[0] + a * (pitch - s[0]), s[1] + a * (roll - s[1])]));
            }
            return;
        }
        // The first walking tick freezes the standing tilt (a robot without an IMU reading
        // before the gait takes its first one).
        let s = *self.stand.get_or_insert([pitch, roll]);
        self.frozen = true;
        let from = *self.started.get_or_insert(t);
        if self.cfg.watch_s > 0.0 && t - from > self.cfg.watch_s {
            return;
        }
        let e = [pitch - s[0], roll - s[1]];
        if e[1].abs() > self.cfg.roll_rad || -e[0] > self.cfg.back_rad || e[0] > self.cfg.forward_rad {
            self.tripped = Some((t, e));
        }
    }

    /// The gyro balance's weight, 0..1 (0 until the watch trips, then fading in over `fade_s`).
    pub fn weight(&self) -> f64 {
        self.weight
    }

    /// What it saw.
    pub fn report(&self) -> SwayReport {
        SwayReport {
            active: self.cfg.enabled,
            tripped_s: self.tripped.map(|t| t.0),
            excess_rad: self.tripped.map(|t| t.1),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.008;

    /// A watch that stood 2 s at (pitch, roll) `stand`, rad.
    fn stood(cfg: &SwayConfig, stand: (f64, f64)) -> SwayWatch {
        let mut w = SwayWatch::new(cfg);
        for k in 0..250 {
            w.observe(k as f64 * DT, DT, false, Some(stand));
        }
        w
    }

    fn on() -> SwayConfig {
        SwayConfig { enabled: true, ..Default::default() }
    }

    #[test]
    fn a_roll_beyond_the_bound_trips_it_and_the_balance_fades_in_and_stays() {
        // Standing 0.05 rad back and 0.01 rad to the right.
        let mut w = stood(&SwayConfig { fade_s: 0.5, ..on() }, (-0.05, 0.01));
        // Walking within the bounds of the standing tilt: nothing.
        for (k, roll) in [0.1, -0.13, 0.15].into_iter().enumerate() {
            w.observe(2.0 + k as f64 * DT, DT, true, Some((-0.05, roll)));
        }
        assert_eq!(w.weight(), 0.0);
        assert_eq!(w.report(), SwayReport { active: true, ..SwayReport::default() });
        // 0.17 rad to the left of the standing roll.
        w.observe(3.0, DT, true, Some((-0.05, -0.16)));
        let r = w.report();
        assert_eq!(r.tripped_s, Some(3.0));
        let e = r.excess_rad.unwrap();
        assert!(e[0].abs() < 1e-12 && (e[1] + 0.17).abs() < 1e-9, "{e:?}");
        // Fades in over fade_s (0.5 s) from the tick it trips, whatever the tilt does, then
        // stays at 1.
        assert!((w.weight() - DT / 0.5).abs() < 1e-12, "{}", w.weight());
        w.observe(3.0 + DT, DT, true, Some((-0.05, 0.01)));
        assert!((w.weight() - 2.0 * DT / 0.5).abs() < 1e-12, "{}", w.weight());
        for k in 0..100 {
            w.observe(3.1 + k as f64 * DT, DT, k % 2 == 0, Some((0.0, 0.0)));
        }
        assert_eq!(w.weight(), 1.0);
        assert_eq!(w.report(), r, "the first trip is kept");
    }

    #[test]
    fn pitch_bounds_back_and_forward_are_their_own() {
        let cfg = SwayConfig { back_rad: 0.08, forward_rad: 0.15, ..on() };
        assert_eq!(on().fade_s, 0.0, "at once as shipped");
        // 0.1 rad forward of the standing tilt: within the forward bound.
        let mut w = stood(&cfg, (-0.05, 0.0));
        w.observe(2.0, DT, true, Some((0.05, 0.0)));
        assert_eq!(w.report().tripped_s, None);
        // 0.1 rad back: beyond the backward bound.
        w.observe(2.1, DT, true, Some((-0.15, 0.0)));
        assert_eq!(w.report().tripped_s, Some(2.1));
        assert_eq!(w.weight(), 1.0, "at once with fade_s 0");
        // 0.16 rad forward trips too.
        let mut w = stood(&cfg, (-0.05, 0.0));
        w.observe(2.0, DT, true, Some((0.11, 0.0)));
        assert_eq!(w.report().tripped_s, Some(2.0));
    }

    #[test]
    fn the_standing_tilt_is_frozen_when_the_gait_starts() {
        let mut w = stood(&on(), (0.0, 0.0));
        w.observe(2.0, DT, true, Some((0.0, 0.1)));
        // Standing again (a sit, a pause) at a new tilt is not measured: 0.16 rad of roll from
        // the first standing tilt trips it, though the robot stood at 0.1 just before.
        for k in 0..250 {
            w.observe(3.0 + k as f64 * DT, DT, false, Some((0.0, 0.1)));
        }
        assert_eq!(w.report().tripped_s, None, "standing does not trip it");
        w.observe(5.0, DT, true, Some((0.0, 0.16)));
        assert_eq!(w.report().tripped_s, Some(5.0));
    }

    #[test]
    fn it_stops_watching_after_watch_s_of_walking() {
        let cfg = SwayConfig { watch_s: 8.0, ..on() };
        // The gait starts at 2 s: a tilt at 9.9 s trips it, the same tilt at 10.1 s does not.
        for (at, trips) in [(9.9, true), (10.1, false)] {
            let mut w = stood(&cfg, (0.0, 0.0));
            w.observe(2.0, DT, true, Some((0.0, 0.0)));
            w.observe(at, DT, true, Some((0.0, 0.3)));
            assert_eq!(w.report().tripped_s.is_some(), trips, "at {at} s");
        }
        // 0: the whole run.
        let mut w = stood(&SwayConfig { watch_s: 0.0, ..on() }, (0.0, 0.0));
        w.observe(2.0, DT, true, Some((0.0, 0.0)));
        w.observe(500.0, DT, true, Some((0.0, 0.3)));
        assert_eq!(w.report().tripped_s, Some(500.0));
    }

    #[test]
    fn switched_off_or_without_an_imu_nothing_happens() {
        let mut off = stood(&SwayConfig::default(), (0.0, 0.0));
        off.observe(2.0, DT, true, Some((-1.0, 1.0)));
        assert_eq!((off.weight(), off.report()), (0.0, SwayReport::default()), "off: not active");
        let mut blind = SwayWatch::new(&on());
        for k in 0..500 {
            blind.observe(k as f64 * DT, DT, k > 250, None);
        }
        blind.observe(4.0, DT, true, Some((f64::NAN, 1.0)));
        assert_eq!((blind.weight(), blind.report()), (0.0, SwayReport { active: true, ..SwayReport::default() }));
    }

    #[test]
    fn bad_values_name_the_key() {
        let c = SwayConfig { roll_rad: 0.0, ..Default::default() };
        assert_eq!(c.validate().unwrap_err().0, "feedback.sway.roll_rad");
        let c = SwayConfig { fade_s: -1.0, ..Default::default() };
        assert_eq!(c.validate().unwrap_err().0, "feedback.sway.fade_s");
        let c = SwayConfig { back_rad: f64::NAN, ..Default::default() };
        assert_eq!(c.validate().unwrap_err().0, "feedback.sway.back_rad");
        assert!(SwayConfig::default().validate().is_ok());
    }
}
