//! What every runner sets up the same way: the control config (or the shipped default), the
//! synergy model and the generator with the CPG config's coupling, and the base that `--watch`
//! checks reloads against.

use std::path::{Path, PathBuf};

use super::ScenarioError;
use crate::config::cpg::CpgConfig;
use crate::control::{self, ControlConfig};
use crate::generator::Generator;
use crate::synergy::model::SynergyModel;

/// `p`, or the shipped file `default` (a path relative to the repository root), found from the
/// working directory or the workspace this library was built in.
pub fn shipped(p: Option<&Path>, default: &str) -> PathBuf {
    match p {
        Some(p) => p.to_path_buf(),
        None => {
            let local = PathBuf::from(default);
            if local.exists() {
                local
            } else {
                PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..").join(default)
            }
        }
    }
}

/// The control config at `path`, or the shipped default.
pub fn load_control(path: Option<&Path>) -> Result<ControlConfig, ScenarioError> {
    let p = shipped(path, control::config::DEFAULT_PATH);
    Ok(ControlConfig::load(&p)?)
}

/// Where a run's telemetry goes (`--log`, `--live`) and what the MCAP log records of the run.
#[derive(Debug, Clone, Default)]
pub struct TelemetryOut {
    /// `--log`: CSV, or MCAP when it ends in `.mcap`.
    pub log: Option<PathBuf>,
    /// `--live HOST:PORT`: the Foxglove WebSocket stream.
    pub live: Option<String>,
    /// The subcommand and its flags as given (`sim`, `--seed`, `3`, ...), for the MCAP log.
    pub args: Vec<String>,
    /// A lock-step run: the MCAP log waits for room instead of dropping frames.
    pub lossless: bool,
}

/// True if `path` names an MCAP log (`.mcap`, any case).
pub fn is_mcap(path: &Path) -> bool {
    path.extension().is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
}

/// The run's telemetry as `out` says (`None` without `--log` or `--live`); a log path that is one
/// of the files the run reads is refused (the control config, the model (`model`, else the
/// config's), the CPG config, the scene or the robot config). A CSV log gets its units sidecar
/// (`FILE.csv.units`); an MCAP log records `extra` input files besides the configs and the model.
pub fn open_telemetry(
    out: &TelemetryOut,
    cfg: &ControlConfig,
    model: Option<&Path>,
    extra: &[(&str, &Path)],
) -> Result<Option<control::telemetry::Telemetry>, ScenarioError> {
    let csv = match &out.log {
        Some(p) if !is_mcap(p) => {
            check_telemetry_path(p, cfg, model)?;
            Some(
                control::telemetry::Telemetry::create(p)
                    .map_err(|source| ScenarioError::Telemetry { path: p.clone(), source })?,
            )
        }
        _ => None,
    };
    let plan = stream_plan(out, cfg, model, extra)?;
    Ok(match (csv, plan) {
        (Some(c), Some(p)) => Some(c.and_stream(p)),
        (Some(c), None) => Some(c),
        (None, Some(p)) => Some(control::telemetry::Telemetry::streaming(p)),
        (None, None) => None,
    })
}

/// The MCAP log and live stream of `out`, if either (see [`open_telemetry`]): the MCAP file is
/// created now, so a bad path fails before the run starts.
pub fn stream_plan(
    out: &TelemetryOut,
    cfg: &ControlConfig,
    model: Option<&Path>,
    extra: &[(&str, &Path)],
) -> Result<Option<control::telemetry::StreamPlan>, ScenarioError> {
    let mcap_path = out.log.as_ref().filter(|p| is_mcap(p));
    if mcap_path.is_none() && out.live.is_none() {
        return Ok(None);
    }
    let mut mcap = None;
    let mut inputs = control::telemetry::RunInputs::default();
    if let Some(p) = mcap_path {
        check_telemetry_path(p, cfg, model)?;
        let mut files: Vec<(&str, &Path)> =
            vec![("control_config", cfg.path.as_path()), ("model", model.unwrap_or(&cfg.model))];
        if let Some(c) = &cfg.cpg {
            files.push(("cpg_config", c.as_path()));
        }
        files.extend_from_slice(extra);
        let (command, args) = out.args.split_first().map_or(("", &[][..]), |(c, a)| (c.as_str(), a));
        inputs = control::telemetry::RunInputs::read(command, args, &files)
            .map_err(|source| ScenarioError::Telemetry { path: p.clone(), source })?;
        let f = std::fs::File::create(p).map_err(|source| ScenarioError::Telemetry { path: p.clone(), source })?;
        mcap = Some((p.clone(), f));
    }
    Ok(Some(control::telemetry::StreamPlan { mcap, live: out.live.clone(), inputs, lossless: out.lossless }))
}

/// Refuses a telemetry path (`--log`) that is one of the files the run reads (see
/// [`open_telemetry`]).
pub fn check_telemetry_path(path: &Path, cfg: &ControlConfig, model: Option<&Path>) -> Result<(), ScenarioError> {
    let mut inputs: Vec<(String, &Path)> = vec![
        ("the control config".into(), cfg.path.as_path()),
        ("the synergy model".into(), model.unwrap_or(&cfg.model)),
        ("the scene".into(), cfg.scene.as_path()),
        ("the robot config".into(), cfg.robot.as_path()),
    ];
    if let Some(c) = &cfg.cpg {
        inputs.push(("the CPG config".into(), c.as_path()));
    }
    crate::files::check_not_input("--log", path, inputs).map_err(|e| ScenarioError::Invalid(e.to_string()))
}

/// The CPG config of `cfg` (its `cpg` key, or the built-in defaults) and the name to report it by.
fn cpg_config(cfg: &ControlConfig) -> Result<(CpgConfig, PathBuf), ScenarioError> {
    Ok(match &cfg.cpg {
        Some(p) => (CpgConfig::load(p)?, p.clone()),
        None => (CpgConfig::default(), PathBuf::from("<built-in cpg config>")),
    })
}

/// A model and the generator built from it.
#[derive(Debug)]
pub struct Built {
    /// The synergy model.
    pub model: SynergyModel,
    /// The generator, every robot started in the configured style.
    pub generator: Generator,
    /// Stability warnings about the CPG config, each prefixed with its file.
    pub warnings: Vec<String>,
    /// The CPG config's distance → frequency law (eq. 17), for followers.
    pub distance: crate::cpg::coupling::DistanceFrequency,
}

impl Built {
    /// The model's style names (telemetry header).
    pub fn styles(&self) -> Vec<String> {
        self.model.styles.iter().map(|s| s.name.clone()).collect()
    }
}

/// The model of `cfg` (overridden by `model`) and the generator for `robots` robots started in
/// the configured style, coupled as the CPG config's `[coupling]` says (`topology`, `strength`
/// per edge in 1/s, through oscillator `unit`; on from the first tick — `start_s` is for
/// `synergait sync`). One robot, or `topology = "none"`: uncoupled.
pub fn generator(cfg: &ControlConfig, model: Option<&Path>, robots: usize) -> Result<Built, ScenarioError> {
    let mpath = model.unwrap_or(&cfg.model);
    let model = SynergyModel::load(mpath)?;
    check_drives_robot(cfg, &model, mpath)?;
    let (cpg, cpath) = cpg_config(cfg)?;
    let c = &cpg.coupling;
    if c.unit >= model.n_sources() {
        return Err(ScenarioError::Invalid(format!(
            "{}: `coupling.unit` = {}: the model {} has {} oscillators (sources); allowed [0, {})",
            cpath.display(),
            c.unit,
            mpath.display(),
            model.n_sources(),
            model.n_sources()
        )));
    }
    let graph = crate::cpg::CouplingGraph::from_topology(c.topology, robots, c.unit, c.strength);
    let context = || format!("building the generator for {} with {}", mpath.display(), cpath.display());
    let mut g = Generator::with_robots(&model, &cpg, robots, &graph)
        .map_err(|e| ScenarioError::Generator { context: context(), message: e.to_string() })?;
    let warnings = g.stability_warnings().iter().map(|w| format!("{}: {w}", cpath.display())).collect();
    let style = match &cfg.style {
        Some(s) => g.style_index(s).ok_or_else(|| {
            ScenarioError::Invalid(format!("{}: `style`: {}", cfg.path.display(), no_style(&model, mpath, s)))
        })?,
        None => 0,
    };
    for r in 0..robots {
        g.start_in_style(r, style)
            .map_err(|e| ScenarioError::Generator { context: context(), message: e.to_string() })?;
    }
    let distance = crate::cpg::coupling::DistanceFrequency::from_config(&cpg.distance);
    Ok(Built { model, generator: g, warnings, distance })
}

/// "the model M has no style 'S' (its styles: a, b, …)".
pub fn no_style(model: &SynergyModel, path: &Path, style: &str) -> String {
    let names: Vec<&str> = model.styles.iter().map(|s| s.name.as_str()).collect();
    format!("the model {} has no style '{style}' (its styles: {})", path.display(), names.join(", "))
}

/// Whether `model` was learned from a human skeleton: BVH inputs, or channels named
/// `<joint>.x|y|z` (the rotation-vector components of the BVH joint set).
pub fn is_human_skeleton(model: &SynergyModel) -> bool {
    let bvh =
        model.inputs.iter().any(|f| Path::new(&f.path).extension().is_some_and(|e| e.eq_ignore_ascii_case("bvh")));
    let rotvec = !model.channels.is_empty()
        && model.channels.iter().all(|c| c.rsplit_once('.').is_some_and(|(_, axis)| matches!(axis, "x" | "y" | "z")));
    bvh || rotvec
}

/// Refuses a model that cannot drive the robot: one without a channel that the joint map of
/// `cfg` (`[[joints]] channel`) names, saying what the model is and which models drive the robot.
pub fn check_drives_robot(cfg: &ControlConfig, model: &SynergyModel, path: &Path) -> Result<(), ScenarioError> {
    let missing: Vec<(usize, &str)> = cfg
        .joints
        .iter()
        .enumerate()
        .map(|(i, m)| (i, m.channel.as_str()))
        .filter(|(_, c)| !model.channels.iter().any(|m| m == c))
        .collect();
    let Some(&(i, first_missing)) = missing.first() else {
        return Ok(());
    };
    const HOW: &str = "drive the robot with a retargeted model (`synergait retarget`, then `synergait learn`; \
                       e.g. config/models/op3-human.toml with config/control/op3-human.toml) or a pattern \
                       model (`synergait pattern`, then `synergait learn`; e.g. config/models/op3-walk.toml)";
    let n = model.channels.len();
    if is_human_skeleton(model) {
        let first: Vec<&str> = model.channels.iter().take(4).map(String::as_str).collect();
        return Err(ScenarioError::Invalid(format!(
            "the model {} has {n} channels of a human skeleton (BVH joint names: {}, …), not the robot's joints; {HOW}",
            path.display(),
            first.join(", ")
        )));
    }
    // Some joints missing: a typo in the joint map, or a model for another robot.
    let hint = if missing.len() == cfg.joints.len() { format!("; {HOW}") } else { String::new() };
    Err(ScenarioError::Invalid(format!(
        "{}: `joints[{i}].channel`: '{first_missing}' is not a channel of the model {} ({} of the joint map's {} \
         channels are missing; the model has {n}: {}){hint}",
        cfg.path.display(),
        path.display(),
        missing.len(),
        cfg.joints.len(),
        model.channels.join(", ")
    )))
}

/// What `--watch` checks reloads against: the configs as loaded and the loop's joints.
pub fn watch_base(
    cfg: &ControlConfig,
    model: &SynergyModel,
    g: &Generator,
    joints: &[String],
) -> Result<control::watch::WatchBase, ScenarioError> {
    let (cpg, _) = cpg_config(cfg)?;
    let style = match &cfg.style {
        Some(s) => s.clone(),
        None => model.styles.first().map(|s| s.name.clone()).unwrap_or_default(),
    };
    Ok(control::watch::WatchBase {
        control: cfg.clone(),
        cpg,
        joints: joints.to_vec(),
        channels: g.channels().to_vec(),
        style,
        step: g.step_check(),
    })
}

/// Starts the `--watch` thread on `base` and says what it watches.
pub fn file_watcher(base: control::watch::WatchBase) -> Result<(control::watch::FileWatcher, String), ScenarioError> {
    let line = format!(
        "watch: {} (+ its cpg config), checked every {} s",
        base.control.path.display(),
        control::watch::CHECK_PERIOD_S
    );
    let w = control::watch::FileWatcher::spawn(base).map_err(ScenarioError::Watch)?;
    Ok((w, line))
}
