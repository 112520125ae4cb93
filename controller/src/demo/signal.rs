//! Resampling, gait-cycle detection and cycle averaging on channel × frame matrices.

use nalgebra::DMatrix;
use std::f64::consts::PI;

/// Cubic Hermite interpolation of one channel sampled at strictly increasing `times` (s),
/// evaluated at `t` (clamped to the sampled range). Slopes are centred finite differences
/// (one-sided at the ends), so uniform samples give Catmull–Rom; two samples give linear.
pub fn interp(times: &[f64], ys: &[f64], t: f64) -> f64 {
    let n = times.len();
    if n == 0 {
        return f64::NAN;
    }
    if n == 1 || t <= times[0] {
        return ys[0];
    }
    if t >= times[n - 1] {
        return ys[n - 1];
    }
    // binary search for the interval [k, k+1]
    let k = match times.binary_search_by(|a| a.partial_cmp(&t).unwrap_or(std::cmp::Ordering::Less)) {
        Ok(k) => return ys[k],
        Err(k) => k - 1,
    };
    let slope = |i: usize| -> f64 {
        if i == 0 {
            (ys[1] - ys[0]) / (times[1] - times[0])
        } else if i == n - 1 {
            (ys[n - 1] - ys[n - 2]) / (times[n - 1] - times[n - 2])
        } else {
            (ys[i + 1] - ys[i - 1]) / (times[i + 1] - times[i - 1])
        }
    };
    let h = times[k + 1] - times[k];
    let s = (t - times[k]) / h;
    let (m0, m1) = (slope(k) * h, slope(k + 1) * h);
    let (s2, s3) = (s * s, s * s * s);
    (2.0 * s3 - 3.0 * s2 + 1.0) * ys[k] + (s3 - 2.0 * s2 + s) * m0 + (-2.0 * s3 + 3.0 * s2) * ys[k + 1] + (s3 - s2) * m1
}

/// Resample the rows of `data` (columns at strictly increasing `times`, s) onto the uniform
/// grid `times[0] + j / rate_hz`, `j = 0..`, up to and including `times[last]` (within 1e-6
/// samples; values past the end are clamped to the last sample).
pub fn resample(data: &DMatrix<f64>, times: &[f64], rate_hz: f64) -> DMatrix<f64> {
    let n = times.len();
    if n == 0 {
        return DMatrix::zeros(data.nrows(), 0);
    }
    let span = times[n - 1] - times[0];
    let m = (span * rate_hz + 1e-6).floor() as usize + 1;
    let mut out = DMatrix::zeros(data.nrows(), m);
    let mut row = vec![0.0; n];
    for r in 0..data.nrows() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = data[(r, c)];
        }
        for j in 0..m {
            out[(r, j)] = interp(times, &row, times[0] + j as f64 / rate_hz);
        }
    }
    out
}

/// Gait cycles found in a clip.
#[derive(Debug, Clone, PartialEq)]
pub struct Cycles {
    /// Gait period (double step), s, from the autocorrelation peak refined to sub-sample;
    /// `None` if no peak in 0.5–2.5 s was found.
    pub period_s: Option<f64>,
    /// Autocorrelation value at the period (1 = perfectly periodic), if found.
    pub periodicity: Option<f64>,
    /// Cycle boundaries as (rounded) frame indices into the clip, ascending; every boundary is
    /// at the same phase (0 = maximum of the fundamental) of [`Cycles::reference_channel`].
    pub boundaries: Vec<usize>,
    /// The same boundaries in seconds from the clip start (sub-sample precision).
    pub boundary_times_s: Vec<f64>,
    /// Per interval `boundaries[k]..boundaries[k+1]`: whether it is an accepted whole cycle
    /// (periodicity ≥ [`CycleOptions::min_periodicity`], duration within 0.75–1.33 periods and
    /// gait amplitude ≥ 35 % of the clip's median).
    pub whole: Vec<bool>,
    /// Channel whose first-harmonic phase defines the boundaries.
    pub reference_channel: Option<String>,
    /// Intervals not accepted as whole cycles: (interval index into [`Cycles::whole`], why).
    pub rejected: Vec<(usize, String)>,
    /// When no clear period lies in the plausible range: a clear repetition outside it (period
    /// s, autocorrelation ≥ 0.5), which suggests a wrong `Frame Time:` in a BVH header.
    pub implausible_period_s: Option<(f64, f64)>,
}

impl Cycles {
    /// No cycles.
    pub fn none() -> Self {
        Cycles {
            period_s: None,
            periodicity: None,
            boundaries: vec![],
            boundary_times_s: vec![],
            whole: vec![],
            reference_channel: None,
            rejected: vec![],
            implausible_period_s: None,
        }
    }
    /// Number of accepted whole cycles.
    pub fn count(&self) -> usize {
        self.whole.iter().filter(|w| **w).count()
    }
    /// Accepted whole cycles as (start, end) times in seconds.
    pub fn whole_cycles_s(&self) -> Vec<(f64, f64)> {
        self.whole
            .iter()
            .enumerate()
            .filter(|(_, w)| **w)
            .map(|(k, _)| (self.boundary_times_s[k], self.boundary_times_s[k + 1]))
            .collect()
    }
}

/// Settings of [`detect_cycles`].
#[derive(Debug, Clone, PartialEq)]
pub struct CycleOptions {
    /// Shortest plausible gait period, s (0.5).
    pub min_period_s: f64,
    /// Longest plausible gait period, s (2.5).
    pub max_period_s: f64,
    /// Prefix of the channels to take the phase reference from (`"l_hip."`); the channel with
    /// the largest first-harmonic amplitude among them is used (all channels if none match).
    pub reference_prefix: String,
    /// Channels the period is measured on (prefix match): by default the legs (hips, knees,
    /// ankles), as arm and trunk channels of stylised clips carry slow non-gait motion; all
    /// channels if none match.
    pub period_prefixes: Vec<String>,
    /// Minimum autocorrelation at the period for any cycle to be accepted as whole (0.4):
    /// below it the period is still reported but the clip is not treated as a steady gait.
    pub min_periodicity: f64,
}

impl Default for CycleOptions {
    fn default() -> Self {
        CycleOptions {
            min_period_s: 0.5,
            max_period_s: 2.5,
            reference_prefix: "l_hip.".into(),
            min_periodicity: 0.4,
            period_prefixes: ["l_hip.", "r_hip.", "l_knee.", "r_knee.", "l_ankle.", "r_ankle."]
                .map(String::from)
                .to_vec(),
        }
    }
}

/// Normalised multichannel autocorrelation `r(L) = [Σ_c Σ_t x_c(t) x_c(t+L) / (N−L)] /
/// [Σ_c Σ_t x_c(t)² / N]` of the mean-removed rows, for lags `0..=max_lag`.
pub fn autocorrelation(data: &DMatrix<f64>, max_lag: usize) -> Vec<f64> {
    let n = data.ncols();
    let mut x = data.clone();
    for mut r in x.row_iter_mut() {
        let m = r.mean();
        r.add_scalar_mut(-m);
    }
    let e0: f64 = x.iter().map(|v| v * v).sum::<f64>() / n.max(1) as f64;
    let mut out = Vec::with_capacity(max_lag + 1);
    for l in 0..=max_lag.min(n.saturating_sub(1)) {
        let mut s = 0.0;
        for r in 0..x.nrows() {
            for t in 0..n - l {
                s += x[(r, t)] * x[(r, t + l)];
            }
        }
        out.push(if e0 > 0.0 { s / (n - l) as f64 / e0 } else { 0.0 });
    }
    out
}

/// Subtract from each row its centred moving average over `width` samples (truncated at the
/// ends): a high-pass that keeps periods shorter than `width` and removes slow drifts
/// (start/stop, posture changes).
pub fn highpass(data: &DMatrix<f64>, width: usize) -> DMatrix<f64> {
    let n = data.ncols();
    let h = width / 2;
    let mut out = data.clone();
    for r in 0..data.nrows() {
        let mut cs = vec![0.0; n + 1];
        for t in 0..n {
            cs[t + 1] = cs[t] + data[(r, t)];
        }
        for t in 0..n {
            let (a, b) = (t.saturating_sub(h), (t + h + 1).min(n));
            out[(r, t)] = data[(r, t)] - (cs[b] - cs[a]) / (b - a) as f64;
        }
    }
    out
}

/// Period (s) and autocorrelation value, measured on the [`CycleOptions::period_prefixes`]
/// channels after a [`highpass`] of one `max_period_s`: the first autocorrelation peak within
/// the plausible range whose value is ≥ 80 % of the best peak there, refined by a parabola
/// through the peak and its neighbours. Lags are limited to 75 % of the clip.
pub fn detect_period(data: &DMatrix<f64>, names: &[String], rate_hz: f64, opts: &CycleOptions) -> Option<(f64, f64)> {
    let rows: Vec<usize> = (0..data.nrows())
        .filter(|&r| names.get(r).is_some_and(|s| opts.period_prefixes.iter().any(|p| s.starts_with(p.as_str()))))
        .collect();
    let sel = if rows.is_empty() { data.clone() } else { data.select_rows(rows.iter()) };
    let data = &highpass(&sel, (opts.max_period_s * rate_hz).round().max(1.0) as usize);
    let n = data.ncols();
    if n < 8 || rate_hz.is_nan() || rate_hz <= 0.0 {
        return None;
    }
    let lmin = ((opts.min_period_s * rate_hz).floor() as usize).max(2);
    let lmax = ((opts.max_period_s * rate_hz).ceil() as usize).min(n * 3 / 4);
    if lmax <= lmin + 1 {
        return None;
    }
    let r = autocorrelation(data, lmax + 1);
    let mut peaks = Vec::new();
    for l in lmin..=lmax.min(r.len().saturating_sub(2)) {
        if l >= 1 && r[l] > r[l - 1] && r[l] >= r[l + 1] && r[l] > 0.0 {
            peaks.push(l);
        }
    }
    let best = peaks.iter().map(|&l| r[l]).fold(f64::NEG_INFINITY, f64::max);
    let &l = peaks.iter().find(|&&l| r[l] >= 0.8 * best)?;
    let (a, b, c) = (r[l - 1], r[l], r[l + 1]);
    let den = a - 2.0 * b + c;
    let d = if den < 0.0 { (0.5 * (a - c) / den).clamp(-0.5, 0.5) } else { 0.0 };
    let val = b - 0.25 * (a - c) * d;
    Some(((l as f64 + d) / rate_hz, val))
}

/// Detect gait cycles: period by [`detect_period`], then boundaries where the first-harmonic
/// phase of the reference channel (sliding one-period window) passes 0 mod 2π. A clip too short
/// for that to find a whole cycle (one cycle of a loop, one cycle and a part) gets its one best
/// closing cycle from [`short_clip_cycle`].
pub fn detect_cycles(data: &DMatrix<f64>, names: &[String], rate_hz: f64, opts: &CycleOptions) -> Cycles {
    let steady = steady_cycles(data, names, rate_hz, opts);
    if steady.count() > 0 {
        return steady;
    }
    match short_clip_cycle(data, names, rate_hz, opts) {
        Some((start, period, fit)) => Cycles {
            period_s: Some(period),
            periodicity: Some(fit),
            boundaries: vec![(start * rate_hz).round() as usize, ((start + period) * rate_hz).round() as usize],
            boundary_times_s: vec![start, start + period],
            whole: vec![true],
            reference_channel: steady.reference_channel,
            rejected: vec![],
            implausible_period_s: None,
        },
        None if steady.period_s.is_none() || steady.periodicity.is_some_and(|v| v < opts.min_periodicity) => {
            // Is there a clear repetition outside human walking (a wrong frame time)?
            let wide = CycleOptions {
                min_period_s: opts.min_period_s / 5.0,
                max_period_s: opts.max_period_s * 5.0,
                ..opts.clone()
            };
            let implausible = detect_period(data, names, rate_hz, &wide)
                .filter(|&(p, v)| v >= 0.5 && !(opts.min_period_s..=opts.max_period_s).contains(&p));
            Cycles { implausible_period_s: implausible, ..steady }
        }
        None => steady,
    }
}

/// Rows of `data` whose names start with one of `prefixes` (all rows if none match).
fn select(data: &DMatrix<f64>, names: &[String], prefixes: &[String]) -> DMatrix<f64> {
    let rows: Vec<usize> = (0..data.nrows())
        .filter(|&r| names.get(r).is_some_and(|s| prefixes.iter().any(|p| s.starts_with(p.as_str()))))
        .collect();
    if rows.is_empty() {
        data.clone()
    } else {
        data.select_rows(rows.iter())
    }
}

/// A leg-channel period that is twice the hips' own (strides alternating in shape, a
/// sub-harmonic in knees or ankles): halved when the hip channels repeat at half of it (their
/// autocorrelation within ±10 % of `period / 2` at least 80 % of that at `period`).
fn check_half_period(data: &DMatrix<f64>, names: &[String], rate_hz: f64, opts: &CycleOptions, period: f64) -> f64 {
    let hips: Vec<String> = ["l_hip.", "r_hip."].map(String::from).to_vec();
    let has_hips = names.iter().any(|n| hips.iter().any(|h| n.starts_with(h.as_str())));
    if !has_hips || period / 2.0 < opts.min_period_s {
        return period;
    }
    let x = highpass(&select(data, names, &hips), (opts.max_period_s * rate_hz).round().max(1.0) as usize);
    let lp = (period * rate_hz).round() as usize;
    if lp + 1 >= x.ncols() * 3 / 4 {
        return period;
    }
    let r = autocorrelation(&x, lp + 1);
    let (lo, hi) = (((0.45 * lp as f64) as usize).max(1), (0.55 * lp as f64).ceil() as usize);
    let Some(best) = (lo..=hi.min(lp)).max_by(|&a, &b| r[a].total_cmp(&r[b])) else { return period };
    if r[lp] > 0.0 && r[best] >= 0.8 * r[lp] {
        best as f64 / rate_hz
    } else {
        period
    }
}

/// Whole cycles whose shape is far from the others' (a stop, a turn, a stumble): each cycle on
/// the period channels resampled to 50 phases; its RMS distance to the phase-wise median cycle,
/// relative to the median cycle's own RMS variation, above 0.5 and above 2.5 × the median of
/// those distances is an outlier. Needs at least 3 cycles. Returns (cycle index, distance).
fn shape_outliers(x: &DMatrix<f64>, rate_hz: f64, cycles: &[(f64, f64)]) -> Vec<(usize, f64)> {
    if cycles.len() < 3 {
        return vec![];
    }
    let mats: Vec<DMatrix<f64>> = cycles.iter().map(|c| average_cycles(x, rate_hz, &[*c], 50)).collect();
    let mut median = DMatrix::zeros(x.nrows(), 50);
    for r in 0..x.nrows() {
        for j in 0..50 {
            let mut v: Vec<f64> = mats.iter().map(|m| m[(r, j)]).collect();
            v.sort_by(f64::total_cmp);
            median[(r, j)] = v[v.len() / 2];
        }
    }
    let mut centred = median.clone();
    for mut row in centred.row_iter_mut() {
        let m = row.mean();
        row.add_scalar_mut(-m);
    }
    let scale = centred.norm();
    if scale <= 0.0 {
        return vec![];
    }
    let dist: Vec<f64> = mats.iter().map(|m| (m - &median).norm() / scale).collect();
    let mut sorted = dist.clone();
    sorted.sort_by(f64::total_cmp);
    let typical = sorted[sorted.len() / 2];
    dist.iter().enumerate().filter(|(_, d)| **d > 0.5 && **d > 2.5 * typical).map(|(k, d)| (k, *d)).collect()
}

/// Largest mismatch of a short clip's closing cycle: mean squared difference between the pose at
/// `t` and at `t + period`, over the overlap, relative to twice the leg channels' variance (0 =
/// the clip repeats exactly, 1 = unrelated poses).
pub const MAX_SHORT_CLIP_MISMATCH: f64 = 0.05;

/// One whole cycle in a clip too short for [`detect_cycles`]' sliding window (under about two
/// cycles): on the [`CycleOptions::period_prefixes`] channels, the lag `L` in the plausible
/// period range (the overlap of the clip with itself shifted by `L` at least 15 % of `L` and 3
/// frames) whose mean squared pose difference `x(t + L) − x(t)` is smallest; a clip that is one
/// cycle of a loop (first and last frames nearly equal) has `L` = its length. Then the cycle
/// `[t₀, t₀ + L]` whose end poses differ least. `Some((t₀ s, L s, 1 − mismatch))` when the
/// mismatch is at most [`MAX_SHORT_CLIP_MISMATCH`]. Comparing poses, not one channel's phase,
/// tells a stride from a step: left and right legs swap after half a stride.
pub fn short_clip_cycle(
    data: &DMatrix<f64>,
    names: &[String],
    rate_hz: f64,
    opts: &CycleOptions,
) -> Option<(f64, f64, f64)> {
    let rows: Vec<usize> = (0..data.nrows())
        .filter(|&r| names.get(r).is_some_and(|s| opts.period_prefixes.iter().any(|p| s.starts_with(p.as_str()))))
        .collect();
    let mut x = if rows.is_empty() { data.clone() } else { data.select_rows(rows.iter()) };
    for mut r in x.row_iter_mut() {
        let m = r.mean();
        r.add_scalar_mut(-m);
    }
    let n = x.ncols();
    if n < 8 || !(rate_hz.is_finite() && rate_hz > 0.0) {
        return None;
    }
    let var = x.iter().map(|v| v * v).sum::<f64>() / n as f64;
    if var <= 0.0 {
        return None;
    }
    let diff = |a: usize, b: usize| -> f64 { (0..x.nrows()).map(|r| (x[(r, a)] - x[(r, b)]).powi(2)).sum() };
    let lmin = ((opts.min_period_s * rate_hz).ceil() as usize).max(2);
    let lmax = ((opts.max_period_s * rate_hz).floor() as usize).min(n - 1);
    let usable = |l: usize| l < n && (l == n - 1 || (n - l >= 3 && (n - l) as f64 >= 0.15 * l as f64));
    let mismatch = |l: usize| (0..n - l).map(|t| diff(t, t + l)).sum::<f64>() / (n - l) as f64 / (2.0 * var);
    let mut best: Option<(usize, f64)> = None;
    // A loop clip (l = n − 1): its last frame closes onto its first.
    for l in (lmin..=lmax).filter(|&l| usable(l)) {
        let m = mismatch(l);
        if best.is_none_or(|(_, b)| m < b) {
            best = Some((l, m));
        }
    }
    let (l, m) = best?;
    if m > MAX_SHORT_CLIP_MISMATCH {
        return None;
    }
    // The period to a fraction of a frame: a parabola through the neighbouring lags (a frame is
    // 3 % of a stride at 30 frames per second).
    let mut period = l as f64;
    if l > lmin && usable(l + 1) {
        let (a, b, c) = (mismatch(l - 1), m, mismatch(l + 1));
        let den = a - 2.0 * b + c;
        if den > 0.0 {
            period += (0.5 * (a - c) / den).clamp(-0.5, 0.5);
        }
    }
    let t0 = (0..n - l).min_by(|&a, &b| diff(a, a + l).total_cmp(&diff(b, b + l)))?;
    let t0 = (t0 as f64).min(n as f64 - 1.0 - period).max(0.0);
    Some((t0 / rate_hz, period / rate_hz, 1.0 - m))
}

/// [`detect_cycles`] on a clip of several steady cycles.
fn steady_cycles(data: &DMatrix<f64>, names: &[String], rate_hz: f64, opts: &CycleOptions) -> Cycles {
    let Some((period, val)) = detect_period(data, names, rate_hz, opts) else {
        return Cycles::none();
    };
    let period = check_half_period(data, names, rate_hz, opts, period);
    let n = data.ncols();
    let p = period * rate_hz; // samples per cycle
    let w = 2.0 * PI / p;
    // reference channel: largest fundamental amplitude among the prefixed channels
    let cand: Vec<usize> = {
        let c: Vec<usize> = (0..data.nrows())
            .filter(|&r| names.get(r).is_some_and(|s| s.starts_with(&opts.reference_prefix)))
            .collect();
        if c.is_empty() {
            (0..data.nrows()).collect()
        } else {
            c
        }
    };
    let amp = |r: usize| -> f64 {
        let (mut re, mut im) = (0.0, 0.0);
        let m = data.row(r).mean();
        for t in 0..n {
            re += (data[(r, t)] - m) * (w * t as f64).cos();
            im += (data[(r, t)] - m) * (w * t as f64).sin();
        }
        (re * re + im * im).sqrt()
    };
    let Some(refc) = cand.iter().copied().max_by(|&a, &b| amp(a).total_cmp(&amp(b))) else {
        return Cycles::none();
    };
    let x: Vec<f64> = data.row(refc).iter().copied().collect();
    // sliding rectangular window of exactly one period (fractional end weights) around t:
    // rejects DC and all higher harmonics of the period.
    let half = p / 2.0;
    let hi = half.floor() as usize;
    let frac = half - hi as f64;
    let valid_lo = hi + 1;
    if n < 2 * valid_lo + 2 {
        return Cycles {
            period_s: Some(period),
            periodicity: Some(val),
            reference_channel: names.get(refc).cloned(),
            ..Cycles::none()
        };
    }
    let valid_hi = n - 1 - valid_lo;
    let mut phase = vec![0.0; n];
    let mut ampl = vec![0.0; n];
    let mut prev_arg: Option<f64> = None;
    for t in valid_lo..=valid_hi {
        let (mut re, mut im) = (0.0, 0.0);
        for s in -(hi as isize) - 1..=(hi as isize) + 1 {
            let wgt = if s.unsigned_abs() <= hi { 1.0 } else { frac };
            let i = (t as isize + s) as usize;
            let a = w * i as f64;
            re += wgt * x[i] * a.cos();
            im -= wgt * x[i] * a.sin();
        }
        let mut arg = im.atan2(re);
        if let Some(pa) = prev_arg {
            while arg - pa > PI {
                arg -= 2.0 * PI;
            }
            while arg - pa < -PI {
                arg += 2.0 * PI;
            }
        }
        prev_arg = Some(arg);
        phase[t] = w * t as f64 + arg;
        ampl[t] = (re * re + im * im).sqrt() * 2.0 / p;
    }
    // extrapolate outside the valid range with the nominal frequency
    for t in 0..valid_lo {
        phase[t] = phase[valid_lo] - w * (valid_lo - t) as f64;
        ampl[t] = ampl[valid_lo];
    }
    for t in valid_hi + 1..n {
        phase[t] = phase[valid_hi] + w * (t - valid_hi) as f64;
        ampl[t] = ampl[valid_hi];
    }
    // make phase monotone for crossing search (it is, unless the signal is very irregular)
    let mut times = Vec::new();
    for t in 0..n - 1 {
        let (a, b) = (phase[t], phase[t + 1]);
        if b <= a {
            continue;
        }
        let k = (b / (2.0 * PI)).floor();
        let target = 2.0 * PI * k;
        if a < target && target <= b {
            let s = (target - a) / (b - a);
            let tt = t as f64 + s;
            if times.last().is_none_or(|&l: &f64| tt - l > 0.5 * p) {
                times.push(tt);
            }
        }
    }
    let mut med: Vec<f64> = ampl[valid_lo..=valid_hi].to_vec();
    med.sort_by(f64::total_cmp);
    let median = med[med.len() / 2];
    let mut rejected = Vec::new();
    let mut whole: Vec<bool> = times
        .windows(2)
        .enumerate()
        .map(|(k, ab)| {
            let d = ab[1] - ab[0];
            let (i0, i1) = (ab[0].ceil() as usize, (ab[1].floor() as usize).min(n - 1));
            let mean_amp = if i1 >= i0 { ampl[i0..=i1].iter().sum::<f64>() / (i1 - i0 + 1) as f64 } else { 0.0 };
            let why = if val < opts.min_periodicity {
                Some(format!("the clip is not steady (periodicity {val:.2} < {})", opts.min_periodicity))
            } else if !(0.75 * p..=1.33 * p).contains(&d) {
                Some(format!("lasts {:.2} s against the {period:.2} s period", d / rate_hz))
            } else if mean_amp < 0.35 * median {
                Some(format!(
                    "moves {:.0} % as much as the clip's median (standing, starting or stopping)",
                    100.0 * mean_amp / median.max(1e-12)
                ))
            } else {
                None
            };
            if let Some(w) = why {
                rejected.push((k, w));
            }
            rejected.last().is_none_or(|(r, _)| *r != k)
        })
        .collect();
    let accepted: Vec<usize> = (0..whole.len()).filter(|&k| whole[k]).collect();
    let spans: Vec<(f64, f64)> = accepted.iter().map(|&k| (times[k] / rate_hz, times[k + 1] / rate_hz)).collect();
    for (i, dist) in shape_outliers(&select(data, names, &opts.period_prefixes), rate_hz, &spans) {
        let k = accepted[i];
        whole[k] = false;
        rejected.push((
            k,
            format!(
                "its shape differs from the other cycles' ({dist:.2} of their variation: a turn, a stop or a stumble)"
            ),
        ));
    }
    rejected.sort_by_key(|(k, _)| *k);
    Cycles {
        period_s: Some(period),
        periodicity: Some(val),
        boundaries: times.iter().map(|t| t.round() as usize).collect(),
        boundary_times_s: times.iter().map(|t| t / rate_hz).collect(),
        whole,
        reference_channel: names.get(refc).cloned(),
        rejected,
        implausible_period_s: None,
    }
}

/// Average of cycles `[start, end)` (seconds, into `data` sampled at `rate_hz` from t=0), each
/// resampled to `samples` points at phases `j / samples`; the end-point gap (mean value at the
/// cycle ends minus the value at phase 0) is removed with a linear ramp so the result is
/// exactly periodic. Returns the `channels × samples` matrix.
pub fn average_cycles(data: &DMatrix<f64>, rate_hz: f64, cycles: &[(f64, f64)], samples: usize) -> DMatrix<f64> {
    let n = data.ncols();
    let times: Vec<f64> = (0..n).map(|i| i as f64 / rate_hz).collect();
    let mut out = DMatrix::zeros(data.nrows(), samples);
    let mut row = vec![0.0; n];
    for r in 0..data.nrows() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = data[(r, c)];
        }
        let mut end_mean = 0.0;
        for &(a, b) in cycles {
            for j in 0..samples {
                out[(r, j)] += interp(&times, &row, a + (b - a) * j as f64 / samples as f64);
            }
            end_mean += interp(&times, &row, b);
        }
        let k = cycles.len().max(1) as f64;
        end_mean /= k;
        for j in 0..samples {
            out[(r, j)] /= k;
        }
        let gap = end_mean - out[(r, 0)];
        for j in 0..samples {
            out[(r, j)] -= gap * j as f64 / samples as f64;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gait(rate: f64, secs: f64, period: f64, drift: f64) -> (DMatrix<f64>, Vec<String>) {
        let n = (secs * rate) as usize;
        let names = vec!["l_hip.x".to_string(), "r_hip.x".to_string(), "l_knee.x".to_string()];
        let m = DMatrix::from_fn(3, n, |r, c| {
            let t = c as f64 / rate;
            let ph = 2.0 * PI * t / period;
            match r {
                0 => 0.5 * ph.cos() + 0.1 * (2.0 * ph).sin() + drift * t,
                1 => 0.5 * (ph + PI).cos(),
                _ => 0.6 * (2.0 * ph).cos() + 0.3 * ph.sin(),
            }
        });
        (m, names)
    }

    #[test]
    fn interp_is_exact_on_samples_and_linear_for_two() {
        let t = [0.0, 1.0, 3.0];
        let y = [1.0, 2.0, 0.0];
        assert_eq!(interp(&t, &y, 1.0), 2.0);
        assert_eq!(interp(&t, &y, -1.0), 1.0);
        assert!((interp(&[0.0, 2.0], &[0.0, 4.0], 0.5) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn period_and_boundaries_on_synthetic_gait() {
        let (m, names) = gait(120.0, 6.0, 1.1, 0.0);
        let c = detect_cycles(&m, &names, 120.0, &CycleOptions::default());
        assert!((c.period_s.unwrap() - 1.1).abs() < 0.005, "{:?}", c.period_s);
        assert_eq!(c.reference_channel.as_deref(), Some("l_hip.x"));
        // boundaries at maxima of cos(ph): t = k * 1.1
        for t in &c.boundary_times_s {
            let k = (t / 1.1).round();
            assert!((t - k * 1.1).abs() < 0.01, "{t}");
        }
        assert!(c.count() >= 4, "{}", c.count());
    }

    #[test]
    fn average_is_periodic_with_drift() {
        let (m, names) = gait(120.0, 6.0, 1.0, 0.2);
        let c = detect_cycles(&m, &names, 120.0, &CycleOptions::default());
        let avg = average_cycles(&m, 120.0, &c.whole_cycles_s(), 100);
        for r in 0..3 {
            let jump = (avg[(r, 0)] - avg[(r, 99)]).abs();
            let max_step = (0..99).map(|j| (avg[(r, j + 1)] - avg[(r, j)]).abs()).fold(0.0, f64::max);
            assert!(jump <= 1.2 * max_step, "row {r}: wrap jump {jump} vs steps {max_step}");
        }
    }

    #[test]
    fn a_leg_period_twice_the_hips_is_halved() {
        // Hips at 1.1 s; knee and ankle dominated by a 2.2 s component (strides alternating).
        let rate = 120.0;
        let n = (12.0 * rate) as usize;
        let names: Vec<String> = ["l_hip.x", "r_hip.x", "l_knee.x", "l_ankle.x"].map(String::from).to_vec();
        let m = DMatrix::from_fn(4, n, |r, c| {
            let ph = 2.0 * PI * (c as f64 / rate) / 1.1;
            match r {
                0 => 0.3 * ph.cos(),
                1 => -0.3 * ph.cos(),
                _ => 1.0 * (0.5 * ph).cos() + 0.05 * ph.sin(),
            }
        });
        let o = CycleOptions::default();
        let (raw, _) = detect_period(&m, &names, rate, &o).unwrap();
        assert!((raw - 2.2).abs() < 0.05, "the legs alone repeat every {raw}");
        let c = detect_cycles(&m, &names, rate, &o);
        assert!((c.period_s.unwrap() - 1.1).abs() < 0.02, "{:?}", c.period_s);
    }

    #[test]
    fn a_repetition_outside_walking_is_reported() {
        // A walk whose frame time is four times too long: strides of 4.3 s.
        let rate = 120.0;
        let names: Vec<String> = ["l_hip.x", "r_hip.x", "l_knee.x"].map(String::from).to_vec();
        let m = DMatrix::from_fn(3, 20 * 120, |r, c| {
            let ph = 2.0 * PI * (c as f64 / rate) / 4.3;
            [ph.cos(), -ph.cos(), ph.sin()][r]
        });
        let c = detect_cycles(&m, &names, rate, &CycleOptions::default());
        assert_eq!(c.count(), 0);
        let (p, r) = c.implausible_period_s.unwrap();
        assert!((p - 4.3).abs() < 0.05 && r > 0.9, "{p} {r}");
    }

    #[test]
    fn no_period_in_noise_free_constant() {
        let m = DMatrix::from_element(3, 500, 1.0);
        assert!(detect_period(&m, &[], 120.0, &CycleOptions::default()).is_none());
        let m = DMatrix::from_element(3, 3, 1.0);
        assert_eq!(detect_cycles(&m, &[], 120.0, &CycleOptions::default()), Cycles::none());
    }
}
