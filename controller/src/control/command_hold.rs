//! Holding a velocity command: its turn rate as a yaw rate held on the robot's own heading
//! estimate, and its forward speed against the estimated speed over the floor
//! (`[behaviour.command.hold]`).
//!
//! While the robot walks by a command `(vx, vy, wz)`:
//!
//! - **heading**: a reference heading ψ_ref starts at the measured heading ψ when the command
//!   starts (or the gait starts again after standing) and turns at `wz`; the turn blend is the
//!   command's feed-forward `wz / ω_max` plus `heading_gain · (ψ_ref − ψ)`. With `wz = 0` the
//!   robot keeps the heading it had; with `wz ≠ 0` it turns at `wz` as far as its styles can. ψ_ref
//!   is kept within `max_error_rad` of ψ, so a turn the styles cannot follow does not wind up.
//! - **forward**: the forward speed the style blend is set for is `vx + forward_gain · max(0, vx
//!   − v_fwd)`, with v_fwd the estimated velocity over the floor along the heading (at most
//!   `max_forward_mps`), so a sideways or on-the-spot command that drifts backwards steps forward
//!   a little against it. It only adds speed: there is no backward style to undo forward drift,
//!   and a walk the estimate reads as too fast is left as the speed map sets it.
//!
//! ψ and the velocity are the loop's pose estimate ([`super::sense::Sense::pose`],
//! `odometry.source`: leg odometry with the IMU yaw by default), else the IMU yaw. Nothing
//! here allocates. Units: rad, rad/s, m/s, s.

use serde::Deserialize;

use firmware_bridge::sensors::wrap_angle;

use super::command::VelocityCommand;

/// `[behaviour.command.hold]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HoldConfig {
    /// On/off.
    pub enabled: bool,
    /// Turn blend per rad of heading error (ψ_ref − ψ), 1/rad.
    pub heading_gain: f64,
    /// Largest heading error the reference is let run ahead of the robot, rad (> 0).
    pub max_error_rad: f64,
    /// Forward speed added per m/s of estimated forward speed below the commanded one, 1 (0:
    /// off; it only adds speed).
    pub forward_gain: f64,
}

impl Default for HoldConfig {
    fn default() -> Self {
        HoldConfig { enabled: false, heading_gain: 2.0, max_error_rad: 0.5, forward_gain: 0.0 }
    }
}

impl HoldConfig {
    /// Range checks: `Err((key, reason))` with the key under `behaviour.command.hold`.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let key = |k: &str| format!("behaviour.command.hold.{k}");
        for (k, v) in [("heading_gain", self.heading_gain), ("forward_gain", self.forward_gain)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err((key(k), format!("expected a finite number >= 0, found {v}")));
            }
        }
        if !(self.max_error_rad.is_finite() && self.max_error_rad > 0.0) {
            return Err((key("max_error_rad"), format!("expected rad > 0, found {}", self.max_error_rad)));
        }
        Ok(())
    }
}

/// What the hold asks of the command's morph this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HoldOutput {
    /// Turn blend added to the command's feed-forward, signed (+ = left).
    pub turn: f64,
    /// The forward speed the style blend is set for, m/s.
    pub vx: f64,
}

/// The hold's state for one robot (see the module docs).
#[derive(Debug, Clone)]
pub struct CommandHold {
    cfg: HoldConfig,
    /// A reference is running.
    active: bool,
    /// The reference heading, rad, on the unwrapped scale of `yaw`.
    psi_ref: f64,
    /// The measured heading, unwrapped, rad.
    yaw: f64,
    /// The last wrapped reading, rad.
    yaw_prev: Option<f64>,
}

impl CommandHold {
    /// A hold running `cfg`, idle.
    pub fn new(cfg: &HoldConfig) -> Self {
        CommandHold { cfg: cfg.clone(), active: false, psi_ref: 0.0, yaw: 0.0, yaw_prev: None }
    }

    /// The config it runs.
    pub fn config(&self) -> &HoldConfig {
        &self.cfg
    }

    /// Stops holding: the next walking tick starts a new reference at the heading it then has.
    pub fn reset(&mut self) {
        self.active = false;
    }

    /// The heading error ψ_ref − ψ, rad (`None` while idle).
    pub fn heading_error(&self) -> Option<f64> {
        self.active.then_some(self.psi_ref - self.yaw)
    }

    /// One tick of period `dt` (s) for command `c`, clamped `max_forward_mps` (m/s): `walking`
    /// false (standing, the start-up ramp) resets the reference; `yaw` the measured heading
    /// (rad, world frame), `velocity` the estimated velocity over the floor (m/s, world frame).
    /// Disabled, or without a heading: no correction (`turn` 0, `vx` as commanded).
    pub fn step(
        &mut self,
        dt: f64,
        c: VelocityCommand,
        max_forward_mps: f64,
        walking: bool,
        yaw: Option<f64>,
        velocity: Option<[f64; 2]>,
    ) -> HoldOutput {
        let open = HoldOutput { turn: 0.0, vx: c.vx };
        let Some(y) = yaw.filter(|y| y.is_finite()) else {
            self.active = false;
            return open;
        };
        match self.yaw_prev {
            Some(p) => self.yaw += wrap_angle(y - p),
            None => self.yaw = y,
        }
        self.yaw_prev = Some(y);
        if !(self.cfg.enabled && walking) {
            self.active = false;
            return open;
        }
        if self.active {
            self.psi_ref += c.wz * dt.max(0.0);
        } else {
            self.psi_ref = self.yaw;
            self.active = true;
        }
        let m = self.cfg.max_error_rad;
        self.psi_ref = self.yaw + (self.psi_ref - self.yaw).clamp(-m, m);
        let turn = self.cfg.heading_gain * (self.psi_ref - self.yaw);
        let vx = match velocity.filter(|v| v.iter().all(|x| x.is_finite())) {
            Some(v) if self.cfg.forward_gain > 0.0 => {
                let along = v[0] * y.cos() + v[1] * y.sin();
                let lost = (c.vx - along).max(0.0);
                (c.vx + self.cfg.forward_gain * lost).min(max_forward_mps.max(c.vx))
            }
            _ => c.vx,
        };
        HoldOutput { turn, vx }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.008;

    fn on() -> HoldConfig {
        HoldConfig { enabled: true, forward_gain: 1.0, ..HoldConfig::default() }
    }

    fn cmd(vx: f64, vy: f64, wz: f64) -> VelocityCommand {
        VelocityCommand { vx, vy, wz }
    }

    #[test]
    fn a_heading_that_drifts_is_turned_back() {
        let mut h = CommandHold::new(&on());
        let c = cmd(0.0, 0.05, 0.0);
        // The first walking tick takes the heading as the reference: no correction.
        let o = h.step(DT, c, 0.21, true, Some(0.3), None);
        assert_eq!(o.turn, 0.0);
        // Turned 0.1 rad left: turn back right by gain × error.
        let o = h.step(DT, c, 0.21, true, Some(0.4), None);
        assert!((o.turn + 0.2).abs() < 1e-12, "{o:?}");
        // Across ±π the error stays the small one.
        let mut h = CommandHold::new(&on());
        h.step(DT, c, 0.21, true, Some(3.1), None);
        let o = h.step(DT, c, 0.21, true, Some(-3.1), None);
        let e = 2.0 * std::f64::consts::PI - 6.2;
        assert!((o.turn + 2.0 * e).abs() < 1e-9, "{o:?}");
    }

    #[test]
    fn the_reference_turns_at_the_commanded_rate_on_a_leash() {
        let mut h = CommandHold::new(&on());
        let c = cmd(0.0, 0.0, 0.5);
        h.step(DT, c, 0.21, true, Some(0.0), None);
        // The robot does not turn: the error grows at 0.5 rad/s ...
        for _ in 0..25 {
            h.step(DT, c, 0.21, true, Some(0.0), None);
        }
        assert!((h.heading_error().unwrap() - 0.5 * 25.0 * DT).abs() < 1e-12);
        // ... up to max_error_rad, not beyond.
        for _ in 0..1000 {
            h.step(DT, c, 0.21, true, Some(0.0), None);
        }
        assert!((h.heading_error().unwrap() - 0.5).abs() < 1e-12);
        // A robot that turns at the rate has no error.
        let mut h = CommandHold::new(&on());
        for k in 0..200 {
            h.step(DT, c, 0.21, true, Some(wrap_angle(0.5 * DT * k as f64)), None);
        }
        assert!(h.heading_error().unwrap().abs() < 1e-9);
    }

    #[test]
    fn standing_or_disabled_resets_and_does_not_correct() {
        let mut h = CommandHold::new(&on());
        let c = cmd(0.0, 0.05, 0.0);
        h.step(DT, c, 0.21, true, Some(0.0), None);
        let o = h.step(DT, c, 0.21, false, Some(0.5), None);
        assert_eq!(o, HoldOutput { turn: 0.0, vx: 0.0 });
        assert_eq!(h.heading_error(), None);
        // Walking again: the reference is the new heading.
        assert_eq!(h.step(DT, c, 0.21, true, Some(0.5), None).turn, 0.0);
        let off = HoldConfig { enabled: false, ..on() };
        let mut h = CommandHold::new(&off);
        h.step(DT, c, 0.21, true, Some(0.0), Some([-0.1, 0.0]));
        let o = h.step(DT, c, 0.21, true, Some(0.5), Some([-0.1, 0.0]));
        assert_eq!(o, HoldOutput { turn: 0.0, vx: 0.0 });
        // No heading: no correction.
        let mut h = CommandHold::new(&on());
        assert_eq!(h.step(DT, c, 0.21, true, None, None), HoldOutput { turn: 0.0, vx: 0.0 });
    }

    #[test]
    fn backward_drift_asks_for_forward_speed() {
        let mut h = CommandHold::new(&on());
        // Heading 90° (world +y), drifting 0.03 m/s backwards (world −y).
        let yaw = std::f64::consts::FRAC_PI_2;
        let o = h.step(DT, cmd(0.0, 0.05, 0.0), 0.21, true, Some(yaw), Some([0.0, -0.03]));
        assert!((o.vx - 0.03).abs() < 1e-12, "{o:?}");
        // Forward drift cannot be undone (no backward style): vx stays at 0.
        let o = h.step(DT, cmd(0.0, 0.05, 0.0), 0.21, true, Some(yaw), Some([0.0, 0.03]));
        assert_eq!(o.vx, 0.0);
        // Never beyond the forward limit.
        let o = h.step(DT, cmd(0.2, 0.0, 0.0), 0.21, true, Some(yaw), Some([0.0, 0.0]));
        assert_eq!(o.vx, 0.21);
        // A walk read as faster than commanded is not slowed.
        let o = h.step(DT, cmd(0.1, 0.0, 0.0), 0.21, true, Some(yaw), Some([0.0, 0.15]));
        assert_eq!(o.vx, 0.1);
    }

    #[test]
    fn bad_gains_name_their_key() {
        let c = HoldConfig { heading_gain: -1.0, ..HoldConfig::default() };
        assert_eq!(c.validate().unwrap_err().0, "behaviour.command.hold.heading_gain");
        let c = HoldConfig { max_error_rad: 0.0, ..HoldConfig::default() };
        assert_eq!(c.validate().unwrap_err().0, "behaviour.command.hold.max_error_rad");
        let c = HoldConfig { forward_gain: f64::NAN, ..HoldConfig::default() };
        assert_eq!(c.validate().unwrap_err().0, "behaviour.command.hold.forward_gain");
        assert!(HoldConfig::default().validate().is_ok());
    }
}
