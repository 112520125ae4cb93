//! The online generator: oscillators → observers → synthesis, for one or more robots.
//!
//! Per robot: `n` van der Pol units (one per source) coupled all-to-all (eq. 10), an observer
//! set (eq. 7–8), the mix (eq. 9) and a style blend (eq. 11–12). Robots are integrated together
//! so that coupling between robots (through unit `coupling.unit`) enters every RK4 stage.
//!
//! Frequencies: style s has ω₀(s) from the config or, by default, the ω₀ whose *measured*
//! limit-cycle period equals the model's `period_s`; λ is scaled with ω₀ (λ/ω₀ fixed) so that
//! the normalised limit cycle, and therefore one observer set, is the same for every style
//! and every blend. A robot's ω₀ is the blend `Σβ_s ω₀(s)` unless a frequency input
//! ([`Generator::set_omega0`], eq. 17) overrides it.
//!
//! Observers are trained at construction from the model (release build, 2 shared cores, a
//! 51-channel 2-style model with per-style delays: phase observer 47 ms, kernel ridge 64 ms,
//! ε-SVR 0.54 s for its 306 regressors; the SVR cost grows linearly with styles × channels).
//!
//! [`Generator::tick`] allocates nothing and never returns NaN/∞: a non-finite oscillator state,
//! or one beyond [`crate::cpg::network::DIVERGENCE_FACTOR`] × the limit cycle's radius (a
//! diverging integration), resets that robot's units onto the limit cycle (a [`Fault`], which
//! the control loop treats as a fault of the run), and a non-finite joint target makes the robot
//! hold its last finite targets (counted in [`FaultReport::output_holds`]).

use std::path::Path;

use crate::config::cpg::{CpgConfig, ObserverKind};
use crate::cpg::coupling::{stability_warnings, CouplingGraph, StabilityWarning};
use crate::cpg::network::{Fault, Network, DIVERGENCE_FACTOR};
use crate::cpg::oscillator::{calibrate_omega0, LimitCycle, OscillatorError, VdpParams, VdpState};
use crate::observer::phase::PhaseObserver;
use crate::observer::svr::{RbfObserver, RbfTrainer, TrainError};
use crate::observer::{Observer, ObserverTargets};
use crate::synergy::model::SynergyModel;

use super::morph::{Morph, MorphError};
use super::synthesis::Synthesis;

/// Errors building a generator.
#[derive(Debug, thiserror::Error)]
pub enum GeneratorError {
    /// Config inconsistent with the model.
    #[error(transparent)]
    Config(#[from] crate::config::cpg::CpgConfigError),
    /// No limit cycle for the parameters.
    #[error(transparent)]
    Oscillator(#[from] OscillatorError),
    /// Observer training failed.
    #[error(transparent)]
    Train(#[from] TrainError),
    /// The model is inconsistent (shapes, non-finite values).
    #[error(transparent)]
    Model(#[from] crate::synergy::model::ModelError),
    /// Bad argument (zero robots, unknown style, …).
    #[error("{0}")]
    Invalid(String),
}

/// Faults seen since construction.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FaultReport {
    /// Robots reset onto the limit cycle because a state was non-finite or exploded.
    pub oscillator_resets: u64,
    /// Ticks on which some robot held its last finite targets.
    pub output_holds: u64,
    /// Most recent oscillator fault.
    pub last: Option<Fault>,
}

/// Largest `z·h` the oscillators' RK4 sub-step may reach, with `z` the fastest rate of the
/// network (below RK4's stability limit of about 2.8 on the real and imaginary axes).
pub const MAX_STEP_STIFFNESS: f64 = 2.5;

/// Refuses an oscillator configuration whose RK4 sub-step `oscillator.max_step_s` cannot follow
/// the fastest rate of the network: `z = max(3 λ k, ω₀) + n α` over the styles (λ scaled with
/// each style's ω₀; 3 λ k bounds the van der Pol damping `λ (y² − k)` on the limit cycle,
/// `y² ≤ 4k`; `n α` the internal velocity coupling of `n` units). Every value can lie in its own
/// range while the combination diverges within a tick; this names the step and what it must be.
fn check_step(
    o: &crate::config::cpg::OscillatorConfig,
    mu: f64,
    omega_style: &[f64],
    units: usize,
) -> Result<(), GeneratorError> {
    let z = omega_style.iter().map(|&w| (3.0 * mu * w * o.k).max(w)).fold(0.0, f64::max) + units as f64 * o.alpha;
    if z * o.max_step_s > MAX_STEP_STIFFNESS {
        return Err(GeneratorError::Invalid(format!(
            "oscillator.max_step_s = {} s is too long for these oscillators: their fastest rate is {z:.1} 1/s \
             (max(3·λ·k, ω₀) + units·α with λ {}, k {}, α {}, the fastest ω₀ {:.2} rad/s), so the integration \
             would diverge; expected max_step_s <= {:.2e} s, or a smaller λ, k or α",
            o.max_step_s,
            o.lambda,
            o.k,
            o.alpha,
            omega_style.iter().fold(0.0, |a: f64, &b| a.max(b)),
            MAX_STEP_STIFFNESS / z
        )));
    }
    Ok(())
}

/// What the build-time step check of a generator needs, to check a live edit of the oscillator
/// parameters (`--watch`) the same way: λ/ω₀, each style's ω₀ (rad/s) and the units per robot.
#[derive(Debug, Clone, PartialEq)]
pub struct StepCheck {
    /// λ/ω₀ (dimensionless; λ is scaled with every style's ω₀).
    pub mu: f64,
    /// ω₀ of each style, rad/s, model order.
    pub omega_style: Vec<f64>,
    /// Style names, model order.
    pub styles: Vec<String>,
    /// Oscillator units per robot.
    pub units: usize,
}

impl StepCheck {
    /// Checks the oscillator settings `o` (its `alpha`, `k`, `max_step_s`; λ/ω₀ stays the
    /// generator's) with `style`'s ω₀ replaced by `o.omega0_rad_s[style]` if it sets one:
    /// the build-time check and its message.
    pub fn check(&self, o: &crate::config::cpg::OscillatorConfig, style: &str) -> Result<(), GeneratorError> {
        let mut w = self.omega_style.clone();
        if let (Some(i), Some(&v)) = (self.styles.iter().position(|s| s == style), o.omega0_rad_s.get(style)) {
            w[i] = v;
        }
        check_step(o, self.mu, &w, self.units)
    }
}

/// The generator.
#[derive(Debug, Clone)]
pub struct Generator {
    net: Network,
    observers: Vec<Observer>,
    synth: Synthesis,
    morph: Vec<Morph>,
    omega_style: Vec<f64>,
    omega_override: Vec<Option<f64>>,
    mu: f64,
    k: f64,
    cycle: LimitCycle,
    sources: Vec<Vec<f64>>,
    active: Vec<Vec<bool>>,
    out: Vec<Vec<f64>>,
    last_good: Vec<Vec<f64>>,
    output_holds: u64,
    warnings: Vec<StabilityWarning>,
    channels: Vec<String>,
    style_names: Vec<String>,
}

impl Generator {
    /// One robot, no coupling to others.
    pub fn new(model: &SynergyModel, cfg: &CpgConfig) -> Result<Generator, GeneratorError> {
        Self::with_robots(model, cfg, 1, &CouplingGraph::none())
    }

    /// `robots` robots coupled by `graph`; every robot starts in style 0 at phase 0.
    pub fn with_robots(
        model: &SynergyModel,
        cfg: &CpgConfig,
        robots: usize,
        graph: &CouplingGraph,
    ) -> Result<Generator, GeneratorError> {
        if robots == 0 {
            return Err(GeneratorError::Invalid("at least one robot is needed".into()));
        }
        model.validate(Path::new("<model>"))?;
        let styles: Vec<&str> = model.styles.iter().map(|s| s.name.as_str()).collect();
        cfg.validate_for_model(Path::new("<config>"), model.n_sources(), &styles)?;
        let o = &cfg.oscillator;
        let k = o.k;
        // Reference frequency (style 0) and μ = λ/ω_ref (fixed point: the period depends on μ).
        let t0 = model.styles[0].period_s;
        let mut w_ref = o.omega0_rad_s.get(&model.styles[0].name).copied().unwrap_or(2.0 * std::f64::consts::PI / t0);
        if !o.omega0_rad_s.contains_key(&model.styles[0].name) {
            for _ in 0..6 {
                w_ref = calibrate_omega0(o.lambda / w_ref, k, t0)?;
            }
        }
        let mu = o.lambda / w_ref;
        let mut omega_style = Vec::with_capacity(model.styles.len());
        for st in &model.styles {
            let w = match o.omega0_rad_s.get(&st.name) {
                Some(&w) => w,
                None => calibrate_omega0(mu, k, st.period_s)?,
            };
            omega_style.push(w);
        }
        check_step(o, mu, &omega_style, model.n_sources())?;
        let params = VdpParams { lambda: mu * w_ref, k, omega0: w_ref };
        let cycle = LimitCycle::measure(params, 2048)?;
        let targets = ObserverTargets::from_model(model);
        let b = &cfg.observer;
        let observer = match b.kind {
            ObserverKind::Phase => Observer::Phase(PhaseObserver::new(
                &cycle,
                &targets,
                b.lut_size,
                b.max_harmonics,
                b.harmonic_energy_tol,
                b.amplitude_gain_max,
            )),
            // observers stored in the model (by `synergait observe`) for this very configuration
            ObserverKind::Svr | ObserverKind::KernelRidge
                if model.observers.as_ref().is_some_and(|s| s.oscillator == *o && s.observer == *b) =>
            {
                Observer::Rbf(model.observers.as_ref().map(|s| s.rbf.clone()).expect("checked above"))
            }
            ObserverKind::Svr => Observer::Rbf(RbfObserver::train(
                &cycle,
                b.training_samples,
                &targets,
                b.rbf_gamma,
                RbfTrainer::Svr { c: b.svr_c, epsilon: b.svr_epsilon },
                b.ridge,
                b.lut_size,
            )?),
            ObserverKind::KernelRidge => Observer::Rbf(RbfObserver::train(
                &cycle,
                b.training_samples,
                &targets,
                b.rbf_gamma,
                RbfTrainer::KernelRidge { mu: b.ridge },
                b.ridge,
                b.lut_size,
            )?),
        };
        let n = model.n_sources();
        let mut net = Network::new(robots, n, params, o.alpha, graph, o.max_step_s, cycle.states[0]);
        // The cycle's shape in the plane (y, ẏ/ω₀) is the same for every style and blend.
        let r_cycle = cycle.states.iter().map(|s| s.y.hypot(s.v / params.omega0)).fold(0.0, f64::max);
        net.set_divergence_bound(DIVERGENCE_FACTOR * r_cycle.max(cycle.amplitude));
        let synth = Synthesis::from_model(model);
        let sets = targets.delay_sets();
        let c = model.channels.len();
        let warnings = stability_warnings(params.lambda, k, n, o.alpha, robots, graph);
        let mut g = Generator {
            net,
            observers: vec![observer; robots],
            synth,
            morph: vec![Morph::new(model.styles.len(), 0, cfg.morph.time_constant_s); robots],
            omega_style,
            omega_override: vec![None; robots],
            mu,
            k,
            cycle,
            sources: vec![vec![0.0; sets * c * n]; robots],
            active: vec![vec![false; sets]; robots],
            out: vec![vec![0.0; c]; robots],
            last_good: vec![vec![0.0; c]; robots],
            output_holds: 0,
            warnings,
            channels: model.channels.clone(),
            style_names: model.styles.iter().map(|s| s.name.clone()).collect(),
        };
        for r in 0..robots {
            g.apply_frequency(r);
            g.synthesise(r);
            g.last_good[r].copy_from_slice(&g.out[r]);
        }
        Ok(g)
    }

    /// Stability conditions (../shared/reference/ALGORITHMS.md §4) the configuration violates (empty: none).
    pub fn stability_warnings(&self) -> &[StabilityWarning] {
        &self.warnings
    }
    /// Channel names of the outputs.
    pub fn channels(&self) -> &[String] {
        &self.channels
    }
    /// Number of robots.
    pub fn robots(&self) -> usize {
        self.net.robots()
    }
    /// Style index by name.
    pub fn style_index(&self, name: &str) -> Option<usize> {
        self.style_names.iter().position(|s| s == name)
    }
    /// ω₀ of each style, rad/s.
    pub fn style_omega0(&self) -> &[f64] {
        &self.omega_style
    }
    /// The reference limit cycle (style 0), with its measured period.
    pub fn limit_cycle(&self) -> &LimitCycle {
        &self.cycle
    }
    /// The oscillator network (read-only).
    pub fn network(&self) -> &Network {
        &self.net
    }
    /// The oscillator network, for pushes and coupling switches.
    pub fn network_mut(&mut self) -> &mut Network {
        &mut self.net
    }
    /// The style blend of a robot.
    pub fn morph(&self, robot: usize) -> &Morph {
        &self.morph[robot]
    }
    /// The style blend of a robot, to set targets (eq. 11–12).
    pub fn morph_mut(&mut self, robot: usize) -> &mut Morph {
        &mut self.morph[robot]
    }

    /// Set robot `robot`'s style target by name (smooth transition).
    pub fn set_style(&mut self, robot: usize, name: &str) -> Result<(), MorphError> {
        let s = self.style_index(name).ok_or_else(|| MorphError::UnknownStyle(name.to_string()))?;
        self.morph[robot].set_target_style(s)
    }

    /// Jump robot `robot` to style `s` at once (start-up; resets its units to phase 0 of that
    /// style's cycle).
    pub fn start_in_style(&mut self, robot: usize, s: usize) -> Result<(), MorphError> {
        self.morph[robot].set_target_style(s)?;
        self.morph[robot].snap();
        self.apply_frequency(robot);
        self.set_phase(robot, 0.0);
        Ok(())
    }

    /// Override (Some) or release (None) robot `robot`'s ω₀, rad/s: the frequency input of
    /// eq. 17. Non-finite or non-positive values are ignored.
    pub fn set_omega0(&mut self, robot: usize, omega0: Option<f64>) {
        if let Some(o) = self.omega_override.get_mut(robot) {
            *o = omega0.filter(|w| w.is_finite() && *w > 0.0);
        }
    }

    /// Current ω₀ of a robot, rad/s.
    pub fn omega0(&self, robot: usize) -> f64 {
        self.net.params(robot, 0).omega0
    }

    /// Put every unit of a robot on the limit cycle at time phase `phi` (cycles).
    pub fn set_phase(&mut self, robot: usize, phi: f64) {
        let n = self.cycle.states.len();
        let q = ((phi.rem_euclid(1.0) * n as f64).round() as usize) % n;
        let s = self.cycle.states[q];
        let scale = self.omega0(robot) / self.cycle.params.omega0;
        for u in 0..self.net.units() {
            self.net.set_state(robot, u, VdpState { y: s.y, v: s.v * scale });
        }
    }

    /// Time phase (cycles, `[0, 1)`) of unit `unit` of a robot, from the limit cycle's table.
    pub fn phase(&self, robot: usize, unit: usize) -> f64 {
        self.observers[robot].phase_of(self.net.state(robot, unit), self.omega0(robot))
    }

    /// The build-time step check with this generator's λ/ω₀, styles and units, for live edits.
    pub fn step_check(&self) -> StepCheck {
        StepCheck {
            mu: self.mu,
            omega_style: self.omega_style.clone(),
            styles: self.style_names.clone(),
            units: self.net.units(),
        }
    }

    /// Faults since construction.
    pub fn faults(&self) -> FaultReport {
        FaultReport {
            oscillator_resets: self.net.fault_count(),
            output_holds: self.output_holds,
            last: self.net.last_fault(),
        }
    }

    /// Robot `robot`'s oscillator resets since construction and the most recent one (see
    /// [`FaultReport`]; `(0, None)` for a robot out of range).
    pub fn robot_faults(&self, robot: usize) -> (u64, Option<Fault>) {
        self.net.robot_faults(robot)
    }

    fn apply_frequency(&mut self, r: usize) {
        let beta = self.morph[r].weights();
        let blended: f64 = beta.iter().zip(&self.omega_style).map(|(b, w)| b * w).sum();
        let w = self.omega_override[r].unwrap_or(blended);
        let w = if w.is_finite() && w > 0.0 { w } else { self.cycle.params.omega0 };
        self.net.set_robot_params(r, VdpParams { lambda: self.mu * w, k: self.k, omega0: w });
    }

    fn synthesise(&mut self, r: usize) -> bool {
        let w = self.omega0(r);
        let beta = self.morph[r].weights();
        self.synth.active_sets(beta, &mut self.active[r]);
        self.observers[r].eval(self.net.robot_states(r), w, self.k, &self.active[r], &mut self.sources[r]);
        self.synth.mix(beta, &self.sources[r], &mut self.out[r]);
        self.out[r].iter().all(|x| x.is_finite())
    }

    /// Advance every robot by `dt` seconds and return robot 0's joint targets (radians, the
    /// model's channels). Allocation-free; a non-finite or non-positive `dt` holds the state.
    pub fn tick(&mut self, dt: f64) -> &[f64] {
        self.advance(dt);
        &self.out[0]
    }

    /// Advance every robot by `dt` seconds (see [`Generator::tick`]).
    pub fn advance(&mut self, dt: f64) {
        let dt_ok = dt.is_finite() && dt > 0.0;
        for r in 0..self.net.robots() {
            if dt_ok {
                self.morph[r].step(dt);
            }
            self.apply_frequency(r);
        }
        self.net.step(if dt_ok { dt } else { 0.0 });
        let mut held = false;
        for r in 0..self.net.robots() {
            if self.synthesise(r) {
                self.last_good[r].copy_from_slice(&self.out[r]);
            } else {
                self.out[r].copy_from_slice(&self.last_good[r]);
                held = true;
            }
        }
        if held {
            self.output_holds += 1;
        }
    }

    /// Current joint targets of a robot, radians.
    pub fn targets(&self, robot: usize) -> &[f64] {
        &self.out[robot]
    }
}

/// Train the RBF observers (ε-SVR or kernel ridge, per `cfg.observer.kind`) of `model` for
/// `cfg`, for storing in the model file (`synergait observe`); the phase observer needs no
/// training and gives an error.
pub fn train_observers(
    model: &SynergyModel,
    cfg: &CpgConfig,
) -> Result<crate::synergy::model::StoredObservers, GeneratorError> {
    if cfg.observer.kind == ObserverKind::Phase {
        return Err(GeneratorError::Invalid(
            "observer.kind = \"phase\" needs no training: choose \"svr\" or \"kernel_ridge\"".into(),
        ));
    }
    let mut fresh = model.clone();
    fresh.observers = None;
    let g = Generator::new(&fresh, cfg)?;
    match &g.observers[0] {
        Observer::Rbf(rbf) => Ok(crate::synergy::model::StoredObservers {
            oscillator: cfg.oscillator.clone(),
            observer: cfg.observer.clone(),
            rbf: rbf.clone(),
        }),
        Observer::Phase(_) => Err(GeneratorError::Invalid("expected an RBF observer".into())),
    }
}
