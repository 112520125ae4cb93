//! The one interface between the control loop and any servo backend (hardware or simulation).
//!
//! Units: positions in radians (joint frame, after direction and zero offset are applied by the
//! backend), velocities in rad/s, effort in N·m where the backend can estimate it, current in
//! amperes, temperature in °C, ages in seconds.

use std::time::Duration;

/// Errors any servo bus can report. Backends add detail in the message fields. The same fault
/// is the same variant in every backend (see [`ServoBus`] for the contract).
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The transport (serial port, CAN socket, simulator) is gone or failed.
    #[error("bus transport failed: {0}")]
    Transport(String),
    /// A servo did not answer in time.
    #[error("servo {id} did not answer: {detail}")]
    Timeout {
        /// Servo ID on the bus.
        id: u8,
        /// What was asked.
        detail: String,
    },
    /// A servo reported a hardware error (overload, overheating, ...).
    #[error("servo {id} reports hardware error 0x{flags:02x} ({}){}", codes.describe(*flags), Remedy(codes.remedy))]
    Hardware {
        /// Servo ID on the bus.
        id: u8,
        /// Raw error byte as reported by the servo.
        flags: u8,
        /// What the backend says the byte means (filled in by the backend that saw it).
        codes: &'static crate::fault::ErrorCodes,
    },
    /// The configuration does not match the bus (wrong model, missing ID, bad limit), or the bus
    /// was used out of order (targets before start-up).
    #[error("bus configuration: {0}")]
    Config(String),
    /// A joint name that the bus does not know.
    #[error("unknown joint '{0}'")]
    UnknownJoint(String),
    /// A fault put the bus in its safe state; targets are no longer passed through.
    #[error("bus in safe state ({mode:?}) after: {event}")]
    Fault {
        /// What happened.
        event: crate::fault::FaultEvent,
        /// The safe state entered.
        mode: crate::fault::BusMode,
    },
    /// The port could not be opened: nothing was sent, so nothing was powered or moved.
    #[error("{0}")]
    NotOpened(String),
    /// The whole bus is gone (port closed or unplugged, no servo answers).
    #[error("bus lost: {0}; the robot was put in its safe state where still possible")]
    BusLost(String),
    /// The bus cannot carry the configured control rate.
    #[error("bus budget: {0}")]
    Budget(String),
    /// A slice passed in has the wrong length.
    #[error("expected {expected} joints, got {got}")]
    Length {
        /// Joints on the bus.
        expected: usize,
        /// Length passed in.
        got: usize,
    },
    /// A target was NaN or infinite: the whole write was refused, nothing was sent, and every
    /// servo keeps its previous goal (see [`ServoBus::write_targets`]).
    #[error(
        "target for joint {joint} '{name}' is not finite ({value} rad): the write was refused, nothing was sent, \
         the servos keep their previous goals"
    )]
    NonFiniteTarget {
        /// Joint index (the first non-finite one).
        joint: usize,
        /// Joint name.
        name: String,
        /// The value passed in (NaN, inf or -inf), radians.
        value: f64,
    },
}

/// "; {remedy}" when the backend gave one.
struct Remedy(&'static str);

impl std::fmt::Display for Remedy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.0.is_empty() {
            Ok(())
        } else {
            write!(f, "; {}", self.0)
        }
    }
}

/// The length rule of the contract: `got` values for a bus of `expected` joints.
pub fn check_len(expected: usize, got: usize) -> Result<(), BusError> {
    if expected == got {
        Ok(())
    } else {
        Err(BusError::Length { expected, got })
    }
}

/// The non-finite rule of the contract: [`BusError::NonFiniteTarget`] for the first target that
/// is NaN or infinite (`names` in bus order gives its name). Allocates only when it refuses.
pub fn check_finite(names: &[String], targets: &[JointCommand]) -> Result<(), BusError> {
    match targets.iter().position(|t| !t.position.is_finite()) {
        None => Ok(()),
        Some(joint) => Err(BusError::NonFiniteTarget {
            joint,
            name: names.get(joint).cloned().unwrap_or_default(),
            value: targets[joint].position,
        }),
    }
}

/// One device found by [`Discover::scan`] (or by a backend's start-up).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct DeviceInfo {
    /// Bus ID.
    pub id: u8,
    /// Model number as the device reports it (Dynamixel: 1020 = XM430-W350); 0 where the protocol
    /// reports none (MIT-mode CAN).
    pub model: u16,
    /// Firmware version.
    pub firmware: u8,
}

/// One joint's commanded target, in the joint frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointCommand {
    /// Target position, radians.
    pub position: f64,
}

/// One joint's measured state, in the joint frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointState {
    /// Present position, radians.
    pub position: f64,
    /// Present velocity, rad/s.
    pub velocity: f64,
    /// Effort: N·m where known, else the motor current in amperes (see [`JointState::effort_is_current`]).
    pub effort: f64,
    /// True if [`JointState::effort`] is a current in amperes rather than a torque.
    pub effort_is_current: bool,
    /// Temperature, °C (NaN if the backend cannot read it).
    pub temperature_c: f64,
    /// Hardware-error flags as reported by the servo (0 = none).
    pub hardware_error: u8,
    /// Age of this reading at the time it was returned, seconds.
    pub age_s: f64,
}

/// A servo bus as the control loop sees it. Joints are addressed by index into
/// [`ServoBus::joint_names`], fixed for the lifetime of the bus, so the hot path never looks up
/// names or allocates.
///
/// Per cycle the loop calls [`ServoBus::write_targets`] then [`ServoBus::read_states`]. A MuJoCo
/// harness implements the same trait with the simulator as the "bus".
///
/// # The contract every backend keeps
/// The same fault gives the same [`BusError`] variant in every backend (Dynamixel, MIT-mode CAN,
/// the simulator's robot bus):
///
/// - **Wrong length**: a `targets` or `out` slice whose length is not the number of joints is
///   [`BusError::Length`]; nothing is sent and `out` is not touched.
/// - **Bus not accepting targets**: before start-up [`BusError::Config`]; in a safe state
///   [`BusError::Fault`] naming the event and the mode (targets are ignored; a CAN bus keeps
///   streaming its hold command); after the transport failed [`BusError::BusLost`]. Backends
///   without a start-up or safe states (the simulator) never return these.
/// - **Non-finite target** (NaN, +inf or -inf, for any joint): the whole write is refused with
///   [`BusError::NonFiniteTarget`] naming the first such joint. Nothing is sent, every servo keeps
///   its previous goal, the bus's mode and start-up ramp progress are unchanged, and the next
///   finite write proceeds normally. It is not a bus fault (no safe state is entered): the caller
///   decides, typically by calling [`ServoBus::safe_state`] and stopping. A servo whose bus
///   watchdog is armed stops by itself if the refusals go on.
/// - **Finite target outside the joint limits**: clamped to the limits, not an error.
/// - **Faults while reading**: a servo error or a silent servo puts the bus in its configured safe
///   state within that same call and returns [`BusError::Fault`] (or [`BusError::BusLost`] when
///   the whole bus is gone); `out` then still holds the last good states, whose `age_s` keeps
///   growing.
///
/// Finding devices is not part of this trait: see [`Discover`].
pub trait ServoBus {
    /// Joint names in the bus's index order.
    fn joint_names(&self) -> &[String];
    /// Enable (true) or disable (false) torque on all servos.
    fn set_torque(&mut self, enabled: bool) -> Result<(), BusError>;
    /// Send one position target per joint (slice in [`ServoBus::joint_names`] order, radians in
    /// the joint frame). See the contract above for wrong lengths and non-finite values.
    fn write_targets(&mut self, targets: &[JointCommand]) -> Result<(), BusError>;
    /// Read the state of every joint into `out` (same order), without allocating.
    fn read_states(&mut self, out: &mut [JointState]) -> Result<(), BusError>;
    /// Put the robot in its configured safe state (hold the present pose or torque off).
    fn safe_state(&mut self) -> Result<(), BusError>;
    /// Nominal duration of one bus cycle (write + read), for budgeting the control rate.
    fn cycle_time(&self) -> Duration;
    /// Counters, mode and the latest fault. Backends without faults report the default.
    fn health(&self) -> crate::fault::BusHealth {
        crate::fault::BusHealth::default()
    }
    /// Leave the robot in its configured exit state (torque off or hold), best effort. Hardware
    /// backends also do this when dropped; the default does nothing.
    fn shutdown(&mut self) -> Result<(), BusError> {
        Ok(())
    }
    /// The latest reading of the sensor board on this bus (IMU, buttons, supply voltage),
    /// refreshed by [`ServoBus::read_states`]; `None` if the bus has no board.
    fn board(&self) -> Option<&crate::sensors::BoardReading> {
        None
    }
    /// Show `state` on the robot's indicators (LEDs, buzzer), if it has any; not for every cycle.
    fn set_indicator(&mut self, _state: crate::sensors::Indicator) -> Result<(), BusError> {
        Ok(())
    }
}

/// A boxed bus is a bus, so `Box<dyn ServoBus + Send>` (what [`crate::robot::open`] returns) can
/// be used wherever a `B: ServoBus` is expected.
impl<B: ServoBus + ?Sized> ServoBus for Box<B> {
    fn joint_names(&self) -> &[String] {
        (**self).joint_names()
    }
    fn set_torque(&mut self, enabled: bool) -> Result<(), BusError> {
        (**self).set_torque(enabled)
    }
    fn write_targets(&mut self, targets: &[JointCommand]) -> Result<(), BusError> {
        (**self).write_targets(targets)
    }
    fn read_states(&mut self, out: &mut [JointState]) -> Result<(), BusError> {
        (**self).read_states(out)
    }
    fn safe_state(&mut self) -> Result<(), BusError> {
        (**self).safe_state()
    }
    fn cycle_time(&self) -> Duration {
        (**self).cycle_time()
    }
    fn health(&self) -> crate::fault::BusHealth {
        (**self).health()
    }
    fn shutdown(&mut self) -> Result<(), BusError> {
        (**self).shutdown()
    }
    fn board(&self) -> Option<&crate::sensors::BoardReading> {
        (**self).board()
    }
    fn set_indicator(&mut self, state: crate::sensors::Indicator) -> Result<(), BusError> {
        (**self).set_indicator(state)
    }
}

/// Finding the devices on a bus. Separate from [`ServoBus`] because it is no per-cycle operation
/// (it allocates and may take many control periods) and only real buses have devices to find.
pub trait Discover {
    /// Every device that answers, sorted by ID. Dynamixel: a broadcast ping; MIT-mode CAN (which
    /// has no ping): the actuators that answered during the last cycle.
    fn scan(&mut self) -> Result<Vec<DeviceInfo>, BusError>;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn length_and_finiteness_rules() {
        assert!(check_len(3, 3).is_ok());
        assert!(matches!(check_len(3, 2), Err(BusError::Length { expected: 3, got: 2 })));
        let names: Vec<String> = ["a", "b", "c"].iter().map(|s| s.to_string()).collect();
        let t = |v: [f64; 3]| v.map(|position| JointCommand { position });
        assert!(check_finite(&names, &t([0.0, 1.0, -1.0])).is_ok());
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            match check_finite(&names, &t([0.0, bad, bad])) {
                Err(BusError::NonFiniteTarget { joint: 1, name, value }) => {
                    assert_eq!(name, "b");
                    assert!(!value.is_finite());
                }
                other => panic!("{other:?}"),
            }
        }
    }

    #[test]
    fn hardware_error_text_comes_from_the_backend() {
        use crate::fault::{ErrorCodes, ErrorEncoding};
        const C: ErrorCodes =
            ErrorCodes { encoding: ErrorEncoding::Bits, names: &[(0x04, "hot")], remedy: "let it cool" };
        let e = BusError::Hardware { id: 3, flags: 0x04, codes: &C };
        assert_eq!(e.to_string(), "servo 3 reports hardware error 0x04 (hot); let it cool");
        let e = BusError::Hardware { id: 3, flags: 0x04, codes: &ErrorCodes::UNKNOWN };
        assert_eq!(e.to_string(), "servo 3 reports hardware error 0x04 (unknown error code)");
    }
}
