//! One generator tick for a 20-joint robot (20 channels, 3 oscillators, 60 observers, mixing)
//! with each observer kind; plus a learnt model (`SYNERGAIT_BENCH_MODEL=model.toml`): its tick
//! and its start-up (observer training at load time).
//! Targets (release): SVR < 10 µs, phase < 2 µs.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use synergait::config::cpg::{CpgConfig, ObserverKind};
use synergait::generator::Generator;
use synergait::synergy::model::{SourceSignal, Style, SynergyModel};

/// 20 channels, 3 sources, `k` harmonics, one style.
fn model(k: usize) -> SynergyModel {
    let c = 20;
    let sources = (0..3)
        .map(|j| SourceSignal {
            re: (0..k).map(|h| 1.0 / (1 + h + j) as f64).collect(),
            im: (0..k).map(|h| 0.3 / (2 + h) as f64).collect(),
        })
        .collect();
    SynergyModel::new(
        (0..c).map(|i| format!("j{i}")).collect(),
        100,
        false,
        sources,
        (0..c).map(|r| vec![0.01 * r as f64, -0.2, 0.1]).collect(),
        vec![Style {
            name: "a".into(),
            period_s: 1.1,
            means: vec![0.1; c],
            weights: (0..c).map(|i| vec![0.2, 0.1 * i as f64 / c as f64, -0.1]).collect(),
            quality: 0.95,
            phase_offset_cycles: 0.0,
        }],
    )
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("tick");
    let dt = 1.0 / 500.0;
    for (kind, name) in
        [(ObserverKind::Phase, "phase"), (ObserverKind::Svr, "svr"), (ObserverKind::KernelRidge, "kernel_ridge")]
    {
        for k in [12, 49] {
            let mut cfg = CpgConfig::default();
            cfg.observer.kind = kind;
            if kind != ObserverKind::Phase && k != 49 {
                continue;
            }
            let mut g = Generator::new(&model(k), &cfg).expect("generator");
            group.bench_function(format!("20ch_3osc_{name}_K{k}"), |b| b.iter(|| black_box(g.tick(black_box(dt))[0])));
        }
    }
    let learnt =
        std::env::var("SYNERGAIT_BENCH_MODEL").ok().and_then(|p| SynergyModel::load(std::path::Path::new(&p)).ok());
    if let Some(m) = &learnt {
        for (kind, name) in [(ObserverKind::Phase, "phase"), (ObserverKind::Svr, "svr")] {
            let mut cfg = CpgConfig::default();
            cfg.observer.kind = kind;
            let mut g = Generator::new(m, &cfg).expect("generator");
            group.bench_function(format!("learnt_model_{name}"), |b| b.iter(|| black_box(g.tick(black_box(dt))[0])));
        }
    } else {
        eprintln!(
            "SKIPPED: learnt-model benchmarks (set SYNERGAIT_BENCH_MODEL=model.toml, e.g. from `synergait learn`)"
        );
    }
    group.finish();
    // Start-up cost: limit cycle + observer training at load time.
    if let Some(m) = &learnt {
        let mut slow = c.benchmark_group("startup");
        slow.sample_size(10);
        for (kind, name) in
            [(ObserverKind::Phase, "phase"), (ObserverKind::Svr, "svr"), (ObserverKind::KernelRidge, "kernel_ridge")]
        {
            let mut cfg = CpgConfig::default();
            cfg.observer.kind = kind;
            slow.bench_function(format!("learnt_model_new_{name}"), |b| {
                b.iter(|| black_box(Generator::new(m, &cfg).expect("generator").channels().len()))
            });
        }
        slow.finish();
    }
}

/// What the control loop adds per tick for `synergait run`'s status line: one publish into the
/// seqlock (the status thread reads it once a second).
fn status(c: &mut Criterion) {
    use synergait::control::status::{LiveStatus, StatusSnapshot};
    let live = LiveStatus::new();
    let snap = StatusSnapshot {
        t_s: 1.0,
        phase: None,
        style: Some((0, 1.0)),
        cmd: Some([0.1, 0.0, 0.2]),
        tilt_rad: Some(0.02),
        bus_errors: 0,
        overruns: 0,
    };
    c.bench_function("status_publish", |b| b.iter(|| live.publish(black_box(&snap))));
    c.bench_function("status_read", |b| b.iter(|| black_box(live.read())));
}

criterion_group!(benches, bench, status);
criterion_main!(benches);
