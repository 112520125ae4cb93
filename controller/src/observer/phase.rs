//! Phase observer (ALGORITHMS.md §5, exact alternative to the SVR): the unit's geometric angle
//! `atan2(−ẏ/ω₀, y)` → time phase θ (cycles) through a monotone table built from the limit
//! cycle, then `s̃_ij = g · s_j(θ − δ_ij)` from the source's Fourier series.
//!
//! Per tick and source: one `atan2`, one `sin_cos`, the harmonics by complex recurrence, then
//! `2K` multiply-adds per (channel, delay set): O(nK·C), no allocation. The delays are folded
//! into precomputed rotated coefficients.
//!
//! Off the limit cycle, `g = min(r / r_cycle(θ), g_max)` (r = radius in the normalised plane
//! `(y, ẏ/ω₀)`): a collapsed unit (r → 0) gives 0 continuously instead of an undefined phase,
//! a kicked unit gives a bounded output, and on the cycle `g = 1` exactly. `g_max = 0`
//! disables the scaling (`g = 1`).

use super::{ObserverTargets, PhaseTable};
use crate::cpg::oscillator::{LimitCycle, VdpState};

/// The phase → Fourier observer.
#[derive(Debug, Clone)]
pub struct PhaseObserver {
    table: PhaseTable,
    n: usize,
    channels: usize,
    sets: usize,
    harmonics: usize,
    /// Rotated coefficients `(A, B)` per `((d·C + i)·n + j)·K + k`.
    coef: Vec<(f64, f64)>,
    cos_k: Vec<f64>,
    sin_k: Vec<f64>,
    gain_max: f64,
}

impl PhaseObserver {
    /// Build from a limit cycle (phase 0 at its first state), the targets, a table of `bins`
    /// bins, at most `max_harmonics` harmonics (0 = all) and the off-cycle gain limit.
    pub fn new(cycle: &LimitCycle, targets: &ObserverTargets, bins: usize, max_harmonics: usize, gain_max: f64) -> PhaseObserver {
        let n = targets.n_sources();
        let c = targets.channels();
        let sets = targets.delay_sets();
        let kmodel = targets.sources.iter().map(|s| s.0.len()).max().unwrap_or(0);
        // Trailing harmonics with no energy are dropped.
        let mut k_eff = 0;
        for k in 0..kmodel {
            let e: f64 = targets.sources.iter().map(|(re, im)| re.get(k).map_or(0.0, |v| v * v) + im.get(k).map_or(0.0, |v| v * v)).sum();
            if e > 1e-20 {
                k_eff = k + 1;
            }
        }
        let harmonics = if max_harmonics > 0 { k_eff.min(max_harmonics) } else { k_eff };
        let mut coef = Vec::with_capacity(sets * c * n * harmonics);
        for d in 0..sets {
            for i in 0..c {
                for j in 0..n {
                    let (re, im) = &targets.sources[j];
                    let delta = targets.delays[d][i][j];
                    for k in 0..harmonics {
                        let (a, b) = (re.get(k).copied().unwrap_or(0.0), im.get(k).copied().unwrap_or(0.0));
                        let (s, cs) = (2.0 * std::f64::consts::PI * (k + 1) as f64 * delta).sin_cos();
                        coef.push((a * cs + b * s, b * cs - a * s));
                    }
                }
            }
        }
        PhaseObserver { table: PhaseTable::new(cycle, bins), n, channels: c, sets, harmonics, coef, cos_k: vec![0.0; harmonics], sin_k: vec![0.0; harmonics], gain_max }
    }

    /// Output length `sets · C · n`.
    pub fn out_len(&self) -> usize {
        self.sets * self.channels * self.n
    }

    /// Harmonics evaluated per source.
    pub fn harmonics(&self) -> usize {
        self.harmonics
    }

    /// Time phase of a state (cycles, `[0, 1)`).
    pub fn phase_of(&self, s: VdpState, omega0: f64) -> f64 {
        self.table.phase_of(s, omega0)
    }

    /// Evaluate (see [`super::Observer::eval`]).
    #[inline]
    pub fn eval(&mut self, states: &[VdpState], omega0: f64, active: &[bool], out: &mut [f64]) {
        let (n, c, kk) = (self.n, self.channels, self.harmonics);
        for (j, s) in states.iter().enumerate().take(n) {
            let (theta, rc) = self.table.lookup(*s, omega0);
            let g = if self.gain_max > 0.0 {
                let r = (s.y * s.y + (s.v / omega0) * (s.v / omega0)).sqrt();
                let g = r / rc.max(1e-12);
                if g.is_finite() {
                    g.min(self.gain_max)
                } else {
                    0.0
                }
            } else {
                1.0
            };
            let (s1, c1) = (2.0 * std::f64::consts::PI * theta).sin_cos();
            let (mut ck, mut sk) = (c1, s1);
            for k in 0..kk {
                self.cos_k[k] = ck;
                self.sin_k[k] = sk;
                let nc = ck * c1 - sk * s1;
                sk = sk * c1 + ck * s1;
                ck = nc;
            }
            for d in 0..self.sets {
                if !active.get(d).copied().unwrap_or(false) {
                    continue;
                }
                for i in 0..c {
                    let o = (d * c + i) * n + j;
                    let cf = &self.coef[o * kk..(o + 1) * kk];
                    out[o] = g * dot_harmonics(cf, &self.cos_k, &self.sin_k);
                }
            }
        }
    }
}

/// `Σ_k A_k cos_k − B_k sin_k` with four independent accumulators (breaks the add latency
/// chain so the loop pipelines).
#[inline]
fn dot_harmonics(cf: &[(f64, f64)], cos_k: &[f64], sin_k: &[f64]) -> f64 {
    let n = cf.len().min(cos_k.len()).min(sin_k.len());
    let (cf, cos_k, sin_k) = (&cf[..n], &cos_k[..n], &sin_k[..n]);
    let mut acc = [0.0f64; 4];
    let chunks = n / 4;
    for c in 0..chunks {
        for l in 0..4 {
            let k = 4 * c + l;
            acc[l] += cf[k].0 * cos_k[k] - cf[k].1 * sin_k[k];
        }
    }
    let mut tail = 0.0;
    for k in 4 * chunks..n {
        tail += cf[k].0 * cos_k[k] - cf[k].1 * sin_k[k];
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::cpg::oscillator::VdpParams;

    pub(crate) fn targets() -> ObserverTargets {
        ObserverTargets {
            sources: vec![(vec![1.0, 0.3, 0.0], vec![0.0, 0.2, 0.1]), (vec![0.0, 0.9], vec![0.5, 0.0]), (vec![0.2, 0.0, 0.7], vec![0.1, 0.4, 0.0])],
            delays: vec![(0..4).map(|i| vec![0.1 * i as f64, -0.2, 0.37 - 0.05 * i as f64]).collect()],
        }
    }

    #[test]
    fn exact_on_the_limit_cycle() {
        let p = VdpParams { lambda: 1.0, k: 1.0, omega0: 5.8 };
        let cyc = LimitCycle::measure(p, 2048).unwrap();
        let t = targets();
        let mut obs = PhaseObserver::new(&cyc, &t, 4096, 0, 1.5);
        let mut out = vec![0.0; obs.out_len()];
        let mut worst: f64 = 0.0;
        for q in (0..2048).step_by(7) {
            let s = cyc.states[q];
            obs.eval(&[s, s, s], p.omega0, &[true], &mut out);
            for i in 0..4 {
                for j in 0..3 {
                    let want = t.source(j, q as f64 / 2048.0 - t.delays[0][i][j]);
                    worst = worst.max((out[i * 3 + j] - want).abs());
                }
            }
        }
        assert!(worst < 2e-3, "phase observer error on the cycle {worst}");
    }

    #[test]
    fn same_table_serves_another_omega_with_the_same_mu() {
        let p = VdpParams { lambda: 1.0, k: 1.0, omega0: 5.8 };
        let cyc = LimitCycle::measure(p, 512).unwrap();
        let w2 = 8.0;
        let p2 = VdpParams { lambda: 1.0 * w2 / 5.8, k: 1.0, omega0: w2 };
        let cyc2 = LimitCycle::measure(p2, 512).unwrap();
        let t = targets();
        let mut obs = PhaseObserver::new(&cyc, &t, 2048, 0, 1.5);
        let mut out = vec![0.0; obs.out_len()];
        for q in (0..512).step_by(13) {
            let s = cyc2.states[q];
            obs.eval(&[s, s, s], w2, &[true], &mut out);
            let want = t.source(1, q as f64 / 512.0 - t.delays[0][2][1]);
            assert!((out[2 * 3 + 1] - want).abs() < 5e-3, "q {q}: {} vs {want}", out[7]);
        }
    }

    #[test]
    fn off_cycle_output_is_bounded_and_vanishes_at_the_origin() {
        let p = VdpParams { lambda: 1.0, k: 1.0, omega0: 5.8 };
        let cyc = LimitCycle::measure(p, 256).unwrap();
        let t = targets();
        let mut obs = PhaseObserver::new(&cyc, &t, 1024, 0, 1.5);
        let mut out = vec![0.0; obs.out_len()];
        let bound: f64 = t.sources.iter().map(|(a, b)| a.iter().chain(b).map(|v| v.abs()).sum::<f64>()).fold(0.0, f64::max) * 1.5;
        for s in [VdpState { y: 50.0, v: -900.0 }, VdpState { y: 0.0, v: 0.0 }, VdpState { y: 1e-9, v: -1e-9 }, VdpState { y: -3.0, v: 1.0 }] {
            obs.eval(&[s, s, s], p.omega0, &[true], &mut out);
            assert!(out.iter().all(|v| v.is_finite() && v.abs() <= bound + 1e-9), "{s:?}: {out:?}");
        }
        obs.eval(&[VdpState::default(); 3], p.omega0, &[true], &mut out);
        assert!(out.iter().all(|v| *v == 0.0));
    }
}
