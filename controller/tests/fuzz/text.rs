//! BVH and CSV demonstrations: generated files round-trip; targeted mutations with a known
//! verdict (a ragged frame or row, a non-numeric or non-finite value, a wrong `Frames:` or
//! `CHANNELS` count, a repeated joint name, axis or column, an out-of-range frame time, time going
//! backwards) must be refused with the file and line; generic mutations must not panic, their
//! errors must name the file, and what is accepted must round-trip.

use std::path::Path;

use nalgebra::Vector3;
use proptest::prelude::*;
use synergait::demo::bvh::{Bvh, BvhJoint, Channel};
use synergait::demo::csv::{parse_csv, CsvLog};
use synergait::demo::rotation::Axis;
use synergait::demo::{load_bvh_str, load_csv_str, LoadOptions};

use super::mutate::{apply, mutations};
use super::{draw, ensure, runner, Tally};

const BVH_FILE: &str = "fuzz.bvh";
const CSV_FILE: &str = "fuzz.csv";

fn channels(root: bool) -> impl Strategy<Value = Vec<Channel>> {
    (Just(()).prop_perturb(|_, mut rng| {
        let mut all = [
            Channel::Position(Axis::X),
            Channel::Position(Axis::Y),
            Channel::Position(Axis::Z),
            Channel::Rotation(Axis::X),
            Channel::Rotation(Axis::Y),
            Channel::Rotation(Axis::Z),
        ];
        for i in (1..6).rev() {
            let j = (rng.next_u32() as usize) % (i + 1);
            all.swap(i, j);
        }
        all
    }),)
        .prop_flat_map(move |(all,)| (Just(all), if root { 1usize..=6 } else { 0usize..=6 }))
        .prop_map(|(all, n)| all[..n].to_vec())
}

/// A random skeleton (1–6 joints in depth-first order, 0–6 channels each) with 2–8 frames.
pub fn skeleton() -> impl Strategy<Value = Bvh> {
    (1usize..=6, 2usize..=8)
        .prop_flat_map(|(nj, nf)| {
            let chans: Vec<BoxedStrategy<Vec<Channel>>> = (0..nj).map(|i| channels(i == 0).boxed()).collect();
            (
                proptest::collection::vec(any::<usize>(), nj),
                chans,
                proptest::collection::vec(proptest::array::uniform3(-50.0f64..50.0), nj),
                proptest::collection::vec(any::<bool>(), nj),
                Just(nf),
                0.001f64..0.1,
            )
        })
        .prop_flat_map(|(pick, chans, offsets, ends, nf, dt)| {
            // Joint i's parent is on the path from the root to joint i − 1 (depth-first order).
            let nj = chans.len();
            let mut parents: Vec<Option<usize>> = vec![None];
            for i in 1..nj {
                let mut path = vec![i - 1];
                while let Some(p) = parents[*path.last().unwrap()] {
                    path.push(p);
                }
                parents.push(Some(path[pick[i] % path.len()]));
            }
            let mut joints = Vec::new();
            let mut first = 0;
            for i in 0..nj {
                let leaf = !parents.contains(&Some(i));
                joints.push(BvhJoint {
                    name: format!("Joint{i}_{}", pick[i] % 1000),
                    parent: parents[i],
                    offset: Vector3::from(offsets[i]),
                    channels: chans[i].clone(),
                    first_channel: first,
                    end_sites: if leaf || ends[i] { vec![Vector3::new(0.0, 1.5, -0.25)] } else { vec![] },
                });
                first += chans[i].len();
            }
            let nc = first;
            (Just(joints), Just(dt), proptest::collection::vec(-720.0f64..720.0, nc * nf), Just(nc))
        })
        .prop_map(|(joints, dt, motion, nc)| Bvh { joints, frame_time_s: dt, num_channels: nc, motion })
}

/// An edit of a written BVH whose verdict is known.
#[derive(Debug, Clone)]
enum BvhEdit {
    /// A frame line gets one value more.
    ExtraValue(usize),
    /// A frame line loses one value.
    MissingValue(usize),
    /// A value becomes a token that is not a number.
    NotANumber(usize, usize, &'static str),
    /// A value becomes non-finite.
    NonFinite(usize, usize, &'static str),
    /// `Frames:` is off by this much (never 0).
    FramesOff(i64),
    /// A CHANNELS count is one more or one less than the names after it.
    ChannelCountOff(usize, bool),
    /// A joint takes another joint's name.
    DuplicateJoint(usize, usize),
    /// A CHANNELS list names one channel twice.
    RepeatedChannel(usize),
    /// `Frame Time:` out of range.
    FrameTime(&'static str),
    /// A joint's CHANNELS (true) or OFFSET line is repeated.
    RepeatedLine(usize, bool),
}

fn bvh_edit() -> impl Strategy<Value = BvhEdit> {
    let bad_num = proptest::sample::select(&["x", "1..2", "0x10", "--1", "1,5", "one", "1e", "NaNa"][..]);
    let non_finite = proptest::sample::select(&["nan", "inf", "-inf", "1e309", "-1e999", "NaN", "infinity"][..]);
    prop_oneof![
        any::<usize>().prop_map(BvhEdit::ExtraValue),
        any::<usize>().prop_map(BvhEdit::MissingValue),
        (any::<usize>(), any::<usize>(), bad_num).prop_map(|(f, c, t)| BvhEdit::NotANumber(f, c, t)),
        (any::<usize>(), any::<usize>(), non_finite).prop_map(|(f, c, t)| BvhEdit::NonFinite(f, c, t)),
        prop_oneof![-1000i64..=-1, 1i64..=1000].prop_map(BvhEdit::FramesOff),
        (any::<usize>(), any::<bool>()).prop_map(|(j, up)| BvhEdit::ChannelCountOff(j, up)),
        (any::<usize>(), any::<usize>()).prop_map(|(a, b)| BvhEdit::DuplicateJoint(a, b)),
        any::<usize>().prop_map(BvhEdit::RepeatedChannel),
        proptest::sample::select(&["0", "-0.01", "1e300", "nan", "inf", "0.00001", "2", "1e-300", "x"][..])
            .prop_map(BvhEdit::FrameTime),
        (any::<usize>(), any::<bool>()).prop_map(|(j, c)| BvhEdit::RepeatedLine(j, c)),
    ]
}

/// Apply `e` to the text of `b`; returns the text and the 1-based line the error must name
/// (`None`: the error only has to name the file), or `None` when `e` does not apply to `b`.
fn apply_bvh_edit(b: &Bvh, e: &BvhEdit) -> Option<(String, Option<usize>)> {
    let text = b.to_bvh_string();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let nf = b.frames();
    let first_frame = lines.len() - nf;
    let frames_line = first_frame - 2;
    let chan_lines: Vec<usize> = (0..lines.len()).filter(|&i| lines[i].trim_start().starts_with("CHANNELS")).collect();
    let joint_lines: Vec<usize> = (0..lines.len())
        .filter(|&i| {
            let t = lines[i].trim_start();
            t.starts_with("ROOT ") || t.starts_with("JOINT ")
        })
        .collect();
    let set_value = |lines: &mut Vec<String>, f: usize, c: usize, tok: &str| -> usize {
        let k = first_frame + f % nf;
        let mut v: Vec<String> = lines[k].split(' ').map(str::to_string).collect();
        let n = v.len();
        v[c % n] = tok.to_string();
        lines[k] = v.join(" ");
        k + 1
    };
    let line = match e {
        BvhEdit::ExtraValue(f) => {
            let k = first_frame + f % nf;
            lines[k].push_str(" 1.5");
            Some(k + 1)
        }
        BvhEdit::MissingValue(f) => {
            let k = first_frame + f % nf;
            let mut v: Vec<&str> = lines[k].split(' ').collect();
            v.pop();
            let empty = v.is_empty();
            lines[k] = v.join(" ");
            // A frame of one value becomes a blank line: then the MOTION section is one short.
            (!empty).then_some(k + 1)
        }
        BvhEdit::NotANumber(f, c, t) | BvhEdit::NonFinite(f, c, t) => Some(set_value(&mut lines, *f, *c, t)),
        BvhEdit::FramesOff(d) => {
            let n = nf as i64 + d;
            if n < 0 {
                return None;
            }
            lines[frames_line] = format!("Frames: {n}");
            None
        }
        BvhEdit::ChannelCountOff(j, up) => {
            let k = chan_lines[j % chan_lines.len()];
            let ind: String = lines[k].chars().take_while(|c| c.is_whitespace()).collect();
            let names: Vec<String> = lines[k].split_whitespace().skip(2).map(str::to_string).collect();
            let n = names.len();
            if !up && n == 0 {
                return None;
            }
            let m = if *up { n + 1 } else { n - 1 };
            lines[k] = format!("{ind}CHANNELS {m} {}", names.join(" "));
            None
        }
        BvhEdit::DuplicateJoint(a, c) => {
            if joint_lines.len() < 2 {
                return None;
            }
            let (a, c) = (a % joint_lines.len(), c % joint_lines.len());
            if a == c {
                return None;
            }
            let name = b.joints[c].name.clone();
            let k = joint_lines[a];
            let kw = lines[k].split_whitespace().next().unwrap_or("JOINT").to_string();
            let ind: String = lines[k].chars().take_while(|c| c.is_whitespace()).collect();
            lines[k] = format!("{ind}{kw} {name}");
            Some(k.max(joint_lines[c]) + 1)
        }
        BvhEdit::RepeatedChannel(j) => {
            let k = chan_lines[j % chan_lines.len()];
            let v: Vec<&str> = lines[k].split_whitespace().collect();
            if v.len() < 4 {
                return None;
            }
            let ind: String = lines[k].chars().take_while(|c| c.is_whitespace()).collect();
            let mut names: Vec<&str> = v[2..].to_vec();
            let last = names.len() - 1;
            names[last] = names[0];
            lines[k] = format!("{ind}CHANNELS {} {}", names.len(), names.join(" "));
            Some(k + 1)
        }
        BvhEdit::FrameTime(t) => {
            lines[frames_line + 1] = format!("Frame Time: {t}");
            Some(frames_line + 2)
        }
        BvhEdit::RepeatedLine(j, channels) => {
            // The joint's OFFSET line is the one before its CHANNELS line.
            let k = chan_lines[j % chan_lines.len()] - usize::from(!channels);
            let l = lines[k].clone();
            lines.insert(k + 1, l);
            Some(k + 2)
        }
    };
    Some((lines.join("\n") + "\n", line))
}

fn names_place(msg: &str, file: &str, line: Option<usize>) -> Result<(), String> {
    let prefix = match line {
        Some(l) => format!("{file}:{l}:"),
        None => format!("{file}:"),
    };
    ensure(msg.starts_with(&prefix), || format!("error does not start with `{prefix}`: {msg}"))
}

/// The BVH family: `n` generated skeletons, each written, edited once and mutated once.
pub fn bvh(n: usize) -> Tally {
    let mut t = Tally::new("BVH");
    let mut r = runner(0xB7B);
    let file = Path::new(BVH_FILE);
    let muts = mutations(
        &[
            "HIERARCHY",
            "ROOT",
            "JOINT",
            "End Site",
            "OFFSET",
            "CHANNELS 3",
            "CHANNELS 7",
            "MOTION",
            "Frames:",
            "Frame Time:",
            "Xrotation",
            "Yposition",
        ],
        &[" ", "\n", ""],
    );
    let opts = LoadOptions::default();
    for _ in 0..n {
        let b = draw(&mut r, &skeleton());
        let text = b.to_bvh_string();
        t.case(
            || text.clone(),
            || match Bvh::parse(&text, file) {
                Ok(p) => ensure(p == b, || "written skeleton read back differently".into()),
                Err(e) => Err(format!("a valid file refused: {e}")),
            },
        );
        let e = draw(&mut r, &bvh_edit());
        if let Some((bad, line)) = apply_bvh_edit(&b, &e) {
            t.case(
                || format!("{e:?}\n{bad}"),
                || match (&e, Bvh::parse(&bad, file)) {
                    // A `Frames:` header one off is tolerated (with a warning) by some readers; if
                    // accepted, every frame line present must be read, none invented.
                    (BvhEdit::FramesOff(-1 | 1), Ok(p)) => {
                        ensure(p.frames() == b.frames() && p.motion == b.motion, || "frames lost or invented".into())
                    }
                    (BvhEdit::FrameTime(_), Ok(p)) => Err(format!("frame time accepted as {}", p.frame_time_s)),
                    (_, Ok(_)) => Err(format!("{e:?} accepted")),
                    (_, Err(err)) => names_place(&err.to_string(), BVH_FILE, line),
                },
            );
        }
        let m = draw(&mut r, &muts);
        let bad = apply(&text, &m);
        t.case(
            || bad.clone(),
            || {
                match Bvh::parse(&bad, file) {
                    Ok(p) => {
                        let again =
                            Bvh::parse(&p.to_bvh_string(), file).map_err(|e| format!("rewritten file refused: {e}"))?;
                        ensure(again == p, || "accepted file does not round-trip".into())?;
                        ensure(p.motion.len() == p.num_channels * p.frames(), || {
                            "motion not a whole number of frames".into()
                        })?;
                    }
                    Err(e) => names_place(&e.to_string(), BVH_FILE, None)?,
                }
                if let Err(e) = load_bvh_str(&bad, file, &opts) {
                    names_place(&e.to_string(), BVH_FILE, None)?;
                }
                Ok(())
            },
        );
    }
    t
}

/// A random CSV log: 1–6 joint columns, 2–12 rows, strictly increasing times.
pub fn csv_log() -> impl Strategy<Value = CsvLog> {
    (1usize..=6, 2usize..=12)
        .prop_flat_map(|(nc, nr)| {
            (
                proptest::collection::vec("[a-z][a-z0-9_.]{0,8}", nc),
                -10.0f64..10.0,
                proptest::collection::vec(1e-4f64..0.5, nr),
                proptest::collection::vec(proptest::collection::vec(-10.0f64..10.0, nc), nr),
            )
        })
        .prop_filter("distinct, non-time names", |(names, ..)| {
            names.iter().enumerate().all(|(i, n)| !names[..i].contains(n) && n != "t" && n != "time")
        })
        .prop_map(|(columns, t0, steps, values)| {
            let mut t = t0;
            let times = steps
                .iter()
                .map(|d| {
                    t += d;
                    t
                })
                .collect();
            CsvLog { columns, times, values }
        })
}

/// Write `log` as CSV; `style` picks the spellings a reader must accept (time column name and
/// place, spaces, comments, blank lines, a byte-order mark, CRLF).
fn write_csv(log: &CsvLog, style: u8) -> String {
    let tname = if style & 1 == 0 { "time" } else { "T" };
    let sp = if style & 2 == 0 { "" } else { " " };
    let eol = if style & 4 == 0 { "\n" } else { "\r\n" };
    let time_last = style & 8 != 0;
    let mut s = String::new();
    if style & 16 != 0 {
        s.push('\u{feff}');
    }
    if style & 32 != 0 {
        s.push_str(&format!("# a comment{eol}{eol}"));
    }
    let row = |t: String, v: Vec<String>| -> String {
        let mut f = v;
        if time_last {
            f.push(t);
        } else {
            f.insert(0, t);
        }
        f.join(&format!("{sp},{sp}"))
    };
    s.push_str(&row(tname.into(), log.columns.clone()));
    s.push_str(eol);
    for (k, t) in log.times.iter().enumerate() {
        s.push_str(&row(format!("{t}"), log.values[k].iter().map(|v| format!("{v}")).collect()));
        s.push_str(eol);
    }
    s
}

#[derive(Debug, Clone)]
enum CsvEdit {
    ExtraField(usize),
    MissingField(usize),
    NotANumber(usize, usize, &'static str),
    NonFinite(usize, usize, &'static str),
    DuplicateColumn(usize),
    TimeBackwards(usize),
    NoTimeColumn,
}

fn csv_edit() -> impl Strategy<Value = CsvEdit> {
    let bad = proptest::sample::select(&["x", "", "1..2", "0x10", "--1", "1 5", "one", "1e", "\"1\""][..]);
    let nf = proptest::sample::select(&["nan", "inf", "-inf", "1e309", "NaN", "infinity"][..]);
    prop_oneof![
        any::<usize>().prop_map(CsvEdit::ExtraField),
        any::<usize>().prop_map(CsvEdit::MissingField),
        (any::<usize>(), any::<usize>(), bad).prop_map(|(r, c, t)| CsvEdit::NotANumber(r, c, t)),
        (any::<usize>(), any::<usize>(), nf).prop_map(|(r, c, t)| CsvEdit::NonFinite(r, c, t)),
        any::<usize>().prop_map(CsvEdit::DuplicateColumn),
        any::<usize>().prop_map(CsvEdit::TimeBackwards),
        Just(CsvEdit::NoTimeColumn),
    ]
}

/// Apply `e` to a plainly written `log` (time first, no comments); the line the error must name.
fn apply_csv_edit(log: &CsvLog, e: &CsvEdit) -> (String, usize) {
    let text = write_csv(log, 0);
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let nr = log.times.len();
    let line = match e {
        CsvEdit::ExtraField(r) => {
            let k = 1 + r % nr;
            lines[k].push_str(",0.5");
            k
        }
        CsvEdit::MissingField(r) => {
            let k = 1 + r % nr;
            let mut v: Vec<&str> = lines[k].split(',').collect();
            v.pop();
            lines[k] = v.join(",");
            k
        }
        CsvEdit::NotANumber(r, c, t) | CsvEdit::NonFinite(r, c, t) => {
            let k = 1 + r % nr;
            let mut v: Vec<String> = lines[k].split(',').map(str::to_string).collect();
            let n = v.len();
            v[c % n] = t.to_string();
            lines[k] = v.join(",");
            k
        }
        CsvEdit::DuplicateColumn(c) => {
            let mut v: Vec<String> = lines[0].split(',').map(str::to_string).collect();
            let n = v.len();
            v.push(v[1 + c % (n - 1)].clone());
            lines[0] = v.join(",");
            for l in lines.iter_mut().skip(1) {
                l.push_str(",0");
            }
            0
        }
        CsvEdit::TimeBackwards(r) => {
            let k = 2 + r % (nr - 1);
            let prev = log.times[k - 2];
            let mut v: Vec<String> = lines[k].split(',').map(str::to_string).collect();
            v[0] = format!("{}", prev - (r % 3) as f64 * 0.01);
            lines[k] = v.join(",");
            k
        }
        CsvEdit::NoTimeColumn => {
            lines[0] = lines[0].replacen("time", "tim", 1);
            0
        }
    };
    (lines.join("\n") + "\n", line + 1)
}

/// The CSV family: `n` generated logs, each written in a random style, edited once, mutated once.
pub fn csv(n: usize) -> Tally {
    let mut t = Tally::new("CSV demonstration");
    let mut r = runner(0xC5F);
    let file = Path::new(CSV_FILE);
    let muts = mutations(&["time", "t", "# x", "nan", "1e300"], &[",", "", " ", "\n"]);
    let opts = LoadOptions::default();
    for _ in 0..n {
        let log = draw(&mut r, &csv_log());
        let style = draw(&mut r, &any::<u8>());
        let text = write_csv(&log, style);
        t.case(
            || text.clone(),
            || match parse_csv(&text, file, None) {
                Ok(p) => ensure(p == log, || format!("read back differently: {p:?}")),
                Err(e) => Err(format!("a valid file refused: {e}")),
            },
        );
        let e = draw(&mut r, &csv_edit());
        let (bad, line) = apply_csv_edit(&log, &e);
        t.case(
            || format!("{e:?}\n{bad}"),
            || match parse_csv(&bad, file, None) {
                Ok(_) => Err(format!("{e:?} accepted")),
                Err(err) => names_place(&err.to_string(), CSV_FILE, Some(line)),
            },
        );
        let m = draw(&mut r, &muts);
        let bad = apply(&text, &m);
        t.case(
            || bad.clone(),
            || {
                match parse_csv(&bad, file, None) {
                    Ok(p) => {
                        ensure(p.values.iter().all(|v| v.len() == p.columns.len()), || "ragged rows accepted".into())?;
                        ensure(p.values.iter().flatten().all(|v| v.is_finite()), || {
                            "non-finite value accepted".into()
                        })?;
                        ensure(p.times.windows(2).all(|w| w[1] > w[0]), || "time not increasing".into())?;
                        let again =
                            parse_csv(&write_csv(&p, 0), file, None).map_err(|e| format!("rewritten refused: {e}"))?;
                        ensure(again == p, || "accepted file does not round-trip".into())?;
                    }
                    Err(e) => names_place(&e.to_string(), CSV_FILE, None)?,
                }
                if let Err(e) = load_csv_str(&bad, file, &opts) {
                    names_place(&e.to_string(), CSV_FILE, None)?;
                }
                Ok(())
            },
        );
    }
    t
}
