//! The data matrix every learner works on: channels × frames of joint angles.

use nalgebra::DMatrix;

/// A demonstration as a matrix: one row per channel (e.g. `l_knee.x`, a rotation-vector
/// component in radians), one column per frame at `rate_hz`.
#[derive(Debug, Clone, PartialEq)]
pub struct DataMatrix {
    /// Channel names, one per row (joint name + `.x`/`.y`/`.z` for rotation-vector components,
    /// or the bare joint name for scalar joints from CSV logs).
    pub channel_names: Vec<String>,
    /// Sampling rate of the columns, Hz. For an average-cycle matrix: frames / period.
    pub rate_hz: f64,
    /// The samples, radians; rows = channels, columns = frames.
    pub data: DMatrix<f64>,
    /// Gait period in seconds, where one was detected.
    pub period_s: Option<f64>,
    /// Number of whole gait cycles the matrix was made from (0 if none detected).
    pub cycles: usize,
}

impl DataMatrix {
    /// Number of frames (columns).
    pub fn frames(&self) -> usize {
        self.data.ncols()
    }
    /// Number of channels (rows).
    pub fn channels(&self) -> usize {
        self.data.nrows()
    }
}
