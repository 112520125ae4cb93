//! One robot's own task in a multi-robot scene: the `task` table of a `[[robot]]` entry in a
//! scene file (`config/scenes/`), e.g. `task = { goals = [[4.0, 0.0]], style = "sad" }`.
//!
//! The control config's `[[schedule]]` applies to every robot; a task is what only this robot
//! does. Positions are in the scene's world frame (metres, see [`super::pose`]).

use serde::Deserialize;

/// One robot's task (see the module docs). The default is no task: the control config alone
/// decides what the robot does.
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotTask {
    /// Waypoints, m, world frame, walked through in order; the robot stops and stands at the
    /// last one. Empty: no goal (the robot walks as the schedule and heading goals say).
    pub goals: Vec<[f64; 2]>,
    /// The style the robot starts in (a model style name); `None`: the control config's.
    pub style: Option<String>,
    /// Follow this robot (scene index) at `follow_distance_m` by the distance → frequency
    /// coupling (eq. 17), heading for it.
    pub follow: Option<usize>,
    /// Distance to keep behind the followed robot, m; `None`: the CPG config's
    /// `distance.d_ref_m`.
    pub follow_distance_m: Option<f64>,
}
