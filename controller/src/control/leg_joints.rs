//! The OP3 leg joints the balance feedback drives, resolved once against the bus joint names,
//! and which leg swings.
//!
//! Directions (see `crate::pattern::ik`): with p a rotation about +Y of the lower link relative to
//! the upper one (positive swings a hanging link backwards) and r one about +X, the right leg's
//! hip pitch is −p, knee −p, ankle pitch +p, the left leg's the opposite; both hip rolls are −r,
//! both ankle rolls +r. Index 0 of every pair is the right leg, 1 the left.

/// Bus indices of both legs' hip roll, hip pitch, knee, ankle pitch and ankle roll.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LegJoints {
    /// Hip roll, (right, left).
    pub hip_roll: [usize; 2],
    /// Hip pitch.
    pub hip_pitch: [usize; 2],
    /// Knee.
    pub knee: [usize; 2],
    /// Ankle pitch.
    pub ank_pitch: [usize; 2],
    /// Ankle roll.
    pub ank_roll: [usize; 2],
}

/// Bus indices of both legs' hip pitch, knee and ankle pitch: the sagittal chain, for the parts
/// that need no roll joints.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PitchJoints {
    /// Hip pitch, (right, left).
    pub hip_pitch: [usize; 2],
    /// Knee.
    pub knee: [usize; 2],
    /// Ankle pitch.
    pub ank_pitch: [usize; 2],
}

impl PitchJoints {
    /// Resolves the six pitch joints in `names` (errors as [`LegJoints::resolve`]).
    pub fn resolve(part: &str, names: &[String]) -> Result<PitchJoints, String> {
        let [pr, pl, kr, kl, ar, al] =
            find(part, names, ["r_hip_pitch", "l_hip_pitch", "r_knee", "l_knee", "r_ank_pitch", "l_ank_pitch"])?;
        Ok(PitchJoints { hip_pitch: [pr, pl], knee: [kr, kl], ank_pitch: [ar, al] })
    }
}

/// The bus indices of `wanted` in `names`; the error (for the config key `part`) names the
/// missing ones and the bus joints there are.
fn find<const N: usize>(part: &str, names: &[String], wanted: [&'static str; N]) -> Result<[usize; N], String> {
    let missing: Vec<&str> = wanted.iter().copied().filter(|w| !names.iter().any(|x| x == w)).collect();
    if !missing.is_empty() {
        return Err(format!(
            "{part} needs the bus joints {} (the robot has: {})",
            missing.join(", "),
            names.join(", ")
        ));
    }
    Ok(wanted.map(|w| names.iter().position(|x| x == w).unwrap_or(0)))
}

/// Bus value per rad of p (about +Y) at the hip pitch, knee and ankle pitch, per leg.
pub const HIP_PITCH_SIGN: [f64; 2] = [-1.0, 1.0];
/// Knee: bus value per rad of flexion (p), per leg.
pub const KNEE_SIGN: [f64; 2] = [-1.0, 1.0];
/// Ankle pitch: bus value per rad of p, per leg.
pub const ANK_PITCH_SIGN: [f64; 2] = [1.0, -1.0];
/// Hip roll: bus value per rad of r (about +X), per leg.
pub const HIP_ROLL_SIGN: [f64; 2] = [-1.0, -1.0];
/// Ankle roll: bus value per rad of r, per leg.
pub const ANK_ROLL_SIGN: [f64; 2] = [1.0, 1.0];

/// The ten leg joints' OP3 bus names, in [`LegJoints::resolve`]'s order: r/l hip roll, r/l hip
/// pitch, r/l knee, r/l ankle pitch, r/l ankle roll.
pub const LEG_NAMES: [&str; 10] = [
    "r_hip_roll",
    "l_hip_roll",
    "r_hip_pitch",
    "l_hip_pitch",
    "r_knee",
    "l_knee",
    "r_ank_pitch",
    "l_ank_pitch",
    "r_ank_roll",
    "l_ank_roll",
];

impl LegJoints {
    /// Resolves the ten leg joints in `names`; the error (for the config key `part`) names the
    /// missing ones and the bus joints there are.
    pub fn resolve(part: &str, names: &[String]) -> Result<LegJoints, String> {
        let [hr, hl, pr, pl, kr, kl, ar, al, rr, rl] = find(part, names, LEG_NAMES)?;
        Ok(LegJoints {
            hip_roll: [hr, hl],
            hip_pitch: [pr, pl],
            knee: [kr, kl],
            ank_pitch: [ar, al],
            ank_roll: [rr, rl],
        })
    }

    /// How far each leg (right, left) is into its swing, 0..=1, from the commanded pose `cmds`
    /// (bus order, rad): its knee's flexion beyond the other knee's, over `full_rad` (the
    /// difference at which a leg counts as fully swinging). Both 0 while the legs bend alike
    /// (standing, double support).
    pub fn swing(&self, cmds: &[f64], full_rad: f64) -> [f64; 2] {
        let flex = |leg: usize| cmds.get(self.knee[leg]).map_or(0.0, |q| KNEE_SIGN[leg] * q);
        let (r, l) = (flex(0), flex(1));
        let w = |d: f64| (d / full_rad.max(1e-6)).clamp(0.0, 1.0);
        [w(r - l), w(l - r)]
    }
}

/// Adds `v` to `cmds[i]` (ignores an index out of range).
pub(crate) fn add(cmds: &mut [f64], i: usize, v: f64) {
    if let Some(c) = cmds.get_mut(i) {
        *c += v;
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Bus order of the leg tests: r/l hip roll, r/l hip pitch, r/l knee, r/l ankle pitch, r/l
    /// ankle roll.
    pub(crate) fn names() -> Vec<String> {
        LEG_NAMES.map(String::from).to_vec()
    }

    #[test]
    fn the_more_bent_knee_swings() {
        let j = LegJoints::resolve("feedback.gyro", &names()).unwrap();
        let mut cmds = vec![0.0; 10];
        // Standing: both knees at 0.6 rad of flexion (right −0.6, left +0.6).
        cmds[4] = -0.6;
        cmds[5] = 0.6;
        assert_eq!(j.swing(&cmds, 0.4), [0.0, 0.0]);
        // Right knee flexed 0.2 rad more: the right leg is half-way into its swing.
        cmds[4] = -0.8;
        let w = j.swing(&cmds, 0.4);
        assert!((w[0] - 0.5).abs() < 1e-12 && w[1] == 0.0, "{w:?}");
        cmds[4] = -0.4;
        let w = j.swing(&cmds, 0.4);
        assert!(w[0] == 0.0 && (w[1] - 0.5).abs() < 1e-12, "{w:?}");
    }

    #[test]
    fn missing_joints_are_named() {
        let e = LegJoints::resolve("feedback.step", &["r_knee".to_string()]).unwrap_err();
        assert!(
            e.starts_with("feedback.step needs") && e.contains("l_ank_roll") && e.contains("(the robot has: r_knee)"),
            "{e}"
        );
    }
}
