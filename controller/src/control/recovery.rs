//! Push recovery (`[feedback.recover]`): a mode that exists only while the robot recovers from a
//! push, so the normal gait keeps its feet apart and its rhythm.
//!
//! It starts when the capture point's error (see [`super::capture_point`]) exceeds `lateral_m`
//! sideways or `backward_m` backwards, and ends once the error has stayed under `release` × that
//! bound for `hold_s`. While it lasts:
//! - **Sideways**: the leg on the side the robot is pushed towards should step out. While it
//!   stands, the oscillator phase is advanced by `advance_cycles_s` (cycles per second on top of
//!   the gait's own rate) so the other leg's swing ends sooner and the pushed-side leg lifts
//!   next; while it swings the phase runs at the gait's rate. The step adjustment may then move
//!   the pushed-side foot out by up to `reach_m` (instead of `[feedback.step].max_m`) and the
//!   other foot in, under the body, by up to `cross_m` (instead of `max_inward_m`).
//! - **Backwards**: the phase is advanced by `back_advance_cycles_s` so the next step (which the
//!   step adjustment moves back) comes sooner.
//! - **Both**: the knees flex by `crouch_rad` (hips and ankles take half each, so the feet stay
//!   flat under the hips), lowering the centre of mass, faded in and out over `fade_s`.
//!
//! Frames: the torso's heading frame, x forward, y left, metres; joint targets in the bus frame
//! (signs in [`super::leg_joints`]). Radians, metres, seconds; fixed-size state, the tick does
//! not allocate.

use serde::Deserialize;

use super::leg_joints::{add, LegJoints, ANK_PITCH_SIGN, HIP_PITCH_SIGN, KNEE_SIGN};

/// `[feedback.recover]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecoverConfig {
    /// On/off.
    pub enabled: bool,
    /// Sideways capture-point error that starts a sideways recovery, m.
    pub lateral_m: f64,
    /// Backward capture-point error that starts a backward recovery, m.
    pub backward_m: f64,
    /// The recovery ends when the error stays under this fraction of its start bound, 0..1.
    pub release: f64,
    /// ... for this long, s.
    pub hold_s: f64,
    /// Phase advance while the pushed-side leg stands (sideways), cycles/s.
    pub advance_cycles_s: f64,
    /// Phase advance during a backward recovery, cycles/s.
    pub back_advance_cycles_s: f64,
    /// Largest outward shift of the pushed-side foot while recovering sideways, m.
    pub reach_m: f64,
    /// Largest shift of the other foot towards (and past) the pushed-side one, m.
    pub cross_m: f64,
    /// Extra knee flexion while recovering, rad (hip and ankle pitch take half each).
    pub crouch_rad: f64,
    /// Fade time of the crouch, s.
    pub fade_s: f64,
}

impl Default for RecoverConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            lateral_m: 0.03,
            backward_m: 0.03,
            release: 0.5,
            hold_s: 0.3,
            advance_cycles_s: 1.0,
            back_advance_cycles_s: 0.0,
            reach_m: 0.05,
            cross_m: 0.01,
            crouch_rad: 0.0,
            fade_s: 0.1,
        }
    }
}

impl RecoverConfig {
    /// Range checks: `Err((key, reason))`.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let range = |k: &str, v: f64, lo: f64, hi: f64| super::config::check_range("feedback.recover", k, v, lo, hi);
        range("lateral_m", self.lateral_m, 0.001, 1.0)?;
        range("backward_m", self.backward_m, 0.001, 1.0)?;
        range("release", self.release, 0.0, 1.0)?;
        range("hold_s", self.hold_s, 0.0, 10.0)?;
        range("advance_cycles_s", self.advance_cycles_s, 0.0, 20.0)?;
        range("back_advance_cycles_s", self.back_advance_cycles_s, 0.0, 20.0)?;
        range("reach_m", self.reach_m, 0.0, 0.15)?;
        range("cross_m", self.cross_m, 0.0, 0.1)?;
        range("crouch_rad", self.crouch_rad, 0.0, 0.8)?;
        range("fade_s", self.fade_s, 0.0, 2.0)
    }
}

/// What a recovery answers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Push {
    /// Towards this leg's side (0 right, 1 left).
    Sideways(usize),
    /// Backwards.
    Backward,
}

/// The recovery's state.
#[derive(Debug, Clone)]
pub struct Recovery {
    cfg: RecoverConfig,
    push: Option<Push>,
    calm_since: Option<f64>,
    crouch: f64,
    count: u64,
}

impl Recovery {
    /// Recovery as `cfg` says (idle).
    pub fn new(cfg: &RecoverConfig) -> Self {
        Self { cfg: *cfg, push: None, calm_since: None, crouch: 0.0, count: 0 }
    }

    /// The push being recovered from, if any.
    pub fn push(&self) -> Option<Push> {
        self.push
    }

    /// Recoveries started so far.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Updates at loop time `t` (s, control period `dt`) with the capture-point error `cp`
    /// (m, x forward, y left); `armed` false (before the gait runs) never starts one.
    pub fn update(&mut self, t: f64, dt: f64, cp: [f64; 2], armed: bool) {
        let q = self.cfg;
        if !q.enabled {
            return;
        }
        match self.push {
            None if armed && cp[1].abs() > q.lateral_m => {
                self.push = Some(Push::Sideways(usize::from(cp[1] > 0.0)));
                self.count += 1;
            }
            None if armed && -cp[0] > q.backward_m => {
                self.push = Some(Push::Backward);
                self.count += 1;
            }
            Some(p) => {
                let calm = match p {
                    Push::Sideways(_) => cp[1].abs() < q.release * q.lateral_m,
                    Push::Backward => -cp[0] < q.release * q.backward_m,
                };
                match (calm, self.calm_since) {
                    (false, _) => self.calm_since = None,
                    (true, None) => self.calm_since = Some(t),
                    (true, Some(c)) if t - c >= q.hold_s => {
                        self.push = None;
                        self.calm_since = None;
                    }
                    _ => {}
                }
            }
            None => {}
        }
        let target = if self.push.is_some() { 1.0 } else { 0.0 };
        let a = if q.fade_s > 0.0 { (dt / q.fade_s).min(1.0) } else { 1.0 };
        self.crouch += (target - self.crouch).clamp(-a, a);
    }

    /// Phase advance for this tick, cycles, with the legs' swing weights `swing` (right, left;
    /// 0..1) of the last tick.
    pub fn phase_advance(&self, swing: [f64; 2], dt: f64) -> f64 {
        match self.push {
            Some(Push::Sideways(leg)) if swing[leg] <= 0.0 => self.cfg.advance_cycles_s * dt,
            Some(Push::Backward) => self.cfg.back_advance_cycles_s * dt,
            _ => 0.0,
        }
    }

    /// The step adjustment's sideways limits per leg (right, left) as (outward, inward), m,
    /// while recovering sideways; `None` otherwise.
    pub fn lateral_limits(&self) -> Option<[[f64; 2]; 2]> {
        let Some(Push::Sideways(p)) = self.push else {
            return None;
        };
        let mut lim = [[0.0; 2]; 2];
        for (leg, l) in lim.iter_mut().enumerate() {
            // The pushed-side leg reaches out; the other may come in under the body.
            *l = if leg == p { [self.cfg.reach_m, 0.0] } else { [0.0, self.cfg.cross_m] };
        }
        Some(lim)
    }

    /// Adds the crouch to `cmds` (bus order, rad), scaled by `gain` (the gait's weight).
    pub fn apply(&self, legs: &LegJoints, gain: f64, cmds: &mut [f64]) {
        let c = self.cfg.crouch_rad * self.crouch * gain;
        if c == 0.0 {
            return;
        }
        for leg in 0..2 {
            // Hip flexes (p −c/2), knee flexes (p +c), ankle (p −c/2): the sole stays parallel.
            add(cmds, legs.hip_pitch[leg], HIP_PITCH_SIGN[leg] * -0.5 * c);
            add(cmds, legs.knee[leg], KNEE_SIGN[leg] * c);
            add(cmds, legs.ank_pitch[leg], ANK_PITCH_SIGN[leg] * -0.5 * c);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn on() -> RecoverConfig {
        RecoverConfig { enabled: true, crouch_rad: 0.2, fade_s: 0.0, ..Default::default() }
    }

    #[test]
    fn a_push_to_the_left_hurries_the_left_leg_into_its_swing_and_ends_when_calm() {
        let mut r = Recovery::new(&on());
        let dt = 0.01;
        r.update(0.0, dt, [0.0, 0.02], true);
        assert_eq!(r.push(), None, "under the bound");
        r.update(0.01, dt, [0.0, 0.05], true);
        assert_eq!(r.push(), Some(Push::Sideways(1)));
        // The right leg swings (the left stands): advance; the left swings: the gait's rate.
        assert!((r.phase_advance([1.0, 0.0], dt) - 0.01).abs() < 1e-12);
        assert_eq!(r.phase_advance([0.0, 0.5], dt), 0.0);
        let lim = r.lateral_limits().unwrap();
        assert_eq!(lim[1], [0.05, 0.0], "the left foot reaches out");
        assert_eq!(lim[0], [0.0, 0.01], "the right foot comes in by cross_m");
        // Calm (under release × bound) for hold_s: over.
        let mut t = 0.02;
        while t < 0.5 {
            r.update(t, dt, [0.0, 0.01], true);
            t += dt;
        }
        assert_eq!(r.push(), None);
        assert_eq!(r.count(), 1);
        assert!(r.lateral_limits().is_none());
    }

    #[test]
    fn backward_pushes_and_the_crouch() {
        let legs = LegJoints { hip_roll: [0, 1], hip_pitch: [2, 3], knee: [4, 5], ank_pitch: [6, 7], ank_roll: [8, 9] };
        let mut r = Recovery::new(&RecoverConfig { back_advance_cycles_s: 2.0, ..on() });
        let mut cmds = [0.0; 10];
        r.apply(&legs, 1.0, &mut cmds);
        assert!(cmds.iter().all(|c| *c == 0.0), "idle: no crouch");
        r.update(0.0, 0.01, [-0.05, 0.0], false);
        assert_eq!(r.push(), None, "not armed");
        r.update(0.0, 0.01, [-0.05, 0.0], true);
        assert_eq!(r.push(), Some(Push::Backward));
        assert!((r.phase_advance([0.0, 0.0], 0.01) - 0.02).abs() < 1e-12);
        r.apply(&legs, 1.0, &mut cmds);
        // Right knee bus −c (flexion), right hip bus +c/2, right ankle bus −c/2; left mirrored.
        assert!((cmds[4] + 0.2).abs() < 1e-12 && (cmds[5] - 0.2).abs() < 1e-12, "{cmds:?}");
        assert!((cmds[2] - 0.1).abs() < 1e-12 && (cmds[6] + 0.1).abs() < 1e-12, "{cmds:?}");
        assert!(cmds[0] == 0.0 && cmds[8] == 0.0, "no roll: {cmds:?}");
        let mut off = Recovery::new(&RecoverConfig::default());
        off.update(0.0, 0.01, [-0.5, 0.5], true);
        assert_eq!(off.push(), None, "off: never");
    }

    #[test]
    fn validation_names_the_key() {
        let (k, r) = RecoverConfig { reach_m: 0.3, ..Default::default() }.validate().unwrap_err();
        assert_eq!(k, "feedback.recover.reach_m");
        assert!(r.contains("0.3"), "{r}");
    }
}
