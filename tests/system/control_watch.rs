//! Live reload (`--watch`) in a lock-step MuJoCo run: the test rewrites the config files at a
//! fixed tick (inside the loop's poll, so the run is deterministic); a valid edit is blended in
//! without a target jump, an invalid one is rejected by file and key and the run goes on exactly
//! as without it.

use std::path::{Path, PathBuf};

use synergait::control::telemetry::Telemetry;
use synergait::control::watch::{ConfigSource, FilePoller, LiveParams, WatchEvent};
use synergait::control::{run_watched, LoopOptions, RunSummary, SimPlant};
use synergait::scenario::build::load_control;
use synergait::scenario::build::watch_base;
use synergait::scenario::sim::world as build_world;
use synergait_system_tests::{root, BIN};

/// Target speed limit of the test configs, rad/s: high enough that the shipped gait is never
/// rate-limited (so an edited run can be compared with an unedited one target by target).
const V: &str = "max_velocity_rad_s = 20.0";

/// The default control config and CPG config copied into `dir` (paths made absolute, `cpg`
/// pointing at the copy, the speed limit set to [`V`]). Returns (control path, cpg path).
fn configs(dir: &Path) -> (PathBuf, PathBuf) {
    let cdir = root().join("config/control");
    let cpg = dir.join("cpg.toml");
    std::fs::copy(root().join("config/gaits/default-cpg.toml"), &cpg).unwrap();
    let text = std::fs::read_to_string(cdir.join("default.toml")).unwrap();
    let text = text
        .replace("cpg = \"../gaits/default-cpg.toml\"", &format!("cpg = \"{}\"", cpg.display()))
        .replace("\"../", &format!("\"{}/../", cdir.display()));
    // Speed limit V; sensory feedback and heading behaviour off (they feed the measured state
    // back into the targets, so an edited run could not be compared target by target with an
    // unedited one).
    let mut section = String::new();
    let text: String = text
        .lines()
        .map(|l| {
            let t = l.trim_start();
            if t.starts_with('[') {
                section = t.split(']').next().unwrap_or("").trim_start_matches('[').to_string();
            }
            if t.starts_with("max_velocity_rad_s") {
                format!("{V}\n")
            } else if (section.starts_with("feedback.") && section != "feedback.fall"
                || section.starts_with("behaviour."))
                && t.starts_with("enabled")
            {
                "enabled = false\n".to_string()
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    assert!(text.contains(V));
    let control = dir.join("control.toml");
    std::fs::write(&control, text).unwrap();
    (control, cpg)
}

/// Replace `from` by `to` in `path` and move its mtime forward (the poller compares mtimes).
fn edit(path: &Path, from: &str, to: &str) {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(text.contains(from), "{from} in {}", path.display());
    std::fs::write(path, text.replace(from, to)).unwrap();
    let f = std::fs::File::options().write(true).open(path).unwrap();
    let m = std::fs::metadata(path).unwrap().modified().unwrap();
    f.set_modified(m + std::time::Duration::from_secs(10)).unwrap();
}

/// A poller that applies its edits when the loop asks at tick `at` (or later), then checks.
struct Editing {
    poller: FilePoller,
    edits: Vec<(u64, PathBuf, String, String)>,
}

impl ConfigSource for Editing {
    fn poll(&mut self, tick: u64) -> Option<LiveParams> {
        let due: Vec<_> = self.edits.iter().filter(|e| e.0 <= tick).cloned().collect();
        self.edits.retain(|e| e.0 > tick);
        for (_, p, from, to) in &due {
            edit(p, from, to);
        }
        self.poller.poll(tick)
    }
    fn applied(&mut self, tick: u64, params: LiveParams) {
        self.poller.applied(tick, params)
    }
}

const TICKS: u64 = 1000; // 8 s at 125 Hz: ramp 2 s, gait fade 2 s, gait from 4 s
const EDIT_TICK: u64 = 620; // 4.96 s, a check tick (every 31 ticks ≈ 0.25 s)

struct Outcome {
    summary: RunSummary,
    csv: String,
    events: Vec<WatchEvent>,
    omega0: f64,
    max_velocity: f64,
    dt: f64,
    /// Per robot: time phase of oscillator 0 relative to robot 0 at the end, rad.
    phase_diff: Vec<f64>,
    /// Strength of the first coupling edge between robots at the end, 1/s.
    strength: Option<f64>,
}

/// One run; `edits`: (file: true = control, false = cpg, from, to), all at EDIT_TICK.
fn run(edits: &[(bool, &str, &str)]) -> Outcome {
    run_with(edits, &[], None, TICKS)
}

/// One run of `ticks` ticks with `robots` robots (None: the scene's); `before`: edits made
/// before the run starts (the run's own config), `edits`: at EDIT_TICK.
fn run_with(edits: &[(bool, &str, &str)], before: &[(bool, &str, &str)], robots: Option<usize>, ticks: u64) -> Outcome {
    let dir = tempfile::tempdir().unwrap();
    let (control, cpg) = configs(dir.path());
    for &(c, f, t) in before {
        edit(if c { &control } else { &cpg }, f, t);
    }
    let cfg = load_control(Some(&control)).unwrap();
    let world = build_world(&cfg, robots).unwrap();
    let synergait::scenario::build::Built { model, generator: mut g, .. } =
        synergait::scenario::build::generator(&cfg, None, world.robot_count()).unwrap();
    let base = watch_base(&cfg, &model, &g, world.joint_names(0).unwrap()).unwrap();
    let mut plant = SimPlant::new(world);
    let log = dir.path().join("t.csv");
    let mut tel = Telemetry::create(&log).unwrap();
    let styles: Vec<String> = model.styles.iter().map(|s| s.name.clone()).collect();
    let opts = LoopOptions { ticks, paced: false, seed: 3, stand_only: false, stop: &|| false, styles: &styles };
    let edits = edits
        .iter()
        .map(|&(c, f, t)| (EDIT_TICK, if c { control.clone() } else { cpg.clone() }, f.to_string(), t.to_string()))
        .collect();
    let mut src = Editing { poller: FilePoller::new(base), edits };
    let summary = run_watched(&mut plant, &cfg, &mut g, &opts, Some(&mut tel), &mut src).unwrap();
    drop(tel);
    Outcome {
        summary,
        csv: std::fs::read_to_string(&log).unwrap(),
        events: src.poller.events,
        omega0: g.omega0(0),
        max_velocity: cfg.safety.max_velocity_rad_s,
        dt: cfg.control_dt(),
        phase_diff: (0..g.robots())
            .map(|r| 2.0 * std::f64::consts::PI * ((g.phase(r, 0) - g.phase(0, 0) + 0.5).rem_euclid(1.0) - 0.5))
            .collect(),
        strength: g.network().edge_strength(0),
    }
}

/// Robot `r`'s rows of a multi-robot telemetry CSV, as a CSV of its own (header kept).
fn robot_rows(csv: &str, r: usize) -> String {
    let mut lines = csv.lines();
    let head = lines.next().unwrap();
    let mut out = format!("{head}\n");
    for l in lines.filter(|l| l.split(',').nth(1) == Some(&r.to_string())) {
        out.push_str(l);
        out.push('\n');
    }
    out
}

/// Per tick, the `target_*` columns of robot 0, and the column names.
fn targets(csv: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let cols: Vec<usize> = (0..head.len()).filter(|&i| head[i].starts_with("target_")).collect();
    let names = cols.iter().map(|&i| head[i].trim_start_matches("target_").to_string()).collect();
    let rows = lines.map(|l| {
        let f: Vec<&str> = l.split(',').collect();
        cols.iter().map(|&i| f[i].parse::<f64>().unwrap()).collect()
    });
    (names, rows.collect())
}

/// Largest per-tick target change, rad.
fn max_step(rows: &[Vec<f64>]) -> f64 {
    rows.windows(2).flat_map(|w| w[0].iter().zip(&w[1]).map(|(a, b)| (b - a).abs())).fold(0.0, f64::max)
}

fn assert_ran_through(o: &Outcome) {
    assert_eq!(o.summary.ticks, TICKS, "{}", o.summary);
    assert_eq!(o.summary.ended_by(), "duration", "{}", o.summary);
    assert_eq!(o.summary.robots[0].fall_tick, None, "{}", o.summary);
}

#[test]
fn gait_amplitude_edit_is_blended_in_without_a_target_jump() {
    let base = run(&[]);
    let o = run(&[(true, "scale = 1.0", "scale = 0.7")]);
    assert_ran_through(&base);
    assert_ran_through(&o);
    let applied: Vec<u64> = o
        .events
        .iter()
        .filter_map(|e| if let WatchEvent::Applied { tick, .. } = e { Some(*tick) } else { None })
        .collect();
    assert_eq!(applied, vec![EDIT_TICK], "{:?}", o.events);
    let (names, a) = targets(&base.csv);
    let (_, b) = targets(&o.csv);
    // Identical until the edit.
    assert_eq!(a[..EDIT_TICK as usize], b[..EDIT_TICK as usize]);
    // No jump: per-tick changes as small as the unedited run's (10 % for the blend's own rate),
    // and no rate limiting.
    assert!(max_step(&b) <= 1.1 * max_step(&a), "step {} > unedited {}", max_step(&b), max_step(&a));
    assert_eq!(o.summary.robots[0].rate_limited, 0, "{}", o.summary);
    assert_eq!(base.summary.robots[0].rate_limited, 0, "{}", base.summary);
    // Applied: after the 2 s blend a mapped joint's target is `offset + 0.7 · channel`, i.e.
    // 0.7 × the unedited target (offsets are 0 and the gait is fully faded in).
    let cfg = load_control(Some(&root().join("config/control/default.toml"))).unwrap();
    let mapped: Vec<usize> =
        (0..names.len()).filter(|&j| cfg.joints.iter().any(|m| m.robot == names[j] && m.offset == 0.0)).collect();
    assert!(!mapped.is_empty());
    let blend_end = EDIT_TICK as usize + (2.0 / o.dt) as usize + 2;
    let (mut checked, mut moving) = (0, 0);
    for k in blend_end..TICKS as usize {
        for &j in &mapped {
            assert!(
                (b[k][j] - 0.7 * a[k][j]).abs() < 1e-6,
                "tick {k} {}: edited {} vs 0.7 × {}",
                names[j],
                b[k][j],
                a[k][j]
            );
            checked += 1;
            moving += usize::from(a[k][j].abs() > 0.01);
        }
    }
    assert!(checked > 1000 && moving > 100, "{checked} {moving}");
    // Part-way through the blend the scale is strictly between the two.
    let mid = EDIT_TICK as usize + (1.0 / o.dt) as usize;
    let j = mapped.iter().copied().max_by(|&x, &y| a[mid][x].abs().total_cmp(&a[mid][y].abs())).unwrap();
    let ratio = b[mid][j] / a[mid][j];
    assert!(ratio > 0.71 && ratio < 0.99, "mid-blend ratio {ratio} ({})", names[j]);
}

#[test]
fn frequency_edit_moves_omega0_smoothly() {
    let base = run(&[]);
    let w0 = base.omega0;
    let w1 = (0.9 * w0 * 1000.0).round() / 1000.0;
    let style = load_control(Some(&root().join("config/control/default.toml")))
        .unwrap()
        .style
        .expect("the shipped config names its style");
    let o = run(&[(false, "[oscillator.omega0_rad_s]\n", &format!("[oscillator.omega0_rad_s]\n{style} = {w1}\n"))]);
    assert_ran_through(&o);
    assert!(
        o.events
            .iter()
            .any(|e| matches!(e, WatchEvent::Applied { tick: EDIT_TICK, params } if params.omega0 == Some(w1))),
        "{:?}",
        o.events
    );
    assert!((o.omega0 - w1).abs() < 1e-12, "ω₀ {} (was {w0}, edited to {w1})", o.omega0);
    let (_, a) = targets(&base.csv);
    let (_, b) = targets(&o.csv);
    assert!(max_step(&b) <= 1.1 * max_step(&a), "step {} vs unedited {}", max_step(&b), max_step(&a));
    assert_eq!(o.summary.robots[0].rate_limited, 0, "{}", o.summary);
}

#[test]
fn invalid_and_not_live_edits_are_rejected_and_the_run_goes_on_unchanged() {
    let base = run(&[]);
    let o = run(&[(false, "alpha = 40.0", "alpha = -1.0")]);
    assert_ran_through(&o);
    let msgs: Vec<String> = o
        .events
        .iter()
        .map(|e| match e {
            WatchEvent::Rejected { error, .. } => error.to_string(),
            WatchEvent::Applied { tick, .. } => panic!("applied at {tick}"),
        })
        .collect();
    assert_eq!(msgs.len(), 1, "{msgs:?}");
    assert!(msgs[0].contains("oscillator.alpha") && msgs[0].contains("cpg.toml"), "{}", msgs[0]);
    assert_eq!(o.csv, base.csv, "a rejected edit changes nothing");

    // Not live: the fall count, the coupling topology; invalid: a negative speed limit, a
    // coupling strength out of range, a joint limit with min > max.
    let cases: [(bool, &str, &str, &[&str]); 5] = [
        (
            true,
            "fall_ticks = 3",
            "fall_ticks = 5",
            &["safety.fall_ticks", "control.toml", "cannot change while running"],
        ),
        (
            false,
            "topology = \"leader\"",
            "topology = \"chain\"",
            &["coupling.topology", "cpg.toml", "cannot change while running", "coupling.strength"],
        ),
        (true, V, "max_velocity_rad_s = -1.0", &["safety.max_velocity_rad_s", "control.toml"]),
        (false, "strength = 16.0", "strength = 500.0", &["coupling.strength", "cpg.toml", "[0, 100]"]),
        (
            true,
            "r_hip_roll = [-0.9424777960769379, 0.9424777960769379]",
            "r_hip_roll = [0.4, -0.4]",
            &["limits.r_hip_roll", "min <= max", "control.toml"],
        ),
    ];
    for (c, from, to, want) in cases {
        let o = run(&[(c, from, to)]);
        assert_ran_through(&o);
        match &o.events[..] {
            [WatchEvent::Rejected { tick: EDIT_TICK, error }] => {
                let m = error.to_string();
                assert!(want.iter().all(|w| m.contains(w)), "{to}: {m}");
            }
            e => panic!("{to}: {e:?}"),
        }
        assert_eq!(o.csv, base.csv, "{to}");
    }
}

#[test]
fn speed_limit_edit_applies_at_the_tick_boundary() {
    let base = run(&[]);
    let o = run(&[(true, V, "max_velocity_rad_s = 0.5")]);
    assert_ran_through(&o);
    assert!(
        o.events
            .iter()
            .any(|e| matches!(e, WatchEvent::Applied { tick: EDIT_TICK, params } if params.max_velocity == 0.5)),
        "{:?}",
        o.events
    );
    let (_, a) = targets(&base.csv);
    let (_, b) = targets(&o.csv);
    let e = EDIT_TICK as usize;
    assert_eq!(a[..e], b[..e], "identical until the edit");
    // From the edit tick on, no target moves faster than the new limit; the unedited run does.
    let limit = 0.5 * o.dt + 1e-12;
    assert!(max_step(&b[e - 1..]) <= limit, "after the edit: step {} > {limit}", max_step(&b[e - 1..]));
    assert!(max_step(&a[e - 1..]) > limit, "the gait moves faster than 0.5 rad/s: {}", max_step(&a[e - 1..]));
    assert!(
        o.summary.robots[0].rate_limited > base.summary.robots[0].rate_limited + 50,
        "{}\n{}",
        o.summary,
        base.summary
    );
}

#[test]
fn tightened_joint_limit_moves_in_without_a_target_jump() {
    // The shipped 4.5 rad/s: slow enough that bringing the target in takes several ticks.
    let slow = [(true, V, "max_velocity_rad_s = 4.5")];
    let base = run_with(&[], &slow, None, TICKS);
    let (names, a) = targets(&base.csv);
    let cfg = load_control(Some(&root().join("config/control/default.toml"))).unwrap();
    let e = EDIT_TICK as usize;
    // The mapped joint farthest from its standing pose at the edit; tighten its limits around
    // the standing pose to a quarter of that deviation, so the present target is outside.
    let j = (0..names.len())
        .filter(|&j| cfg.joints.iter().any(|m| m.robot == names[j]))
        .max_by(|&x, &y| {
            (a[e - 1][x] - cfg.stand[&names[x]]).abs().total_cmp(&(a[e - 1][y] - cfg.stand[&names[y]]).abs())
        })
        .unwrap();
    let name = &names[j];
    let stand = cfg.stand[name];
    let dev = a[e - 1][j] - stand;
    assert!(dev.abs() > 0.05, "{name} deviates {dev} rad from stand at the edit");
    let [lo, hi] = cfg.limits[name];
    let (nlo, nhi) = (stand - 0.25 * dev.abs(), stand + 0.25 * dev.abs());
    let from = format!("{name} = [{lo:?}, {hi:?}]");
    let to = format!("{name} = [{nlo:?}, {nhi:?}]");
    let o = run_with(&[(true, &from, &to)], &slow, None, TICKS);
    assert_ran_through(&o);
    assert_eq!(o.max_velocity, 4.5);
    assert!(o.events.iter().any(|e| matches!(e, WatchEvent::Applied { tick: EDIT_TICK, .. })), "{:?}", o.events);
    let (_, b) = targets(&o.csv);
    assert_eq!(a[..e], b[..e]);
    // No jump anywhere: every step within the speed limit.
    let limit = o.max_velocity * o.dt + 1e-12;
    assert!(max_step(&b) <= limit, "step {} > {limit}", max_step(&b));
    assert!(max_step(&b[e - 1..e + 1]) > 0.5 * limit, "it moves in at the speed limit: {}", max_step(&b[e - 1..e + 1]));
    // At the edit tick the target is still outside the new limits (it is brought in, not
    // clamped), and within 0.75·|dev| / (v·dt) + 2 ticks it is inside and stays inside.
    assert!(b[e][j] > nhi + 1e-9 || b[e][j] < nlo - 1e-9, "{name}: {} at the edit, new limits [{nlo}, {nhi}]", b[e][j]);
    let n_in = (0.75 * dev.abs() / (o.max_velocity * o.dt)).ceil() as usize + 2;
    for (k, row) in b.iter().enumerate().skip(e + n_in) {
        assert!(row[j] >= nlo - 1e-12 && row[j] <= nhi + 1e-12, "tick {k}: {name} = {} outside [{nlo}, {nhi}]", row[j]);
    }
    assert!(o.summary.robots[0].clamped > base.summary.robots[0].clamped, "{}\n{}", o.summary, base.summary);
}

#[test]
fn coupling_strength_edit_locks_robots_without_a_target_jump() {
    // Two robots, coupling configured off (strength 0), switched on live at EDIT_TICK.
    let off = [(false, "strength = 16.0", "strength = 0.0")];
    let ticks = 1500; // 12 s
    let base = run_with(&[], &off, Some(2), ticks);
    let o = run_with(&[(false, "strength = 0.0", "strength = 12.0")], &off, Some(2), ticks);
    assert_eq!(base.strength, Some(0.0));
    assert!(base.phase_diff[1].abs() > 0.5, "uncoupled robots stay apart: {:?}", base.phase_diff);
    assert!(
        o.events
            .iter()
            .any(|e| matches!(e, WatchEvent::Applied { tick: EDIT_TICK, params } if params.coupling_strength == 12.0)),
        "{:?}",
        o.events
    );
    assert_eq!(o.strength, Some(12.0), "blended to the new strength");
    assert!(
        o.phase_diff[1].abs() < 0.1,
        "locked after the edit: {:?} (uncoupled: {:?})",
        o.phase_diff,
        base.phase_diff
    );
    for r in 0..2 {
        let (_, a) = targets(&robot_rows(&base.csv, r));
        let (_, b) = targets(&robot_rows(&o.csv, r));
        assert_eq!(a.len(), ticks as usize, "robot {r} ran through");
        assert_eq!(a[..EDIT_TICK as usize], b[..EDIT_TICK as usize], "robot {r}: identical until the edit");
        assert!(max_step(&b) <= o.max_velocity * o.dt + 1e-12, "robot {r}: step {}", max_step(&b));
    }
}

#[test]
fn sim_help_documents_watch_and_view_and_view_fails_clearly() {
    let bin = BIN;
    let help = std::process::Command::new(bin).args(["sim", "--help"]).output().unwrap();
    let help = String::from_utf8_lossy(&help.stdout);
    assert!(help.contains("--watch") && help.contains("--view") && help.contains("--features viewer"), "{help}");
    let out = std::process::Command::new(bin)
        .args(["sim", "--view", "--duration", "0.1"])
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    if cfg!(feature = "viewer") {
        assert!(err.contains("no display"), "{err}");
    } else {
        assert!(err.contains("--features viewer"), "{err}");
    }
}
