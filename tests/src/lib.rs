//! Helpers shared by the system tests (`tests/system/`, one test binary): the repository root,
//! the `synergait` binary under test, an emulated servo chain served by `synergait emulate`
//! (and the MuJoCo-backed twin of `synergait emulate --physics`), starting a run and waiting until
//! its loop is live, a per-thread counting allocator, the look-up of the optional data in
//! `../shared`, and for the hardware run path: posing the emulated servos, reading back their
//! Torque Enable, an in-process chain's start pose, and a fake bus with a lock-step plant for loop
//! tests without a pty.
//!
//! The system tests run the `synergait` binary, which Cargo builds for the tests of the
//! `synergait` package only: `cargo test --workspace` (`scripts/test.sh`) builds it; with
//! `cargo test -p synergait-system-tests` alone, build it first (`cargo build --release -p
//! synergait`), else the tests run the binary as it was last built.

#![warn(missing_docs)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::ffi::OsStr;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::sync::{Mutex, MutexGuard, OnceLock};

/// The repository root (where `config/` is, and beside which `../shared` sits).
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ sits in the repository root").to_path_buf()
}

/// The `synergait` binary under test; use it wherever a program path goes (`Command::new(BIN)`).
/// See [`Bin::path`] for where it is looked for.
pub const BIN: Bin = Bin;

/// The type of [`BIN`]: resolves to the binary's path on first use.
#[derive(Clone, Copy, Debug)]
pub struct Bin;

impl Bin {
    /// Path of the `synergait` binary: `$SYNERGAIT_BIN` if set, else `synergait` in the profile
    /// folder of the running test binary (`target/release/deps/system-…` →
    /// `target/release/synergait`, so `CARGO_TARGET_DIR` and `--target` are followed), else in
    /// `$CARGO_TARGET_DIR` (or `target/`) under this build's profile. Panics with the command
    /// that builds it if it is absent.
    pub fn path(self) -> &'static Path {
        static PATH: OnceLock<Result<PathBuf, String>> = OnceLock::new();
        match PATH.get_or_init(find_bin) {
            Ok(p) => p,
            Err(e) => panic!("{e}"),
        }
    }
}

impl AsRef<OsStr> for Bin {
    fn as_ref(&self) -> &OsStr {
        self.path().as_os_str()
    }
}

impl AsRef<Path> for Bin {
    fn as_ref(&self) -> &Path {
        self.path()
    }
}

fn find_bin() -> Result<PathBuf, String> {
    let name = format!("synergait{}", std::env::consts::EXE_SUFFIX);
    if let Some(p) = std::env::var_os("SYNERGAIT_BIN") {
        let p = PathBuf::from(p);
        return if p.is_file() {
            Ok(p)
        } else {
            Err(format!("SYNERGAIT_BIN is set to {}, which is not a file", p.display()))
        };
    }
    let mut profile = if cfg!(debug_assertions) { "debug" } else { "release" }.to_string();
    let mut candidates = Vec::new();
    // Cargo puts test binaries in `<target>/<profile>/deps/`, binaries in `<target>/<profile>/`.
    if let Some(dir) = std::env::current_exe().ok().and_then(|e| e.parent().map(Path::to_path_buf)) {
        if dir.file_name() == Some(OsStr::new("deps")) {
            if let Some(profile_dir) = dir.parent() {
                if let Some(p) = profile_dir.file_name() {
                    profile = p.to_string_lossy().into_owned();
                }
                candidates.push(profile_dir.join(&name));
            }
        }
    }
    let target = std::env::var_os("CARGO_TARGET_DIR").map_or_else(|| root().join("target"), |t| root().join(t));
    let fallback = target.join(&profile).join(&name);
    if !candidates.contains(&fallback) {
        candidates.push(fallback);
    }
    if let Some(p) = candidates.iter().find(|p| p.is_file()) {
        return Ok(p.clone());
    }
    let flag = match profile.as_str() {
        "debug" => String::new(),
        "release" => " --release".to_string(),
        p => format!(" --profile {p}"),
    };
    let looked: Vec<String> = candidates.iter().map(|p| p.display().to_string()).collect();
    Err(format!(
        "the synergait binary is not built (looked for {}). Cargo builds it for the tests of the \
         synergait package only: run `cargo test --workspace{flag}` (scripts/test.sh does), or build \
         it first with `cargo build{flag} -p synergait`, or set SYNERGAIT_BIN to its path",
        looked.join(", ")
    ))
}

/// A running `synergait emulate` (killed on drop) and the pty it serves.
pub struct Emu {
    /// The emulator process.
    pub child: Child,
    /// Its pseudo-terminal, from the `PORT /dev/pts/N` first line.
    pub port: String,
}

impl Drop for Emu {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Start an emulated chain of servos 1–20 with extra emulator options.
pub fn emulate(extra: &[&str]) -> Emu {
    let mut child = Command::new(BIN)
        .args(["emulate", "--ids", "1-20", "--duration", "60"])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn synergait emulate");
    let stdout = child.stdout.take().unwrap();
    let mut line = String::new();
    BufReader::new(stdout).read_line(&mut line).unwrap();
    let port = line.trim().strip_prefix("PORT ").unwrap_or_else(|| panic!("first line was {line:?}")).to_string();
    assert!(port.starts_with("/dev/"), "{port}");
    Emu { child, port }
}

/// A running `synergait emulate --physics` (killed on drop): its pty and the rest of its
/// stdout, which holds the ground-truth summary once it has ended.
pub struct TwinProcess {
    /// The twin process.
    pub child: Child,
    /// Its pseudo-terminal, from the `PORT /dev/pts/N` first line.
    pub port: String,
    stdout: BufReader<ChildStdout>,
}

impl TwinProcess {
    /// Waits until the twin ends by itself (its `--duration`) and returns the rest of its stdout
    /// (the summary; with `--json` one JSON line).
    pub fn wait(&mut self) -> String {
        let mut rest = String::new();
        std::io::Read::read_to_string(&mut self.stdout, &mut rest).expect("read the twin's stdout");
        let _ = self.child.wait();
        rest
    }

    /// Sends SIGINT (as Ctrl-C), then [`TwinProcess::wait`]s.
    pub fn finish(&mut self) -> String {
        let ok = Command::new("kill").args(["-INT", &self.child.id().to_string()]).status();
        assert!(ok.is_ok_and(|s| s.success()), "kill -INT {}", self.child.id());
        self.wait()
    }
}

impl Drop for TwinProcess {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Start `synergait emulate --physics` (the MuJoCo OP3 behind the emulated servos and OpenCR,
/// paced to real time) with extra options, e.g. `["--json", "--duration", "20"]`.
pub fn twin(extra: &[&str]) -> TwinProcess {
    let mut child = Command::new(BIN)
        .args(["emulate", "--physics"])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn synergait emulate --physics");
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    stdout.read_line(&mut line).unwrap();
    let port = line.trim().strip_prefix("PORT ").unwrap_or_else(|| panic!("first line was {line:?}")).to_string();
    assert!(port.starts_with("/dev/"), "{port}");
    TwinProcess { child, port, stdout }
}

/// Held by a test that runs something paced to real time (a twin, `synergait run`): such tests
/// take turns, so they do not slow each other down on a small machine.
pub fn real_time_turn() -> MutexGuard<'static, ()> {
    static TURN: Mutex<()> = Mutex::new(());
    TURN.lock().unwrap_or_else(|e| e.into_inner())
}

/// Spawn `synergait ARGS…` with piped output and wait until it reports `running:` on stderr
/// (the loop is live); panics if the process ends first. Keep the returned stderr reader alive
/// until the process has ended: dropping it closes the pipe under the running process.
pub fn spawn_until_running(args: &[&str], extra: &[&OsStr]) -> (Child, BufReader<std::process::ChildStderr>) {
    let mut child = Command::new(BIN)
        .args(args)
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn synergait");
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    while !line.contains("running:") {
        line.clear();
        assert!(err.read_line(&mut line).unwrap() > 0, "{args:?} ended before it was running");
    }
    (child, err)
}

/// A global allocator that counts allocations and reallocations per thread (installed in
/// `system/main.rs`). The tests run in parallel threads of one binary, so each thread sees only
/// its own count: measure code that runs on the test's own thread.
pub struct Counting;

thread_local! {
    // Const-initialised and without a destructor: usable inside the allocator.
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

fn count_one() {
    let _ = ALLOCS.try_with(|n| n.set(n.get() + 1));
}

/// Allocations and reallocations made so far on the calling thread (with [`Counting`] installed).
pub fn allocations_so_far() -> usize {
    ALLOCS.with(Cell::get)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count_one();
        unsafe { System.alloc(l) }
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        count_one();
        unsafe { System.alloc_zeroed(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        count_one();
        unsafe { System.realloc(p, l, n) }
    }
}

/// `../shared/<rel>` beside the checkout if it exists; else prints why `test` is skipped
/// (`SKIPPED: …`) and returns `None`.
pub fn shared(rel: &str, test: &str) -> Option<PathBuf> {
    let p = root().join("../shared").join(rel);
    if p.exists() {
        Some(p)
    } else {
        println!("SKIPPED: {test}: {} is absent (../shared must sit beside the checkout)", p.display());
        None
    }
}

/// Runs `s` in MuJoCo with no outputs (lock-step, never stopped from outside) and returns the
/// control loop's summary.
pub fn simulate(
    s: &synergait::scenario::Scenario,
) -> Result<synergait::control::RunSummary, synergait::scenario::ScenarioError> {
    synergait::scenario::Runner::new(s).sim().map(|r| r.summary)
}

/// A scenario of `duration_s` simulated seconds, otherwise the shipped default.
pub fn scenario(duration_s: f64) -> synergait::scenario::Scenario {
    synergait::scenario::Scenario { duration_s, ..Default::default() }
}

/// The shipped control config (`config/control/default.toml`).
pub fn shipped_control() -> synergait::control::ControlConfig {
    synergait::control::ControlConfig::load(root().join("config/control/default.toml"))
        .expect("the shipped control config")
}

/// Moves the emulated servos on `port` (robot config `robot`) into `pose` (rad by joint name;
/// missing joints to 0) through the Dynamixel backend — start, ramp, hold — and switches their
/// torque off again, so a run finds the robot there. Panics with the bus error if that fails.
pub fn pose_emulated(port: &str, robot: &Path, pose: &std::collections::BTreeMap<String, f64>) {
    use firmware_bridge::{JointCommand, JointState, ServoBus};
    let cfg = firmware_bridge::RobotConfig::load(robot).expect("robot config");
    let mut bus = firmware_bridge::dynamixel::DynamixelBus::open_port(cfg, port).expect("open the emulator's pty");
    bus.start().expect("start the emulated chain");
    let targets: Vec<JointCommand> =
        bus.joint_names().iter().map(|n| JointCommand { position: pose.get(n).copied().unwrap_or(0.0) }).collect();
    let mut st = vec![JointState::default(); targets.len()];
    let t0 = std::time::Instant::now();
    loop {
        bus.write_targets(&targets).expect("write targets");
        bus.read_states(&mut st).expect("read states");
        let off = st.iter().zip(&targets).map(|(s, t)| (s.position - t.position).abs()).fold(0.0, f64::max);
        if off < 0.01 || t0.elapsed().as_secs_f64() > 10.0 {
            assert!(off < 0.01, "the emulated servos did not reach the pose: {off} rad off");
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(8));
    }
    bus.set_torque(false).expect("torque off");
}

/// Torque Enable (register 64) of every servo of the robot config `robot` on `port`, read
/// through the library: `(id, value)` in joint order.
pub fn torque_enable(port: &str, robot: &Path) -> Vec<(u8, u8)> {
    let cfg = firmware_bridge::RobotConfig::load(robot).expect("robot config");
    let ids = cfg.ids();
    let mut bus = firmware_bridge::dynamixel::DynamixelBus::open_port(cfg, port).expect("open the emulator's pty");
    ids.into_iter()
        .map(|id| {
            let mut b = [0u8; 4];
            bus.read_register(id, 64, 1, &mut b).unwrap_or_else(|e| panic!("servo {id}: {e}"));
            (id, b[0])
        })
        .collect()
}

/// Initial shaft positions (ticks, 2048 = 0 rad) for an in-process emulated chain of the robot
/// config `robot` standing in `pose` (rad by joint name, servo frame = joint frame there).
pub fn initial_ticks(robot: &Path, pose: &std::collections::BTreeMap<String, f64>) -> Vec<i32> {
    let cfg = firmware_bridge::RobotConfig::load(robot).expect("robot config");
    cfg.joint
        .iter()
        .map(|j| {
            let rad = j.servo_from_joint(pose.get(&j.name).copied().unwrap_or(0.0));
            firmware_bridge::dynamixel::control_table::rad_to_ticks(rad)
        })
        .collect()
}

/// A servo bus for loop tests without a pty: servos at their targets at once, an upright board
/// at rest; counts the writes and the torque-off commands.
#[derive(Debug, Clone)]
pub struct FakeBus {
    /// Joint names, bus order.
    pub names: Vec<String>,
    /// Present positions, rad.
    pub q: Vec<f64>,
    /// The board reading (`None`: no board).
    pub board: Option<firmware_bridge::sensors::BoardReading>,
    /// Target writes so far.
    pub writes: u64,
    /// Torque-off commands so far.
    pub torque_off: u64,
}

impl FakeBus {
    /// The joints of `pose` (by name, bus order = name order), standing in it.
    pub fn new(pose: &std::collections::BTreeMap<String, f64>) -> Self {
        let board =
            firmware_bridge::sensors::BoardReading { accel: [0.0, 0.0, 9.81], voltage_v: 12.0, ..Default::default() };
        Self {
            names: pose.keys().cloned().collect(),
            q: pose.values().copied().collect(),
            board: Some(board),
            writes: 0,
            torque_off: 0,
        }
    }
}

impl firmware_bridge::ServoBus for FakeBus {
    fn joint_names(&self) -> &[String] {
        &self.names
    }
    fn set_torque(&mut self, enabled: bool) -> Result<(), firmware_bridge::BusError> {
        self.torque_off += u64::from(!enabled);
        Ok(())
    }
    fn write_targets(&mut self, targets: &[firmware_bridge::JointCommand]) -> Result<(), firmware_bridge::BusError> {
        self.writes += 1;
        for (q, t) in self.q.iter_mut().zip(targets) {
            *q = t.position;
        }
        Ok(())
    }
    fn read_states(&mut self, out: &mut [firmware_bridge::JointState]) -> Result<(), firmware_bridge::BusError> {
        for (o, &q) in out.iter_mut().zip(&self.q) {
            o.position = q;
        }
        Ok(())
    }
    fn safe_state(&mut self) -> Result<(), firmware_bridge::BusError> {
        Ok(())
    }
    fn cycle_time(&self) -> std::time::Duration {
        std::time::Duration::from_millis(1)
    }
    fn board(&self) -> Option<&firmware_bridge::sensors::BoardReading> {
        self.board.as_ref()
    }
}

/// A plant run lock-step (not paced to wall-clock time), otherwise the plant itself.
#[derive(Debug)]
pub struct LockStep<P>(pub P);

impl<P: synergait::control::Plant> synergait::control::Plant for LockStep<P> {
    fn robots(&self) -> usize {
        self.0.robots()
    }
    fn joint_names(&self, r: usize) -> &[String] {
        self.0.joint_names(r)
    }
    fn sense(&mut self, r: usize, out: &mut synergait::control::sense::Sense) -> Result<(), firmware_bridge::BusError> {
        self.0.sense(r, out)
    }
    fn actuate(&mut self, r: usize, t: &[firmware_bridge::JointCommand]) -> Result<(), firmware_bridge::BusError> {
        self.0.actuate(r, t)
    }
    fn advance(&mut self) -> Result<synergait::control::Advance, synergait::control::PlantError> {
        self.0.advance()
    }
    fn safe_state(&mut self, r: usize, p: synergait::control::SafePolicy) -> Result<(), firmware_bridge::BusError> {
        self.0.safe_state(r, p)
    }
    fn real_time(&self) -> bool {
        false
    }
    fn imu_source(&self) -> synergait::control::ImuSource {
        self.0.imu_source()
    }
}

/// The shipped control config with a shorter gait fade (0.5 s) and sit (2 s), its relative
/// paths made absolute so it works from a temporary file.
pub fn fast_control() -> tempfile::NamedTempFile {
    let dir = root().join("config/control");
    let text = std::fs::read_to_string(dir.join("default.toml")).unwrap();
    let text = text
        .replace("\"../", &format!("\"{}/../", dir.display()))
        .replace("gait_fade_s = 2.0", "gait_fade_s = 0.5")
        .replace("sit_s = 3.0", "sit_s = 2.0");
    let mut f = tempfile::NamedTempFile::with_suffix(".toml").unwrap();
    std::io::Write::write_all(&mut f, text.as_bytes()).unwrap();
    f
}

/// The shipped OP3 scene with one joint made a stiff spring (1e12 N·m/rad), which MuJoCo's
/// explicit integration of joint springs cannot follow: the accelerations explode within a few
/// physics steps. Returns the control config (with `on_bus_fault` as given) naming that scene.
pub fn unstable_control(dir: &Path, on_bus_fault: &str) -> PathBuf {
    let robots = root().join("config/robots");
    let xml = std::fs::read_to_string(robots.join("op3.xml")).unwrap();
    let joint = r#"<joint name="l_sho_pitch" axis="0 1 0" range="-2.83 2.83"/>"#;
    assert!(xml.contains(joint));
    let stiff = r#"<joint name="l_sho_pitch" axis="0 1 0" range="-2.83 2.83" stiffness="1e12" springref="1"/>"#;
    std::fs::write(dir.join("op3.xml"), xml.replace(joint, stiff)).unwrap();
    std::fs::copy(robots.join("op3-sim.toml"), dir.join("op3-sim.toml")).unwrap();
    let scene = std::fs::read_to_string(root().join("config/scenes/op3.toml")).unwrap();
    std::fs::write(dir.join("scene.toml"), scene.replace("../robots/op3-sim.toml", "op3-sim.toml")).unwrap();
    let cdir = root().join("config/control");
    let text = std::fs::read_to_string(cdir.join("default.toml")).unwrap();
    assert!(text.contains("on_bus_fault = \"hold\""));
    let text = text
        .replace("scene = \"../scenes/op3.toml\"", &format!("scene = \"{}\"", dir.join("scene.toml").display()))
        .replace("on_bus_fault = \"hold\"", &format!("on_bus_fault = \"{on_bus_fault}\""))
        .replace("\"../", &format!("\"{}/../", cdir.display()));
    let control = dir.join("control.toml");
    std::fs::write(&control, text).unwrap();
    control
}
