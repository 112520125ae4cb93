//! Synchronisation of several robots through their leading oscillators (paper §V.B).

use std::path::Path;

use synergait::config::cpg::{CpgConfig, Topology};
use synergait::demo::{load_csv_str, LoadOptions};
use synergait::experiments::sync::{pca_model, run_experiment, run_sync, SyncError, SyncRun, SyncSettings};
use synergait::synergy::model::{SourceSignal, Style, SynergyModel};

/// 6 channels, 3 sources (harmonics 1, 2, 3 dominant), one style.
fn model() -> SynergyModel {
    let c = 6;
    let sources = (0..3)
        .map(|j| SourceSignal {
            re: (0..6).map(|k| if k == j { 1.0 } else { 0.05 }).collect(),
            im: (0..6).map(|k| 0.03 * k as f64).collect(),
        })
        .collect();
    SynergyModel::new(
        (0..c).map(|i| format!("j{i}")).collect(),
        100,
        false,
        sources,
        (0..c).map(|r| vec![0.03 * r as f64, -0.1, 0.2]).collect(),
        vec![Style {
            name: "walk".into(),
            period_s: 1.08,
            means: vec![0.0; c],
            weights: (0..c).map(|i| vec![0.3, 0.1 + 0.02 * i as f64, -0.05]).collect(),
            quality: 0.95,
            phase_offset_cycles: 0.0,
        }],
    )
}

/// `robots` robots, the config's topology and strength, 250 Hz, 12 cycles, random phases.
fn opts(cfg: &CpgConfig, robots: usize, seed: u64) -> SyncRun {
    SyncSettings { robots, dt_s: 1.0 / 250.0, cycles: 12, seed, ..SyncSettings::default() }.run(cfg)
}

#[test]
fn default_config_locks_eight_robots_within_three_cycles() {
    let m = model();
    let cfg = CpgConfig::default();
    for seed in 1..=4 {
        let r = run_sync(&m, &cfg, &opts(&cfg, 8, seed)).unwrap();
        assert!(r.locked, "seed {seed}: {r:?}");
        let max = r.max_cycles_to_lock.unwrap();
        assert!(max <= 3.0, "seed {seed}: {max} cycles");
        assert!(r.warnings.is_empty(), "default config meets the Wang–Slotine conditions: {:?}", r.warnings);
        assert_eq!(r.cycles_to_lock[0], Some(0.0), "the leader is the reference");
    }
}

#[test]
fn without_coupling_random_phases_do_not_lock() {
    let m = model();
    let cfg = CpgConfig::default();
    let run =
        SyncRun { strength_per_s: 0.0, initial_phases_cycles: Some(vec![0.0, 0.3, 0.5, 0.8]), ..opts(&cfg, 4, 3) };
    let r = run_sync(&m, &cfg, &run).unwrap();
    assert!(!r.locked);
    assert_eq!(r.max_cycles_to_lock, None);
    assert!(r.cycles_to_lock[1].is_none() && r.cycles_to_lock[2].is_none());
}

#[test]
fn stronger_coupling_locks_faster_and_symmetric_lock_step_works() {
    let m = model();
    let cfg = CpgConfig::default();
    let three = SyncRun { initial_phases_cycles: Some(vec![0.0, 0.4, 0.7]), ..opts(&cfg, 3, 5) };
    let slow = run_sync(&m, &cfg, &SyncRun { strength_per_s: 3.0, ..three.clone() }).unwrap();
    let fast = run_sync(&m, &cfg, &SyncRun { strength_per_s: 12.0, ..three }).unwrap();
    assert!(slow.locked && fast.locked);
    assert!(fast.max_cycles_to_lock.unwrap() < slow.max_cycles_to_lock.unwrap());
    let sym = run_sync(
        &m,
        &cfg,
        &SyncRun { topology: Topology::Symmetric, strength_per_s: 2.0, cycles: 20, ..opts(&cfg, 4, 2) },
    )
    .unwrap();
    assert!(sym.locked, "{sym:?}");
}

#[test]
fn weak_coupling_is_warned_about() {
    let m = model();
    let mut cfg = CpgConfig::default();
    cfg.oscillator.alpha = 0.1;
    let r = run_sync(&m, &cfg, &SyncRun { strength_per_s: 0.2, ..opts(&cfg, 2, 1) }).unwrap();
    assert!(r.warnings.iter().any(|w| w.contains("robot-internal")), "{:?}", r.warnings);
    assert!(r.warnings.iter().any(|w| w.contains("robot 1")), "{:?}", r.warnings);
}

#[test]
fn pca_model_reproduces_its_cycle() {
    let m = model();
    let t = 100;
    let d = nalgebra::DMatrix::from_fn(6, t, |i, s| m.channel(0, i, s as f64 / t as f64));
    let p = pca_model(&d, &m.channels, 6, 1.08).unwrap();
    assert_eq!(p.n_sources(), 6, "full rank: exact");
    let mut worst: f64 = 0.0;
    for i in 0..6 {
        for s in 0..t {
            worst = worst.max((p.channel(0, i, s as f64 / t as f64) - d[(i, s)]).abs());
        }
    }
    assert!(worst < 1e-6, "{worst}");
}

#[test]
fn experiment_runs_the_main_run_the_sweep_and_records_the_portrait() {
    let m = model();
    let cfg = CpgConfig::default();
    let settings = SyncSettings {
        robots: 3,
        cycles: 8,
        sweep_per_s: vec![4.0, cfg.coupling.strength],
        record_portrait: true,
        ..SyncSettings::default()
    };
    let rep = run_experiment(&m, &cfg, &settings, None).unwrap();
    assert_eq!((rep.topology, rep.strength_per_s), (cfg.coupling.topology, cfg.coupling.strength));
    assert_eq!((rep.unit, rep.onset_s), (cfg.coupling.unit, cfg.coupling.start_s));
    // The main run is the single run of the same settings, plus its portrait.
    let main = run_sync(&m, &cfg, &settings.run(&cfg)).unwrap();
    assert_eq!(rep.result, main);
    let portrait = rep.result.portrait.as_ref().expect("portrait requested");
    assert_eq!(portrait.len(), 3);
    assert!(portrait.iter().all(|tr| tr.len() > 100 && tr.iter().all(|(y, v)| y.is_finite() && v.is_finite())));
    // The sweep: one row per strength, in order, without portraits; the row at the main
    // strength repeats the main run's lock figures.
    assert_eq!(rep.sweep.iter().map(|p| p.strength_per_s).collect::<Vec<_>>(), [4.0, cfg.coupling.strength]);
    assert!(rep.sweep.iter().all(|p| p.result.portrait.is_none()));
    assert_eq!(rep.sweep[1].result.lock_summary(), rep.result.lock_summary());
    assert!(rep.pca_comparison.is_none());
    // The JSON summary has exactly the documented keys.
    let v = serde_json::to_value(rep.result.lock_summary()).unwrap();
    let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
    assert_eq!(keys.len(), 4);
    for k in ["robots", "cycles_to_lock", "max_cycles_to_lock", "locked"] {
        assert!(keys.contains(&k), "{keys:?}");
    }
}

#[test]
fn defaults_are_those_of_the_command_line() {
    let s = SyncSettings::default();
    assert_eq!(s.robots, 8);
    assert_eq!(s.sweep_per_s, [0.5, 1.0, 2.0, 4.0, 8.0, 12.0, 16.0, 24.0]);
    assert_eq!((s.seed, s.cycles), (1, 20));
    assert_eq!(s.dt_s, 1.0 / 250.0);
    assert_eq!((s.topology, s.strength_per_s), (None, None));
    let cfg = CpgConfig::default();
    let run = SyncSettings { topology: Some(Topology::Chain), strength_per_s: Some(3.0), ..s }.run(&cfg);
    assert_eq!((run.topology, run.strength_per_s), (Topology::Chain, 3.0));
}

#[test]
fn bad_settings_are_typed_errors_naming_the_field() {
    let m = model();
    let cfg = CpgConfig::default();
    let field = |e: SyncError| match e {
        SyncError::Setting(s) => s.field,
        other => panic!("expected a setting error, found {other:?}"),
    };
    let base = opts(&cfg, 2, 1);
    for (run, want) in [
        (SyncRun { robots: 0, ..base.clone() }, "robots"),
        (SyncRun { robots: SyncSettings::MAX_ROBOTS + 1, ..base.clone() }, "robots"),
        (SyncRun { strength_per_s: f64::NAN, ..base.clone() }, "strength_per_s"),
        (SyncRun { strength_per_s: -1.0, ..base.clone() }, "strength_per_s"),
        (SyncRun { dt_s: 0.0, ..base.clone() }, "dt_s"),
        (SyncRun { dt_s: f64::INFINITY, ..base.clone() }, "dt_s"),
        (SyncRun { cycles: 2, ..base.clone() }, "cycles"),
        (SyncRun { initial_phases_cycles: Some(vec![0.0]), ..base.clone() }, "initial_phases_cycles"),
        (SyncRun { initial_phases_cycles: Some(vec![0.0, f64::NAN]), ..base.clone() }, "initial_phases_cycles[1]"),
    ] {
        assert_eq!(field(run_sync(&m, &cfg, &run).unwrap_err()), want);
    }
    let sweep = SyncSettings { robots: 2, sweep_per_s: vec![1.0, 500.0], ..SyncSettings::default() };
    let e = run_experiment(&m, &cfg, &sweep, None).unwrap_err();
    assert_eq!(e.to_string(), "sweep_per_s[1]: expected 0..=100 1/s, found 500");
    let e = pca_model(&nalgebra::DMatrix::zeros(3, 20), &m.channels, 2, 1.0).unwrap_err();
    assert!(matches!(&e, SyncError::Setting(s) if s.field == "channels"), "{e:?}");
}

#[test]
fn fig5_comparison_drives_a_leader_and_a_follower_with_both_models() {
    let m = model();
    let cfg = CpgConfig::default();
    // A 100 Hz joint log of 12 s of the model's gait.
    let mut csv = format!("t,{}\n", m.channels.join(","));
    for q in 0..1200 {
        let t = q as f64 / 100.0;
        let row: Vec<String> = (0..6).map(|i| m.channel(0, i, (t / 1.08).fract()).to_string()).collect();
        csv += &format!("{t},{}\n", row.join(","));
    }
    let demo = load_csv_str(&csv, Path::new("walk.csv"), &LoadOptions::default()).unwrap();
    let settings = SyncSettings { robots: 3, cycles: 8, sweep_per_s: Vec::new(), ..SyncSettings::default() };
    let rep = run_experiment(&m, &cfg, &settings, Some(&demo)).unwrap();
    let cmp = rep.pca_comparison.expect("a demonstration was given");
    // The anechoic row is the 2-robot leader run with the follower half a cycle behind.
    let pair = SyncRun {
        robots: 2,
        topology: Topology::Leader,
        initial_phases_cycles: Some(vec![0.0, 0.5]),
        ..settings.run(&cfg)
    };
    assert_eq!(cmp.anechoic, run_sync(&m, &cfg, &pair).unwrap());
    for r in [&cmp.anechoic, &cmp.pca] {
        assert_eq!(r.robots, 2);
        assert!(r.locked, "{r:?}");
        assert!(r.transient_jerk_rad_s3.is_finite() && r.transient_jerk_rad_s3 > 0.0, "{r:?}");
    }
    assert!(rep.sweep.is_empty());
}
