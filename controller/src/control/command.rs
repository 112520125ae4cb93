//! Velocity commands: forward speed, sideways speed and turn rate, mapped onto the style morph.
//!
//! A command `(vx, vy, wz)` (forward m/s, sideways m/s + = left, turn rad/s + = left) comes from
//! a `[[schedule]]` entry `{ at_s, cmd = [vx, vy, wz] }` (or `[vx, wz]`: no sideways part),
//! `synergait sim --cmd-at T=VX,VY,WZ` (or `T=VX,WZ`), or the keyboard (`--teleop`, through a
//! [`SharedCommand`]). `[behaviour.command]` holds the limits and the map:
//!
//! - **speed → style**: the forward speed picks a point on the path `slow_style` →
//!   `straight_style` → `fast_style` by the speeds these styles walk (`slow_mps`,
//!   `straight_mps`, `fast_mps`; measured, see the README), linearly in between; below
//!   `slow_mps` a share `1 − vx / slow_mps` of the slow style goes to stepping in place (the
//!   two on-the-spot styles in equal parts, if the model has them). ω₀ follows the blend (each
//!   style has its own).
//! - **sideways → side_left/side_right**: the blend toward `side_left_style` (vy > 0) or
//!   `side_right_style` (vy < 0) is `|vy| / side_left_mps` (or `side_right_mps`, the speeds those
//!   styles walk sideways), at most 1; the forward blend gets the rest.
//! - **turn → left/right**: the blend toward `left_style`/`right_style` (those of
//!   `[behaviour.navigation]`) is `|wz| / ω_max` (the navigation's ω_max). Below `slow_mps` a
//!   share `1 − vx / slow_mps` of it goes to `spot_left_style`/`spot_right_style` instead (turning
//!   on the spot, no forward travel), if the model has them.
//! - **stop**: `vx` below `stop_below_mps`, `|vy|` below `stop_below_mps` and `|wz|` below
//!   `stop_below_rad_s` fades the gait out to the standing pose; a later command fades it in
//!   again.
//!
//! Out-of-range commands at run time (keyboard, `--cmd-at`) are clamped to `[0, max_forward_mps]`,
//! `±max_lateral_mps` and `±max_turn_rad_s` and counted; in a config file they are refused naming
//! the key.
//!
//! - **hold** (`[behaviour.command.hold]`, [`super::command_hold`]): the turn rate is held as a
//!   yaw rate on the robot's heading estimate (`wz = 0` keeps the heading), and forward speed
//!   lost to drift is stepped back.
//!
//! Units: m/s, rad/s.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use serde::Deserialize;

use super::command_hold::HoldConfig;

/// `[behaviour.command]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CommandConfig {
    /// Largest forward speed, m/s.
    pub max_forward_mps: f64,
    /// Largest sideways speed, m/s (either way).
    pub max_lateral_mps: f64,
    /// Largest turn rate, rad/s (either way).
    pub max_turn_rad_s: f64,
    /// Below this forward and sideways speed (and turn rate) the robot stands, m/s.
    pub stop_below_mps: f64,
    /// Below this turn rate (and forward speed) the robot stands, rad/s.
    pub stop_below_rad_s: f64,
    /// The slowest straight style.
    pub slow_style: String,
    /// Its walking speed, m/s.
    pub slow_mps: f64,
    /// The normal straight style.
    pub straight_style: String,
    /// Its walking speed, m/s.
    pub straight_mps: f64,
    /// The fastest straight style.
    pub fast_style: String,
    /// Its walking speed, m/s.
    pub fast_mps: f64,
    /// The style stepping sideways to the left.
    pub side_left_style: String,
    /// Its sideways speed, m/s (> 0, to the left).
    pub side_left_mps: f64,
    /// The style stepping sideways to the right.
    pub side_right_style: String,
    /// Its sideways speed, m/s (> 0, to the right).
    pub side_right_mps: f64,
    /// The style turning left on the spot (used if the model has it).
    pub spot_left_style: String,
    /// The style turning right on the spot (used if the model has it).
    pub spot_right_style: String,
    /// Heading and forward-speed hold under a command (`[behaviour.command.hold]`).
    pub hold: HoldConfig,
}

impl Default for CommandConfig {
    fn default() -> Self {
        CommandConfig {
            max_forward_mps: 0.21,
            max_lateral_mps: 0.06,
            max_turn_rad_s: 1.0,
            stop_below_mps: 0.01,
            stop_below_rad_s: 0.05,
            slow_style: "slow".into(),
            slow_mps: 0.05,
            straight_style: "straight".into(),
            straight_mps: 0.175,
            fast_style: "fast".into(),
            fast_mps: 0.21,
            side_left_style: "side_left".into(),
            side_left_mps: 0.06,
            side_right_style: "side_right".into(),
            side_right_mps: 0.06,
            spot_left_style: "spot_left".into(),
            spot_right_style: "spot_right".into(),
            hold: HoldConfig::default(),
        }
    }
}

impl CommandConfig {
    /// Range checks: `Err((key, reason))` with the key under `behaviour.command`.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let key = |k: &str| format!("behaviour.command.{k}");
        for (k, v) in [
            ("max_forward_mps", self.max_forward_mps),
            ("max_lateral_mps", self.max_lateral_mps),
            ("max_turn_rad_s", self.max_turn_rad_s),
            ("slow_mps", self.slow_mps),
            ("side_left_mps", self.side_left_mps),
            ("side_right_mps", self.side_right_mps),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err((key(k), format!("expected a finite number > 0, found {v}")));
            }
        }
        for (k, v) in [("stop_below_mps", self.stop_below_mps), ("stop_below_rad_s", self.stop_below_rad_s)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err((key(k), format!("expected a finite number >= 0, found {v}")));
            }
        }
        if !(self.straight_mps.is_finite() && self.straight_mps > self.slow_mps) {
            return Err((
                key("straight_mps"),
                format!("expected > slow_mps = {}, found {}", self.slow_mps, self.straight_mps),
            ));
        }
        if !(self.fast_mps.is_finite() && self.fast_mps > self.straight_mps) {
            return Err((
                key("fast_mps"),
                format!("expected > straight_mps = {}, found {}", self.straight_mps, self.fast_mps),
            ));
        }
        self.hold.validate()
    }

    /// Checks a command given in a file under `key`: `Err((key, reason))` if outside the limits.
    pub fn check(&self, key: &str, c: VelocityCommand) -> Result<(), (String, String)> {
        if !(c.vx.is_finite() && (0.0..=self.max_forward_mps).contains(&c.vx)) {
            return Err((
                key.to_string(),
                format!(
                    "forward speed {} m/s outside [0, behaviour.command.max_forward_mps = {}]",
                    c.vx, self.max_forward_mps
                ),
            ));
        }
        if !(c.vy.is_finite() && c.vy.abs() <= self.max_lateral_mps) {
            return Err((
                key.to_string(),
                format!(
                    "sideways speed {} m/s outside ±behaviour.command.max_lateral_mps = {}",
                    c.vy, self.max_lateral_mps
                ),
            ));
        }
        if !(c.wz.is_finite() && c.wz.abs() <= self.max_turn_rad_s) {
            return Err((
                key.to_string(),
                format!("turn rate {} rad/s outside ±behaviour.command.max_turn_rad_s = {}", c.wz, self.max_turn_rad_s),
            ));
        }
        Ok(())
    }

    /// `c` clamped into the limits (non-finite parts become 0), and whether it had to be.
    pub fn clamp(&self, c: VelocityCommand) -> (VelocityCommand, bool) {
        let vx = if c.vx.is_finite() { c.vx.clamp(0.0, self.max_forward_mps) } else { 0.0 };
        let vy = if c.vy.is_finite() { c.vy.clamp(-self.max_lateral_mps, self.max_lateral_mps) } else { 0.0 };
        let wz = if c.wz.is_finite() { c.wz.clamp(-self.max_turn_rad_s, self.max_turn_rad_s) } else { 0.0 };
        let out = VelocityCommand { vx, vy, wz };
        (out, out != c)
    }

    /// True if `c` means: stand.
    pub fn stands(&self, c: VelocityCommand) -> bool {
        c.vx < self.stop_below_mps && c.vy.abs() < self.stop_below_mps && c.wz.abs() < self.stop_below_rad_s
    }

    /// The sideways blend for sideways speed `vy` (m/s, + = left): `Some((true, λ))` toward the
    /// left-stepping style, `Some((false, λ))` toward the right-stepping one, λ ∈ (0, 1];
    /// `None` below `stop_below_mps` (no sideways part).
    pub fn lateral_blend(&self, vy: f64) -> Option<(bool, f64)> {
        if !(vy.is_finite() && vy.abs() >= self.stop_below_mps && vy != 0.0) {
            return None;
        }
        let speed = if vy > 0.0 { self.side_left_mps } else { self.side_right_mps };
        Some((vy > 0.0, (vy.abs() / speed).min(1.0)))
    }

    /// The share of the turn blend that goes to the on-the-spot styles at forward speed `vx`
    /// (m/s): 1 standing still, falling linearly to 0 at `slow_mps`.
    pub fn spot_share(&self, vx: f64) -> f64 {
        if vx.is_finite() {
            (1.0 - vx / self.slow_mps).clamp(0.0, 1.0)
        } else {
            0.0
        }
    }

    /// Position on the path slow → straight → fast (0..=2) for forward speed `vx`, m/s.
    pub fn speed_path(&self, vx: f64) -> f64 {
        if vx <= self.slow_mps {
            0.0
        } else if vx <= self.straight_mps {
            (vx - self.slow_mps) / (self.straight_mps - self.slow_mps)
        } else {
            1.0 + ((vx - self.straight_mps) / (self.fast_mps - self.straight_mps)).min(1.0)
        }
    }
}

/// A velocity command: forward speed, sideways speed and turn rate (torso frame).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VelocityCommand {
    /// Forward speed, m/s (along the robot's heading).
    pub vx: f64,
    /// Sideways speed, m/s, + = to the left of the heading.
    pub vy: f64,
    /// Turn rate, rad/s, + = left (counter-clockwise seen from above).
    pub wz: f64,
}

impl VelocityCommand {
    /// A command from a schedule's or the command line's numbers: `[vx, wz]` or `[vx, vy, wz]`
    /// (m/s, rad/s); `None` for any other count.
    pub fn from_slice(v: &[f64]) -> Option<VelocityCommand> {
        match *v {
            [vx, wz] => Some(VelocityCommand { vx, vy: 0.0, wz }),
            [vx, vy, wz] => Some(VelocityCommand { vx, vy, wz }),
            _ => None,
        }
    }
}

/// A command handed from another thread (the keyboard) to the loop without locks: three f64 bit
/// patterns and a sequence number that counts the changes, and an end request.
#[derive(Debug, Default)]
pub struct SharedCommand {
    vx: AtomicU64,
    vy: AtomicU64,
    wz: AtomicU64,
    seq: AtomicU64,
    quit: AtomicBool,
}

impl SharedCommand {
    /// A shared command at rest (0, 0, 0), never set.
    pub const fn new() -> Self {
        SharedCommand {
            vx: AtomicU64::new(0),
            vy: AtomicU64::new(0),
            wz: AtomicU64::new(0),
            seq: AtomicU64::new(0),
            quit: AtomicBool::new(false),
        }
    }

    /// Publishes a new command. The parts are written before the sequence number is raised; a
    /// reader that sees the new number sees all parts (release/acquire). One writer.
    pub fn set(&self, c: VelocityCommand) {
        self.vx.store(c.vx.to_bits(), Ordering::Relaxed);
        self.vy.store(c.vy.to_bits(), Ordering::Relaxed);
        self.wz.store(c.wz.to_bits(), Ordering::Relaxed);
        self.seq.fetch_add(1, Ordering::Release);
    }

    /// The latest command and its sequence number (0: never set).
    pub fn get(&self) -> (u64, VelocityCommand) {
        let seq = self.seq.load(Ordering::Acquire);
        let c = VelocityCommand {
            vx: f64::from_bits(self.vx.load(Ordering::Relaxed)),
            vy: f64::from_bits(self.vy.load(Ordering::Relaxed)),
            wz: f64::from_bits(self.wz.load(Ordering::Relaxed)),
        };
        (seq, c)
    }

    /// Asks the run to end.
    pub fn request_quit(&self) {
        self.quit.store(true, Ordering::SeqCst);
    }

    /// True once the run was asked to end.
    pub fn quit_requested(&self) -> bool {
        self.quit.load(Ordering::SeqCst)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speed_maps_onto_the_slow_straight_fast_path() {
        let c = CommandConfig::default();
        assert_eq!(c.speed_path(0.0), 0.0);
        assert_eq!(c.speed_path(c.slow_mps), 0.0);
        assert!((c.speed_path(c.straight_mps) - 1.0).abs() < 1e-12);
        assert!((c.speed_path(c.fast_mps) - 2.0).abs() < 1e-12);
        let mid = c.speed_path(0.5 * (c.slow_mps + c.straight_mps));
        assert!((mid - 0.5).abs() < 1e-12);
        assert_eq!(c.speed_path(10.0), 2.0);
    }

    #[test]
    fn out_of_range_commands_are_clamped_or_refused() {
        let c = CommandConfig::default();
        let (v, clamped) = c.clamp(VelocityCommand { vx: 1.0, vy: 0.0, wz: -5.0 });
        assert!(clamped);
        assert_eq!(v, VelocityCommand { vx: c.max_forward_mps, vy: 0.0, wz: -c.max_turn_rad_s });
        let (v, clamped) = c.clamp(VelocityCommand { vx: 0.1, vy: 0.0, wz: 0.2 });
        assert!(!clamped);
        assert_eq!(v, VelocityCommand { vx: 0.1, vy: 0.0, wz: 0.2 });
        let (v, clamped) = c.clamp(VelocityCommand { vx: -0.1, vy: 0.0, wz: f64::NAN });
        assert!(clamped);
        assert_eq!(v, VelocityCommand { vx: 0.0, vy: 0.0, wz: 0.0 });
        let e = c.check("schedule[2].cmd", VelocityCommand { vx: 0.5, vy: 0.0, wz: 0.0 }).unwrap_err();
        assert_eq!(e.0, "schedule[2].cmd");
        assert!(e.1.contains("max_forward_mps"), "{}", e.1);
        assert!(c.check("k", VelocityCommand { vx: 0.1, vy: 0.0, wz: -0.5 }).is_ok());
    }

    #[test]
    fn sideways_speed_maps_onto_the_side_styles() {
        let c = CommandConfig { side_left_mps: 0.06, side_right_mps: 0.04, ..CommandConfig::default() };
        assert_eq!(c.lateral_blend(0.0), None);
        assert_eq!(c.lateral_blend(0.5 * c.stop_below_mps), None);
        let (left, l) = c.lateral_blend(0.03).unwrap();
        assert!(left && (l - 0.5).abs() < 1e-12, "{l}");
        let (left, l) = c.lateral_blend(-0.03).unwrap();
        assert!(!left && (l - 0.75).abs() < 1e-12, "{l}");
        assert_eq!(c.lateral_blend(-1.0), Some((false, 1.0)));
        assert_eq!(c.lateral_blend(f64::NAN), None);
        // A sideways command walks; it is clamped and checked like the other parts.
        assert!(!c.stands(VelocityCommand { vx: 0.0, vy: -0.03, wz: 0.0 }));
        let (v, clamped) = c.clamp(VelocityCommand { vx: 0.0, vy: 0.5, wz: 0.0 });
        assert!(clamped && v.vy == c.max_lateral_mps, "{v:?}");
        let e = c.check("schedule[0].cmd", VelocityCommand { vx: 0.0, vy: -0.5, wz: 0.0 }).unwrap_err();
        assert!(e.1.contains("max_lateral_mps"), "{}", e.1);
        let bad = CommandConfig { side_right_mps: 0.0, ..CommandConfig::default() };
        assert_eq!(bad.validate().unwrap_err().0, "behaviour.command.side_right_mps");
    }

    #[test]
    fn turning_without_forward_speed_goes_to_the_spot_styles() {
        let c = CommandConfig::default();
        assert_eq!(c.spot_share(0.0), 1.0);
        assert!((c.spot_share(0.5 * c.slow_mps) - 0.5).abs() < 1e-12);
        assert_eq!(c.spot_share(c.slow_mps), 0.0);
        assert_eq!(c.spot_share(c.fast_mps), 0.0);
        assert_eq!(c.spot_share(f64::NAN), 0.0);
    }

    #[test]
    fn commands_read_two_or_three_numbers() {
        assert_eq!(VelocityCommand::from_slice(&[0.1, 0.2]), Some(VelocityCommand { vx: 0.1, vy: 0.0, wz: 0.2 }));
        assert_eq!(
            VelocityCommand::from_slice(&[0.0, -0.05, 0.3]),
            Some(VelocityCommand { vx: 0.0, vy: -0.05, wz: 0.3 })
        );
        assert_eq!(VelocityCommand::from_slice(&[0.1]), None);
        assert_eq!(VelocityCommand::from_slice(&[0.1, 0.0, 0.0, 0.0]), None);
    }

    #[test]
    fn standing_commands() {
        let c = CommandConfig::default();
        assert!(c.stands(VelocityCommand::default()));
        assert!(!c.stands(VelocityCommand { vx: 0.0, vy: 0.0, wz: 0.5 }));
        assert!(!c.stands(VelocityCommand { vx: 0.1, vy: 0.0, wz: 0.0 }));
    }

    #[test]
    fn the_shared_command_hands_over_values_and_counts_changes() {
        let s = SharedCommand::new();
        assert_eq!(s.get(), (0, VelocityCommand::default()));
        s.set(VelocityCommand { vx: 0.1, vy: -0.02, wz: -0.3 });
        assert_eq!(s.get(), (1, VelocityCommand { vx: 0.1, vy: -0.02, wz: -0.3 }));
        std::thread::scope(|sc| {
            sc.spawn(|| s.set(VelocityCommand { vx: 0.2, vy: 0.0, wz: 0.0 }));
        });
        assert_eq!(s.get(), (2, VelocityCommand { vx: 0.2, vy: 0.0, wz: 0.0 }));
        assert!(!s.quit_requested());
        s.request_quit();
        assert!(s.quit_requested());
    }

    #[test]
    fn bad_limits_name_their_key() {
        let c = CommandConfig { max_turn_rad_s: -1.0, ..CommandConfig::default() };
        assert_eq!(c.validate().unwrap_err().0, "behaviour.command.max_turn_rad_s");
        let c = CommandConfig { fast_mps: 0.1, ..CommandConfig::default() };
        assert_eq!(c.validate().unwrap_err().0, "behaviour.command.fast_mps");
        let hold = HoldConfig { heading_gain: -1.0, ..HoldConfig::default() };
        let c = CommandConfig { hold, ..CommandConfig::default() };
        assert_eq!(c.validate().unwrap_err().0, "behaviour.command.hold.heading_gain");
        assert!(CommandConfig::default().validate().is_ok());
    }
}
