//! `synergait bus …`: commands for people at a real robot (ROBOTIS U2D2 or OpenCR on Linux):
//! scan the bus, read or write one control-table register, torque on/off, and the present pose
//! in radians by joint name. The logic lives in `firmware_bridge::tools`.

use std::path::PathBuf;

use anyhow::bail;
use firmware_bridge::dynamixel::budget;
use firmware_bridge::tools::{self, DEFAULT_BAUD, DEFAULT_PORT};
use firmware_bridge::RobotConfig;

/// Arguments of `synergait bus`.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Examples:\n  synergait bus scan --json\n  synergait bus read 7 132        # Present Position of servo 7\n  synergait bus write 7 65 1      # LED on\n  synergait bus torque off\n  synergait bus pose --robot config/robots/op3-dynamixel.toml\n  synergait bus run --duration 10 --robot config/robots/op3-dynamixel.toml\n  synergait bus budget --baud 1000000 --period-ms 8"
)]
pub struct BusArgs {
    /// The bus command.
    #[command(subcommand)]
    pub command: BusCommand,
}

/// How to reach the bus: the serial device, its baud rate, the OP3's servo power.
#[derive(Debug, Clone, clap::Args)]
pub struct LinkArgs {
    /// Serial device: a U2D2 is usually /dev/ttyUSB0, an OpenCR /dev/ttyACM0
    /// [default: /dev/ttyUSB0; for `pose` and `run`: the robot config's bus.port].
    #[arg(long, value_name = "PORT")]
    pub port: Option<String>,
    /// Baud rate in bits/s (OP3: 2000000; factory default of X servos: 57600)
    /// [default: 2000000; for `pose` and `run`: the robot config's bus.baud].
    #[arg(long, value_name = "BAUD")]
    pub baud: Option<u32>,
    /// Leave the OP3's servo power as it is. By default, when an OpenCR answers at ID 200 with
    /// servo power off, the commands that talk to servos switch it on first (register 24; the
    /// servos boot with torque off, nothing moves).
    #[arg(long)]
    pub no_power_on: bool,
}

/// `synergait bus` subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum BusCommand {
    /// Broadcast ping: list every servo's ID, model number and firmware version, and the OP3's
    /// OpenCR (servo power, supply voltage, IMU) if it answers at ID 200. Every expected ID the
    /// broadcast missed is pinged again (up to 12 times); missed and corrupt replies are
    /// reported, and the command fails when the servos found differ from the expected ones.
    Scan {
        /// The bus.
        #[command(flatten)]
        link: LinkArgs,
        /// Print one JSON array of the servos' {"id", "model", "firmware"} (the OpenCR is shown in
        /// the text output only; the reply counts go to stderr).
        #[arg(long)]
        json: bool,
        /// The servo IDs that must answer, e.g. `1-20` or `1,3,5-7`, or `any` to list what answers
        /// without checking [default: the IDs of --robot].
        #[arg(long, value_name = "IDS")]
        expect: Option<String>,
        /// Robot config whose joint IDs are expected when --expect is not given [default:
        /// config/robots/op3-dynamixel.toml, if it exists].
        #[arg(long, value_name = "TOML")]
        robot: Option<PathBuf>,
    },
    /// Read one register; the size comes from the XM430 control table (the OpenCR's for ID 200)
    /// unless --len is given.
    Read {
        /// The bus.
        #[command(flatten)]
        link: LinkArgs,
        /// Servo ID.
        id: u8,
        /// Control-table address (e.g. 132 = Present Position).
        address: u16,
        /// Bytes to read (default: the item's size).
        #[arg(long)]
        len: Option<u16>,
    },
    /// Write one register (little endian; size from the control table unless --len is given).
    Write {
        /// The bus.
        #[command(flatten)]
        link: LinkArgs,
        /// Servo ID (254 = broadcast).
        id: u8,
        /// Control-table address (e.g. 64 = Torque Enable).
        address: u16,
        /// Value to write (raw units).
        #[arg(allow_negative_numbers = true)]
        value: i64,
        /// Bytes to write (default: the item's size).
        #[arg(long)]
        len: Option<u16>,
    },
    /// Torque on or off on every servo (broadcast).
    Torque {
        /// The bus.
        #[command(flatten)]
        link: LinkArgs,
        /// on | off
        #[arg(value_parser = ["on", "off"])]
        state: String,
    },
    /// Present pose in radians by joint name, from the robot's joint map.
    Pose {
        /// The bus.
        #[command(flatten)]
        link: LinkArgs,
        /// Robot config (joint map).
        #[arg(long, default_value = "config/robots/op3-dynamixel.toml", value_name = "TOML")]
        robot: PathBuf,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Run the real control path: scan, check models, configure, torque on, ramp, then hold the
    /// present pose (or ramp to zero) every control period until Ctrl-C or --duration; then the
    /// configured shutdown (torque off or hold).
    Run {
        /// The bus.
        #[command(flatten)]
        link: LinkArgs,
        /// Robot config (joint map, bus and fault settings).
        #[arg(long, default_value = "config/robots/op3-dynamixel.toml", value_name = "TOML")]
        robot: PathBuf,
        /// Stop after this many seconds (default: until Ctrl-C). `--seconds` is accepted as
        /// an older spelling.
        #[arg(long, alias = "seconds", value_name = "SECONDS")]
        duration: Option<f64>,
        /// Ramp every joint to 0 rad instead of holding the present pose.
        #[arg(long)]
        to_zero: bool,
    },
    /// Print the bus-budget table: wire time per cycle (the servos alone and with the OP3's
    /// OpenCR read each cycle) at --baud, or at 1, 2, 3 and 4 Mbps; computed, no bus needed. The
    /// round trips measured on a real bus are printed by `bus run` and `run` at start-up.
    Budget {
        /// Baud rate in bits/s to compute the budget for [default: 1, 2, 3 and 4 Mbps].
        #[arg(long, value_name = "BAUD")]
        baud: Option<u32>,
        /// Servos on the bus.
        #[arg(long, default_value_t = 20, value_name = "N")]
        servos: usize,
        /// Return Delay Time, microseconds.
        #[arg(long, default_value_t = 0.0, value_name = "US")]
        return_delay_us: f64,
        /// Control period, milliseconds.
        #[arg(long, default_value_t = 8.0, value_name = "MS")]
        period_ms: f64,
    },
}

fn port_baud(args: &LinkArgs, cfg: Option<&RobotConfig>) -> (String, u32) {
    let port =
        args.port.clone().or_else(|| cfg.map(|c| c.bus.port.clone())).unwrap_or_else(|| DEFAULT_PORT.to_string());
    let baud = args.baud.or_else(|| cfg.map(|c| c.bus.baud)).unwrap_or(DEFAULT_BAUD);
    (port, baud)
}

fn open(
    args: &LinkArgs,
    cfg: Option<&RobotConfig>,
) -> anyhow::Result<firmware_bridge::dynamixel::fast_sync_read::Link> {
    let (port, baud) = port_baud(args, cfg);
    tools::open_raw(&port, baud).map_err(|e| {
        let ports = tools::list_ports();
        let hint = if ports.is_empty() {
            "no serial ports found: is the U2D2/OpenCR plugged in?".to_string()
        } else {
            format!("serial ports on this machine: {}", ports.join(", "))
        };
        anyhow::anyhow!("{e}; {hint}")
    })
}

/// Default robot config of `bus scan`'s expectation.
const DEFAULT_ROBOT: &str = "config/robots/op3-dynamixel.toml";

/// The servo IDs `bus scan` expects, and where they come from: `--expect` (`any`: none), else
/// `--robot`'s joints, else the default robot config's if it exists.
fn expected_ids(expect: Option<&str>, robot: Option<&std::path::Path>) -> anyhow::Result<Option<(Vec<u8>, String)>> {
    if let Some(e) = expect {
        if e.trim().eq_ignore_ascii_case("any") {
            return Ok(None);
        }
        let ids = firmware_bridge::emulator::spec::parse_ids(e).map_err(|x| {
            anyhow::anyhow!(
                "{}; expected IDs such as 1-20 or 1,3,5-7, or any",
                x.to_string().replace("--ids", "--expect")
            )
        })?;
        return Ok(Some((ids, "--expect".into())));
    }
    let path = match robot {
        Some(p) => p.to_path_buf(),
        None if std::path::Path::new(DEFAULT_ROBOT).exists() => PathBuf::from(DEFAULT_ROBOT),
        None => {
            eprintln!(
                "note: no {DEFAULT_ROBOT} here: listing what answers without checking it; pass --expect IDS or --robot FILE"
            );
            return Ok(None);
        }
    };
    let cfg = RobotConfig::load(&path)?;
    let mut ids: Vec<u8> = cfg.joint.iter().map(|j| j.id).collect();
    ids.sort_unstable();
    Ok(Some((ids, path.display().to_string())))
}

/// IDs as ranges: `1-7, 9, 11-20`.
fn id_ranges(ids: &[u8]) -> String {
    let mut parts: Vec<String> = Vec::new();
    let mut i = 0;
    while i < ids.len() {
        let mut j = i;
        while j + 1 < ids.len() && ids[j + 1] == ids[j] + 1 {
            j += 1;
        }
        parts.push(if j > i { format!("{}-{}", ids[i], ids[j]) } else { ids[i].to_string() });
        i = j + 1;
    }
    parts.join(", ")
}

/// Switch the servos' power on through an OpenCR at ID 200 unless `--no-power-on` (or the
/// command addresses the board itself); a note on stderr when it did.
fn power_on(
    args: &LinkArgs,
    link: &mut firmware_bridge::dynamixel::fast_sync_read::Link,
    target: Option<u8>,
) -> anyhow::Result<()> {
    if args.no_power_on || target == Some(firmware_bridge::opencr::ID) {
        return Ok(());
    }
    if tools::ensure_servo_power(link, firmware_bridge::opencr::ID)? == tools::ServoPower::SwitchedOn {
        eprintln!(
            "note: switched servo power on through the OpenCR at ID {} (register 24); --no-power-on leaves it as it is",
            firmware_bridge::opencr::ID
        );
    }
    Ok(())
}

/// Register size at `address`: the OpenCR's table for its ID, else the XM430's.
fn item_size(id: u8, address: u16) -> u16 {
    if id == firmware_bridge::opencr::ID {
        firmware_bridge::opencr::item_size(address)
    } else {
        tools::item_size(address)
    }
}

/// Run `synergait bus`.
pub fn run(bus: BusArgs) -> anyhow::Result<()> {
    match &bus.command {
        BusCommand::Scan { link: args, json, expect, robot } => {
            let expected = expected_ids(expect.as_deref(), robot.as_deref())?;
            let mut link = open(args, None)?;
            let (port, baud) = port_baud(args, None);
            power_on(args, &mut link, None)?;
            let want: &[u8] = expected.as_ref().map_or(&[], |(ids, _)| ids);
            let scan = tools::scan_expecting(&mut link, baud, want)?;
            let board = firmware_bridge::opencr::ID;
            let servos: Vec<_> = scan
                .devices
                .iter()
                .filter(|d| !(d.id == board && d.model == firmware_bridge::opencr::MODEL_NUMBER))
                .collect();
            let recovered: Vec<String> = scan
                .recovered
                .iter()
                .map(|(id, n)| format!("{id} after {n} ping{}", if *n == 1 { "" } else { "s" }))
                .collect();
            let replies = format!(
                "replies: {} missed, {} corrupt{}",
                scan.missed,
                scan.corrupt,
                if recovered.is_empty() {
                    String::new()
                } else {
                    format!("; found by a retried ping: {}", recovered.join(", "))
                }
            );
            let mismatch = expected.as_ref().and_then(|(ids, from)| {
                let got: Vec<u8> = servos.iter().map(|d| d.id).collect();
                let missing: Vec<u8> = ids.iter().copied().filter(|i| !got.contains(i)).collect();
                let extra: Vec<u8> = got.iter().copied().filter(|i| !ids.contains(i)).collect();
                (!missing.is_empty() || !extra.is_empty()).then(|| {
                    let mut m = format!("{port}: expected servos {} ({from}), ", id_ranges(ids));
                    if !missing.is_empty() {
                        m.push_str(&format!(
                            "missing {} (each pinged {} more times)",
                            id_ranges(&missing),
                            tools::SCAN_PING_ATTEMPTS
                        ));
                    }
                    if !extra.is_empty() {
                        m.push_str(&format!(
                            "{}unexpected {}",
                            if missing.is_empty() { "" } else { ", " },
                            id_ranges(&extra)
                        ));
                    }
                    m.push_str(&format!("; {replies}"));
                    m
                })
            });
            if *json {
                println!("{}", serde_json::to_string(&servos)?);
                if scan.missed + scan.corrupt > 0 {
                    eprintln!("{replies}");
                }
                if let Some(m) = mismatch {
                    bail!("{m}");
                }
                return Ok(());
            }
            if servos.is_empty() {
                println!("no servo answered on {port} at {baud} baud");
            } else {
                println!("{:>4}  {:>6}  {:>8}", "id", "model", "firmware");
                for d in &servos {
                    println!("{:>4}  {:>6}  {:>8}", d.id, d.model, d.firmware);
                }
            }
            println!("{replies}");
            if let Some(b) = tools::read_board(&mut link, board)? {
                let r = b.reading;
                let k = r.buttons;
                let held: Vec<&str> = [(k.mode, "mode"), (k.start, "start"), (k.user, "user"), (k.reset, "reset")]
                    .iter()
                    .filter_map(|&(on, n)| on.then_some(n))
                    .collect();
                println!(
                    "OpenCR at ID {} (model {}, firmware {}): servo power {}, {:.1} V, buttons held: {}, \
                     gyro [{:+.3}, {:+.3}, {:+.3}] rad/s, accel [{:+.2}, {:+.2}, {:+.2}] m/s² (torso frame)",
                    b.info.id,
                    b.info.model,
                    b.info.firmware,
                    if b.servo_power { "on" } else { "off" },
                    r.voltage_v,
                    if held.is_empty() { "none".to_string() } else { held.join(", ") },
                    r.gyro[0],
                    r.gyro[1],
                    r.gyro[2],
                    r.accel[0],
                    r.accel[1],
                    r.accel[2]
                );
            }
            if let Some(m) = mismatch {
                bail!("{m}");
            }
        }
        BusCommand::Read { link: args, id, address, len } => {
            let mut link = open(args, None)?;
            power_on(args, &mut link, Some(*id))?;
            let n = len.unwrap_or_else(|| item_size(*id, *address));
            let (data, err) = tools::read_register(&mut link, *id, *address, n)?;
            if err & 0x7F != 0 {
                bail!("servo {id} answered status error 0x{err:02x} ({})", tools::status_text(err));
            }
            let mut v: i64 = 0;
            for (k, b) in data.iter().enumerate().take(8) {
                v |= i64::from(*b) << (8 * k);
            }
            // Sign-extend 2- and 4-byte values.
            let v = match data.len() {
                2 => i64::from(v as u16 as i16),
                4 => i64::from(v as u32 as i32),
                _ => v,
            };
            let alert = if err & 0x80 != 0 { "  (alert: hardware error set)" } else { "" };
            println!("{v}{alert}");
        }
        BusCommand::Write { link: args, id, address, value, len } => {
            let mut link = open(args, None)?;
            power_on(args, &mut link, Some(*id))?;
            let n = usize::from(len.unwrap_or_else(|| item_size(*id, *address)));
            if !(1..=4).contains(&n) {
                bail!("--len must be 1, 2 or 4");
            }
            let data = &value.to_le_bytes()[..n];
            let err = tools::write_register(&mut link, *id, *address, data)?;
            if err & 0x7F != 0 {
                bail!("servo {id} refused the write: status error 0x{err:02x} ({})", tools::status_text(err));
            }
        }
        BusCommand::Torque { link: args, state } => {
            let mut link = open(args, None)?;
            power_on(args, &mut link, None)?;
            tools::torque_all(&mut link, state == "on")?;
        }
        BusCommand::Pose { link: args, robot, json } => {
            let cfg = RobotConfig::load(robot)?;
            let mut link = open(args, Some(&cfg))?;
            if cfg.opencr.present && !args.no_power_on {
                tools::ensure_servo_power(&mut link, cfg.opencr.id)?;
            }
            let pose = tools::pose(&mut link, &cfg);
            if *json {
                println!("{}", serde_json::to_string(&pose)?);
            } else {
                for p in &pose {
                    match p.position_rad {
                        Some(q) => println!("{:<12} {:>3}  {:+.4} rad", p.name, p.id, q),
                        None => println!("{:<12} {:>3}  (no answer)", p.name, p.id),
                    }
                }
            }
        }
        BusCommand::Run { link: args, robot, duration, to_zero } => {
            let mut cfg = RobotConfig::load(robot)?;
            let (port, baud) = port_baud(args, Some(&cfg));
            cfg.bus.baud = baud;
            firmware_bridge::fault::install_stop_handler();
            let target = if *to_zero { tools::RunTarget::Zero } else { tools::RunTarget::Present };
            let mut stderr = std::io::stderr();
            let s =
                tools::run_loop(cfg, &port, target, *duration, &firmware_bridge::fault::stop_requested, &mut stderr)?;
            let h = s.health;
            println!(
                "cycles {}  mode {:?}  crc_errors {}  missed_replies {}  alerts {}  fast_sync_read {}  ended_by {}",
                s.cycles, h.mode, h.crc_errors, h.missed_replies, h.alerts, h.fast_sync_read, s.ended_by
            );
            match &s.ended_by {
                tools::EndedBy::Fault(_) => bail!("{}", s.ended_by),
                tools::EndedBy::CtrlC | tools::EndedBy::TimeLimit => {}
            }
        }
        BusCommand::Budget { baud, servos, return_delay_us, period_ms } => {
            if !(period_ms.is_finite() && *period_ms > 0.0) {
                bail!("--period-ms: expected a control period > 0 ms, found {period_ms}");
            }
            if !(return_delay_us.is_finite() && *return_delay_us >= 0.0) {
                bail!("--return-delay-us: expected a delay >= 0 µs, found {return_delay_us}");
            }
            let bauds = match baud {
                Some(0) => bail!("--baud: expected a baud rate > 0 bits/s, found 0"),
                Some(b) => vec![*b],
                None => budget::STANDARD_BAUDS.to_vec(),
            };
            print!("{}", budget::table_at(&bauds, *servos, return_delay_us * 1e-6, period_ms * 1e-3));
        }
    }
    Ok(())
}
