//! TOML configs (control, CPG, walking pattern, robot bus, robot map, scene) and model files.
//!
//! Structure-aware: each shipped file is read as a TOML tree and one value is changed — to a
//! wrong type, a non-finite or huge number, a numeric vector of the wrong length, or an unknown
//! key is added. Each such file must be refused with an error naming the file and the key. Plus
//! byte/token mutations of the text (no panic; the error names the file) and, for models, a
//! round trip through `save` of whatever is accepted.

use std::path::{Path, PathBuf};

use proptest::prelude::*;
use toml::Value;

use super::mutate::{apply, mutations};
use super::{draw, ensure, runner, Tally};

/// One step into a TOML tree.
#[derive(Debug, Clone, PartialEq)]
pub enum Step {
    /// A table key.
    Key(String),
    /// An array index.
    Idx(usize),
}

/// Every node of `v` (tables, arrays and scalars) with its path.
pub fn nodes(v: &Value, path: &mut Vec<Step>, out: &mut Vec<Vec<Step>>) {
    out.push(path.clone());
    match v {
        Value::Table(t) => {
            for (k, x) in t {
                path.push(Step::Key(k.clone()));
                nodes(x, path, out);
                path.pop();
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                path.push(Step::Idx(i));
                nodes(x, path, out);
                path.pop();
            }
        }
        _ => {}
    }
}

fn at<'a>(v: &'a mut Value, path: &[Step]) -> &'a mut Value {
    path.iter().fold(v, |v, s| match (s, v) {
        (Step::Key(k), Value::Table(t)) => t.get_mut(k).expect("path from nodes()"),
        (Step::Idx(i), Value::Array(a)) => &mut a[*i],
        _ => unreachable!("path from nodes()"),
    })
}

/// The last key on `path` (what an error about the node must name).
pub fn last_key(path: &[Step]) -> Option<&str> {
    path.iter().rev().find_map(|s| match s {
        Step::Key(k) => Some(k.as_str()),
        Step::Idx(_) => None,
    })
}

/// A change of one node whose verdict is known: the file must be refused.
#[derive(Debug, Clone)]
pub enum Edit {
    /// A scalar of another type.
    WrongType,
    /// A float that is NaN or ±∞.
    NonFinite(f64),
    /// A number of absurd magnitude.
    Huge(f64),
    /// A numeric vector (2–4 numbers) one longer or shorter.
    VectorLength(bool),
    /// An unknown key in a table.
    UnknownKey,
}

/// Key added by [`Edit::UnknownKey`].
pub const UNKNOWN: &str = "fuzz_unknown_key";

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        Just(Edit::WrongType),
        proptest::sample::select(&[f64::NAN, f64::INFINITY, f64::NEG_INFINITY][..]).prop_map(Edit::NonFinite),
        proptest::sample::select(&[1e300, -1e300, 1e12, -1e12][..]).prop_map(Edit::Huge),
        any::<bool>().prop_map(Edit::VectorLength),
        Just(Edit::UnknownKey),
    ]
}

fn is_vector(v: &Value) -> bool {
    matches!(v, Value::Array(a) if (2..=4).contains(&a.len()) && a.iter().all(|x| matches!(x, Value::Float(_) | Value::Integer(_))))
}

/// Apply `e` at node `path` of `root`; false if it does not apply to that node.
pub fn apply_edit(root: &mut Value, path: &[Step], e: &Edit) -> bool {
    let v = at(root, path);
    match (e, &*v) {
        (Edit::WrongType, Value::String(_)) => *v = Value::Integer(7),
        (Edit::WrongType, Value::Integer(_) | Value::Float(_)) => *v = Value::String("seven".into()),
        (Edit::WrongType, Value::Boolean(_)) => *v = Value::String("yes".into()),
        (Edit::WrongType, Value::Table(_)) if !path.is_empty() => *v = Value::Integer(1),
        (Edit::NonFinite(x), Value::Float(_)) => *v = Value::Float(*x),
        (Edit::Huge(x), Value::Float(_)) => *v = Value::Float(*x),
        (Edit::Huge(x), Value::Integer(_)) => *v = Value::Integer(if *x > 0.0 { i64::MAX } else { i64::MIN }),
        (Edit::VectorLength(longer), _) if is_vector(v) => {
            let Value::Array(a) = v else { return false };
            if *longer {
                let last = a[a.len() - 1].clone();
                a.push(last);
            } else {
                a.pop();
            }
        }
        (Edit::UnknownKey, Value::Table(t)) => {
            let mut t = t.clone();
            t.insert(UNKNOWN.into(), Value::Integer(1));
            *v = Value::Table(t);
        }
        _ => return false,
    }
    true
}

/// How a family reads a file: `Ok(Some(rewritten))` for a round trip where the format has one.
pub type Reader = Box<dyn Fn(&str) -> Result<Option<String>, String> + Sync>;

/// A TOML family: its shipped seeds and how it reads one.
pub struct Family {
    /// Table row.
    pub name: &'static str,
    /// Seed file texts.
    pub seeds: Vec<String>,
    /// The file name errors must name.
    pub file: String,
    /// Reads a text.
    pub read: Reader,
    /// Keys (of a table or value) whose edits are free by design, with why.
    pub free: &'static [(&'static str, &'static str)],
}

/// Run `n` cases of family `f`: each case one structural edit and one text mutation.
pub fn run(f: &Family, n: usize, seed: u64) -> Tally {
    let mut t = Tally::new(f.name);
    let mut r = runner(seed);
    let trees: Vec<Value> =
        f.seeds.iter().map(|s| toml::from_str::<Value>(s).expect("shipped config is valid TOML")).collect();
    let node_lists: Vec<Vec<Vec<Step>>> = trees
        .iter()
        .map(|v| {
            let mut out = Vec::new();
            nodes(v, &mut Vec::new(), &mut out);
            out
        })
        .collect();
    for s in &f.seeds {
        t.case(|| s.clone(), || (f.read)(s).map(|_| ()).map_err(|e| format!("shipped file refused: {e}")));
    }
    let muts = mutations(&["[", "]]", "=", "true", "\"x\"", "[]", "{}", "1e400", "nan", "inf", "-1"], &["", " ", "\n"]);
    for _ in 0..n {
        let k = draw(&mut r, &(0..f.seeds.len()));
        let e = draw(&mut r, &edit());
        let pick = draw(&mut r, &any::<usize>());
        let list = &node_lists[k];
        // Try nodes from `pick` on until the edit applies to one.
        let mut tree = trees[k].clone();
        let mut chosen = None;
        for d in 0..list.len() {
            let path = &list[(pick + d) % list.len()];
            if apply_edit(&mut tree, path, &e) {
                chosen = Some(path.clone());
                break;
            }
        }
        if let Some(path) = chosen {
            let key = match e {
                Edit::UnknownKey => UNKNOWN.to_string(),
                _ => last_key(&path).unwrap_or("").to_string(),
            };
            let node = last_key(&path).unwrap_or("");
            if !f.free.iter().any(|(k, _)| *k == node) {
                let text = toml::to_string(&tree).expect("edited tree serialises");
                t.case(
                    || format!("{e:?} at {path:?}\n{text}"),
                    || match (f.read)(&text) {
                        Ok(_) => Err(format!("{e:?} at `{}` accepted", path_str(&path))),
                        Err(msg) => {
                            ensure(msg.contains(&f.file), || format!("error does not name the file: {msg}"))?;
                            ensure(msg.contains(&key), || format!("error does not name `{key}`: {msg}"))
                        }
                    },
                );
            }
        }
        let m = draw(&mut r, &muts);
        let bad = apply(&f.seeds[k], &m);
        t.case(
            || bad.clone(),
            || match (f.read)(&bad) {
                Ok(Some(again)) => {
                    let back = (f.read)(&again).map_err(|e| format!("rewritten file refused: {e}"))?;
                    ensure(back.as_deref() == Some(again.as_str()), || "accepted file does not round-trip".into())
                }
                Ok(None) => Ok(()),
                Err(msg) => ensure(msg.contains(&f.file), || format!("error does not name the file: {msg}")),
            },
        );
    }
    t
}

fn path_str(p: &[Step]) -> String {
    let mut s = String::new();
    for x in p {
        match x {
            Step::Key(k) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(k);
            }
            Step::Idx(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

/// The workspace's `config/` folder.
pub fn config_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../config")
}

/// Text of `config/<rel>`.
pub fn seed(rel: &str) -> String {
    std::fs::read_to_string(config_dir().join(rel)).expect("shipped config readable")
}
