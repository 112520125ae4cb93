//! BVH (Biovision hierarchy) parser and writer.
//!
//! Accepts what common exporters write: any joint may have 0..=6 channels in any order
//! (`Xposition Yposition Zposition Xrotation Yrotation Zrotation`, case-insensitive), rotations
//! in degrees composed in the listed order (see [`super::rotation`]), any length unit, `{`/`}`
//! on their own lines or not, blank lines anywhere. Position channels *replace* the matching
//! component of the joint's OFFSET (Bandai writes the offset into them; CMU roots have zero
//! offsets, so add and replace agree there).
//!
//! Bad input gives a [`DemoError`] with file and line; the parser never panics and never
//! allocates in proportion to a number it read from the file.

use super::error::DemoError;
use super::rotation::{axis_rotation_deg, Axis};
use nalgebra::{UnitQuaternion, Vector3};
use std::fmt::Write as _;
use std::path::Path;

/// Shortest accepted `Frame Time:`, s (10000 frames per second).
pub const MIN_FRAME_TIME_S: f64 = 1e-4;
/// Longest accepted `Frame Time:`, s (1 frame per second; a walk sampled more slowly has no gait).
pub const MAX_FRAME_TIME_S: f64 = 1.0;

/// One BVH channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    /// Translation along an axis, file length units.
    Position(Axis),
    /// Rotation about an axis, degrees.
    Rotation(Axis),
}

impl Channel {
    /// Parse a channel name (`Xposition`, `zrotation`, ...).
    pub fn parse(s: &str) -> Option<Channel> {
        let l = s.to_ascii_lowercase();
        let axis = match l.as_bytes().first()? {
            b'x' => Axis::X,
            b'y' => Axis::Y,
            b'z' => Axis::Z,
            _ => return None,
        };
        match &l[1..] {
            "position" => Some(Channel::Position(axis)),
            "rotation" => Some(Channel::Rotation(axis)),
            _ => None,
        }
    }
    /// The canonical name, e.g. `Zrotation`.
    pub fn name(self) -> &'static str {
        match self {
            Channel::Position(Axis::X) => "Xposition",
            Channel::Position(Axis::Y) => "Yposition",
            Channel::Position(Axis::Z) => "Zposition",
            Channel::Rotation(Axis::X) => "Xrotation",
            Channel::Rotation(Axis::Y) => "Yrotation",
            Channel::Rotation(Axis::Z) => "Zrotation",
        }
    }
}

/// One joint of the hierarchy.
#[derive(Debug, Clone, PartialEq)]
pub struct BvhJoint {
    /// Name as in the file.
    pub name: String,
    /// Index of the parent joint in [`Bvh::joints`] (`None` for the root).
    pub parent: Option<usize>,
    /// OFFSET from the parent joint, in the parent's frame, file units.
    pub offset: Vector3<f64>,
    /// CHANNELS in file order.
    pub channels: Vec<Channel>,
    /// Index of this joint's first channel within a frame.
    pub first_channel: usize,
    /// OFFSETs of `End Site` children, file units.
    pub end_sites: Vec<Vector3<f64>>,
}

/// A parsed BVH file: hierarchy plus motion.
#[derive(Debug, Clone, PartialEq)]
pub struct Bvh {
    /// Joints in file order (parents before children; index 0 is the root).
    pub joints: Vec<BvhJoint>,
    /// Seconds per frame (`Frame Time:`).
    pub frame_time_s: f64,
    /// Channels per frame (sum over joints).
    pub num_channels: usize,
    /// Motion values, frame-major: `motion[f * num_channels + c]` (degrees / file units).
    pub motion: Vec<f64>,
}

/// Normalise a joint name for matching: lower case, namespace prefix (`mixamorig:`) removed.
pub fn normalize_name(s: &str) -> String {
    let s = s.rsplit([':', '|']).next().unwrap_or(s);
    s.trim().to_ascii_lowercase()
}

struct Tok<'a> {
    text: &'a str,
    line: usize,
}

impl Bvh {
    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.motion.len().checked_div(self.num_channels).unwrap_or(0)
    }

    /// The values of frame `f`.
    pub fn frame(&self, f: usize) -> &[f64] {
        &self.motion[f * self.num_channels..(f + 1) * self.num_channels]
    }

    /// Index of the joint called `name` (matched with [`normalize_name`]).
    pub fn find(&self, name: &str) -> Option<usize> {
        let n = normalize_name(name);
        self.joints.iter().position(|j| normalize_name(&j.name) == n)
    }

    /// Local rotation of joint `j` at frame `f` relative to its parent (channels composed in
    /// file order, `R = R_c1 · R_c2 · R_c3`).
    pub fn local_rotation(&self, j: usize, f: usize) -> UnitQuaternion<f64> {
        let joint = &self.joints[j];
        let vals = &self.frame(f)[joint.first_channel..joint.first_channel + joint.channels.len()];
        let mut q = UnitQuaternion::identity();
        for (c, &v) in joint.channels.iter().zip(vals) {
            if let Channel::Rotation(a) = c {
                q *= axis_rotation_deg(*a, v);
            }
        }
        q
    }

    /// Local translation of joint `j` at frame `f` in its parent's frame (file units): the
    /// OFFSET with position channels replacing their components.
    pub fn local_translation(&self, j: usize, f: usize) -> Vector3<f64> {
        let joint = &self.joints[j];
        let vals = &self.frame(f)[joint.first_channel..joint.first_channel + joint.channels.len()];
        let mut t = joint.offset;
        for (c, &v) in joint.channels.iter().zip(vals) {
            if let Channel::Position(a) = c {
                t[a.index()] = v;
            }
        }
        t
    }

    /// Global (world) rotation and position (file units) of joint `j` at frame `f`.
    pub fn global(&self, j: usize, f: usize) -> (UnitQuaternion<f64>, Vector3<f64>) {
        let mut chain = vec![j];
        let mut k = j;
        while let Some(p) = self.joints[k].parent {
            chain.push(p);
            k = p;
        }
        let mut q = UnitQuaternion::identity();
        let mut p = Vector3::zeros();
        for &i in chain.iter().rev() {
            p += q * self.local_translation(i, f);
            q *= self.local_rotation(i, f);
        }
        (q, p)
    }

    /// True if `a` is an ancestor of `b` (or equal).
    pub fn is_ancestor(&self, a: usize, b: usize) -> bool {
        let mut k = Some(b);
        while let Some(i) = k {
            if i == a {
                return true;
            }
            k = self.joints[i].parent;
        }
        false
    }

    /// Sum of OFFSET lengths on the path from ancestor `a` down to `b` (file units), if `a` is
    /// an ancestor of `b`.
    pub fn chain_length(&self, a: usize, b: usize) -> Option<f64> {
        let mut len = 0.0;
        let mut k = b;
        while k != a {
            len += self.joints[k].offset.norm();
            k = self.joints[k].parent?;
        }
        Some(len)
    }

    /// Parse BVH text. `file` is used only in error messages. A leading UTF-8 byte-order mark
    /// (written by some Windows exporters) is skipped. A MOTION section one frame longer or
    /// shorter than its `Frames:` header is an error here; [`Bvh::parse_lenient`] accepts it.
    pub fn parse(text: &str, file: &Path) -> Result<Bvh, DemoError> {
        Self::parse_inner(text, file, false).map(|(b, _)| b)
    }

    /// [`Bvh::parse`], but a MOTION section one frame longer or shorter than its `Frames:`
    /// header is accepted as other readers do (every frame line present is used), with a
    /// warning (file, line, counts) in the returned list.
    pub fn parse_lenient(text: &str, file: &Path) -> Result<(Bvh, Vec<String>), DemoError> {
        Self::parse_inner(text, file, true)
    }

    fn parse_inner(text: &str, file: &Path, lenient: bool) -> Result<(Bvh, Vec<String>), DemoError> {
        let mut warnings = Vec::new();
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let syntax = |line: usize, expected: &str, found: &str| DemoError::Syntax {
            file: file.to_path_buf(),
            line,
            expected: expected.to_string(),
            found: found.to_string(),
        };
        let lines: Vec<&str> = text.lines().collect();
        // --- hierarchy tokens up to MOTION ---
        let mut toks: Vec<Tok> = Vec::new();
        let mut motion_line = None;
        'outer: for (i, l) in lines.iter().enumerate() {
            for raw in l.split_whitespace() {
                if raw.eq_ignore_ascii_case("MOTION") {
                    motion_line = Some(i);
                    break 'outer;
                }
                // split braces glued to other text
                let mut rest = raw;
                while !rest.is_empty() {
                    if let Some(pos) = rest.find(['{', '}']) {
                        if pos > 0 {
                            toks.push(Tok { text: &rest[..pos], line: i + 1 });
                        }
                        toks.push(Tok { text: &rest[pos..pos + 1], line: i + 1 });
                        rest = &rest[pos + 1..];
                    } else {
                        toks.push(Tok { text: rest, line: i + 1 });
                        rest = "";
                    }
                }
            }
        }
        let last_line = lines.len().max(1);
        let mut it = toks.iter().peekable();
        let next = |it: &mut std::iter::Peekable<std::slice::Iter<Tok>>,
                    expected: &str|
         -> Result<(String, usize), DemoError> {
            match it.next() {
                Some(t) => Ok((t.text.to_string(), t.line)),
                None => Err(syntax(last_line, expected, "end of HIERARCHY (MOTION or end of file)")),
            }
        };
        let number = |it: &mut std::iter::Peekable<std::slice::Iter<Tok>>, what: &str| -> Result<f64, DemoError> {
            let (t, line) = next(it, what)?;
            match t.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                Ok(_) => Err(DemoError::NonFinite { file: file.to_path_buf(), line, what: what.to_string(), found: t }),
                Err(_) => {
                    Err(DemoError::NotANumber { file: file.to_path_buf(), line, what: what.to_string(), found: t })
                }
            }
        };
        let (t, line) = next(&mut it, "`HIERARCHY`")?;
        if !t.eq_ignore_ascii_case("HIERARCHY") {
            return Err(syntax(line, "`HIERARCHY`", &format!("`{t}`")));
        }
        let (t, line) = next(&mut it, "`ROOT <name>`")?;
        if !t.eq_ignore_ascii_case("ROOT") {
            return Err(syntax(line, "`ROOT <name>`", &format!("`{t}`")));
        }
        let mut joints: Vec<BvhJoint> = Vec::new();
        // stack entries: Some(joint index) or None for End Site
        let mut stack: Vec<Option<usize>> = Vec::new();
        let mut num_channels = 0usize;
        // open a joint: name then `{`
        // The line of each joint's name, for the duplicate-name error.
        let mut joint_lines: Vec<usize> = Vec::new();
        let mut open_joint = |it: &mut std::iter::Peekable<std::slice::Iter<Tok>>,
                              joints: &mut Vec<BvhJoint>,
                              parent: Option<usize>|
         -> Result<usize, DemoError> {
            let (name, line) = next(it, "a joint name")?;
            if name == "{" || name == "}" {
                return Err(syntax(line, "a joint name", &format!("`{name}`")));
            }
            // Joints are bound to the joint set by name: a second joint of the same name would be
            // silently ignored.
            if let Some(k) = joints.iter().position(|j| j.name == name) {
                return Err(DemoError::Duplicate {
                    file: file.to_path_buf(),
                    line,
                    what: format!("joint name `{name}`"),
                    first_line: joint_lines[k],
                });
            }
            joint_lines.push(line);
            let (b, line) = next(it, "`{`")?;
            if b != "{" {
                return Err(syntax(line, "`{`", &format!("`{b}`")));
            }
            joints.push(BvhJoint {
                name,
                parent,
                offset: Vector3::zeros(),
                channels: Vec::new(),
                first_channel: 0,
                end_sites: Vec::new(),
            });
            Ok(joints.len() - 1)
        };
        let root = open_joint(&mut it, &mut joints, None)?;
        stack.push(Some(root));
        let mut end_site_offset = Vector3::zeros();
        // (joint, keyword, line) of every OFFSET and CHANNELS line: a second one in the same
        // joint would silently replace the first (and a second CHANNELS miscount the frames).
        let mut seen: Vec<(usize, &str, usize)> = Vec::new();
        let mut once = |j: usize, what: &'static str, line: usize, name: &str| -> Result<(), DemoError> {
            if let Some(&(_, _, first_line)) = seen.iter().find(|(k, w, _)| *k == j && *w == what) {
                return Err(DemoError::Duplicate {
                    file: file.to_path_buf(),
                    line,
                    what: format!("{what} line in joint `{name}`"),
                    first_line,
                });
            }
            seen.push((j, what, line));
            Ok(())
        };
        while !stack.is_empty() {
            let (t, line) = next(&mut it, "`OFFSET`, `CHANNELS`, `JOINT`, `End Site` or `}`")?;
            let current = *stack.last().unwrap_or(&None);
            match t.to_ascii_uppercase().as_str() {
                "OFFSET" => {
                    if let Some(j) = current {
                        once(j, "OFFSET", line, &joints[j].name)?;
                    }
                    let mut o = Vector3::zeros();
                    for k in 0..3 {
                        o[k] = number(&mut it, "OFFSET value")?;
                    }
                    match current {
                        Some(j) => joints[j].offset = o,
                        None => end_site_offset = o,
                    }
                }
                "CHANNELS" => {
                    let Some(j) = current else {
                        return Err(syntax(line, "`OFFSET` or `}` inside End Site", "`CHANNELS`"));
                    };
                    once(j, "CHANNELS", line, &joints[j].name)?;
                    let (n, nline) = next(&mut it, "channel count")?;
                    let n: usize = match n.parse() {
                        Ok(n) if n <= 6 => n,
                        _ => return Err(syntax(nline, "a channel count 0..=6", &format!("`{n}`"))),
                    };
                    let mut chans = Vec::with_capacity(n);
                    for _ in 0..n {
                        let (c, cline) = next(&mut it, "a channel name")?;
                        match Channel::parse(&c) {
                            Some(ch) if chans.contains(&ch) => {
                                return Err(DemoError::Duplicate {
                                    file: file.to_path_buf(),
                                    line: cline,
                                    what: format!("channel `{c}` in the CHANNELS list of `{}`", joints[j].name),
                                    first_line: line,
                                })
                            }
                            Some(ch) => chans.push(ch),
                            None => {
                                return Err(syntax(
                                    cline,
                                    &format!("{n} channel names (Xposition … Zrotation) after `CHANNELS {n}`"),
                                    &format!("`{c}`"),
                                ))
                            }
                        }
                    }
                    joints[j].first_channel = num_channels;
                    num_channels += n;
                    joints[j].channels = chans;
                }
                "JOINT" => {
                    let Some(j) = current else {
                        return Err(syntax(line, "`OFFSET` or `}` inside End Site", "`JOINT`"));
                    };
                    let k = open_joint(&mut it, &mut joints, Some(j))?;
                    stack.push(Some(k));
                }
                "END" => {
                    let (s, sline) = next(&mut it, "`Site`")?;
                    if !s.eq_ignore_ascii_case("Site") {
                        return Err(syntax(sline, "`Site` after `End`", &format!("`{s}`")));
                    }
                    if current.is_none() {
                        return Err(syntax(line, "`OFFSET` or `}` inside End Site", "`End Site`"));
                    }
                    // Some exporters name or number their End Sites (`End Site 1`, `End Site LeftToe_End`).
                    if it.peek().is_some_and(|t| t.text != "{") && it.clone().nth(1).is_some_and(|t| t.text == "{") {
                        it.next();
                    }
                    let (b, bline) = next(&mut it, "`{`")?;
                    if b != "{" {
                        return Err(syntax(bline, "`{`", &format!("`{b}`")));
                    }
                    end_site_offset = Vector3::zeros();
                    stack.push(None);
                }
                "}" => {
                    stack.pop();
                    if current.is_none() {
                        if let Some(Some(p)) = stack.last() {
                            joints[*p].end_sites.push(end_site_offset);
                        }
                    }
                }
                _ => return Err(syntax(line, "`OFFSET`, `CHANNELS`, `JOINT`, `End Site` or `}`", &format!("`{t}`"))),
            }
        }
        if let Some(t) = it.next() {
            return Err(syntax(t.line, "`MOTION` after the root joint's closing `}`", &format!("`{}`", t.text)));
        }
        let Some(ml) = motion_line else {
            return Err(syntax(last_line, "`MOTION` section", "end of file"));
        };
        if num_channels == 0 {
            return Err(syntax(ml + 1, "at least one CHANNELS entry in the HIERARCHY", "none"));
        }
        // --- MOTION header ---
        let mut li = ml + 1;
        // the MOTION line might carry more tokens; standard files do not.
        let header_value = |key: &str, li: &mut usize| -> Result<(String, usize), DemoError> {
            while *li < lines.len() && lines[*li].trim().is_empty() {
                *li += 1;
            }
            if *li >= lines.len() {
                return Err(syntax(last_line, &format!("`{key}: <value>`"), "end of file"));
            }
            let l = lines[*li].trim();
            let lno = *li + 1;
            *li += 1;
            let lower = l.to_ascii_lowercase();
            let key_l = key.to_ascii_lowercase();
            // tolerate `Frame Time:` / `Frame Time :` / `Frames:` / `Frames :`
            let compact: String = lower.split_whitespace().collect::<Vec<_>>().join(" ");
            let rest =
                compact.strip_prefix(&format!("{key_l}:")).or_else(|| compact.strip_prefix(&format!("{key_l} :")));
            match rest {
                Some(r) => Ok((r.trim().to_string(), lno)),
                None => Err(syntax(lno, &format!("`{key}: <value>`"), &format!("`{l}`"))),
            }
        };
        let (fv, fline) = header_value("Frames", &mut li)?;
        let declared: usize = fv.parse().map_err(|_| DemoError::NotANumber {
            file: file.to_path_buf(),
            line: fline,
            what: "`Frames:` (a whole number of frames)".into(),
            found: fv.clone(),
        })?;
        let (tv, tline) = header_value("Frame Time", &mut li)?;
        let frame_time_s: f64 = match tv.parse::<f64>() {
            Ok(v) if (MIN_FRAME_TIME_S..=MAX_FRAME_TIME_S).contains(&v) => v,
            Ok(_) => {
                return Err(DemoError::OutOfRange {
                    file: file.to_path_buf(),
                    line: tline,
                    what: "`Frame Time:` (seconds per frame)".into(),
                    expected: format!("{MIN_FRAME_TIME_S}..={MAX_FRAME_TIME_S} s (10000 to 1 frames per second)"),
                    found: tv,
                })
            }
            Err(_) => {
                return Err(DemoError::NotANumber {
                    file: file.to_path_buf(),
                    line: tline,
                    what: "`Frame Time:` (seconds per frame)".into(),
                    found: tv,
                })
            }
        };
        if declared < 2 {
            return Err(DemoError::TooFewFrames { file: file.to_path_buf(), found: declared });
        }
        // --- frames ---
        let chan_name = |c: usize| -> String {
            joints
                .iter()
                .find(|j| c >= j.first_channel && c < j.first_channel + j.channels.len())
                .map(|j| format!("{}.{}", j.name, j.channels[c - j.first_channel].name()))
                .unwrap_or_else(|| format!("#{c}"))
        };
        let mut motion: Vec<f64> = Vec::with_capacity(num_channels * declared.min(lines.len().saturating_sub(li)));
        let mut frames = 0usize;
        for (i, l) in lines.iter().enumerate().skip(li) {
            let l = l.trim();
            if l.is_empty() {
                continue;
            }
            if frames == declared + usize::from(lenient) {
                return Err(DemoError::TooManyFrames { file: file.to_path_buf(), line: i + 1, expected: declared });
            }
            if frames == declared {
                warnings.push(format!(
                    "{}:{}: `Frames:` says {declared} frames, the MOTION section has one more; all {} are used",
                    file.display(),
                    i + 1,
                    declared + 1
                ));
            }
            let n = l.split_whitespace().count();
            if n != num_channels {
                return Err(DemoError::ChannelCount {
                    file: file.to_path_buf(),
                    line: i + 1,
                    frame: frames,
                    expected: num_channels,
                    found: n,
                });
            }
            for (c, s) in l.split_whitespace().enumerate() {
                match s.parse::<f64>() {
                    Ok(v) if v.is_finite() => motion.push(v),
                    Ok(_) => {
                        return Err(DemoError::NonFinite {
                            file: file.to_path_buf(),
                            line: i + 1,
                            what: format!("frame {frames}, channel {}", chan_name(c)),
                            found: s.to_string(),
                        })
                    }
                    Err(_) => {
                        return Err(DemoError::NotANumber {
                            file: file.to_path_buf(),
                            line: i + 1,
                            what: format!("frame {frames}, channel {}", chan_name(c)),
                            found: s.to_string(),
                        })
                    }
                }
            }
            frames += 1;
        }
        if lenient && frames + 1 == declared {
            warnings.push(format!(
                "{}:{last_line}: `Frames:` says {declared} frames, the MOTION section has {frames}; the {frames} present are used",
                file.display()
            ));
        } else if frames < declared {
            return Err(DemoError::Truncated {
                file: file.to_path_buf(),
                line: last_line,
                expected: declared,
                found: frames,
            });
        }
        Ok((Bvh { joints, frame_time_s, num_channels, motion }, warnings))
    }

    /// Write this skeleton and motion as BVH text (numbers in shortest round-trip form, so
    /// `parse(write(b)) == b`).
    pub fn to_bvh_string(&self) -> String {
        let mut s = String::from("HIERARCHY\n");
        // children lists
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); self.joints.len()];
        for (i, j) in self.joints.iter().enumerate() {
            if let Some(p) = j.parent {
                children[p].push(i);
            }
        }
        fn write_joint(b: &Bvh, children: &[Vec<usize>], j: usize, depth: usize, s: &mut String) {
            let ind = "\t".repeat(depth);
            let joint = &b.joints[j];
            let kw = if joint.parent.is_none() { "ROOT" } else { "JOINT" };
            let _ = writeln!(s, "{ind}{kw} {}", joint.name);
            let _ = writeln!(s, "{ind}{{");
            let o = joint.offset;
            let _ = writeln!(s, "{ind}\tOFFSET {} {} {}", o.x, o.y, o.z);
            let names: Vec<&str> = joint.channels.iter().map(|c| c.name()).collect();
            let _ = writeln!(s, "{ind}\tCHANNELS {} {}", names.len(), names.join(" "));
            for &c in &children[j] {
                write_joint(b, children, c, depth + 1, s);
            }
            for e in &joint.end_sites {
                let _ = writeln!(s, "{ind}\tEnd Site\n{ind}\t{{\n{ind}\t\tOFFSET {} {} {}\n{ind}\t}}", e.x, e.y, e.z);
            }
            let _ = writeln!(s, "{ind}}}");
        }
        if !self.joints.is_empty() {
            write_joint(self, &children, 0, 0, &mut s);
        }
        let _ = writeln!(s, "MOTION\nFrames: {}\nFrame Time: {}", self.frames(), self.frame_time_s);
        for f in 0..self.frames() {
            let line: Vec<String> = self.frame(f).iter().map(|v| format!("{v}")).collect();
            let _ = writeln!(s, "{}", line.join(" "));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TINY: &str = "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n JOINT Knee\n {\n  OFFSET 0 -10 0\n  CHANNELS 3 Xrotation Yrotation Zrotation\n  End Site\n  {\n   OFFSET 0 -10 0\n  }\n }\n}\nMOTION\nFrames: 2\nFrame Time: 0.5\n1 2 3 0 0 0 10 0 0\n1 2 3 0 90 0 20 0 0\n";

    #[test]
    fn parses_tiny_and_round_trips() {
        let b = Bvh::parse(TINY, Path::new("t.bvh")).unwrap();
        assert_eq!(b.joints.len(), 2);
        assert_eq!(b.num_channels, 9);
        assert_eq!(b.frames(), 2);
        assert_eq!(b.joints[1].first_channel, 6);
        assert_eq!(b.joints[1].end_sites.len(), 1);
        assert_eq!(b.local_translation(0, 0), Vector3::new(1.0, 2.0, 3.0));
        let (_, p) = b.global(1, 1);
        // root yawed 90° about Y: (0,-10,0) stays (0,-10,0)
        assert!((p - Vector3::new(1.0, -8.0, 3.0)).norm() < 1e-12);
        let b2 = Bvh::parse(&b.to_bvh_string(), Path::new("t2.bvh")).unwrap();
        assert_eq!(b, b2);
    }

    #[test]
    fn glued_braces_and_namespace() {
        let t = TINY.replace("\n {\n", "{\n").replace("Knee", "mixamorig:Knee");
        let b = Bvh::parse(&t, Path::new("t.bvh")).unwrap();
        assert_eq!(b.find("knee"), Some(1));
    }
}
