//! Source block step: with weights and delays fixed, every harmonic's source coefficients are a
//! complex linear least-squares problem, solved exactly (so the error never increases).

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;

use super::params::{Params, Problem};

/// Replace `p.s` by the least-squares optimum for the current weights and delays, then rescale
/// every source to unit norm (`Σ_k |S_jk|² = 1`), absorbing the factor into the weights.
pub fn update_sources(prob: &Problem, p: &mut Params) {
    let (n, k, rows) = (p.n, prob.k(), prob.spec.rows);
    let groups = prob.groups.len();
    // phasors per (group, source, harmonic)
    let mut ph = vec![Complex64::new(0.0, 0.0); groups * n * k];
    for c in 0..groups {
        for j in 0..n {
            let tau = p.tau[c * n + j];
            prob.phasors(tau, &mut ph[(c * n + j) * k..(c * n + j + 1) * k]);
        }
    }
    let mut normal = DMatrix::<Complex64>::zeros(n, n);
    let mut rhs = DVector::<Complex64>::zeros(n);
    let mut m_row = vec![Complex64::new(0.0, 0.0); n];
    for kk in 0..k {
        normal.fill(Complex64::new(0.0, 0.0));
        rhs.fill(Complex64::new(0.0, 0.0));
        for i in 0..rows {
            let c = prob.groups.row_group[i];
            for j in 0..n {
                m_row[j] = p.w[i * n + j] * ph[(c * n + j) * k + kk];
            }
            let x = prob.spec.x[i * k + kk];
            for j in 0..n {
                let cj = m_row[j].conj();
                rhs[j] += cj * x;
                for l in 0..n {
                    normal[(j, l)] += cj * m_row[l];
                }
            }
        }
        let trace: f64 = (0..n).map(|j| normal[(j, j)].re).sum();
        let ridge = 1e-12 * trace.max(1e-300) / n as f64;
        for j in 0..n {
            normal[(j, j)] += Complex64::new(ridge, 0.0);
        }
        let sol = normal.clone().cholesky().map(|ch| ch.solve(&rhs)).or_else(|| normal.clone().lu().solve(&rhs));
        if let Some(sol) = sol {
            if sol.iter().all(|v| v.re.is_finite() && v.im.is_finite()) {
                for j in 0..n {
                    p.s[j * k + kk] = sol[j];
                }
            }
        }
    }
    normalise_sources(p, k);
}

/// Rescale each source to unit norm, moving the factor into the weights; an (all but) zero source
/// is left as it is.
pub fn normalise_sources(p: &mut Params, k: usize) {
    let n = p.n;
    for j in 0..n {
        let norm = p.s[j * k..(j + 1) * k].iter().map(|c| c.norm_sqr()).sum::<f64>().sqrt();
        if norm > 1e-300 {
            p.s[j * k..(j + 1) * k].iter_mut().for_each(|c| *c /= norm);
            let rows = p.w.len() / n;
            for i in 0..rows {
                p.w[i * n + j] *= norm;
            }
        }
    }
}
