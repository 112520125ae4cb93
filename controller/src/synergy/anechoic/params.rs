//! The unknowns of the anechoic mixture and the grouping of rows that share delays.

use num_complex::Complex64;

use crate::synergy::fourier::Spectrum;

/// Which rows share their delays. Row `i` belongs to channel group `row_group[i]`; all rows of a
/// group use the same delay vector `τ_c·` (e.g. the same joint angle in several styles).
#[derive(Debug, Clone, PartialEq)]
pub struct Groups {
    /// Group index of every row.
    pub row_group: Vec<usize>,
    /// Rows of every group.
    pub members: Vec<Vec<usize>>,
}

impl Groups {
    /// Every row has its own delays.
    pub fn independent(rows: usize) -> Groups {
        Groups { row_group: (0..rows).collect(), members: (0..rows).map(|i| vec![i]).collect() }
    }

    /// `styles` blocks of `channels` rows, style-major (row = style·channels + channel); the rows of
    /// one channel share delays across styles.
    pub fn shared_across_styles(styles: usize, channels: usize) -> Groups {
        let row_group = (0..styles * channels).map(|r| r % channels).collect();
        let members = (0..channels).map(|c| (0..styles).map(|s| s * channels + c).collect()).collect();
        Groups { row_group, members }
    }

    /// Number of groups (delay vectors).
    pub fn len(&self) -> usize {
        self.members.len()
    }

    /// True if there are no groups.
    pub fn is_empty(&self) -> bool {
        self.members.is_empty()
    }
}

/// Parameters of an anechoic mixture with `n` sources over `K` harmonics.
///
/// `F_ik = Σ_j W_ij S_jk e^{−iω_k τ_{g(i)j}}`, delays in samples of the `T`-sample cycle.
#[derive(Debug, Clone)]
pub struct Params {
    /// Number of sources.
    pub n: usize,
    /// Row-major `rows × n` mixing weights (real, any sign).
    pub w: Vec<f64>,
    /// Row-major `groups × n` delays, samples.
    pub tau: Vec<f64>,
    /// Row-major `n × K` source spectra.
    pub s: Vec<Complex64>,
}

/// Precomputed quantities of a problem: the spectrum, the grouping and the frequencies.
#[derive(Debug)]
pub struct Problem<'a> {
    /// Data spectrum (`rows × K`).
    pub spec: &'a Spectrum,
    /// Row grouping for shared delays.
    pub groups: &'a Groups,
    /// `ω_k = 2πk/T`, radians per sample.
    pub omega: Vec<f64>,
}

impl<'a> Problem<'a> {
    /// Set up a problem.
    pub fn new(spec: &'a Spectrum, groups: &'a Groups) -> Self {
        Problem { spec, groups, omega: crate::synergy::fourier::omegas(spec.samples, spec.harmonics) }
    }

    /// Number of harmonics `K`.
    pub fn k(&self) -> usize {
        self.spec.harmonics
    }

    /// Fill `out[k] = e^{−iω_k τ}` for all kept harmonics.
    pub fn phasors(&self, tau: f64, out: &mut [Complex64]) {
        let step = Complex64::from_polar(1.0, -self.omega[0] * tau);
        let mut z = step;
        for (k, o) in out.iter_mut().enumerate() {
            if k % 16 == 15 {
                // re-anchor the recurrence now and then to keep it exact to rounding
                *o = Complex64::from_polar(1.0, -self.omega[k] * tau);
                z = *o;
            } else {
                *o = z;
            }
            z *= step;
        }
    }

    /// Model spectrum of row `i` under `p`, written into `out` (length K).
    pub fn model_row(&self, p: &Params, i: usize, out: &mut [Complex64], scratch: &mut [Complex64]) {
        let k = self.k();
        let c = self.groups.row_group[i];
        out.iter_mut().for_each(|v| *v = Complex64::new(0.0, 0.0));
        for j in 0..p.n {
            let wij = p.w[i * p.n + j];
            if wij == 0.0 {
                continue;
            }
            self.phasors(p.tau[c * p.n + j], scratch);
            for kk in 0..k {
                out[kk] += wij * p.s[j * k + kk] * scratch[kk];
            }
        }
    }

    /// Squared error `E = Σ_ik |X_ik − F_ik|²`.
    pub fn error(&self, p: &Params) -> f64 {
        let k = self.k();
        let mut f = vec![Complex64::new(0.0, 0.0); k];
        let mut scratch = vec![Complex64::new(0.0, 0.0); k];
        let mut e = 0.0;
        for i in 0..self.spec.rows {
            self.model_row(p, i, &mut f, &mut scratch);
            e += self.spec.row(i).iter().zip(&f).map(|(x, y)| (x - y).norm_sqr()).sum::<f64>();
        }
        e
    }
}
