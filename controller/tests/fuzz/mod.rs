//! The fuzz harness shared by every parser family: deterministic generation (proptest strategies
//! drawn from a fixed seed), one oracle call per input under `catch_unwind`, and the tally that
//! becomes a row of the table (inputs tried, crashes, silent successes).
//!
//! A *crash* is a panic inside the parser. A *silent success* is an input the oracle knows to be
//! invalid (or whose data would be lost) that the parser accepted, a round trip that is not the
//! identity, or an error message that does not name the file (and line or field) it is about.

pub mod dynamixel;
pub mod mutate;
pub mod text;
pub mod toml_configs;

use std::panic::{catch_unwind, AssertUnwindSafe};

use proptest::strategy::{Strategy, ValueTree};
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

/// Examples kept per family for the failure message.
const KEEP: usize = 8;
/// Characters of an input shown in a failure message.
const SHOW: usize = 400;

/// One family's counts.
#[derive(Debug, Clone)]
pub struct Tally {
    /// Family name (a row of the table).
    pub family: &'static str,
    /// Inputs tried.
    pub tried: usize,
    /// Parser panics.
    pub crashes: usize,
    /// Invalid inputs accepted, broken round trips, errors that do not say where.
    pub silent: usize,
    /// The first few failures: oracle message and the input.
    pub examples: Vec<String>,
}

impl Tally {
    /// An empty tally for `family`.
    pub fn new(family: &'static str) -> Self {
        Self { family, tried: 0, crashes: 0, silent: 0, examples: Vec::new() }
    }

    /// Run one input: `oracle` returns `Err(why)` for a silent success; a panic is a crash.
    /// `input` describes the input for the failure message.
    pub fn case(&mut self, input: impl Fn() -> String, oracle: impl FnOnce() -> Result<(), String>) {
        self.tried += 1;
        match catch_unwind(AssertUnwindSafe(oracle)) {
            Ok(Ok(())) => {}
            Ok(Err(why)) => {
                self.silent += 1;
                self.keep(format!("silent success: {why}\n  input: {}", show(&input())));
            }
            Err(p) => {
                self.crashes += 1;
                let msg = p
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default();
                self.keep(format!("crash: {msg}\n  input: {}", show(&input())));
            }
        }
    }

    fn keep(&mut self, s: String) {
        // FUZZ_KEEP_ALL=1 keeps every failure (to list them all while fixing parsers).
        if self.examples.len() < KEEP || std::env::var_os("FUZZ_KEEP_ALL").is_some() {
            self.examples.push(s);
        }
    }
}

fn show(s: &str) -> String {
    let n = if std::env::var_os("FUZZ_KEEP_ALL").is_some() { usize::MAX } else { SHOW };
    let mut t: String = s.chars().take(n).collect();
    if t.len() < s.len() {
        t.push('…');
    }
    t.escape_debug().to_string()
}

/// A proptest runner with a fixed seed: the same inputs on every run.
pub fn runner(seed: u64) -> TestRunner {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    TestRunner::new_with_rng(Config::default(), TestRng::from_seed(RngAlgorithm::ChaCha, &key))
}

/// Draw one value of `s` from `r`.
pub fn draw<S: Strategy>(r: &mut TestRunner, s: &S) -> S::Value {
    s.new_tree(r).expect("strategy rejected every value").current()
}

/// The table of `rows` (Markdown).
pub fn table(rows: &[Tally]) -> String {
    let mut s = String::from("| family | inputs | crashes | silent successes |\n|---|---:|---:|---:|\n");
    let (mut t, mut c, mut q) = (0, 0, 0);
    for r in rows {
        s.push_str(&format!("| {} | {} | {} | {} |\n", r.family, r.tried, r.crashes, r.silent));
        t += r.tried;
        c += r.crashes;
        q += r.silent;
    }
    s.push_str(&format!("| **all** | **{t}** | **{c}** | **{q}** |\n"));
    s
}

/// `Err(why)` unless `cond`.
pub fn ensure(cond: bool, why: impl FnOnce() -> String) -> Result<(), String> {
    if cond {
        Ok(())
    } else {
        Err(why())
    }
}
