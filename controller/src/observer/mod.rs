//! Observers (eq. 7–8): maps from a unit's state `(y_j, ẏ_j)` to the delayed sources
//! `s̃_ij = s_j(t − τ_ij)` of every channel i.
//!
//! Both kinds are built from one stationary cycle of the unit ([`LimitCycle`], phase 0 = the
//! upward zero crossing = source time 0) and from the model's sources and delays:
//! - [`phase::PhaseObserver`]: phase of the unit → Fourier series of the source, exact on the
//!   limit cycle;
//! - [`svr::RbfObserver`]: ε-SVR (or kernel ridge) with an RBF kernel, trained at load time,
//!   evaluated by a compact allocation-free evaluator.
//!
//! Output layout (both kinds): `out[(d·C + i)·n + j]` for delay set `d` (one per style if the
//! model has per-style delays, else one), channel `i` of `C`, source `j` of `n`. Values are in
//! source units (unit RMS over a cycle; multiply by weights in radians to get joint angles).

pub mod phase;
pub mod svr;

use crate::cpg::oscillator::{LimitCycle, VdpState};
use crate::synergy::model::SynergyModel;

/// The delays and sources an observer must reproduce, taken from a model.
#[derive(Debug, Clone, PartialEq)]
pub struct ObserverTargets {
    /// Sources' Fourier coefficients `(re, im)` per harmonic `1..=K` (model convention).
    pub sources: Vec<(Vec<f64>, Vec<f64>)>,
    /// Delays `δ` in cycles, `[d][i][j]`.
    pub delays: Vec<Vec<Vec<f64>>>,
}

impl ObserverTargets {
    /// From a model: one delay set per style if `per_style_delays`, else one.
    pub fn from_model(m: &SynergyModel) -> Self {
        let c = m.channels.len();
        let sets = if m.per_style_delays { m.styles.len() } else { 1 };
        let delays = (0..sets).map(|d| (0..c).map(|i| m.delays_cycles[d * c + i].clone()).collect()).collect();
        ObserverTargets { sources: m.sources.iter().map(|s| (s.re.clone(), s.im.clone())).collect(), delays }
    }
    /// Number of sources n.
    pub fn n_sources(&self) -> usize {
        self.sources.len()
    }
    /// Number of channels C.
    pub fn channels(&self) -> usize {
        self.delays.first().map_or(0, Vec::len)
    }
    /// Number of delay sets.
    pub fn delay_sets(&self) -> usize {
        self.delays.len()
    }
    /// Source j at phase φ (cycles), the offline reference.
    pub fn source(&self, j: usize, phi: f64) -> f64 {
        let (re, im) = &self.sources[j];
        let mut acc = 0.0;
        for (k, (a, b)) in re.iter().zip(im).enumerate() {
            let (s, c) = (2.0 * std::f64::consts::PI * (k + 1) as f64 * phi).sin_cos();
            acc += a * c - b * s;
        }
        acc
    }
}

/// Either observer kind behind one interface.
#[derive(Debug, Clone)]
pub enum Observer {
    /// Phase → Fourier observer.
    Phase(phase::PhaseObserver),
    /// RBF regression observer (ε-SVR or kernel ridge).
    Rbf(svr::RbfObserver),
}

impl Observer {
    /// Evaluate every delayed source of the active delay sets into `out` (layout in the module
    /// doc; inactive sets are left untouched). `states[j]` is unit j, `omega0` the units'
    /// current ω₀ (rad/s), `k` their amplitude parameter. Allocates nothing.
    #[inline]
    pub fn eval(&mut self, states: &[VdpState], omega0: f64, k: f64, active: &[bool], out: &mut [f64]) {
        match self {
            Observer::Phase(p) => p.eval(states, omega0, active, out),
            Observer::Rbf(r) => r.eval(states, omega0, k, active, out),
        }
    }

    /// Length of the output buffer.
    pub fn out_len(&self) -> usize {
        match self {
            Observer::Phase(p) => p.out_len(),
            Observer::Rbf(r) => r.out_len(),
        }
    }

    /// Time phase (cycles, `[0, 1)`) of a unit state, from the limit cycle's angle table.
    pub fn phase_of(&self, s: VdpState, omega0: f64) -> f64 {
        match self {
            Observer::Phase(p) => p.phase_of(s, omega0),
            Observer::Rbf(r) => r.phase_table().phase_of(s, omega0),
        }
    }
}

/// Geometric angle → time phase table of a limit cycle (shared by both kinds for phase
/// read-outs, e.g. the synchronisation error).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PhaseTable {
    /// Time phase at angles `−π/2 + 2π b/M`, `b = 0..=M` (last entry = 1).
    phase: Vec<f64>,
    /// Cycle radius in the normalised plane `(y, −ẏ/ω₀)` at the same angles.
    radius: Vec<f64>,
}

impl PhaseTable {
    /// Build from a limit cycle with `bins` bins.
    pub fn new(cycle: &LimitCycle, bins: usize) -> PhaseTable {
        use std::f64::consts::PI;
        let w = cycle.params.omega0;
        let n = cycle.states.len();
        // Unwrapped angles from −π/2, with time phases q/n; close with (−π/2 + 2π, 1).
        let mut ang = Vec::with_capacity(n + 1);
        let mut rad = Vec::with_capacity(n + 1);
        let mut prev = -PI / 2.0;
        for (q, s) in cycle.states.iter().enumerate() {
            let mut a = crate::cpg::oscillator::geometric_angle(*s, w);
            if q == 0 {
                a = -PI / 2.0;
            } else {
                while a < prev {
                    a += 2.0 * PI;
                }
            }
            prev = a;
            ang.push(a);
            rad.push((s.y * s.y + (s.v / w) * (s.v / w)).sqrt());
        }
        ang.push(-PI / 2.0 + 2.0 * PI);
        rad.push(rad[0]);
        let bins = bins.max(8);
        let mut phase = Vec::with_capacity(bins + 1);
        let mut radius = Vec::with_capacity(bins + 1);
        let mut seg = 0;
        for b in 0..=bins {
            let a = -PI / 2.0 + 2.0 * PI * b as f64 / bins as f64;
            while seg + 1 < ang.len() - 1 && ang[seg + 1] < a {
                seg += 1;
            }
            let (a0, a1) = (ang[seg], ang[seg + 1]);
            let f = if a1 > a0 { ((a - a0) / (a1 - a0)).clamp(0.0, 1.0) } else { 0.0 };
            phase.push((seg as f64 + f) / n as f64);
            radius.push(rad[seg] + f * (rad[seg + 1] - rad[seg]));
        }
        phase[bins] = 1.0;
        PhaseTable { phase, radius }
    }

    /// Time phase (cycles in `[0, 1)`) and cycle radius at the state's geometric angle.
    #[inline]
    pub fn lookup(&self, s: VdpState, omega0: f64) -> (f64, f64) {
        use std::f64::consts::PI;
        let mut a = crate::cpg::oscillator::geometric_angle(s, omega0);
        if !a.is_finite() {
            return (0.0, self.radius[0]);
        }
        if a < -PI / 2.0 {
            a += 2.0 * PI;
        }
        let m = (self.phase.len() - 1) as f64;
        let x = ((a + PI / 2.0) / (2.0 * PI) * m).clamp(0.0, m);
        let b = (x as usize).min(self.phase.len() - 2);
        let f = x - b as f64;
        let ph = self.phase[b] + f * (self.phase[b + 1] - self.phase[b]);
        let r = self.radius[b] + f * (self.radius[b + 1] - self.radius[b]);
        (if ph >= 1.0 { ph - 1.0 } else { ph }, r)
    }

    /// Time phase only (cycles, `[0, 1)`).
    #[inline]
    pub fn phase_of(&self, s: VdpState, omega0: f64) -> f64 {
        self.lookup(s, omega0).0
    }
}
