//! Joint sets: which joints a data matrix has, and how file joint names map onto them
//! (per skeleton family, with priority-ordered aliases). Format and design:
//! `config/joints/default.toml`.

use super::bvh::{normalize_name, Bvh};
use super::error::DemoError;
use super::names::alias_matches;
use nalgebra::Vector3;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The embedded default joint set (the paper's 17 joints).
pub const DEFAULT_JOINT_SET_TOML: &str = include_str!("../../../config/joints/default.toml");

/// What to do when no alias of a joint is in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum IfMissing {
    /// Fail with [`DemoError::MissingJoints`] (the default).
    #[default]
    Error,
    /// Fill with the identity rotation (zero rotation vector) and record it.
    Identity,
}

/// One joint of a joint set.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointSpec {
    /// Joint name; channels are `<name>.x/.y/.z`.
    pub name: String,
    /// The root joint: global orientation with the heading removed (exactly one per set).
    #[serde(default)]
    pub root: bool,
    /// Policy when the file has none of this joint's aliases.
    #[serde(default)]
    pub if_missing: IfMissing,
}

/// Relative tolerance of a [`Family::detect_offsets`] match (of the offset's length).
pub const OFFSET_MATCH_TOLERANCE: f64 = 1e-4;

/// A skeleton family: detection markers and per-joint alias lists.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Family {
    /// Family name (reported in errors and [`super::SourceInfo`]).
    pub name: String,
    /// File joint names that must ALL be present for this family to match (empty = always).
    #[serde(default)]
    pub detect: Vec<String>,
    /// File joint → its `OFFSET` (file units), which must also match (within
    /// [`OFFSET_MATCH_TOLERANCE`] of its length) for this family: tells apart skeletons with
    /// the same joint names, e.g. one dataset retargeted onto another's skeleton.
    #[serde(default)]
    pub detect_offsets: BTreeMap<String, [f64; 3]>,
    /// Joint-set joint → file joint names, tried in order.
    #[serde(default)]
    pub map: BTreeMap<String, Vec<String>>,
}

/// A joint set: the joints of the data matrix and how to find them in files.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointSet {
    /// Name of the set.
    pub name: String,
    /// Joints in channel order.
    #[serde(rename = "joint")]
    pub joints: Vec<JointSpec>,
    /// Skeleton families in detection priority order.
    #[serde(rename = "family", default)]
    pub families: Vec<Family>,
}

/// How one joint of a set was found in a BVH skeleton.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MappedBy {
    /// By a name in the family's alias list.
    Alias,
    /// By the skeleton's shape ([`super::structure`]): no alias matched.
    Structure,
    /// Not in the skeleton: filled with the identity rotation (`if_missing = "identity"`).
    Identity,
}

/// The result of mapping a joint set onto a BVH skeleton.
#[derive(Debug, Clone, PartialEq)]
pub struct JointMapping {
    /// Family whose aliases were used (the detected one, or the catch-all family when that
    /// maps more of the skeleton).
    pub family: String,
    /// Per joint-set joint: the BVH joint index used, or `None` (identity fill).
    pub bvh_joint: Vec<Option<usize>>,
    /// Per joint-set joint: how it was found.
    pub by: Vec<MappedBy>,
    /// The family detected from the skeleton's names, when its aliases left joints unmapped and
    /// the catch-all family was used instead.
    pub fallback_from: Option<String>,
}

impl JointSet {
    /// The default set (the paper's 17 joints, `config/joints/default.toml`, embedded).
    pub fn default_set() -> Self {
        Self::from_toml_str(DEFAULT_JOINT_SET_TOML, Path::new("<embedded config/joints/default.toml>"))
            .expect("embedded default joint set is valid (checked by tests)")
    }

    /// Read a joint set from a TOML file.
    pub fn from_toml_file(path: &Path) -> Result<Self, DemoError> {
        let text =
            std::fs::read_to_string(path).map_err(|source| DemoError::Io { file: path.to_path_buf(), source })?;
        Self::from_toml_str(&text, path)
    }

    /// Parse a joint set from TOML text; `origin` names it in errors.
    pub fn from_toml_str(text: &str, origin: &Path) -> Result<Self, DemoError> {
        let cfg = |message: String| DemoError::JointSetConfig { file: origin.to_path_buf(), message };
        let set: JointSet = toml::from_str(text).map_err(|e| cfg(e.to_string()))?;
        if set.joints.is_empty() {
            return Err(cfg("expected at least one [[joint]]".into()));
        }
        let mut seen = std::collections::HashSet::new();
        for j in &set.joints {
            if j.name.is_empty() || !seen.insert(j.name.clone()) {
                return Err(cfg(format!("expected unique non-empty joint names, found `{}` twice or empty", j.name)));
            }
        }
        if set.joints.iter().filter(|j| j.root).count() > 1 {
            return Err(cfg("expected at most one joint with `root = true`".into()));
        }
        for f in &set.families {
            for k in f.map.keys() {
                if !seen.contains(k) {
                    return Err(cfg(format!("family `{}` maps `{k}`, which is not a [[joint]] of the set", f.name)));
                }
            }
        }
        Ok(set)
    }

    /// Channel names: `<joint>.x`, `<joint>.y`, `<joint>.z` per joint, in order.
    pub fn channel_names(&self) -> Vec<String> {
        self.joints.iter().flat_map(|j| ["x", "y", "z"].map(|a| format!("{}.{a}", j.name))).collect()
    }

    /// Index of the root joint, if the set has one.
    pub fn root_index(&self) -> Option<usize> {
        self.joints.iter().position(|j| j.root)
    }

    /// Index of the joint called `name`.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Detect the family of `bvh`: the first whose `detect` names are all present and whose
    /// `detect_offsets` all match.
    pub fn detect_family(&self, bvh: &Bvh) -> Option<&Family> {
        self.families.iter().find(|f| {
            f.detect.iter().all(|n| bvh.find(n).is_some())
                && f.detect_offsets.iter().all(|(n, want)| {
                    bvh.find(n).is_some_and(|j| {
                        let got = bvh.joints[j].offset;
                        let want = nalgebra::Vector3::from(*want);
                        (got - want).norm() <= OFFSET_MATCH_TOLERANCE * want.norm().max(1e-9)
                    })
                })
        })
    }

    /// Map the set onto `bvh` (Y up). `strict` treats `if_missing = "identity"` joints as
    /// required. `file` is for error messages. See [`JointSet::map_bvh_up`].
    pub fn map_bvh(&self, bvh: &Bvh, strict: bool, file: &Path) -> Result<JointMapping, DemoError> {
        self.map_bvh_up(bvh, strict, &Vector3::y(), file)
    }

    /// The aliases of `fam` matched against `bvh`: per joint the file joint found (names compared
    /// with [`alias_matches`], an exact name first), each file joint used once.
    fn by_names(&self, fam: &Family, bvh: &Bvh) -> Vec<Option<usize>> {
        let mut used: Vec<usize> = Vec::new();
        let mut out = Vec::with_capacity(self.joints.len());
        for j in &self.joints {
            let names = fam.map.get(&j.name).map(Vec::as_slice).unwrap_or_default();
            let found = names.iter().find_map(|n| {
                bvh.find(n).filter(|i| !used.contains(i)).or_else(|| {
                    (0..bvh.joints.len()).find(|i| !used.contains(i) && alias_matches(n, &bvh.joints[*i].name))
                })
            });
            if let Some(i) = found {
                used.push(i);
            }
            out.push(found);
        }
        out
    }

    /// Map the set onto `bvh`, whose vertical axis is `up`: names first (the detected family's
    /// aliases, or the catch-all family's when those map more joints), then the skeleton's
    /// structure ([`super::structure::guess`], for joints named like the paper's set) for the
    /// joints no alias found, then identity for `if_missing = "identity"` joints (unless
    /// `strict`). Joints still unmapped are a [`DemoError::MissingJoints`] naming each and the
    /// aliases tried. `file` is for error messages.
    pub fn map_bvh_up(
        &self,
        bvh: &Bvh,
        strict: bool,
        up: &Vector3<f64>,
        file: &Path,
    ) -> Result<JointMapping, DemoError> {
        let empty =
            Family { name: "<none>".into(), detect: vec![], detect_offsets: BTreeMap::new(), map: BTreeMap::new() };
        let detected = self.detect_family(bvh).unwrap_or(&empty);
        let mut fam = detected;
        let mut found = self.by_names(fam, bvh);
        let mut fallback_from = None;
        let required_missing = |f: &[Option<usize>]| {
            self.joints.iter().zip(f).filter(|(j, b)| b.is_none() && j.if_missing == IfMissing::Error).count()
        };
        if found.iter().any(Option::is_none) {
            if let Some(catch_all) =
                self.families.iter().rev().find(|f| f.detect.is_empty() && f.detect_offsets.is_empty())
            {
                if catch_all.name != fam.name {
                    let alt = self.by_names(catch_all, bvh);
                    let key = |f: &[Option<usize>]| (required_missing(f), f.iter().filter(|b| b.is_none()).count());
                    if key(&alt) < key(&found) {
                        fallback_from = Some(fam.name.clone());
                        fam = catch_all;
                        found = alt;
                    }
                }
            }
        }
        let mut by: Vec<MappedBy> = found.iter().map(|_| MappedBy::Alias).collect();
        if found.iter().any(Option::is_none) {
            let shape = super::structure::guess(bvh, up);
            let role = |k: usize| shape.get(self.joints[k].name.as_str()).copied();
            for k in 0..self.joints.len() {
                if found[k].is_some() {
                    continue;
                }
                let Some(b) = role(k) else { continue };
                match found.iter().position(|x| *x == Some(b)) {
                    None => {
                        found[k] = Some(b);
                        by[k] = MappedBy::Structure;
                    }
                    // A required joint's bone taken by an optional one (a single torso joint
                    // named `Chest`): the required joint gets it, the optional one its own
                    // structural bone if free, else nothing.
                    Some(o)
                        if self.joints[k].if_missing == IfMissing::Error
                            && self.joints[o].if_missing == IfMissing::Identity =>
                    {
                        found[k] = Some(b);
                        by[k] = MappedBy::Structure;
                        found[o] = role(o).filter(|r| *r != b && !found.contains(&Some(*r)));
                        by[o] = MappedBy::Structure;
                    }
                    Some(_) => {}
                }
            }
        }
        let mut missing = Vec::new();
        let mut tried = Vec::new();
        for (k, j) in self.joints.iter().enumerate() {
            if found[k].is_some() {
                continue;
            }
            by[k] = MappedBy::Identity;
            if j.if_missing == IfMissing::Error || strict {
                missing.push(j.name.clone());
                tried.push((j.name.clone(), fam.map.get(&j.name).cloned().unwrap_or_default()));
            }
        }
        if !missing.is_empty() {
            return Err(DemoError::MissingJoints {
                file: PathBuf::from(file),
                family: fam.name.clone(),
                joint_set: self.name.clone(),
                missing,
                tried,
            });
        }
        Ok(JointMapping { family: fam.name.clone(), bvh_joint: found, by, fallback_from })
    }
}

/// `normalize_name` re-exported for joint-name comparisons elsewhere.
pub fn same_name(a: &str, b: &str) -> bool {
    normalize_name(a) == normalize_name(b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_set_is_valid_and_has_51_channels() {
        let s = JointSet::default_set();
        assert_eq!(s.joints.len(), 17);
        assert_eq!(s.channel_names().len(), 51);
        assert_eq!(s.root_index(), Some(0));
        assert_eq!(s.families.last().unwrap().name, "generic");
        assert!(s.families.last().unwrap().detect.is_empty());
        for f in &s.families {
            for j in &s.joints {
                assert!(f.map.contains_key(&j.name), "family {} lacks {}", f.name, j.name);
            }
        }
    }

    /// A CMU MotionBuilder-named skeleton whose LeftUpLeg/LeftLeg offsets are `hip` and `knee`.
    fn cmu_names(hip: &str, knee: &str) -> Bvh {
        let text = format!(
            "HIERARCHY\nROOT Hips\n{{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n\
             JOINT LHipJoint\n {{\n OFFSET 0 0 0\n CHANNELS 3 Zrotation Yrotation Xrotation\n\
             JOINT LeftUpLeg\n {{\n OFFSET {hip}\n CHANNELS 3 Zrotation Yrotation Xrotation\n\
             JOINT LeftLeg\n {{\n OFFSET {knee}\n CHANNELS 3 Zrotation Yrotation Xrotation\n\
             End Site\n {{\n OFFSET 0 -1 0\n }}\n }}\n }}\n }}\n\
             JOINT LowerBack\n {{\n OFFSET 0 1 0\n CHANNELS 3 Zrotation Yrotation Xrotation\n\
             JOINT LeftArm\n {{\n OFFSET 1 1 0\n CHANNELS 3 Zrotation Yrotation Xrotation\n\
             JOINT LeftForeArm\n {{\n OFFSET 1 0 0\n CHANNELS 3 Zrotation Yrotation Xrotation\n\
             End Site\n {{\n OFFSET 1 0 0\n }}\n }}\n }}\n }}\n}}\n\
             MOTION\nFrames: 2\nFrame Time: 0.008333\n{0}\n{0}\n",
            ["0"; 24].join(" ")
        );
        Bvh::parse(&text, Path::new("t.bvh")).unwrap()
    }

    #[test]
    fn the_xia_skeleton_is_told_from_cmu_by_its_bone_offsets() {
        let s = JointSet::default_set();
        let xia = cmu_names("1.363060 -1.794630 0.839290", "2.448110 -6.726130 0.000000");
        assert_eq!(s.detect_family(&xia).unwrap().name, "xia");
        // cmu_02_01's bone lengths: the same names, the CMU family.
        let cmu = cmu_names("1.65674 -1.80282 0.62477", "2.59720 -7.13576 0");
        assert_eq!(s.detect_family(&cmu).unwrap().name, "cmu_motionbuilder");
        // One offset off by 1 % is another skeleton.
        let near = cmu_names("1.3767 -1.794630 0.839290", "2.448110 -6.726130 0.000000");
        assert_eq!(s.detect_family(&near).unwrap().name, "cmu_motionbuilder");
    }

    #[test]
    fn bad_toml_is_an_error() {
        let e = JointSet::from_toml_str("name = 3", Path::new("x.toml")).unwrap_err().to_string();
        assert!(e.contains("x.toml") && e.contains("invalid joint set"), "{e}");
        let e = JointSet::from_toml_str(
            "name='a'\n[[joint]]\nname='p'\n[[family]]\nname='f'\n[family.map]\nq=['Q']\n",
            Path::new("y.toml"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("`q`"), "{e}");
    }
}
