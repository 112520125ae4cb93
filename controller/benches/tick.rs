//! One generator tick for a 20-joint robot (20 channels, 3 oscillators, 60 observers, mixing)
//! with each observer kind; plus a learnt model (`SYNERGAIT_BENCH_MODEL=model.toml`): its tick
//! and its start-up (observer training at load time).
//! Targets (release): SVR < 10 µs, phase < 2 µs.
//!
//! `control_tick`: one whole control tick as `synergait run` does it on the OP3 (shipped
//! control config and model, the robot file `config/robots/op3-dynamixel.toml`), walking:
//! sensors and the OpenCR's IMU through the attitude filter → feedback → generator → safety
//! filter (joint limits, speed limit, fall watch) → the servo goals encoded. `no_io`: the
//! plant is a bus without I/O that encodes the goals as the Dynamixel backend's Sync Write
//! packet (robot file directions and zero offsets, ticks) and reads back what it was sent;
//! `emulated_pty`: the real Dynamixel backend over a pseudo-terminal to the emulated 20-servo
//! chain and OpenCR (Sync Write + Fast Sync Read + the board read per tick). Both lock-step.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use synergait::config::cpg::{CpgConfig, ObserverKind};
use synergait::generator::Generator;
use synergait::synergy::model::{SourceSignal, Style, SynergyModel};

/// 20 channels, 3 sources, `k` harmonics, one style.
fn model(k: usize) -> SynergyModel {
    let c = 20;
    let sources = (0..3)
        .map(|j| SourceSignal {
            re: (0..k).map(|h| 1.0 / (1 + h + j) as f64).collect(),
            im: (0..k).map(|h| 0.3 / (2 + h) as f64).collect(),
        })
        .collect();
    SynergyModel::new(
        (0..c).map(|i| format!("j{i}")).collect(),
        100,
        false,
        sources,
        (0..c).map(|r| vec![0.01 * r as f64, -0.2, 0.1]).collect(),
        vec![Style {
            name: "a".into(),
            period_s: 1.1,
            means: vec![0.1; c],
            weights: (0..c).map(|i| vec![0.2, 0.1 * i as f64 / c as f64, -0.1]).collect(),
            quality: 0.95,
            phase_offset_cycles: 0.0,
        }],
    )
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("tick");
    let dt = 1.0 / 500.0;
    for (kind, name) in
        [(ObserverKind::Phase, "phase"), (ObserverKind::Svr, "svr"), (ObserverKind::KernelRidge, "kernel_ridge")]
    {
        for k in [12, 49] {
            let mut cfg = CpgConfig::default();
            cfg.observer.kind = kind;
            if kind != ObserverKind::Phase && k != 49 {
                continue;
            }
            let mut g = Generator::new(&model(k), &cfg).expect("generator");
            group.bench_function(format!("20ch_3osc_{name}_K{k}"), |b| b.iter(|| black_box(g.tick(black_box(dt))[0])));
        }
    }
    let learnt =
        std::env::var("SYNERGAIT_BENCH_MODEL").ok().and_then(|p| SynergyModel::load(std::path::Path::new(&p)).ok());
    if let Some(m) = &learnt {
        for (kind, name) in [(ObserverKind::Phase, "phase"), (ObserverKind::Svr, "svr")] {
            let mut cfg = CpgConfig::default();
            cfg.observer.kind = kind;
            let mut g = Generator::new(m, &cfg).expect("generator");
            group.bench_function(format!("learnt_model_{name}"), |b| b.iter(|| black_box(g.tick(black_box(dt))[0])));
        }
    } else {
        eprintln!(
            "SKIPPED: learnt-model benchmarks (set SYNERGAIT_BENCH_MODEL=model.toml, e.g. from `synergait learn`)"
        );
    }
    group.finish();
    // Start-up cost: limit cycle + observer training at load time.
    if let Some(m) = &learnt {
        let mut slow = c.benchmark_group("startup");
        slow.sample_size(10);
        for (kind, name) in
            [(ObserverKind::Phase, "phase"), (ObserverKind::Svr, "svr"), (ObserverKind::KernelRidge, "kernel_ridge")]
        {
            let mut cfg = CpgConfig::default();
            cfg.observer.kind = kind;
            slow.bench_function(format!("learnt_model_new_{name}"), |b| {
                b.iter(|| black_box(Generator::new(m, &cfg).expect("generator").channels().len()))
            });
        }
        slow.finish();
    }
}

/// What the control loop adds per tick for `synergait run`'s status line: one publish into the
/// seqlock (the status thread reads it once a second).
fn status(c: &mut Criterion) {
    use synergait::control::status::{LiveStatus, StatusSnapshot};
    let live = LiveStatus::new();
    let snap = StatusSnapshot {
        t_s: 1.0,
        phase: None,
        style: Some((0, 1.0)),
        cmd: Some([0.1, 0.0, 0.2]),
        tilt_rad: Some(0.02),
        bus_errors: 0,
        overruns: 0,
    };
    c.bench_function("status_publish", |b| b.iter(|| live.publish(black_box(&snap))));
    c.bench_function("status_read", |b| b.iter(|| black_box(live.read())));
}

mod whole_tick {
    use std::time::Duration;

    use firmware_bridge::config::{JointConfig, RobotConfig};
    use firmware_bridge::dynamixel::control_table as ct;
    use firmware_bridge::dynamixel::protocol::{encode_instruction, inst, BROADCAST_ID};
    use firmware_bridge::sensors::{BoardReading, Indicator};
    use firmware_bridge::{BusError, JointCommand, JointState, ServoBus};
    use synergait::control::sense::Sense;
    use synergait::control::{Advance, ImuSource, Plant, PlantError, SafePolicy};

    /// The OP3 robot file (IDs, directions, zero offsets), with a generous reply margin for the
    /// emulator on a loaded machine.
    pub fn op3() -> RobotConfig {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/robots/op3-dynamixel.toml");
        let mut c = RobotConfig::load(path).expect("op3 robot file");
        c.bus.reply_margin_s = 0.05;
        c
    }

    /// Servos without I/O: each goal is encoded as the Dynamixel backend encodes it (joint →
    /// servo angle → ticks, one Sync Write packet of Goal Position into a reused buffer), and
    /// the servos are read back where they were sent; the board reads upright at rest.
    pub struct NoIoBus {
        names: Vec<String>,
        joints: Vec<JointConfig>,
        q: Vec<f64>,
        params: Vec<u8>,
        packet: Vec<u8>,
        board: BoardReading,
    }

    impl NoIoBus {
        pub fn new(cfg: &RobotConfig) -> Self {
            let n = cfg.joint.len();
            Self {
                names: cfg.joint.iter().map(|j| j.name.clone()).collect(),
                joints: cfg.joint.clone(),
                q: vec![0.0; n],
                params: Vec::with_capacity(4 + 5 * n),
                packet: Vec::with_capacity(16 + 2 * (4 + 5 * n)),
                board: BoardReading { accel: [0.0, 0.0, 9.81], voltage_v: 12.0, ..BoardReading::default() },
            }
        }
    }

    impl ServoBus for NoIoBus {
        fn joint_names(&self) -> &[String] {
            &self.names
        }
        fn set_torque(&mut self, _enabled: bool) -> Result<(), BusError> {
            Ok(())
        }
        fn write_targets(&mut self, targets: &[JointCommand]) -> Result<(), BusError> {
            self.params.clear();
            self.params.extend_from_slice(&ct::addr::GOAL_POSITION.to_le_bytes());
            self.params.extend_from_slice(&4u16.to_le_bytes());
            for ((j, t), q) in self.joints.iter().zip(targets).zip(self.q.iter_mut()) {
                let ticks = ct::rad_to_ticks(j.direction * t.position + j.zero_offset);
                self.params.push(j.id);
                self.params.extend_from_slice(&ticks.to_le_bytes());
                *q = t.position;
            }
            self.packet.clear();
            encode_instruction(&mut self.packet, BROADCAST_ID, inst::SYNC_WRITE, &self.params);
            std::hint::black_box(&self.packet);
            Ok(())
        }
        fn read_states(&mut self, out: &mut [JointState]) -> Result<(), BusError> {
            for (o, &q) in out.iter_mut().zip(&self.q) {
                *o = JointState { position: q, velocity: 0.0, effort: 0.0, ..JointState::default() };
            }
            Ok(())
        }
        fn safe_state(&mut self) -> Result<(), BusError> {
            Ok(())
        }
        fn cycle_time(&self) -> Duration {
            Duration::from_millis(8)
        }
        fn board(&self) -> Option<&BoardReading> {
            Some(&self.board)
        }
        fn set_indicator(&mut self, _state: Indicator) -> Result<(), BusError> {
            Ok(())
        }
    }

    /// A hardware plant run lock-step: the bench times the tick's work, not the wait for the
    /// next deadline.
    pub struct Unpaced<P: Plant>(pub P);

    impl<P: Plant> Plant for Unpaced<P> {
        fn robots(&self) -> usize {
            self.0.robots()
        }
        fn joint_names(&self, r: usize) -> &[String] {
            self.0.joint_names(r)
        }
        fn sense(&mut self, r: usize, out: &mut Sense) -> Result<(), BusError> {
            self.0.sense(r, out)
        }
        fn actuate(&mut self, r: usize, targets: &[JointCommand]) -> Result<(), BusError> {
            self.0.actuate(r, targets)
        }
        fn advance(&mut self) -> Result<Advance, PlantError> {
            self.0.advance()
        }
        fn safe_state(&mut self, r: usize, policy: SafePolicy) -> Result<(), BusError> {
            self.0.safe_state(r, policy)
        }
        fn real_time(&self) -> bool {
            false
        }
        fn imu_source(&self) -> ImuSource {
            self.0.imu_source()
        }
        fn health(&self) -> Option<firmware_bridge::BusHealth> {
            self.0.health()
        }
    }

    /// Lock-step ticks of the shipped config and model on `plant`, walking (past the start-up
    /// ramp and the gait's fade-in), timed one tick per iteration.
    pub fn bench_plant(c: &mut criterion::Criterion, name: &str, plant: &mut dyn Plant) {
        use synergait::control::{ControlLoop, LoopOptions};
        let cfg = synergait::scenario::build::load_control(None).expect("shipped control config");
        let synergait::scenario::build::Built { model, generator: mut g, .. } =
            synergait::scenario::build::generator(&cfg, None, 1).expect("shipped model");
        let styles: Vec<String> = model.styles.iter().map(|s| s.name.clone()).collect();
        let never = || false;
        let opts =
            LoopOptions { ticks: u64::MAX, paced: false, seed: 1, stand_only: false, stop: &never, styles: &styles };
        let mut l = ControlLoop::new(plant, &cfg, &mut g, &opts).expect("control loop");
        let walking = ((cfg.startup.ramp_s + cfg.startup.gait_fade_s) * cfg.rates.control_hz).ceil() as u64 + 1;
        for _ in 0..walking {
            assert!(l.step().expect("tick").is_none(), "the run ended during the start-up");
        }
        c.bench_function(name, |b| {
            b.iter(|| {
                let stop = l.step().expect("tick");
                assert!(stop.is_none(), "the run ended: {stop:?}");
            })
        });
    }
}

/// One whole control tick (see the module docs): without I/O, and over the emulated chain.
fn control_tick(c: &mut Criterion) {
    use firmware_bridge::dynamixel::DynamixelBus;
    use firmware_bridge::emulator::{ChainOptions, Emulator, TimeMode};
    use synergait::control::BusPlant;
    use whole_tick::{bench_plant, op3, NoIoBus, Unpaced};

    let rc = op3();
    let dt = 0.008;
    let mut plant = Unpaced(BusPlant::new(NoIoBus::new(&rc), dt));
    bench_plant(c, "control_tick/no_io", &mut plant);

    let emu = Emulator::spawn(ChainOptions { time: TimeMode::PerSyncWrite(dt), ..ChainOptions::default() })
        .expect("emulated chain on a pty");
    let mut bus = DynamixelBus::open_port(rc, emu.path().to_str().expect("pty path")).expect("open the pty");
    bus.start().expect("start the emulated chain");
    let mut plant = Unpaced(BusPlant::new(bus, dt));
    bench_plant(c, "control_tick/emulated_pty", &mut plant);
}

criterion_group!(benches, bench, status, control_tick);
criterion_main!(benches);
