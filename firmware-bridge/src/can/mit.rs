//! The "MIT mode" actuator protocol (Mini Cheetah heritage; T-Motor/CubeMars AK series and many
//! clones): 8-byte command frames of position, velocity, kp, kd and feed-forward torque as
//! 16/12/12/12/12-bit unsigned fixed point over per-model ranges; 6-byte (or longer) replies of
//! motor ID, position (16 bits), velocity (12) and current/torque (12); and three special frames.
//!
//! Units: rad, rad/s, N·m/rad, N·m·s/rad, N·m (the reply's third field is the torque estimate).

use serde::Deserialize;

/// Enter motor mode (enable the controller).
pub const ENTER_MOTOR_MODE: [u8; 8] = [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFC];
/// Exit motor mode (disable; the motor goes limp).
pub const EXIT_MOTOR_MODE: [u8; 8] = [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFD];
/// Set the present position as zero.
pub const SET_ZERO: [u8; 8] = [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFE];

/// Per-model fixed-point ranges.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MitRanges {
    /// Position range, rad.
    pub p_min: f64,
    /// Position range, rad.
    pub p_max: f64,
    /// Velocity range, rad/s.
    pub v_min: f64,
    /// Velocity range, rad/s.
    pub v_max: f64,
    /// Stiffness range, N·m/rad.
    pub kp_min: f64,
    /// Stiffness range, N·m/rad.
    pub kp_max: f64,
    /// Damping range, N·m·s/rad.
    pub kd_min: f64,
    /// Damping range, N·m·s/rad.
    pub kd_max: f64,
    /// Torque range, N·m.
    pub t_min: f64,
    /// Torque range, N·m.
    pub t_max: f64,
}

impl MitRanges {
    /// Ranges of the T-Motor AK80-6 (a common default in MIT-mode firmwares).
    pub const AK80_6: MitRanges = MitRanges {
        p_min: -12.5,
        p_max: 12.5,
        v_min: -76.0,
        v_max: 76.0,
        kp_min: 0.0,
        kp_max: 500.0,
        kd_min: 0.0,
        kd_max: 5.0,
        t_min: -12.0,
        t_max: 12.0,
    };

    /// The first range that is not finite and non-empty: its two key names and values.
    pub fn first_invalid(&self) -> Option<(&'static str, f64, &'static str, f64)> {
        [
            ("p_min", self.p_min, "p_max", self.p_max),
            ("v_min", self.v_min, "v_max", self.v_max),
            ("kp_min", self.kp_min, "kp_max", self.kp_max),
            ("kd_min", self.kd_min, "kd_max", self.kd_max),
            ("t_min", self.t_min, "t_max", self.t_max),
        ]
        .into_iter()
        .find(|&(_, a, _, b)| !(a.is_finite() && b.is_finite() && a < b))
    }

    /// True if every range is finite and non-empty.
    pub fn is_valid(&self) -> bool {
        [
            (self.p_min, self.p_max),
            (self.v_min, self.v_max),
            (self.kp_min, self.kp_max),
            (self.kd_min, self.kd_max),
            (self.t_min, self.t_max),
        ]
        .iter()
        .all(|&(a, b)| a.is_finite() && b.is_finite() && a < b)
    }
}

/// What the error byte of an 8-byte reply means (one code, 0 = none), as CubeMars AK-series
/// firmware sends it; other MIT-mode firmwares may use other codes, which print as "unknown".
pub const ERROR_CODES: crate::fault::ErrorCodes = crate::fault::ErrorCodes {
    encoding: crate::fault::ErrorEncoding::Code,
    names: &[
        (1, "motor over-temperature"),
        (2, "over-current"),
        (3, "over-voltage"),
        (4, "under-voltage"),
        (5, "encoder fault"),
        (6, "driver (MOSFET) over-temperature"),
        (7, "motor stall"),
    ],
    remedy: "remove the cause, then enter motor mode again (the actuator stays disabled until then)",
};

/// One MIT-mode command.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MitCommand {
    /// Desired position, rad.
    pub p: f64,
    /// Desired velocity, rad/s.
    pub v: f64,
    /// Stiffness, N·m/rad.
    pub kp: f64,
    /// Damping, N·m·s/rad.
    pub kd: f64,
    /// Feed-forward torque, N·m.
    pub t_ff: f64,
}

/// One decoded reply.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MitReply {
    /// Motor ID (first data byte).
    pub id: u8,
    /// Position, rad.
    pub p: f64,
    /// Velocity, rad/s.
    pub v: f64,
    /// Torque estimate, N·m.
    pub t: f64,
    /// Temperature, °C, if the firmware sends it (byte 6).
    pub temperature_c: Option<f64>,
    /// Error code, if the firmware sends it (byte 7; 0 = none).
    pub error: Option<u8>,
}

/// A malformed reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum MitError {
    /// Fewer than 6 data bytes.
    #[error("MIT reply has {0} bytes, at least 6 are needed")]
    Short(usize),
}

/// Quantize `x` (clamped to [min, max]) to an unsigned `bits`-bit integer.
pub fn float_to_uint(x: f64, min: f64, max: f64, bits: u32) -> u32 {
    let top = ((1u32 << bits) - 1) as f64;
    let x = if x.is_nan() { min } else { x.clamp(min, max) };
    (((x - min) * top / (max - min)).round() as u32).min((1u32 << bits) - 1)
}

/// Inverse of [`float_to_uint`].
pub fn uint_to_float(u: u32, min: f64, max: f64, bits: u32) -> f64 {
    let top = ((1u32 << bits) - 1) as f64;
    f64::from(u) * (max - min) / top + min
}

/// Pack a command into its 8 data bytes.
pub fn encode_command(c: &MitCommand, r: &MitRanges) -> [u8; 8] {
    let p = float_to_uint(c.p, r.p_min, r.p_max, 16);
    let v = float_to_uint(c.v, r.v_min, r.v_max, 12);
    let kp = float_to_uint(c.kp, r.kp_min, r.kp_max, 12);
    let kd = float_to_uint(c.kd, r.kd_min, r.kd_max, 12);
    let t = float_to_uint(c.t_ff, r.t_min, r.t_max, 12);
    [
        (p >> 8) as u8,
        p as u8,
        (v >> 4) as u8,
        (((v & 0xF) << 4) | (kp >> 8)) as u8,
        kp as u8,
        (kd >> 4) as u8,
        (((kd & 0xF) << 4) | (t >> 8)) as u8,
        t as u8,
    ]
}

/// Unpack a command (what an actuator does with a frame).
pub fn decode_command(d: &[u8; 8], r: &MitRanges) -> MitCommand {
    let p = (u32::from(d[0]) << 8) | u32::from(d[1]);
    let v = (u32::from(d[2]) << 4) | (u32::from(d[3]) >> 4);
    let kp = ((u32::from(d[3]) & 0xF) << 8) | u32::from(d[4]);
    let kd = (u32::from(d[5]) << 4) | (u32::from(d[6]) >> 4);
    let t = ((u32::from(d[6]) & 0xF) << 8) | u32::from(d[7]);
    MitCommand {
        p: uint_to_float(p, r.p_min, r.p_max, 16),
        v: uint_to_float(v, r.v_min, r.v_max, 12),
        kp: uint_to_float(kp, r.kp_min, r.kp_max, 12),
        kd: uint_to_float(kd, r.kd_min, r.kd_max, 12),
        t_ff: uint_to_float(t, r.t_min, r.t_max, 12),
    }
}

/// Pack a reply (actuator side). `extra` = (temperature °C, error) for 8-byte replies.
pub fn encode_reply(id: u8, p: f64, v: f64, t: f64, r: &MitRanges, extra: Option<(u8, u8)>) -> ([u8; 8], usize) {
    let p = float_to_uint(p, r.p_min, r.p_max, 16);
    let v = float_to_uint(v, r.v_min, r.v_max, 12);
    let t = float_to_uint(t, r.t_min, r.t_max, 12);
    let mut d = [id, (p >> 8) as u8, p as u8, (v >> 4) as u8, (((v & 0xF) << 4) | (t >> 8)) as u8, t as u8, 0, 0];
    match extra {
        Some((temp, err)) => {
            d[6] = temp;
            d[7] = err;
            (d, 8)
        }
        None => (d, 6),
    }
}

/// Decode a reply's data bytes.
pub fn decode_reply(d: &[u8], r: &MitRanges) -> Result<MitReply, MitError> {
    if d.len() < 6 {
        return Err(MitError::Short(d.len()));
    }
    let p = (u32::from(d[1]) << 8) | u32::from(d[2]);
    let v = (u32::from(d[3]) << 4) | (u32::from(d[4]) >> 4);
    let t = ((u32::from(d[4]) & 0xF) << 8) | u32::from(d[5]);
    Ok(MitReply {
        id: d[0],
        p: uint_to_float(p, r.p_min, r.p_max, 16),
        v: uint_to_float(v, r.v_min, r.v_max, 12),
        t: uint_to_float(t, r.t_min, r.t_max, 12),
        temperature_c: d.get(6).map(|&x| f64::from(x)),
        error: d.get(7).copied(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const R: MitRanges = MitRanges::AK80_6;

    #[test]
    fn command_round_trips_within_one_step() {
        let c = MitCommand { p: 1.234, v: -3.5, kp: 40.0, kd: 1.2, t_ff: -0.75 };
        let d = decode_command(&encode_command(&c, &R), &R);
        assert!((d.p - c.p).abs() <= 25.0 / 65535.0);
        assert!((d.v - c.v).abs() <= 152.0 / 4095.0);
        assert!((d.kp - c.kp).abs() <= 500.0 / 4095.0);
        assert!((d.kd - c.kd).abs() <= 5.0 / 4095.0);
        assert!((d.t_ff - c.t_ff).abs() <= 24.0 / 4095.0);
    }

    #[test]
    fn packing_matches_the_bit_layout() {
        // Mid-scale everything except kp = 0 and kd = max.
        let c = MitCommand { p: 0.0, v: 0.0, kp: 0.0, kd: 5.0, t_ff: 0.0 };
        let d = encode_command(&c, &R);
        // p = 32768 (0x8000), v = 2048 (0x800), kp = 0, kd = 4095 (0xFFF), t = 2048 (0x800).
        assert_eq!(d, [0x80, 0x00, 0x80, 0x00, 0x00, 0xFF, 0xF8, 0x00]);
    }

    #[test]
    fn out_of_range_and_nan_are_clamped() {
        let c = MitCommand { p: 99.0, v: -1e9, kp: f64::NAN, kd: 7.0, t_ff: 0.0 };
        let d = decode_command(&encode_command(&c, &R), &R);
        assert_eq!(d.p, 12.5);
        assert_eq!(d.v, -76.0);
        assert_eq!(d.kp, 0.0);
        assert_eq!(d.kd, 5.0);
    }

    #[test]
    fn reply_round_trip_and_short_frames() {
        let (d, n) = encode_reply(3, -2.0, 10.0, 1.5, &R, Some((41, 0)));
        let r = decode_reply(&d[..n], &R).unwrap();
        assert_eq!(r.id, 3);
        assert!((r.p + 2.0).abs() < 1e-3 && (r.v - 10.0).abs() < 0.04 && (r.t - 1.5).abs() < 0.006);
        assert_eq!(r.temperature_c, Some(41.0));
        assert_eq!(decode_reply(&d[..5], &R), Err(MitError::Short(5)));
    }
}
