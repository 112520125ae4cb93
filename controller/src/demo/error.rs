//! Typed errors of the demonstration loaders. Every variant names the file; where the problem
//! sits on a line, the (1-based) line number; and what was expected.

use std::path::PathBuf;

/// Everything that can go wrong turning a demonstration file into a [`super::DataMatrix`].
///
/// The `Display` text has the form `<file>:<line>: <what was expected> ...` (no line where
/// the problem is not on one line). Loaders never panic on bad input; they return one of these.
#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    /// The file could not be read.
    #[error("{}: cannot read file: {source}", .file.display())]
    Io {
        /// The file.
        file: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The extension is neither `.bvh` nor `.csv`.
    #[error("{}: unsupported file type: expected extension .bvh or .csv", .file.display())]
    UnsupportedFormat {
        /// The file.
        file: PathBuf,
    },
    /// A token or line did not have the expected form.
    #[error("{}:{line}: expected {expected}, found {found}", .file.display())]
    Syntax {
        /// The file.
        file: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What the parser expected.
        expected: String,
        /// What it found (quoted token, or "end of file").
        found: String,
    },
    /// A BVH frame line has the wrong number of values.
    #[error("{}:{line}: frame {frame} has {found} numbers, expected {expected} (one per channel in the HIERARCHY)", .file.display())]
    ChannelCount {
        /// The file.
        file: PathBuf,
        /// 1-based line number.
        line: usize,
        /// 0-based frame index.
        frame: usize,
        /// Number of channels declared by the hierarchy.
        expected: usize,
        /// Number of values on the line.
        found: usize,
    },
    /// A value that must be a number is not one.
    #[error("{}:{line}: {what}: expected a number, found `{found}`", .file.display())]
    NotANumber {
        /// The file.
        file: PathBuf,
        /// 1-based line number.
        line: usize,
        /// Which value (e.g. `frame 3, channel Hips.Zrotation` or `column l_knee`).
        what: String,
        /// The offending text.
        found: String,
    },
    /// A number is NaN or infinite.
    #[error("{}:{line}: {what}: expected a finite number, found `{found}`", .file.display())]
    NonFinite {
        /// The file.
        file: PathBuf,
        /// 1-based line number.
        line: usize,
        /// Which value.
        what: String,
        /// The offending text.
        found: String,
    },
    /// The MOTION section ends before the declared number of frames.
    #[error("{}:{line}: MOTION section truncated: expected {expected} frames (from `Frames:`), found {found}", .file.display())]
    Truncated {
        /// The file.
        file: PathBuf,
        /// Last line of the file.
        line: usize,
        /// Declared frame count.
        expected: usize,
        /// Frames actually present.
        found: usize,
    },
    /// More frame lines than declared.
    #[error("{}:{line}: expected {expected} frames (from `Frames:`), found an extra frame line", .file.display())]
    TooManyFrames {
        /// The file.
        file: PathBuf,
        /// Line of the first extra frame.
        line: usize,
        /// Declared frame count.
        expected: usize,
    },
    /// A name that must be unique appears twice (joint names, CHANNELS entries, CSV columns).
    #[error("{}:{line}: {what} appears twice (first at line {first_line}); expected unique names", .file.display())]
    Duplicate {
        /// The file.
        file: PathBuf,
        /// 1-based line of the second occurrence.
        line: usize,
        /// What is repeated.
        what: String,
        /// 1-based line of the first occurrence.
        first_line: usize,
    },
    /// A value parses but lies outside its range.
    #[error("{}:{line}: {what}: expected {expected}, found `{found}`", .file.display())]
    OutOfRange {
        /// The file.
        file: PathBuf,
        /// 1-based line.
        line: usize,
        /// Which value.
        what: String,
        /// The allowed range.
        expected: String,
        /// The text found.
        found: String,
    },
    /// Fewer than two frames / rows: no rate, no motion.
    #[error("{}: expected at least 2 frames, found {found}", .file.display())]
    TooFewFrames {
        /// The file.
        file: PathBuf,
        /// Frames found (after dropping a T-pose frame, if any).
        found: usize,
    },
    /// The joint set asks for joints the skeleton does not have.
    #[error("{}: skeleton (family `{family}`) cannot fill joint set `{joint_set}`: missing joint(s) {}; names tried: {}; the skeleton's shape (legs, spine, arms) did not give them either: name them in a joint-set file's alias table ([[family]] with detect and map)", .file.display(), .missing.join(", "), fmt_tried(.tried))]
    MissingJoints {
        /// The file.
        file: PathBuf,
        /// Skeleton family detected (see `config/joints/default.toml`).
        family: String,
        /// Joint-set name.
        joint_set: String,
        /// Joint-set joints that could not be mapped.
        missing: Vec<String>,
        /// For each missing joint, the file joint names that were tried, in priority order.
        tried: Vec<(String, Vec<String>)>,
    },
    /// A CSV lacks a required column.
    #[error("{}:{line}: missing column(s) {}: expected a header with `time` (or `t`) and {}; header has [{}]", .file.display(), .missing.join(", "), .expected, .header.join(", "))]
    MissingColumn {
        /// The file.
        file: PathBuf,
        /// Line of the header.
        line: usize,
        /// The missing columns.
        missing: Vec<String>,
        /// Description of what was expected.
        expected: String,
        /// The header as found.
        header: Vec<String>,
    },
    /// A CSV row has the wrong number of fields.
    #[error("{}:{line}: expected {expected} comma-separated fields (as in the header), found {found}", .file.display())]
    FieldCount {
        /// The file.
        file: PathBuf,
        /// 1-based line number.
        line: usize,
        /// Number of header columns.
        expected: usize,
        /// Fields on the line.
        found: usize,
    },
    /// The CSV time column is not strictly increasing.
    #[error("{}:{line}: time must be strictly increasing: expected > {previous} s, found {found} s", .file.display())]
    TimeNotIncreasing {
        /// The file.
        file: PathBuf,
        /// 1-based line number.
        line: usize,
        /// Previous time, s.
        previous: f64,
        /// This time, s.
        found: f64,
    },
    /// The CSV's time column spans less than two samples at the loading rate: its rows
    /// collapse into one frame when resampled.
    #[error("{}: the time column spans {:.6} s ({first_s} to {last_s} s over {rows} rows): resampled at {rate_hz} Hz that is {frames} frame(s); expected times in seconds spanning at least two samples ({:.6} s) — are the times in another unit (minutes, hours)?", .file.display(), .last_s - .first_s, 1.0 / .rate_hz)]
    TimeSpanTooShort {
        /// The file.
        file: PathBuf,
        /// Data rows.
        rows: usize,
        /// First time stamp, s.
        first_s: f64,
        /// Last time stamp, s.
        last_s: f64,
        /// The loading rate, Hz.
        rate_hz: f64,
        /// Frames after resampling.
        frames: usize,
    },
    /// A joint-set TOML file is malformed or inconsistent.
    #[error("{}: invalid joint set: {message}", .file.display())]
    JointSetConfig {
        /// The TOML file (or `<embedded default>`).
        file: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A load option is out of range.
    #[error("{}: invalid option: {message}", .file.display())]
    InvalidOption {
        /// The file being loaded.
        file: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// No whole gait cycle was detected, so no average cycle can be formed.
    #[error("{}: expected at least one whole gait cycle (period 0.5–2.5 s), found none: {reason}", .file.display())]
    NoCycles {
        /// The file.
        file: PathBuf,
        /// Why (no periodicity, clip too short, ...).
        reason: String,
    },
}

fn fmt_tried(tried: &[(String, Vec<String>)]) -> String {
    tried
        .iter()
        .map(|(j, names)| {
            if names.is_empty() {
                format!("{j}: (no aliases for this family)")
            } else {
                format!("{j}: [{}]", names.join(", "))
            }
        })
        .collect::<Vec<_>>()
        .join("; ")
}
