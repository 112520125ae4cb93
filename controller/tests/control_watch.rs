//! Live reload (`--watch`) in a lock-step MuJoCo run: the test rewrites the config files at a
//! fixed tick (inside the loop's poll, so the run is deterministic); a valid edit is blended in
//! without a target jump, an invalid one is rejected by file and key and the run goes on exactly
//! as without it.

use std::path::{Path, PathBuf};

use synergait::cli::sim::{build_generator, build_world, load_control, watch_base};
use synergait::control::telemetry::Telemetry;
use synergait::control::watch::{ConfigSource, FilePoller, LiveParams, WatchEvent};
use synergait::control::{run_watched, LoopOptions, RunSummary, SimPlant};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The default control config and CPG config copied into `dir` (paths made absolute, `cpg`
/// pointing at the copy). Returns (control path, cpg path).
fn configs(dir: &Path) -> (PathBuf, PathBuf) {
    let cdir = root().join("config/control");
    let cpg = dir.join("cpg.toml");
    std::fs::copy(root().join("config/gaits/default-cpg.toml"), &cpg).unwrap();
    let text = std::fs::read_to_string(cdir.join("default.toml")).unwrap();
    let text = text
        .replace("cpg = \"../gaits/default-cpg.toml\"", &format!("cpg = \"{}\"", cpg.display()))
        .replace("\"../", &format!("\"{}/../", cdir.display()));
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
}

/// One run; `edits`: (file: true = control, false = cpg, from, to), all at EDIT_TICK.
fn run(edits: &[(bool, &str, &str)]) -> Outcome {
    let dir = tempfile::tempdir().unwrap();
    let (control, cpg) = configs(dir.path());
    let cfg = load_control(Some(&control)).unwrap();
    let world = build_world(&cfg, None).unwrap();
    let (model, mut g) = build_generator(&cfg, None, world.robot_count()).unwrap();
    let base = watch_base(&cfg, &model, &g, world.joint_names(0).unwrap()).unwrap();
    let mut plant = SimPlant { world };
    let log = dir.path().join("t.csv");
    let mut tel = Telemetry::create(&log).unwrap();
    let styles: Vec<String> = model.styles.iter().map(|s| s.name.clone()).collect();
    let opts = LoopOptions { ticks: TICKS, paced: false, seed: 3, stand_only: false, stop: &|| false, styles: &styles };
    let edits = edits.iter().map(|&(c, f, t)| (EDIT_TICK, if c { control.clone() } else { cpg.clone() }, f.to_string(), t.to_string())).collect();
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
    }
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
    assert_eq!(o.summary.ended_by, "duration", "{}", o.summary);
    assert_eq!(o.summary.robots[0].fall_tick, None, "{}", o.summary);
}

#[test]
fn gait_amplitude_edit_is_blended_in_without_a_target_jump() {
    let base = run(&[]);
    let o = run(&[(true, "scale = 1.0", "scale = 0.7")]);
    assert_ran_through(&base);
    assert_ran_through(&o);
    let applied: Vec<u64> = o.events.iter().filter_map(|e| if let WatchEvent::Applied { tick, .. } = e { Some(*tick) } else { None }).collect();
    assert_eq!(applied, vec![EDIT_TICK], "{:?}", o.events);
    let (names, a) = targets(&base.csv);
    let (_, b) = targets(&o.csv);
    // Identical until the edit.
    assert_eq!(a[..EDIT_TICK as usize], b[..EDIT_TICK as usize]);
    // No jump: within the velocity limit per tick, and the blend did not make the limiter work
    // harder than the unedited run.
    let limit = o.max_velocity * o.dt + 1e-12;
    assert!(max_step(&b) <= limit, "step {} > {limit}", max_step(&b));
    assert!(o.summary.robots[0].rate_limited <= base.summary.robots[0].rate_limited, "{}\n{}", o.summary, base.summary);
    // Applied: after the 2 s blend a mapped joint's target is `offset + 0.7 · channel`, i.e.
    // 0.7 × the unedited target (offsets are 0 and the gait is fully faded in).
    let cfg = load_control(Some(&root().join("config/control/default.toml"))).unwrap();
    let mapped: Vec<usize> = (0..names.len()).filter(|&j| cfg.joints.iter().any(|m| m.robot == names[j] && m.offset == 0.0)).collect();
    assert!(!mapped.is_empty());
    let blend_end = EDIT_TICK as usize + (2.0 / o.dt) as usize + 2;
    let (mut checked, mut moving) = (0, 0);
    for k in blend_end..TICKS as usize {
        for &j in &mapped {
            assert!((b[k][j] - 0.7 * a[k][j]).abs() < 1e-6, "tick {k} {}: edited {} vs 0.7 × {}", names[j], b[k][j], a[k][j]);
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
    let o = run(&[(false, "[oscillator.omega0_rad_s]\n", &format!("[oscillator.omega0_rad_s]\nstepping = {w1}\n"))]);
    assert_ran_through(&o);
    assert!(o.events.iter().any(|e| matches!(e, WatchEvent::Applied { tick: EDIT_TICK, params } if params.omega0 == Some(w1))), "{:?}", o.events);
    assert!((o.omega0 - w1).abs() < 1e-12, "ω₀ {} (was {w0}, edited to {w1})", o.omega0);
    let (_, b) = targets(&o.csv);
    assert!(max_step(&b) <= o.max_velocity * o.dt + 1e-12);
    assert!(o.summary.robots[0].rate_limited <= base.summary.robots[0].rate_limited, "{}\n{}", o.summary, base.summary);
}

#[test]
fn invalid_and_not_live_edits_are_rejected_and_the_run_goes_on_unchanged() {
    let base = run(&[]);
    let o = run(&[(false, "alpha = 2.0", "alpha = -1.0")]);
    assert_ran_through(&o);
    let msgs: Vec<String> = o.events.iter().map(|e| match e {
        WatchEvent::Rejected { error, .. } => error.to_string(),
        WatchEvent::Applied { tick, .. } => panic!("applied at {tick}"),
    }).collect();
    assert_eq!(msgs.len(), 1, "{msgs:?}");
    assert!(msgs[0].contains("oscillator.alpha") && msgs[0].contains("cpg.toml"), "{}", msgs[0]);
    assert_eq!(o.csv, base.csv, "a rejected edit changes nothing");

    let o = run(&[(true, "max_velocity_rad_s = 2.0", "max_velocity_rad_s = 5.0")]);
    assert_ran_through(&o);
    match &o.events[..] {
        [WatchEvent::Rejected { tick: EDIT_TICK, error }] => {
            let m = error.to_string();
            assert!(m.contains("safety") && m.contains("control.toml") && m.contains("cannot change while running"), "{m}");
        }
        e => panic!("{e:?}"),
    }
    assert_eq!(o.csv, base.csv);
}

#[test]
fn sim_help_documents_watch_and_view_and_view_fails_clearly() {
    let bin = env!("CARGO_BIN_EXE_synergait");
    let help = std::process::Command::new(bin).args(["sim", "--help"]).output().unwrap();
    let help = String::from_utf8_lossy(&help.stdout);
    assert!(help.contains("--watch") && help.contains("--view") && help.contains("--features viewer"), "{help}");
    let out = std::process::Command::new(bin).args(["sim", "--view", "--duration", "0.1"]).env_remove("DISPLAY").env_remove("WAYLAND_DISPLAY").output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    if cfg!(feature = "viewer") {
        assert!(err.contains("no display"), "{err}");
    } else {
        assert!(err.contains("--features viewer"), "{err}");
    }
}
