//! Joints found by the skeleton's shape when their names are not known: the pose of the first
//! frame (forward kinematics; the zero-rotation pose of some exporters is not a human pose) gives
//! the feet (lowest end joints), the head (highest), the
//! pelvis (where legs and spine meet), the knee and ankle (the two longest bones of a leg
//! chain), the elbow and wrist (the last two bones of an arm chain at least 40 % as long as its
//! longest: clavicles can be longer than forearms, fingers are shorter), the spine chain up to
//! the joint the arms hang from, and the neck and head above it. Left is `up × forward`, with
//! forward from the toes (ankle → toe), else from the clip's travel, else +Z (the BVH
//! convention: facing +Z, left +X).

use super::bvh::Bvh;
use nalgebra::Vector3;
use std::collections::BTreeMap;

/// Roles the structure can find, named as the joints of the paper's joint set.
pub const ROLES: [&str; 17] = [
    "pelvis",
    "spine",
    "chest",
    "neck",
    "head",
    "l_shoulder",
    "l_elbow",
    "l_wrist",
    "r_shoulder",
    "r_elbow",
    "r_wrist",
    "l_hip",
    "l_knee",
    "l_ankle",
    "r_hip",
    "r_knee",
    "r_ankle",
];

struct Tree<'a> {
    bvh: &'a Bvh,
    children: Vec<Vec<usize>>,
    /// Position of each joint in the first frame, file units.
    pos: Vec<Vector3<f64>>,
    /// Where each joint's first End Site is in the first frame (its position if it has none).
    tips: Vec<Vector3<f64>>,
}

impl Tree<'_> {
    fn path_from(&self, ancestor: usize, j: usize) -> Option<Vec<usize>> {
        let mut p = vec![j];
        let mut k = j;
        while k != ancestor {
            k = self.bvh.joints[k].parent?;
            p.push(k);
        }
        p.reverse();
        Some(p)
    }
    fn lca(&self, a: usize, b: usize) -> usize {
        let mut k = a;
        loop {
            if self.bvh.is_ancestor(k, b) {
                return k;
            }
            match self.bvh.joints[k].parent {
                Some(p) => k = p,
                None => return k,
            }
        }
    }
    /// Where a leaf ends: its position plus its first End Site.
    fn tip(&self, j: usize) -> Vector3<f64> {
        self.tips[j]
    }
    fn bone(&self, j: usize) -> f64 {
        self.bvh.joints[j].offset.norm()
    }
    /// The two longest bones of `chain` (excluding its first joint), in chain order, and the
    /// joint before the first of them: (upper joint, middle joint, lower joint).
    fn leg(&self, chain: &[usize]) -> Option<(usize, usize, usize)> {
        if chain.len() < 3 {
            return None;
        }
        let mut idx: Vec<usize> = (1..chain.len()).collect();
        idx.sort_by(|&a, &b| self.bone(chain[b]).total_cmp(&self.bone(chain[a])));
        let (mut m, mut l) = (idx[0], *idx.get(1)?);
        if m > l {
            std::mem::swap(&mut m, &mut l);
        }
        (m >= 2 && self.bone(chain[l]) > 0.0).then(|| (chain[m - 1], chain[m], chain[l]))
    }
    /// The last two bones of `chain` at least 40 % as long as its longest, and the joint before
    /// the first of them: (shoulder, elbow, wrist).
    fn arm(&self, chain: &[usize]) -> Option<(usize, usize, usize)> {
        let longest = chain.iter().skip(1).map(|&j| self.bone(j)).fold(0.0, f64::max);
        if longest <= 0.0 {
            return None;
        }
        let long: Vec<usize> = (1..chain.len()).filter(|&k| self.bone(chain[k]) >= 0.4 * longest).collect();
        let [.., m, l] = long.as_slice() else { return None };
        (*m >= 2).then(|| (chain[m - 1], chain[*m], chain[*l]))
    }
}

/// Rest-pose structural guess: role (see [`ROLES`]) → BVH joint index. Roles it cannot find
/// are absent. `up` is the vertical axis of the file.
pub fn guess(bvh: &Bvh, up: &Vector3<f64>) -> BTreeMap<&'static str, usize> {
    let mut out = BTreeMap::new();
    let n = bvh.joints.len();
    if n < 5 {
        return out;
    }
    if bvh.frames() == 0 {
        return out;
    }
    let mut children = vec![Vec::new(); n];
    for (i, j) in bvh.joints.iter().enumerate() {
        if let Some(p) = j.parent {
            children[p].push(i);
        }
    }
    let pose: Vec<_> = (0..n).map(|j| bvh.global(j, 0)).collect();
    let pos: Vec<Vector3<f64>> = pose.iter().map(|(_, p)| *p).collect();
    let tips = (0..n)
        .map(|j| pose[j].1 + pose[j].0 * bvh.joints[j].end_sites.first().copied().unwrap_or_else(Vector3::zeros))
        .collect();
    let t = Tree { bvh, children, pos, tips };
    let leaves: Vec<usize> = (0..n).filter(|&j| t.children[j].is_empty()).collect();
    let h = |j: usize| t.tip(j).dot(up);
    let Some(&foot1) = leaves.iter().min_by(|&&a, &&b| h(a).total_cmp(&h(b))) else { return out };
    let Some(&head) = leaves.iter().max_by(|&&a, &&b| h(a).total_cmp(&h(b))) else { return out };
    let height = h(head) - h(foot1);
    if height <= 0.0 {
        return out;
    }
    // The other foot: the lowest end joint that meets the first foot well above the ground
    // (a toe and a heel of one foot meet at its ankle).
    let foot2 = leaves
        .iter()
        .copied()
        .filter(|&l| l != foot1 && t.pos[t.lca(l, foot1)].dot(up) - h(foot1) > 0.3 * height)
        .min_by(|&a, &b| h(a).total_cmp(&h(b)));
    let Some(foot2) = foot2 else { return out };
    let pelvis = t.lca(t.lca(foot1, foot2), head);
    if pelvis == head || t.lca(foot1, foot2) == foot1 {
        return out;
    }
    out.insert("pelvis", pelvis);
    let pos_pelvis = t.pos[pelvis];
    let legs: Vec<Option<(usize, usize, usize)>> =
        [foot1, foot2].iter().map(|&f| t.path_from(pelvis, f).and_then(|c| t.leg(&c))).collect();
    // Forward: ankle → toe, where the leg goes on past the ankle.
    let mut fwd = Vector3::zeros();
    for (leg, foot) in legs.iter().zip([foot1, foot2]) {
        if let Some((_, _, ankle)) = leg {
            if *ankle != foot {
                let d = t.tip(foot) - t.pos[*ankle];
                fwd += d - up * d.dot(up);
            }
        }
    }
    if fwd.norm() < 1e-9 && bvh.frames() >= 2 {
        let d = bvh.global(pelvis, bvh.frames() - 1).1 - pos_pelvis;
        fwd = d - up * d.dot(up);
    }
    if fwd.norm() < 1e-9 {
        fwd = Vector3::z();
    }
    let left = up.cross(&fwd.normalize());
    let lateral = |j: usize| (t.pos[j] - t.pos[pelvis]).dot(&left);
    let leg_side = |leg: &(usize, usize, usize)| 2.0 * lateral(leg.0) + lateral(leg.1);
    if let (Some(a), Some(b)) = (legs[0], legs[1]) {
        let (l, r) = if leg_side(&a) >= leg_side(&b) { (a, b) } else { (b, a) };
        for (names, (hip, knee, ankle)) in [(["l_hip", "l_knee", "l_ankle"], l), (["r_hip", "r_knee", "r_ankle"], r)] {
            out.insert(names[0], hip);
            out.insert(names[1], knee);
            out.insert(names[2], ankle);
        }
    }
    // Spine: pelvis → head. Arms: the two side branches of the spine that reach farthest (to
    // their deepest end joint), left and right by where their shoulders sit.
    let Some(spine_path) = t.path_from(pelvis, head) else { return out };
    let mut branches: Vec<(usize, usize, f64)> = Vec::new(); // (spine index, hand, reach)
    for k in 1..spine_path.len() {
        for &c in &t.children[spine_path[k]] {
            if spine_path.get(k + 1) == Some(&c) {
                continue;
            }
            let hand = leaves
                .iter()
                .copied()
                .filter(|&l| bvh.is_ancestor(c, l))
                .filter_map(|l| bvh.chain_length(spine_path[k], l).map(|r| (l, r)))
                .max_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((l, r)) = hand {
                branches.push((k, l, r));
            }
        }
    }
    branches.sort_by(|a, b| b.2.total_cmp(&a.2));
    let arms: Vec<(usize, (usize, usize, usize))> = branches
        .iter()
        .take(2)
        .filter_map(|&(k, hand, _)| t.path_from(spine_path[k], hand).and_then(|c| t.arm(&c)).map(|a| (k, a)))
        .collect();
    let mut branch_depth = None::<usize>;
    if let [(ka, a), (kb, b)] = arms.as_slice() {
        let side = |arm: &(usize, usize, usize)| lateral(arm.0) + lateral(arm.1);
        let (l, r) = if side(a) >= side(b) { (a, b) } else { (b, a) };
        for (names, (sh, el, wr)) in
            [(["l_shoulder", "l_elbow", "l_wrist"], l), (["r_shoulder", "r_elbow", "r_wrist"], r)]
        {
            out.insert(names[0], *sh);
            out.insert(names[1], *el);
            out.insert(names[2], *wr);
        }
        branch_depth = Some(*ka.max(kb));
    }
    let Some(k) = branch_depth else { return out };
    let torso = &spine_path[1..=k];
    out.insert("spine", torso[0]);
    if torso.len() >= 2 {
        out.insert("chest", torso[torso.len() - 1]);
    }
    let mut above: Vec<usize> = spine_path[k + 1..].to_vec();
    if above.len() >= 3 {
        let last = bvh.joints[above[above.len() - 1]].name.to_ascii_lowercase();
        let site_like = bvh.joints[above[above.len() - 1]].channels.is_empty()
            || ["end", "top", "site", "nub", "tip"].iter().any(|s| last.ends_with(s));
        if site_like {
            above.pop();
        }
    }
    match above.as_slice() {
        [] => {}
        [h] => {
            out.insert("head", *h);
        }
        [n, .., h] => {
            out.insert("neck", *n);
            out.insert("head", *h);
        }
    }
    out
}
