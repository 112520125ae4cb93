//! Generator unit tests on a small synthetic model.

use super::*;
use crate::config::cpg::{CpgConfig, ObserverKind};
use crate::cpg::oscillator::VdpState;
use crate::synergy::model::{SourceSignal, Style, SynergyModel};

/// 2 styles × 4 channels, 3 sources, per-style delays.
pub(crate) fn synthetic_model() -> SynergyModel {
    let sources = vec![
        SourceSignal { re: vec![1.0, 0.2, 0.0, 0.05], im: vec![0.0, 0.1, 0.05, 0.0] },
        SourceSignal { re: vec![0.0, 1.0, 0.1, 0.0], im: vec![0.1, 0.3, 0.0, 0.02] },
        SourceSignal { re: vec![0.1, 0.0, 0.9, 0.1], im: vec![0.0, 0.2, 0.3, 0.0] },
    ];
    let style = |name: &str, period: f64, sc: f64| Style {
        name: name.into(),
        period_s: period,
        means: (0..4).map(|i| 0.1 * i as f64 * sc).collect(),
        weights: (0..4).map(|i| (0..3).map(|j| sc * (0.3 + 0.1 * i as f64 - 0.05 * j as f64)).collect()).collect(),
        quality: 0.95,
        phase_offset_cycles: 0.0,
    };
    let delays = (0..8).map(|r| vec![0.02 * r as f64, -0.1 + 0.01 * r as f64, 0.3 - 0.03 * r as f64]).collect();
    SynergyModel::new(
        vec!["a.x".into(), "a.y".into(), "b.x".into(), "b.y".into()],
        100,
        true,
        sources,
        delays,
        vec![style("neutral", 1.08, 1.0), style("happy", 0.95, 1.4)],
    )
}

fn cfg(kind: ObserverKind) -> CpgConfig {
    let mut c = CpgConfig::default();
    c.observer.kind = kind;
    c
}

/// On the limit cycle the online output matches the offline model at the oscillator's phase.
fn online_matches_offline(kind: ObserverKind, tol: f64) {
    let m = synthetic_model();
    let mut g = Generator::new(&m, &cfg(kind)).unwrap();
    let dt = 1.0 / 250.0;
    for _ in 0..1000 {
        g.tick(dt);
    }
    let (mut e2, mut d2) = (0.0, 0.0);
    for _ in 0..500 {
        let x = g.tick(dt).to_vec();
        let phi = g.phase(0, 0);
        for (i, xi) in x.iter().enumerate() {
            let want = m.channel(0, i, phi);
            e2 += (xi - want).powi(2);
            d2 += (want - m.styles[0].means[i]).powi(2);
        }
    }
    let rel = (e2 / d2).sqrt();
    assert!(rel < tol, "{kind:?}: online vs offline {rel}");
}

#[test]
fn phase_generator_reproduces_the_offline_model() {
    online_matches_offline(ObserverKind::Phase, 1e-3);
}

#[test]
fn svr_generator_reproduces_the_offline_model() {
    online_matches_offline(ObserverKind::Svr, 0.05);
}

#[test]
fn kernel_ridge_generator_reproduces_the_offline_model() {
    online_matches_offline(ObserverKind::KernelRidge, 0.02);
}

#[test]
fn measured_period_equals_the_style_period() {
    let m = synthetic_model();
    let g = Generator::new(&m, &CpgConfig::default()).unwrap();
    assert!((g.limit_cycle().period_s - 1.08).abs() < 1e-6, "{}", g.limit_cycle().period_s);
    assert!(g.style_omega0()[1] > g.style_omega0()[0]);
}

#[test]
fn morphing_has_no_jumps_in_targets_or_their_rate() {
    let m = synthetic_model();
    let mut g = Generator::new(&m, &CpgConfig::default()).unwrap();
    let dt = 1.0 / 500.0;
    let mut prev = g.tick(dt).to_vec();
    let mut prev_d = vec![0.0; prev.len()];
    let mut max_step: f64 = 0.0;
    let mut max_dd: f64 = 0.0;
    for t in 0..5000 {
        if t == 1000 {
            g.set_style(0, "happy").unwrap();
        }
        if t == 1100 {
            g.morph_mut(0).set_target_barycentric(&[0.5, 0.5]).unwrap();
        }
        if t == 3000 {
            g.set_style(0, "neutral").unwrap();
        }
        let x = g.tick(dt).to_vec();
        for i in 0..x.len() {
            let d = (x[i] - prev[i]) / dt;
            max_step = max_step.max((x[i] - prev[i]).abs());
            if t > 1 {
                max_dd = max_dd.max((d - prev_d[i]).abs() / dt);
            }
            prev_d[i] = d;
        }
        prev = x;
    }
    // Steady gait alone: |dx/dt| up to ~ 2π/T · Σ|w| ≈ 10 rad/s → 0.02 rad per 2 ms tick.
    assert!(max_step < 0.05, "largest per-tick change {max_step}");
    assert!(max_dd < 2000.0, "acceleration bounded (no kink) {max_dd}");
    assert!((g.morph(0).weights()[0] - 1.0).abs() < 1e-3);
}

#[test]
fn non_finite_state_falls_back_and_is_reported() {
    let m = synthetic_model();
    let mut g = Generator::new(&m, &CpgConfig::default()).unwrap();
    for _ in 0..100 {
        g.tick(0.004);
    }
    g.network_mut().set_state(0, 1, VdpState { y: f64::NAN, v: f64::INFINITY });
    let x = g.tick(0.004).to_vec();
    assert!(x.iter().all(|v| v.is_finite()));
    let f = g.faults();
    assert_eq!(f.oscillator_resets, 1);
    assert!(f.last.unwrap().non_finite);
    // Safe state: units back on the cycle at phase 0, in phase.
    let s = g.network().robot_states(0);
    assert!(s.iter().all(|s| s.is_finite()));
    for _ in 0..100 {
        assert!(g.tick(f64::NAN).iter().all(|v| v.is_finite()));
    }
}

#[test]
fn kicked_oscillator_returns_and_output_stays_bounded() {
    let m = synthetic_model();
    for kind in [ObserverKind::Phase, ObserverKind::Svr, ObserverKind::KernelRidge] {
        // One kicked unit under a moderate internal coupling: the shipped 40 1/s drags the other
        // units along with it at once (a per-tick target change of ~0.2 rad at 250 Hz, which the
        // control loop's velocity limit smooths); this checks the observers' return.
        let mut c = cfg(kind);
        c.oscillator.alpha = 2.0;
        let mut g = Generator::new(&m, &c).unwrap();
        for _ in 0..500 {
            g.tick(0.004);
        }
        let amp = g.limit_cycle().amplitude;
        g.network_mut().set_state(0, 0, VdpState { y: 6.0, v: -60.0 });
        let bound: f64 = 3.0 * m.styles[0].weights.iter().flatten().map(|w| w.abs()).sum::<f64>() + 1.0;
        let mut prev = g.tick(0.004).to_vec();
        let mut max_step: f64 = 0.0;
        for _ in 0..5000 {
            let x = g.tick(0.004).to_vec();
            assert!(x.iter().all(|v| v.is_finite() && v.abs() < bound));
            max_step = max_step.max(x.iter().zip(&prev).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max));
            prev = x;
        }
        // Smooth return: after the kick itself no tick changes a target by more than 0.1 rad.
        assert!(max_step < 0.1, "{kind:?}: per-tick change during the return {max_step}");
        let mut peak: f64 = 0.0;
        for _ in 0..300 {
            g.tick(0.004);
            peak = peak.max(g.network().state(0, 0).y.abs());
        }
        assert!((peak - amp).abs() < 1e-2, "{kind:?}: back on the cycle {peak} vs {amp}");
        let s = g.network().robot_states(0);
        assert!((s[0].y - s[1].y).abs() < 1e-2, "{kind:?}: units resynchronised");
    }
}

#[test]
fn omega_override_changes_the_period() {
    let m = synthetic_model();
    let mut g = Generator::new(&m, &CpgConfig::default()).unwrap();
    let w = g.omega0(0);
    g.set_omega0(0, Some(w * 1.1));
    g.tick(0.004);
    assert!((g.omega0(0) - w * 1.1).abs() < 1e-12);
    g.set_omega0(0, Some(f64::NAN));
    g.tick(0.004);
    assert!((g.omega0(0) - w).abs() < 1e-12);
}

#[test]
fn blend_with_shared_delays_is_eq_11() {
    let mut m = synthetic_model();
    m.per_style_delays = false;
    m.delays_cycles.truncate(4);
    let mut g = Generator::new(&m, &CpgConfig::default()).unwrap();
    g.morph_mut(0).set_target_barycentric(&[0.3, 0.7]).unwrap();
    g.morph_mut(0).snap();
    // The start state belongs to style 0's frequency: let the transient die out.
    for _ in 0..5000 {
        g.tick(0.004);
    }
    let w_expect = 0.3 * g.style_omega0()[0] + 0.7 * g.style_omega0()[1];
    assert!((g.omega0(0) - w_expect).abs() < 1e-12, "eq. 12");
    for _ in 0..50 {
        let x = g.tick(0.004).to_vec();
        let phi = g.phase(0, 0);
        for (i, xi) in x.iter().enumerate() {
            let mut want = 0.3 * m.styles[0].means[i] + 0.7 * m.styles[1].means[i];
            for j in 0..3 {
                let w = 0.3 * m.styles[0].weights[i][j] + 0.7 * m.styles[1].weights[i][j];
                want += w * m.source(j, phi - m.delays_cycles[i][j]);
            }
            assert!((xi - want).abs() < 1e-3, "channel {i}: {xi} vs {want}");
        }
    }
}

#[test]
fn eq_17_follower_settles_at_the_reference_distance() {
    use crate::cpg::coupling::DistanceFrequency;
    let m = synthetic_model();
    let cfg = CpgConfig::default();
    let mut g = Generator::with_robots(&m, &cfg, 2, &crate::cpg::CouplingGraph::none()).unwrap();
    let law = DistanceFrequency::from_config(&cfg.distance);
    let (mut x0, mut x1) = (0.0, -(cfg.distance.d_ref_m + 0.8));
    let (mut p0, mut p1) = (g.phase(0, 0), g.phase(1, 0));
    let w_leader = g.omega0(0);
    let dt = 0.004;
    for _ in 0..(120.0 / dt) as usize {
        g.set_omega0(1, Some(law.omega0(x0 - x1, w_leader)));
        g.advance(dt);
        let (n0, n1) = (g.phase(0, 0), g.phase(1, 0));
        x0 += cfg.distance.stride_m * (n0 - p0).rem_euclid(1.0);
        x1 += cfg.distance.stride_m * (n1 - p1).rem_euclid(1.0);
        (p0, p1) = (n0, n1);
    }
    let d = x0 - x1;
    assert!((d - cfg.distance.d_ref_m).abs() < 0.05, "distance {d} vs {}", cfg.distance.d_ref_m);
    assert!((g.omega0(1) / w_leader - 1.0).abs() < 0.01);
}

#[test]
fn bad_inputs_are_errors_not_panics() {
    let m = synthetic_model();
    let cfg = CpgConfig::default();
    assert!(matches!(
        Generator::with_robots(&m, &cfg, 0, &crate::cpg::CouplingGraph::none()),
        Err(GeneratorError::Invalid(_))
    ));
    let mut bad = m.clone();
    bad.styles.clear();
    assert!(matches!(Generator::new(&bad, &cfg), Err(GeneratorError::Model(_))));
    let mut bad = m.clone();
    bad.styles[0].weights[1][2] = f64::NAN;
    assert!(Generator::new(&bad, &cfg).unwrap_err().to_string().contains("weights"));
    let mut c2 = cfg.clone();
    c2.coupling.unit = 9;
    assert!(Generator::new(&m, &c2).unwrap_err().to_string().contains("coupling.unit"));
    let mut g = Generator::new(&m, &cfg).unwrap();
    assert!(matches!(g.set_style(0, "nope"), Err(MorphError::UnknownStyle(_))));
}

#[test]
fn control_rates_from_125_hz_to_1_khz_agree() {
    let m = synthetic_model();
    let cfg = CpgConfig::default();
    let run = |hz: f64| {
        let mut g = Generator::new(&m, &cfg).unwrap();
        let n = (10.0 * hz) as usize;
        let mut x = Vec::new();
        for _ in 0..n {
            x = g.tick(1.0 / hz).to_vec();
        }
        (g.network().state(0, 0), x)
    };
    let (a, xa) = run(125.0);
    let (b, xb) = run(1000.0);
    assert!((a.y - b.y).abs() < 1e-6 && (a.v - b.v).abs() < 1e-5, "{a:?} vs {b:?}");
    assert!(xa.iter().zip(&xb).all(|(p, q)| (p - q).abs() < 1e-5));
}

#[test]
fn oscillators_the_integration_step_cannot_follow_are_refused_naming_the_step() {
    // Every value inside its own range, the combination stiff: λ 50, k 100, α 100, h 0.02 s,
    // ω₀ 200 rad/s.
    let mut c = cfg(ObserverKind::Phase);
    for s in ["neutral", "happy"] {
        c.oscillator.omega0_rad_s.insert(s.into(), 200.0);
    }
    c.oscillator.lambda = 50.0;
    c.oscillator.k = 100.0;
    c.oscillator.alpha = 100.0;
    c.oscillator.max_step_s = 0.02;
    c.validate(std::path::Path::new("c.toml")).unwrap();
    let e = Generator::new(&synthetic_model(), &c).unwrap_err().to_string();
    assert!(e.contains("oscillator.max_step_s = 0.02 s is too long") && e.contains("expected max_step_s <="), "{e}");
    // The shipped settings pass.
    Generator::new(&synthetic_model(), &cfg(ObserverKind::Phase)).unwrap();
}
