//! A network of van der Pol units: `robots × units` oscillators, all-to-all velocity coupling
//! α inside each robot (eq. 10) plus directed edges between robots ([`CouplingGraph`]).
//!
//! Integration: classical RK4 over the whole network (the coupling is evaluated inside every
//! stage), fixed step; a tick longer than `max_step_s` is split into equal sub-steps. All
//! buffers are allocated in [`Network::new`]; [`Network::step`] allocates nothing.
//!
//! Safety: after every sub-step the states are checked. A robot whose state is non-finite or
//! outside the divergence bound is reset to its safe state (every unit at the upward zero
//! crossing of its limit cycle, in phase) and a [`Fault`] is recorded. The bound is a radius in
//! the normalised plane `(y, ẏ/ω₀)` ([`Network::set_divergence_bound`]; the generator sets
//! [`DIVERGENCE_FACTOR`] × the limit cycle's largest radius): a van der Pol unit off its cycle
//! only returns towards it, and its bounded coupling inputs cannot carry it far beyond, so a
//! state out there is the integration diverging (e.g. an RK4 sub-step too long for the
//! oscillators' rates), not a kick. Without a bound set, `10³ · 2√k` applies to `|y|` and
//! `|ẏ|/ω₀`.

use super::coupling::CouplingGraph;
use super::oscillator::{VdpParams, VdpState};

/// How far beyond its limit cycle an oscillator may be before it counts as diverging: the bound
/// the generator sets is this times the cycle's largest radius in the normalised plane
/// `(y, ẏ/ω₀)` (a kick of the state to 6× the amplitude still returns without a fault).
pub const DIVERGENCE_FACTOR: f64 = 10.0;

/// Something the network detected and repaired.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    /// Robot that was reset.
    pub robot: usize,
    /// The first unit of that robot found non-finite or out of bounds.
    pub unit: usize,
    /// Network time at detection, seconds.
    pub time_s: f64,
    /// True if a state was NaN/∞, false if it was only out of bounds.
    pub non_finite: bool,
    /// That unit's radius in the normalised plane `(y, ẏ/ω₀)` (dimensionless; NaN or ∞ for a
    /// non-finite state).
    pub radius: f64,
    /// The bound it crossed, same units (see [`Network::divergence_bound`]).
    pub bound: f64,
}

impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.non_finite {
            write!(f, "robot {} oscillator {} became non-finite at t = {:.3} s", self.robot, self.unit, self.time_s)
        } else {
            write!(
                f,
                "robot {} oscillator {} diverged at t = {:.3} s: radius {:.4e} in the plane (y, ẏ/ω₀), beyond the bound {:.3}",
                self.robot, self.unit, self.time_s, self.radius, self.bound
            )
        }
    }
}

/// The oscillator network of one or more robots.
#[derive(Debug, Clone)]
pub struct Network {
    robots: usize,
    units: usize,
    params: Vec<VdpParams>,
    alpha: Vec<f64>,
    edges: Vec<(usize, usize, f64)>,
    external_gain: f64,
    /// Scheduled onset of the coupling between robots: (start, ramp), s of network time.
    onset: Option<(f64, f64)>,
    state: Vec<VdpState>,
    safe: Vec<VdpState>,
    k1: Vec<VdpState>,
    k2: Vec<VdpState>,
    k3: Vec<VdpState>,
    k4: Vec<VdpState>,
    tmp: Vec<VdpState>,
    max_step_s: f64,
    /// Divergence bound: a radius in the plane (y, ẏ/ω₀); `None`: the legacy per-axis bound.
    bound: Option<f64>,
    time_s: f64,
    faults: u64,
    last_fault: Option<Fault>,
    /// Per robot: faults detected and the most recent one.
    robot_faults: Vec<(u64, Option<Fault>)>,
}

/// Derivative of the whole network into `out` (no allocation).
#[allow(clippy::too_many_arguments, clippy::needless_range_loop)]
fn deriv(
    robots: usize,
    units: usize,
    params: &[VdpParams],
    alpha: &[f64],
    edges: &[(usize, usize, f64)],
    ext: f64,
    s: &[VdpState],
    out: &mut [VdpState],
) {
    for r in 0..robots {
        let base = r * units;
        let mut vsum = 0.0;
        for j in 0..units {
            vsum += s[base + j].v;
        }
        let a = alpha[r];
        for j in 0..units {
            let i = base + j;
            let u = a * (vsum - units as f64 * s[i].v);
            out[i] = VdpState { y: s[i].v, v: params[i].accel(s[i], u) };
        }
    }
    if ext != 0.0 {
        for &(from, to, k) in edges {
            out[to].v += ext * k * (s[from].v - s[to].v);
        }
    }
}

/// The edges of `graph` between oscillators of `robots × units` as (from, to, strength) over
/// flat oscillator indices; edges naming a robot or unit out of range, or with a non-finite
/// strength, are left out.
fn edges_of(graph: &CouplingGraph, robots: usize, units: usize) -> Vec<(usize, usize, f64)> {
    graph
        .edges
        .iter()
        .filter(|e| {
            e.from_robot < robots
                && e.to_robot < robots
                && e.from_unit < units
                && e.to_unit < units
                && e.strength.is_finite()
        })
        .map(|e| (e.from_robot * units + e.from_unit, e.to_robot * units + e.to_unit, e.strength))
        .collect()
}

impl Network {
    /// A network of `robots` robots with `units` units each, all with `params`, internal
    /// coupling `alpha` (1/s), inter-robot `graph` (edges out of range are ignored), sub-step
    /// limit `max_step_s` (s). `safe` is the per-unit reset state (normally the upward zero
    /// crossing of the limit cycle); every unit starts there.
    pub fn new(
        robots: usize,
        units: usize,
        params: VdpParams,
        alpha: f64,
        graph: &CouplingGraph,
        max_step_s: f64,
        safe: VdpState,
    ) -> Network {
        let n = robots * units;
        let edges = edges_of(graph, robots, units);
        let z = vec![VdpState::default(); n];
        Network {
            robots,
            units,
            params: vec![params; n],
            alpha: vec![alpha; robots],
            edges,
            external_gain: 1.0,
            onset: None,
            state: vec![safe; n],
            safe: vec![safe; n],
            k1: z.clone(),
            k2: z.clone(),
            k3: z.clone(),
            k4: z.clone(),
            tmp: z,
            max_step_s: if max_step_s.is_finite() && max_step_s > 0.0 { max_step_s } else { 0.004 },
            bound: None,
            time_s: 0.0,
            faults: 0,
            last_fault: None,
            robot_faults: vec![(0, None); robots],
        }
    }

    /// Number of robots.
    pub fn robots(&self) -> usize {
        self.robots
    }
    /// Units per robot.
    pub fn units(&self) -> usize {
        self.units
    }
    /// Network time, seconds since construction.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }
    /// State of unit `unit` of robot `robot`.
    pub fn state(&self, robot: usize, unit: usize) -> VdpState {
        self.state[robot * self.units + unit]
    }
    /// States of one robot's units.
    pub fn robot_states(&self, robot: usize) -> &[VdpState] {
        &self.state[robot * self.units..(robot + 1) * self.units]
    }
    /// Overwrite a unit's state (e.g. a push). Non-finite values are caught at the next step.
    pub fn set_state(&mut self, robot: usize, unit: usize, s: VdpState) {
        if let Some(x) = self.state.get_mut(robot * self.units + unit) {
            *x = s;
        }
    }
    /// Parameters of a unit.
    pub fn params(&self, robot: usize, unit: usize) -> VdpParams {
        self.params[robot * self.units + unit]
    }
    /// Set the parameters of every unit of a robot (invalid parameters are ignored, returns
    /// false).
    pub fn set_robot_params(&mut self, robot: usize, p: VdpParams) -> bool {
        if !p.is_valid() || robot >= self.robots {
            return false;
        }
        for x in &mut self.params[robot * self.units..(robot + 1) * self.units] {
            *x = p;
        }
        true
    }
    /// Internal coupling α of a robot, 1/s.
    pub fn set_alpha(&mut self, robot: usize, alpha: f64) {
        if let Some(a) = self.alpha.get_mut(robot) {
            if alpha.is_finite() && alpha >= 0.0 {
                *a = alpha;
            }
        }
    }
    /// Internal coupling α of a robot, 1/s (`NaN` for a robot out of range).
    pub fn alpha(&self, robot: usize) -> f64 {
        self.alpha.get(robot).copied().unwrap_or(f64::NAN)
    }
    /// Number of edges between robots.
    pub fn edge_count(&self) -> usize {
        self.edges.len()
    }
    /// Strength of edge `i` between robots (graph order, out-of-range edges dropped), 1/s.
    pub fn edge_strength(&self, i: usize) -> Option<f64> {
        self.edges.get(i).map(|e| e.2)
    }
    /// Sending and receiving robot of edge `i` between robots (graph order).
    pub fn edge_robots(&self, i: usize) -> Option<(usize, usize)> {
        self.edges.get(i).map(|e| (e.0 / self.units, e.1 / self.units))
    }
    /// Set the strength of edge `i` between robots alone, 1/s (e.g. by the distance between
    /// the two robots). Allocation-free. A non-finite or negative value, or an edge out of
    /// range, is ignored and returns false.
    pub fn set_edge_strength(&mut self, i: usize, strength: f64) -> bool {
        match self.edges.get_mut(i) {
            Some(e) if strength.is_finite() && strength >= 0.0 => {
                e.2 = strength;
                true
            }
            _ => false,
        }
    }
    /// Replace the coupling graph between robots (set-up: allocates; edges out of range are
    /// ignored, as in [`Network::new`]).
    pub fn set_graph(&mut self, graph: &CouplingGraph) {
        let (robots, units) = (self.robots, self.units);
        self.edges = edges_of(graph, robots, units);
    }
    /// Set the strength of every edge between robots, 1/s (live `coupling.strength`; the
    /// graph's shape stays). Allocation-free. A non-finite or negative value is ignored and
    /// returns false.
    pub fn set_coupling_strength(&mut self, strength: f64) -> bool {
        if !(strength.is_finite() && strength >= 0.0) {
            return false;
        }
        for e in &mut self.edges {
            e.2 = strength;
        }
        true
    }
    /// Switch the coupling between robots on or off (inside robots it stays on).
    /// Clears a scheduled onset ([`Network::set_coupling_onset`]).
    pub fn set_external(&mut self, on: bool) {
        self.onset = None;
        self.external_gain = if on { 1.0 } else { 0.0 };
    }
    /// Scale every edge between robots by `gain` (clamped to `[0, 1]`; e.g. a smooth onset).
    /// Clears a scheduled onset ([`Network::set_coupling_onset`]).
    pub fn set_external_gain(&mut self, gain: f64) {
        self.onset = None;
        self.external_gain = if gain.is_finite() { gain.clamp(0.0, 1.0) } else { 0.0 };
    }
    /// Schedules the coupling between robots to switch on at network time `start_s` (s, see
    /// [`Network::time_s`]), its gain rising 0 → 1 as a C¹ smoothstep over `ramp_s` (s; 0: a
    /// step), so the coupling force does not jump. The gain is updated before every RK4
    /// sub-step; until `start_s` the robots are uncoupled.
    pub fn set_coupling_onset(&mut self, start_s: f64, ramp_s: f64) {
        let start = if start_s.is_finite() { start_s } else { 0.0 };
        let ramp = if ramp_s.is_finite() && ramp_s > 0.0 { ramp_s } else { 0.0 };
        self.onset = Some((start, ramp));
        self.update_onset();
    }
    /// The present gain of the coupling between robots, `[0, 1]`.
    pub fn external_gain(&self) -> f64 {
        self.external_gain
    }
    fn update_onset(&mut self) {
        if let Some((start, ramp)) = self.onset {
            let x = if ramp > 0.0 {
                ((self.time_s - start) / ramp).clamp(0.0, 1.0)
            } else if self.time_s >= start {
                1.0
            } else {
                0.0
            };
            self.external_gain = x * x * (3.0 - 2.0 * x);
        }
    }
    /// Sets the divergence bound: a radius in the normalised plane `(y, ẏ/ω₀)` (dimensionless)
    /// beyond which a unit counts as diverging (see the module docs). A non-finite or
    /// non-positive value is ignored and returns false.
    pub fn set_divergence_bound(&mut self, radius: f64) -> bool {
        if !(radius.is_finite() && radius > 0.0) {
            return false;
        }
        self.bound = Some(radius);
        true
    }

    /// The divergence bound in the plane `(y, ẏ/ω₀)`, if one is set.
    pub fn divergence_bound(&self) -> Option<f64> {
        self.bound
    }

    /// Faults detected so far.
    pub fn fault_count(&self) -> u64 {
        self.faults
    }
    /// The most recent fault.
    pub fn last_fault(&self) -> Option<Fault> {
        self.last_fault
    }

    /// Faults detected so far on robot `robot`'s oscillators, and the most recent of them
    /// (`(0, None)` for a robot out of range).
    pub fn robot_faults(&self, robot: usize) -> (u64, Option<Fault>) {
        self.robot_faults.get(robot).copied().unwrap_or((0, None))
    }

    /// Reset a robot's units to the safe state.
    pub fn reset_robot(&mut self, robot: usize) {
        let r = robot * self.units..((robot + 1) * self.units).min(self.state.len());
        for i in r {
            self.state[i] = self.safe[i];
        }
    }

    fn rk4(&mut self, h: f64) {
        let (r, u, e) = (self.robots, self.units, self.external_gain);
        deriv(r, u, &self.params, &self.alpha, &self.edges, e, &self.state, &mut self.k1);
        for i in 0..self.state.len() {
            self.tmp[i] =
                VdpState { y: self.state[i].y + 0.5 * h * self.k1[i].y, v: self.state[i].v + 0.5 * h * self.k1[i].v };
        }
        deriv(r, u, &self.params, &self.alpha, &self.edges, e, &self.tmp, &mut self.k2);
        for i in 0..self.state.len() {
            self.tmp[i] =
                VdpState { y: self.state[i].y + 0.5 * h * self.k2[i].y, v: self.state[i].v + 0.5 * h * self.k2[i].v };
        }
        deriv(r, u, &self.params, &self.alpha, &self.edges, e, &self.tmp, &mut self.k3);
        for i in 0..self.state.len() {
            self.tmp[i] = VdpState { y: self.state[i].y + h * self.k3[i].y, v: self.state[i].v + h * self.k3[i].v };
        }
        deriv(r, u, &self.params, &self.alpha, &self.edges, e, &self.tmp, &mut self.k4);
        for i in 0..self.state.len() {
            let s = &mut self.state[i];
            s.y += h / 6.0 * (self.k1[i].y + 2.0 * self.k2[i].y + 2.0 * self.k3[i].y + self.k4[i].y);
            s.v += h / 6.0 * (self.k1[i].v + 2.0 * self.k2[i].v + 2.0 * self.k3[i].v + self.k4[i].v);
        }
    }

    /// Check and repair; returns the number of robots reset.
    fn guard(&mut self) -> usize {
        let mut resets = 0;
        for r in 0..self.robots {
            let mut first: Option<(usize, bool, f64, f64)> = None;
            for j in 0..self.units {
                let i = r * self.units + j;
                let s = self.state[i];
                let p = self.params[i];
                let radius = (s.y * s.y + (s.v / p.omega0) * (s.v / p.omega0)).sqrt();
                let (out, bound) = match self.bound {
                    Some(b) => (radius > b, b),
                    None => {
                        let lim = 1e3 * 2.0 * p.k.sqrt();
                        (s.y.abs() > lim || s.v.abs() > lim * p.omega0, lim)
                    }
                };
                if !s.is_finite() {
                    first = Some((j, true, radius, bound));
                    break;
                } else if out && first.is_none() {
                    first = Some((j, false, radius, bound));
                }
            }
            if let Some((unit, non_finite, radius, bound)) = first {
                self.reset_robot(r);
                self.faults += 1;
                let fault = Fault { robot: r, unit, time_s: self.time_s, non_finite, radius, bound };
                self.last_fault = Some(fault);
                if let Some(rf) = self.robot_faults.get_mut(r) {
                    *rf = (rf.0 + 1, Some(fault));
                }
                resets += 1;
            }
        }
        resets
    }

    /// Advance by `dt` seconds (sub-stepped at `max_step_s`, at most 1000 sub-steps; a
    /// non-finite or non-positive `dt` does nothing). Returns the number of robots reset by
    /// the safety check.
    pub fn step(&mut self, dt: f64) -> usize {
        let mut resets = self.guard();
        if !(dt.is_finite() && dt > 0.0) {
            return resets;
        }
        let n = ((dt / self.max_step_s).ceil() as usize).clamp(1, 1000);
        let h = dt / n as f64;
        for _ in 0..n {
            self.update_onset();
            self.rk4(h);
            self.time_s += h;
            resets += self.guard();
        }
        resets
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::cpg::Topology;
    use crate::cpg::oscillator::LimitCycle;

    fn p() -> VdpParams {
        VdpParams { lambda: 1.0, k: 1.0, omega0: 5.8 }
    }

    #[test]
    fn internal_coupling_synchronises_units() {
        let c = LimitCycle::measure(p(), 100).unwrap();
        let mut net = Network::new(1, 3, p(), 0.5, &CouplingGraph::none(), 0.004, c.states[0]);
        net.set_state(0, 1, c.states[33]);
        net.set_state(0, 2, c.states[70]);
        for _ in 0..(20.0 / 0.008) as usize {
            net.step(0.008);
        }
        let s = net.robot_states(0);
        assert!((s[0].y - s[1].y).abs() < 1e-3 && (s[0].y - s[2].y).abs() < 1e-3, "{s:?}");
    }

    #[test]
    fn a_scheduled_onset_keeps_robots_apart_until_it_then_locks_them() {
        let c = LimitCycle::measure(p(), 100).unwrap();
        let g = CouplingGraph::from_topology(Topology::Leader, 2, 0, 8.0);
        let mut net = Network::new(2, 1, p(), 0.0, &g, 0.004, c.states[0]);
        net.set_state(1, 0, c.states[50]);
        net.set_coupling_onset(4.0, 0.5);
        assert_eq!(net.external_gain(), 0.0);
        let apart = |n: &Network| (n.state(0, 0).y - n.state(1, 0).y).abs() + (n.state(0, 0).v - n.state(1, 0).v).abs();
        for _ in 0..(3.9 / 0.008) as usize {
            net.step(0.008);
        }
        assert_eq!(net.external_gain(), 0.0);
        assert!(apart(&net) > 0.5, "uncoupled before the onset: {}", apart(&net));
        for _ in 0..(0.35 / 0.008) as usize {
            net.step(0.008);
        }
        let g = net.external_gain();
        assert!(g > 0.0 && g < 1.0, "ramping: {g}");
        for _ in 0..(10.0 / 0.008) as usize {
            net.step(0.008);
        }
        assert_eq!(net.external_gain(), 1.0);
        assert!(apart(&net) < 1e-3, "locked after the onset: {}", apart(&net));
        // An explicit gain replaces the schedule.
        net.set_external_gain(0.25);
        net.step(0.008);
        assert_eq!(net.external_gain(), 0.25);
    }

    #[test]
    fn without_coupling_units_stay_apart() {
        let c = LimitCycle::measure(p(), 100).unwrap();
        let mut net = Network::new(1, 3, p(), 0.0, &CouplingGraph::none(), 0.004, c.states[0]);
        net.set_state(0, 1, c.states[50]);
        for _ in 0..2500 {
            net.step(0.008);
        }
        assert!((net.state(0, 0).y - net.state(0, 1).y).abs() > 0.5);
    }

    #[test]
    fn leader_is_not_affected_by_followers() {
        let c = LimitCycle::measure(p(), 100).unwrap();
        let g = CouplingGraph::from_topology(Topology::Leader, 2, 0, 2.0);
        let mut a = Network::new(2, 3, p(), 1.0, &g, 0.004, c.states[0]);
        let mut solo = Network::new(1, 3, p(), 1.0, &CouplingGraph::none(), 0.004, c.states[0]);
        for u in 0..3 {
            a.set_state(1, u, c.states[40]);
        }
        for _ in 0..4000 {
            a.step(0.008);
            solo.step(0.008);
        }
        assert_eq!(a.state(0, 0), solo.state(0, 0));
        assert!(
            (a.state(1, 0).y - a.state(0, 0).y).abs() < 1e-2,
            "follower locked: {:?} vs {:?}",
            a.state(1, 0),
            a.state(0, 0)
        );
    }

    #[test]
    fn coupling_strength_can_be_set_and_zero_decouples() {
        let c = LimitCycle::measure(p(), 100).unwrap();
        let g = CouplingGraph::from_topology(Topology::Leader, 3, 0, 2.0);
        let mut a = Network::new(3, 3, p(), 1.0, &g, 0.004, c.states[0]);
        assert_eq!(a.edge_count(), 2);
        assert!(!a.set_coupling_strength(f64::NAN) && !a.set_coupling_strength(-1.0));
        assert_eq!(a.edge_strength(1), Some(2.0));
        assert!(a.set_coupling_strength(0.0));
        assert_eq!(a.edge_strength(0), Some(0.0));
        for u in 0..3 {
            a.set_state(1, u, c.states[40]);
        }
        for _ in 0..2000 {
            a.step(0.008);
        }
        assert!((a.state(1, 0).y - a.state(0, 0).y).abs() > 0.3, "strength 0: no lock");
        assert!(a.set_coupling_strength(4.0));
        for _ in 0..4000 {
            a.step(0.008);
        }
        assert!((a.state(1, 0).y - a.state(0, 0).y).abs() < 1e-2, "strength 4: locked");
    }

    #[test]
    fn non_finite_state_is_detected_and_reset() {
        let c = LimitCycle::measure(p(), 100).unwrap();
        let mut net = Network::new(2, 3, p(), 1.0, &CouplingGraph::none(), 0.004, c.states[0]);
        net.step(0.1);
        net.set_state(1, 2, VdpState { y: f64::NAN, v: 0.0 });
        let r = net.step(0.008);
        assert_eq!(r, 1);
        assert_eq!(net.fault_count(), 1);
        assert_eq!(net.last_fault().unwrap().robot, 1);
        assert_eq!(net.robot_faults(0), (0, None), "robot 0 is untouched");
        assert_eq!(net.robot_faults(1).0, 1);
        assert_eq!(net.robot_faults(1).1.map(|f| f.unit), Some(2));
        assert!(net.last_fault().unwrap().non_finite);
        assert!(net.robot_states(1).iter().all(|s| s.is_finite()));
        assert!(net.robot_states(0).iter().all(|s| s.is_finite() && s.y != c.states[0].y));
        net.set_state(0, 0, VdpState { y: 1e9, v: 0.0 });
        net.step(0.008);
        assert_eq!(net.fault_count(), 2);
        assert!(!net.last_fault().unwrap().non_finite);
        // Bad dt does nothing.
        let before = net.state(0, 0);
        net.step(f64::NAN);
        net.step(-1.0);
        assert_eq!(before, net.state(0, 0));
    }

    #[test]
    fn a_diverging_integration_is_caught_at_the_bound_and_a_kick_is_not() {
        let c = LimitCycle::measure(p(), 100).unwrap();
        let r_cycle = c.states.iter().map(|s| (s.y * s.y + (s.v / p().omega0).powi(2)).sqrt()).fold(0.0, f64::max);
        let bound = DIVERGENCE_FACTOR * r_cycle;
        // α = 400 1/s over 3 units with 4 ms sub-steps: z·h ≈ 4.8, beyond RK4's stability limit.
        let mut net = Network::new(1, 3, p(), 400.0, &CouplingGraph::none(), 0.004, c.states[0]);
        assert!(net.set_divergence_bound(bound) && !net.set_divergence_bound(f64::NAN));
        net.set_state(0, 1, c.states[30]);
        let mut ticks = 0;
        while net.fault_count() == 0 && ticks < 100 {
            net.step(0.008);
            ticks += 1;
        }
        let f = net.last_fault().expect("the divergence is detected");
        assert!(!f.non_finite, "caught while still finite: {f:?}");
        assert!(f.radius > bound && f.bound == bound && f.radius < 1e6 * bound, "{f:?}");
        assert!(ticks < 20, "caught within {ticks} ticks");
        assert!(f.to_string().contains("diverged") && f.to_string().contains("robot 0"), "{f}");
        // The same kick as the generator's test (6× the amplitude) on a stable network: no fault.
        let mut ok = Network::new(1, 3, p(), 2.0, &CouplingGraph::none(), 0.004, c.states[0]);
        ok.set_divergence_bound(bound);
        ok.set_state(0, 0, VdpState { y: 6.0, v: -60.0 });
        for _ in 0..2000 {
            ok.step(0.008);
        }
        assert_eq!(ok.fault_count(), 0);
    }
}
