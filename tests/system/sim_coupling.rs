//! Multi-robot CPG coupling in `synergait sim`: the CPG config's `[coupling]` couples the
//! simulated robots' oscillators. Robots started from different (seeded) phases lock with
//! coupling and keep their phase offsets without it. Phases are measured two ways: the
//! generator's time phase of the coupled oscillator at the end, and the geometric angle of the
//! oscillator state `(y, ẏ/ω₀)` in the telemetry at the start and at the end.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use synergait::control::telemetry::Telemetry;
use synergait::control::SimPlant;
use synergait::control::{run, LoopOptions};
use synergait::scenario::build::load_control;
use synergait::scenario::sim::world as build_world;
use synergait_system_tests::root;

/// The shipped CPG config with its `[coupling]` topology and strength replaced, in `dir`.
fn cpg_with(dir: &Path, topology: &str, strength: f64) -> PathBuf {
    let text = std::fs::read_to_string(root().join("config/gaits/default-cpg.toml")).unwrap();
    assert!(text.contains("topology = \"leader\"") && text.contains("strength = 16.0"));
    let text = text
        .replace("topology = \"leader\"", &format!("topology = \"{topology}\""))
        .replace("strength = 16.0", &format!("strength = {strength:?}"));
    let p = dir.join(format!("cpg-{topology}-{strength}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

fn wrap(x: f64) -> f64 {
    (x + PI).rem_euclid(2.0 * PI) - PI
}

struct Phases {
    /// Per robot: geometric phase of oscillator `unit` relative to robot 0 at tick 0, rad.
    start: Vec<f64>,
    /// Per robot: generator time-phase difference to robot 0 at tick 0, rad.
    start_time_phase: Vec<f64>,
    /// The same at the last tick, rad.
    end: Vec<f64>,
    /// Per robot: generator time-phase difference to robot 0 at the end, rad.
    end_time_phase: Vec<f64>,
    /// Edges between robots in the generator's network.
    edges: usize,
}

/// Run `robots` robots for `seconds` with `cpg` (None: the shipped config) and `seed`; also a
/// one-tick run with the same seed for the time phases at the start.
fn run_robots(cpg: Option<PathBuf>, robots: usize, seed: u64, seconds: f64) -> Phases {
    let (start_time_phase, _) = run_once(cpg.clone(), robots, seed, 1);
    let (end_time_phase, mut p) = run_once(cpg, robots, seed, (seconds * 125.0).round() as u64);
    p.start_time_phase = start_time_phase;
    p.end_time_phase = end_time_phase;
    p
}

/// One run of `ticks` ticks: (time-phase differences to robot 0 at the end, the rest).
fn run_once(cpg: Option<PathBuf>, robots: usize, seed: u64, ticks: u64) -> (Vec<f64>, Phases) {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = load_control(Some(&root().join("config/control/default.toml"))).unwrap();
    if let Some(p) = cpg {
        cfg.cpg = Some(p);
    }
    let world = build_world(&cfg, Some(robots)).unwrap();
    let synergait::scenario::build::Built { model, generator: mut g, .. } =
        synergait::scenario::build::generator(&cfg, None, robots).unwrap();
    let styles: Vec<String> = model.styles.iter().map(|s| s.name.clone()).collect();
    let mut plant = SimPlant::new(world);
    let log = dir.path().join("t.csv");
    let mut tel = Telemetry::create(&log).unwrap();
    assert_eq!(cfg.rates.control_hz, 125.0);
    let opts = LoopOptions { ticks, paced: false, seed, stand_only: false, stop: &|| false, styles: &styles };
    let s = run(&mut plant, &cfg, &mut g, &opts, Some(&mut tel)).unwrap();
    drop(tel);
    assert_eq!(s.ticks, ticks, "{s}");
    assert_eq!(s.ended_by(), "duration", "{s}");
    let unit = synergait::config::cpg::CpgConfig::load(cfg.cpg.as_ref().unwrap()).unwrap().coupling.unit;
    // Telemetry: geometric phase atan2(ẏ/ω₀, y) of unit `unit` per robot at the first and last tick.
    let csv = std::fs::read_to_string(&log).unwrap();
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap_or_else(|| panic!("{n} in {head:?}"));
    let (cy, cv, cr, ck) = (col(&format!("osc{unit}_y")), col(&format!("osc{unit}_v")), col("robot"), col("tick"));
    let w = g.omega0(0);
    let (mut first, mut last) = (vec![f64::NAN; robots], vec![f64::NAN; robots]);
    for l in lines {
        let f: Vec<&str> = l.split(',').collect();
        let (r, k): (usize, u64) = (f[cr].parse().unwrap(), f[ck].parse().unwrap());
        let th = (f[cv].parse::<f64>().unwrap() / w).atan2(f[cy].parse::<f64>().unwrap());
        if k == 0 {
            first[r] = th;
        }
        if k == ticks - 1 {
            last[r] = th;
        }
    }
    let rel = |v: &[f64]| v.iter().map(|x| wrap(x - v[0])).collect::<Vec<f64>>();
    let end_time_phase = (0..robots).map(|r| wrap(2.0 * PI * (g.phase(r, unit) - g.phase(0, unit)))).collect();
    (
        end_time_phase,
        Phases {
            start: rel(&first),
            end: rel(&last),
            start_time_phase: Vec::new(),
            end_time_phase: Vec::new(),
            edges: g.network().edge_count(),
        },
    )
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

#[test]
fn coupled_robots_from_different_phases_lock() {
    // The shipped config: leader coupling, 16 1/s, through oscillator 0. Two seeds.
    for seed in [1, 7] {
        let p = run_robots(None, 4, seed, 6.0);
        assert_eq!(p.edges, 3, "leader graph of 4 robots");
        assert!(
            max_abs(&p.start) > 0.5 && max_abs(&p.start_time_phase) > 0.5,
            "seed {seed}: robots start apart: {:?} {:?}",
            p.start,
            p.start_time_phase
        );
        assert!(
            p.start.iter().all(|x| x.is_finite()) && p.end.iter().all(|x| x.is_finite()),
            "{:?} {:?}",
            p.start,
            p.end
        );
        assert!(max_abs(&p.end) < 0.1, "seed {seed}: locked (geometric phase): start {:?} end {:?}", p.start, p.end);
        assert!(max_abs(&p.end_time_phase) < 0.1, "seed {seed}: locked (time phase): {:?}", p.end_time_phase);
        eprintln!(
            "leader 16 1/s, seed {seed}: start {:.3} rad, end {:.4} rad (max |Δφ| to robot 0)",
            max_abs(&p.start_time_phase),
            max_abs(&p.end_time_phase)
        );
    }
    // Symmetric coupling locks too (to a common phase).
    let dir = tempfile::tempdir().unwrap();
    let p = run_robots(Some(cpg_with(dir.path(), "symmetric", 4.0)), 4, 3, 8.0);
    assert_eq!(p.edges, 12);
    assert!(max_abs(&p.start_time_phase) > 0.5, "{:?}", p.start_time_phase);
    assert!(max_abs(&p.end_time_phase) < 0.1, "symmetric, 4 1/s: {:?} (start {:?})", p.end_time_phase, p.start);
    eprintln!(
        "symmetric 4 1/s, seed 3: start {:.3} rad, end {:.4} rad",
        max_abs(&p.start_time_phase),
        max_abs(&p.end_time_phase)
    );
}

#[test]
fn uncoupled_robots_keep_their_phase_offsets() {
    let dir = tempfile::tempdir().unwrap();
    for cpg in [cpg_with(dir.path(), "none", 12.0), cpg_with(dir.path(), "leader", 0.0)] {
        let p = run_robots(Some(cpg.clone()), 4, 1, 6.0);
        assert!(max_abs(&p.start_time_phase) > 0.5, "{:?}", p.start_time_phase);
        assert!(max_abs(&p.end_time_phase) > 0.5, "{}: not locked: {:?}", cpg.display(), p.end_time_phase);
        eprintln!(
            "{}: start {:.3} rad, end {:.3} rad",
            cpg.file_name().unwrap().to_string_lossy(),
            max_abs(&p.start_time_phase),
            max_abs(&p.end_time_phase)
        );
        // Same ω₀ for every robot: the time-phase offsets stay what they were at the start.
        for (a, b) in p.start_time_phase.iter().zip(&p.end_time_phase) {
            assert!(
                wrap(a - b).abs() < 0.05,
                "{}: offset drifted: start {:?} end {:?}",
                cpg.display(),
                p.start_time_phase,
                p.end_time_phase
            );
        }
    }
}

#[test]
fn a_coupling_unit_the_model_does_not_have_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root().join("config/gaits/default-cpg.toml"))
        .unwrap()
        .replace("unit = 0 ", "unit = 5 ");
    let p = dir.path().join("cpg.toml");
    std::fs::write(&p, text).unwrap();
    let mut cfg = load_control(Some(&root().join("config/control/default.toml"))).unwrap();
    cfg.cpg = Some(p.clone());
    let e = format!(
        "{:#}",
        synergait::scenario::build::generator(&cfg, None, 4).expect_err("coupling unit 5: the model has fewer sources")
    );
    assert!(e.contains("coupling.unit") && e.contains("cpg.toml"), "{e}");
}
