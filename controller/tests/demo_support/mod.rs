//! Exporter-style clips built from the shared clips (../shared/data/mocap): joints renamed to
//! another exporter's convention, a joint removed (its children re-parented), frames cut or
//! spliced. Used by the `demo_*` tests; the shared clips are read, never copied.

#![allow(dead_code)]

use std::path::{Path, PathBuf};

use synergait::demo::bvh::Bvh;
use synergait::demo::DataMatrix;
use synergait::synergy::anechoic::AnechoicOptions;
use synergait::synergy::learn::{anechoic_curve, stack, CycleInput, StyleInput};
use synergait::synergy::quality::quality;

/// A shared clip, or `None` (with a SKIPPED message) when ../shared is absent.
pub fn clip(name: &str) -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/mocap").join(name);
    if p.is_file() {
        Some(p)
    } else {
        eprintln!("SKIPPED: shared clip {} not found", p.display());
        None
    }
}

/// Parse a BVH file (panics: test input).
pub fn parse(p: &Path) -> Bvh {
    Bvh::parse(&std::fs::read_to_string(p).unwrap(), p).unwrap()
}

/// `b` with joints renamed by `f` (`None` keeps the name).
pub fn rename(b: &Bvh, f: impl Fn(&str) -> Option<String>) -> Bvh {
    let mut b = b.clone();
    for j in &mut b.joints {
        if let Some(n) = f(&j.name) {
            j.name = n;
        }
    }
    b
}

/// `b` without joint `name`: its children hang from its parent (offsets composed), its channels
/// leave every frame.
pub fn drop_joint(b: &Bvh, name: &str) -> Bvh {
    let k = b.find(name).unwrap_or_else(|| panic!("no joint {name}"));
    let gone = &b.joints[k];
    let (c0, nc) = (gone.first_channel, gone.channels.len());
    let mut joints = Vec::new();
    for (i, j) in b.joints.iter().enumerate() {
        if i == k {
            continue;
        }
        let mut j = j.clone();
        let mut parent = j.parent;
        if parent == Some(k) {
            parent = gone.parent;
            j.offset += gone.offset;
        }
        j.parent = parent.map(|p| if p > k { p - 1 } else { p });
        if j.first_channel > c0 {
            j.first_channel -= nc;
        }
        joints.push(j);
    }
    let n = b.num_channels;
    let motion: Vec<f64> = (0..b.frames())
        .flat_map(|f| {
            b.motion[f * n..(f + 1) * n].iter().enumerate().filter(|(c, _)| !(c0..c0 + nc).contains(c)).map(|(_, v)| *v)
        })
        .collect();
    Bvh { joints, frame_time_s: b.frame_time_s, num_channels: n - nc, motion }
}

/// Frames `from..to` of `b`.
pub fn cut(b: &Bvh, from: usize, to: usize) -> Bvh {
    let n = b.num_channels;
    Bvh { motion: b.motion[from * n..to * n].to_vec(), ..b.clone() }
}

/// Frames of `a` then frames of `b` (same skeleton).
pub fn splice(a: &Bvh, b: &Bvh) -> Bvh {
    let mut m = a.motion.clone();
    m.extend_from_slice(&b.motion);
    Bvh { motion: m, ..a.clone() }
}

/// `frames` copies of frame `f` of `b` (standing still in that pose).
pub fn hold(b: &Bvh, f: usize, frames: usize) -> Bvh {
    let one = b.frame(f).to_vec();
    Bvh { motion: one.repeat(frames), ..b.clone() }
}

/// The anechoic quality with 3 sources of one average cycle (delays per row).
pub fn q3_of(cycle: DataMatrix) -> f64 {
    let styles =
        [StyleInput { name: "a".into(), inputs: vec![CycleInput { path: "a".into(), sha256: String::new(), cycle }] }];
    let stacked = stack(&styles).unwrap();
    let fits = anechoic_curve(
        &stacked,
        synergait::synergy::learn::DelaySharing::PerRow,
        None,
        3,
        &AnechoicOptions::default(),
        &mut |_| {},
    );
    quality(&stacked.data, &fits[2].reconstruct()).unwrap().q
}
