//! `synergait retarget`: a human BVH walk → anatomical joint angles (FK) → the OP3's bus joints
//! through a retarget config (`config/retarget/op3.toml`) → a CSV demonstration for `learn`.

use std::path::PathBuf;

use anyhow::Context;

use crate::demo::retarget::{anatomical_angles_file, retarget, AnatomyOptions, RetargetConfig};
use crate::demo::{Axis, JointSet};

/// Arguments of `synergait retarget`.
#[derive(Debug, Clone, clap::Args)]
#[command(
    after_help = "Example:\n  synergait retarget --bvh ../shared/data/mocap/bandai_dataset-1_walk_happy_001.bvh \\\n      --config config/retarget/op3.toml --reference ../shared/data/mocap/bandai_dataset-1_walk_normal_001.bvh -o happy.csv\n\nEach OP3 joint is offset + sign * sum(scale * (angle - mean)), clamped to the limits; the means are\nthe clip's own, or the --reference clip's (keeps a style's posture relative to that walk)."
)]
pub struct RetargetArgs {
    /// Human motion capture clip (BVH: Bandai, CMU or Xia skeletons).
    #[arg(long, value_name = "CLIP.bvh")]
    pub bvh: PathBuf,
    /// Retarget config (per OP3 joint: source angle(s), sign, scale, offset; limits file).
    #[arg(long, value_name = "TOML", default_value = "config/retarget/op3.toml")]
    pub config: PathBuf,
    /// Output CSV demonstration (`time,<op3 joints…>`, radians).
    #[arg(short = 'o', long = "output", value_name = "CSV")]
    pub output: PathBuf,
    /// Take deviations from this clip's mean angles instead of the input's own.
    #[arg(long, value_name = "REF.bvh")]
    pub reference: Option<PathBuf>,
    /// Joint set / alias table used to find the joints (default: config/joints/default.toml).
    #[arg(long, value_name = "FILE")]
    pub joints: Option<PathBuf>,
    /// World vertical axis of the BVH (for trunk flexion).
    #[arg(long, value_enum, default_value_t = UpAxis::Y)]
    pub up: UpAxis,
    /// Print the anatomical angle ranges.
    #[arg(long)]
    pub verbose: bool,
}

/// Vertical axis on the command line.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum UpAxis {
    /// X up.
    X,
    /// Y up (BVH convention).
    Y,
    /// Z up.
    Z,
}

/// Run `synergait retarget`.
pub fn run(a: RetargetArgs) -> anyhow::Result<()> {
    let mut inputs =
        vec![("the clip (--bvh)".to_string(), a.bvh.as_path()), ("the config (--config)".into(), a.config.as_path())];
    if let Some(r) = &a.reference {
        inputs.push(("the reference clip (--reference)".into(), r.as_path()));
    }
    if let Some(j) = &a.joints {
        inputs.push(("the joint set (--joints)".into(), j.as_path()));
    }
    crate::files::check_not_input("--output", &a.output, inputs)?;
    let cfg = RetargetConfig::load(&a.config)?;
    let joint_set = match &a.joints {
        Some(p) => JointSet::from_toml_file(p)?,
        None => JointSet::default_set(),
    };
    let up_axis = match a.up {
        UpAxis::X => Axis::X,
        UpAxis::Y => Axis::Y,
        UpAxis::Z => Axis::Z,
    };
    let opts = AnatomyOptions { joint_set, up_axis, drop_frame0: None };
    let warn = |x: &crate::demo::retarget::AnatomicalAngles| {
        for w in &x.warnings {
            super::output::err_line(&format!("warning: {w}"));
        }
    };
    let angles = anatomical_angles_file(&a.bvh, &opts)?;
    warn(&angles);
    let reference = match &a.reference {
        Some(r) => {
            let x = anatomical_angles_file(r, &opts)?;
            warn(&x);
            Some(x.means())
        }
        None => None,
    };
    let motion = retarget(&angles, &cfg, reference.as_deref());
    crate::files::write_atomic(&a.output, motion.to_csv().as_bytes())
        .with_context(|| format!("{}: cannot write the CSV", a.output.display()))?;
    println!(
        "{} ({}, {} frames at {:.1} Hz{}) -> {} ({} joints)",
        a.bvh.display(),
        angles.family,
        angles.frames(),
        1.0 / angles.frame_time_s,
        if angles.tpose_dropped { ", T-pose frame 0 dropped" } else { "" },
        a.output.display(),
        motion.joints.len()
    );
    let range = |v: &[f64]| v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| (lo.min(x), hi.max(x)));
    if a.verbose {
        println!("{:<22} {:>8} {:>8} {:>8}", "anatomical angle", "min", "mean", "max");
        for (n, v) in angles.names.iter().zip(&angles.values) {
            let (lo, hi) = range(v);
            println!("{:<22} {:>8.3} {:>8.3} {:>8.3}", n, lo, v.iter().sum::<f64>() / v.len() as f64, hi);
        }
    }
    println!("{:<14} {:>8} {:>8} {:>8}", "op3 joint", "min", "max", "clamped");
    for ((n, v), c) in motion.joints.iter().zip(&motion.values).zip(&motion.clamped) {
        let (lo, hi) = range(v);
        println!("{:<14} {:>8.3} {:>8.3} {:>8}", n, lo, hi, c);
    }
    Ok(())
}
