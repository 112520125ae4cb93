//! The anechoic mixture `x_i(t) = m_i + Σ_j w_ij s_j(t − τ_ij)` (paper eq. 1), fitted in the
//! Fourier domain.
//!
//! Method (ALGORITHMS.md §2; the file names follow it):
//! - [`init`]: starting points — NMF of the power spectra (paper eq. 4), PCA, and a warm start
//!   from the fit with one source fewer (this makes the quality non-decreasing in `n`).
//! - [`sources`]: exact complex least squares for the source spectra, one harmonic at a time.
//! - [`rows`]: per channel group, delays by Newton-polished coordinate steps (continuous, not
//!   grid-bound) and weights by exact least squares.
//! - [`search`]: a periodic global delay search per group against local minima.
//! - [`gauge`]: the ambiguities fixed after fitting.
//!
//! Every block step minimises `E = Σ_ik |X_ik − F_ik|²` exactly or is accepted only if `E` drops,
//! so `E` never increases. Delays are in samples of the `T`-sample cycle.

pub mod gauge;
pub mod init;
pub mod params;
pub mod rows;
pub mod search;
pub mod sources;

use nalgebra::DMatrix;
use num_complex::Complex64;
use rand::rngs::StdRng;
use rand::SeedableRng;

pub use params::{Groups, Params, Problem};

use crate::synergy::fourier::{synthesize_row, Spectrum};
use rows::GroupFit;
use search::{search_group, SearchOptions, SearchTables};

/// Settings of the anechoic fit. Defaults follow ALGORITHMS.md §2 where it gives numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct AnechoicOptions {
    /// Maximum alternating iterations per start.
    pub max_iterations: usize,
    /// Stop when the relative decrease of `E` on a non-search iteration is below this.
    pub tolerance: f64,
    /// Run the global delay search every this many iterations (and after initialisation).
    pub search_every: usize,
    /// Stop searching once a search improves `E` by less than this fraction.
    pub search_min_gain: f64,
    /// Largest number of sources searched exhaustively on a delay grid.
    pub exhaustive_max_sources: usize,
    /// Grid points per cycle of the exhaustive search for 3 sources (2 sources use `T`).
    pub exhaustive_points_3: usize,
    /// Random starts of the coordinate search for more sources than `exhaustive_max_sources`.
    pub random_starts: usize,
    /// Number of NMF initialisations (different seeds).
    pub nmf_seeds: usize,
    /// Multiplicative-update iterations of each NMF.
    pub nmf_iterations: usize,
    /// Also start from PCA.
    pub pca_start: bool,
    /// Seed of all random choices (deterministic for a given seed).
    pub seed: u64,
}

impl Default for AnechoicOptions {
    fn default() -> Self {
        AnechoicOptions {
            max_iterations: 300,
            tolerance: 1e-7,
            search_every: 10,
            search_min_gain: 1e-5,
            exhaustive_max_sources: 3,
            exhaustive_points_3: 0,
            random_starts: 8,
            nmf_seeds: 2,
            nmf_iterations: 800,
            pca_start: true,
            seed: 1,
        }
    }
}

/// A fitted anechoic mixture over the rows of a spectrum.
#[derive(Debug, Clone)]
pub struct AnechoicFit {
    /// Number of sources.
    pub n: usize,
    /// Samples per cycle `T`.
    pub samples: usize,
    /// Kept harmonics `K`.
    pub harmonics: usize,
    /// Weights, `rows × n` (radians per unit source).
    pub weights: DMatrix<f64>,
    /// Delays, `groups × n`, samples of the `T`-sample cycle, in `[−T/2, T/2)`.
    pub delays: DMatrix<f64>,
    /// Source spectra, `n × K` (bins `1..=K`), each of unit norm `Σ_k |S_jk|² = 1`.
    pub sources: DMatrix<Complex64>,
    /// Row grouping (rows of one group share delays).
    pub groups: Groups,
    /// Final squared error in the Fourier domain (over the kept bins).
    pub error: f64,
    /// Which start won ("nmf#s", "pca", "warm").
    pub start: String,
    /// Iterations run by the winning start.
    pub iterations: usize,
}

/// Progress of a fit, for progress bars.
#[derive(Debug, Clone, Copy)]
pub struct Progress {
    /// Number of sources being fitted.
    pub n: usize,
    /// Start index within this `n`.
    pub start: usize,
    /// Number of starts for this `n`.
    pub starts: usize,
}

fn params_of(fit: &AnechoicFit) -> Params {
    let (rows, n) = fit.weights.shape();
    let groups = fit.delays.nrows();
    let k = fit.harmonics;
    Params {
        n,
        w: (0..rows * n).map(|x| fit.weights[(x / n, x % n)]).collect(),
        tau: (0..groups * n).map(|x| fit.delays[(x / n, x % n)]).collect(),
        s: (0..n * k).map(|x| fit.sources[(x / k, x % k)]).collect(),
    }
}

fn fit_of(prob: &Problem, p: &Params, error: f64, start: String, iterations: usize) -> AnechoicFit {
    let (rows, groups, n, k) = (prob.spec.rows, prob.groups.len(), p.n, prob.k());
    AnechoicFit {
        n,
        samples: prob.spec.samples,
        harmonics: k,
        weights: DMatrix::from_fn(rows, n, |i, j| p.w[i * n + j]),
        delays: DMatrix::from_fn(groups, n, |c, j| p.tau[c * n + j]),
        sources: DMatrix::from_fn(n, k, |j, kk| p.s[j * k + kk]),
        groups: prob.groups.clone(),
        error,
        start,
        iterations,
    }
}

/// One sweep of the row step over all groups; with `search`, every group is also searched
/// globally. Returns the new error.
fn sweep_rows(prob: &Problem, p: &mut Params, search: Option<(&SearchTables, &SearchOptions)>, rng: &mut StdRng) -> f64 {
    let k = prob.k();
    let max_rows = prob.groups.members.iter().map(|m| m.len()).max().unwrap_or(1);
    let mut z = vec![Complex64::new(0.0, 0.0); max_rows * k];
    let mut total = 0.0;
    let snapshot = p.clone();
    for c in 0..prob.groups.len() {
        let mut g = GroupFit::new(prob, &snapshot, c);
        if let Some((tables, opts)) = search {
            search_group(prob, &snapshot, &mut g, tables, opts, rng);
        } else {
            let before = g.snapshot();
            let e0 = g.error();
            for j in 0..p.n {
                g.newton_coordinate(&snapshot, j, &mut z[..g.row_count() * k], 1.0);
            }
            g.solve_weights();
            if g.error() > e0 {
                g.restore(&snapshot, &before);
            }
        }
        total += g.error();
        g.store(p);
    }
    total
}

/// Run the alternating iteration from `p`. Returns the final error and the iterations used.
fn iterate(prob: &Problem, p: &mut Params, rows_first: bool, opts: &AnechoicOptions, rng: &mut StdRng) -> (f64, usize) {
    let search_opts = SearchOptions { exhaustive_max: opts.exhaustive_max_sources, random_starts: opts.random_starts, passes: 3 };
    let pts3 = if opts.exhaustive_points_3 == 0 { (prob.spec.samples / 2).max(8) } else { opts.exhaustive_points_3 };
    let exhaustive_points = if p.n == 3 { pts3 } else { prob.spec.samples };
    let tables_for = |p: &Params| SearchTables::new(prob, p, exhaustive_points, prob.spec.samples, opts.exhaustive_max_sources);
    let mut err = prob.error(p);
    if rows_first {
        let tables = tables_for(p);
        err = sweep_rows(prob, p, Some((&tables, &search_opts)), rng);
    }
    let mut searching = true;
    let mut it = 0;
    while it < opts.max_iterations {
        it += 1;
        sources::update_sources(prob, p);
        let do_search = searching && it % opts.search_every.max(1) == 0;
        let before = prob.error(p).min(err);
        let new_err = if do_search {
            let tables = tables_for(p);
            sweep_rows(prob, p, Some((&tables, &search_opts)), rng)
        } else {
            sweep_rows(prob, p, None, rng)
        };
        let gain = (before - new_err) / before.max(1e-300);
        err = new_err;
        if do_search {
            if gain < opts.search_min_gain {
                searching = false;
            }
        } else if gain < opts.tolerance {
            break;
        }
    }
    (err, it)
}

/// Fit `n` sources to `spec` with the row grouping `groups`, from all configured starts (and the
/// warm start `previous`, an `n−1`-source fit of the same data, if given); the lowest error wins.
pub fn fit(spec: &Spectrum, groups: &Groups, n: usize, previous: Option<&AnechoicFit>, opts: &AnechoicOptions, progress: &mut dyn FnMut(Progress)) -> AnechoicFit {
    let prob = Problem::new(spec, groups);
    let mut starts: Vec<(String, Params, bool)> = Vec::new();
    if let Some(prev) = previous.filter(|f| f.n + 1 == n) {
        starts.push(("warm".into(), init::from_previous(&prob, &params_of(prev)), false));
    }
    for s in 0..opts.nmf_seeds {
        starts.push((format!("nmf#{s}"), init::from_nmf(&prob, n, opts.nmf_iterations, opts.seed.wrapping_add(s as u64)), true));
    }
    if opts.pca_start {
        starts.push(("pca".into(), init::from_pca(&prob, n), true));
    }
    let count = starts.len();
    let mut best: Option<(f64, Params, String, usize)> = None;
    for (idx, (name, mut p, rows_first)) in starts.into_iter().enumerate() {
        progress(Progress { n, start: idx, starts: count });
        let mut rng = StdRng::seed_from_u64(opts.seed.wrapping_mul(31).wrapping_add(idx as u64));
        sources::normalise_sources(&mut p, prob.k());
        let (e, its) = iterate(&prob, &mut p, rows_first, opts, &mut rng);
        if best.as_ref().is_none_or(|b| e < b.0) {
            best = Some((e, p, name, its));
        }
    }
    let (_, mut p, name, its) = best.expect("at least one start");
    gauge::canonical(&prob, &mut p);
    let e = prob.error(&p);
    fit_of(&prob, &p, e, name, its)
}

/// Fits with `1..=max_n` sources, each warm-started from the previous one.
pub fn fit_curve(spec: &Spectrum, groups: &Groups, max_n: usize, opts: &AnechoicOptions, progress: &mut dyn FnMut(Progress)) -> Vec<AnechoicFit> {
    let mut out: Vec<AnechoicFit> = Vec::with_capacity(max_n);
    for n in 1..=max_n {
        let f = fit(spec, groups, n, out.last(), opts, progress);
        out.push(f);
    }
    out
}

impl AnechoicFit {
    /// Model spectrum of row `i` (bins `1..=K`).
    pub fn row_spectrum(&self, i: usize) -> Vec<Complex64> {
        let spec_dummy = Spectrum { samples: self.samples, harmonics: self.harmonics, rows: 0, x: Vec::new() };
        let prob = Problem::new(&spec_dummy, &self.groups);
        let p = params_of(self);
        let mut out = vec![Complex64::new(0.0, 0.0); self.harmonics];
        let mut scratch = out.clone();
        prob.model_row(&p, i, &mut out, &mut scratch);
        out
    }

    /// Time-domain reconstruction (rows × T) of the mean-removed data.
    pub fn reconstruct(&self) -> DMatrix<f64> {
        let rows = self.weights.nrows();
        let mut out = DMatrix::zeros(rows, self.samples);
        let mut buf = vec![0.0; self.samples];
        for i in 0..rows {
            synthesize_row(&self.row_spectrum(i), self.samples, &mut buf);
            for t in 0..self.samples {
                out[(i, t)] = buf[t];
            }
        }
        out
    }

    /// Source `j` in the time domain at the integer samples `0..T`.
    pub fn source_signal(&self, j: usize) -> Vec<f64> {
        let coeffs: Vec<Complex64> = (0..self.harmonics).map(|k| self.sources[(j, k)]).collect();
        let mut buf = vec![0.0; self.samples];
        synthesize_row(&coeffs, self.samples, &mut buf);
        buf
    }
}
