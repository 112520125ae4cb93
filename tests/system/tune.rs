//! `scripts/tune.py`: two worker processes tune one study through a shared storage, `--apply`
//! writes the best values into a copy of the gait file's `[walk]` table only and regenerates a
//! model that loads, a journal storage works, and a bad `--space` is refused by file and key.
//! The script installs Optuna into its venv on first use, so these tests need PyPI once; without
//! it they fail with pip's message.

use std::path::Path;
use std::process::{Command, Output};

use synergait::synergy::model::SynergyModel;
use synergait_system_tests::{root, BIN};

/// `python3 scripts/tune.py ARGS` on the binary under test, a tiny budget per trial.
fn tune(args: &[&str]) -> Command {
    let mut c = Command::new("python3");
    c.arg(root().join("scripts/tune.py")).arg("--binary").arg(BIN.path()).args(args).current_dir(root());
    c
}

fn check(o: &Output, what: &str) -> String {
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{what} failed ({}):\n{err}", o.status);
    String::from_utf8_lossy(&o.stdout).into_owned()
}

const TINY: [&str; 8] = ["--trials", "2", "--eval-trials", "2", "--eval-duration", "6", "--threads", "1"];

fn show(storage: &str, study: &str, gait: &Path) -> serde_json::Value {
    let out = check(
        &tune(&["--show", "--json", "--storage", storage, "--study", study, "--gait"]).arg(gait).output().unwrap(),
        "--show",
    );
    serde_json::from_str(&out).unwrap()
}

#[test]
fn two_workers_share_one_study_and_apply_edits_only_the_walk_table() {
    let dir = tempfile::tempdir().unwrap();
    let gait = dir.path().join("op3-walk.toml");
    let original = std::fs::read_to_string(root().join("config/gaits/op3-walk.toml")).unwrap();
    std::fs::write(&gait, &original).unwrap();
    let storage = format!("sqlite:///{}", dir.path().join("tune.db").display());
    // Two independent processes, as on two machines: only the storage is shared.
    let workers: Vec<_> = (0..2)
        .map(|k| {
            tune(&["--storage", &storage, "--study", "tiny", "--seed", &k.to_string(), "--gait"])
                .arg(&gait)
                .args(TINY)
                .output_spawned()
        })
        .collect();
    for (k, w) in workers.into_iter().enumerate() {
        check(&w.wait_with_output().unwrap(), &format!("worker {k}"));
    }
    let s = show(&storage, "tiny", &gait);
    let trials = s["trials"].as_array().unwrap();
    assert_eq!(trials.len(), 4, "{s}");
    assert!(trials.iter().all(|t| t["state"] == "COMPLETE"), "{s}");
    let mut workers: Vec<&str> = trials.iter().map(|t| t["worker"].as_str().unwrap()).collect();
    workers.sort();
    workers.dedup();
    assert_eq!(workers.len(), 2, "the trials of both workers: {workers:?}");
    for t in trials {
        let st = &t["styles"]["straight"];
        assert_eq!(st["direction"], "forward", "{t}");
        assert_eq!(st["runs"], 3, "2 randomised runs + the nominal one: {t}");
        let w = st["walked"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&w), "{t}");
    }
    let best = s["best"][0].clone();
    let best_value = best["values"][0].as_f64().unwrap();
    assert!(trials.iter().all(|t| t["values"][0].as_f64().unwrap() <= best_value), "{s}");

    let model = dir.path().join("model.toml");
    check(
        &tune(&["--apply", "--storage", &storage, "--study", "tiny", "--gait"])
            .arg(&gait)
            .arg("--model-out")
            .arg(&model)
            .output()
            .unwrap(),
        "--apply",
    );
    // The best values are in the copy's [walk] table ...
    let text = std::fs::read_to_string(&gait).unwrap();
    let doc: toml::Table = text.parse().unwrap();
    let walk = doc["walk"].as_table().unwrap();
    let params = best["params"].as_object().unwrap();
    assert!(params.len() >= 5, "{best}");
    for (k, v) in params {
        let got = walk[k].as_float().unwrap();
        assert!((got - v.as_f64().unwrap()).abs() < 1e-9, "{k}: {got} vs {v}");
    }
    // ... and only there: every other line is unchanged, a [walk] line keeps its key and comment.
    let old: Vec<&str> = original.lines().collect();
    let new: Vec<&str> = text.lines().collect();
    assert_eq!(old.len(), new.len());
    let mut in_walk = false;
    let (mut changed, mut expected) = (0, 0);
    for (a, b) in old.iter().zip(&new) {
        if a.starts_with('[') {
            in_walk = *a == "[walk]";
        }
        let key = a.split('=').next().unwrap().trim();
        if in_walk && params.contains_key(key) {
            assert_eq!(a.split_once('#').map(|x| x.1), b.split_once('#').map(|x| x.1), "{a} → {b}");
            assert!(b.starts_with(&format!("{key} = ")), "{b}");
            changed += usize::from(a != b);
            let was: f64 = a.split('=').nth(1).unwrap().split('#').next().unwrap().trim().parse().unwrap();
            expected += usize::from((was - params[key].as_f64().unwrap()).abs() > 1e-9);
        } else {
            assert_eq!(a, b);
        }
    }
    assert_eq!(changed, expected, "the [walk] lines whose value the best trial changed");
    let styles = doc["style"].as_array().unwrap().len();
    // The regenerated model loads and has every style of the gait file.
    let m = SynergyModel::load(&model).unwrap();
    assert_eq!(m.styles.len(), styles);
    assert_eq!(m.styles[0].name, "straight");
}

#[test]
fn a_journal_storage_works_and_a_bad_space_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let gait = root().join("config/gaits/op3-walk.toml");
    let journal = dir.path().join("tune.journal");
    let storage = format!("journal:{}", journal.display());
    check(
        &tune(&["--storage", &storage, "--study", "j", "--space"])
            .arg(space(dir.path(), "good", "[space]\nstep_m = [0.04, 0.06]\nperiod_s = [0.55, 0.65, 0.01]\n"))
            .args(["--trials", "1", "--eval-trials", "1", "--eval-duration", "5"])
            .output()
            .unwrap(),
        "journal worker",
    );
    assert!(journal.is_file());
    let s = show(&storage, "j", &gait);
    let t = &s["trials"][0];
    assert_eq!(s["trials"].as_array().unwrap().len(), 1, "{s}");
    let period = t["params"]["period_s"].as_f64().unwrap();
    assert!((0.55..=0.65).contains(&period), "{t}");
    assert_eq!(t["params"].as_object().unwrap().len(), 2, "{t}");

    for (k, (body, what)) in [
        ("[space]\nstep_mm = [0.04, 0.06]\n", "space.step_mm"),
        ("[space]\nstep_m = [0.06, 0.04]\n", "space.step_m"),
        ("[space]\nheight_m = [0.15, 0.3]\n", "space.height_m"),
        ("[spaces]\nstep_m = [0.04, 0.06]\n", "spaces"),
    ]
    .into_iter()
    .enumerate()
    {
        let file = space(dir.path(), &format!("bad-{k}"), body);
        let o = tune(&["--storage", &storage, "--study", "j", "--trials", "1", "--space"]).arg(&file).output().unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{body}");
        assert!(e.contains(&file.display().to_string()) && e.contains(what), "{body}: {e}");
        assert!(!e.contains("Traceback"), "{e}");
    }
}

fn space(dir: &Path, name: &str, body: &str) -> std::path::PathBuf {
    let p = dir.join(format!("space-{name}.toml"));
    std::fs::write(&p, body).unwrap();
    p
}

trait Spawn {
    fn output_spawned(&mut self) -> std::process::Child;
}

impl Spawn for Command {
    fn output_spawned(&mut self) -> std::process::Child {
        self.stdout(std::process::Stdio::piped()).stderr(std::process::Stdio::piped()).spawn().unwrap()
    }
}
