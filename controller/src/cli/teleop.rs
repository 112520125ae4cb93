//! `--teleop`: drive the robot from the keyboard (`synergait sim --teleop`, `synergait run
//! --teleop`). The terminal is put into raw mode and read on a thread of its own; each key
//! changes the velocity command in steps and hands it to the control loop through a
//! [`SharedCommand`] (atomics: the loop takes no lock and allocates nothing). The terminal is
//! restored on every way out (the end of the run, an error, a panic: the guard's drop).
//!
//! Keys: ↑/W faster, ↓/S slower, ←/A turn more left, →/D turn more right, Z step more to the
//! left, X step more to the right, space stop (stand), Q, Esc or Ctrl-C end the run. Steps:
//! [`SPEED_STEP_MPS`], [`LATERAL_STEP_MPS`], [`TURN_STEP_RAD_S`]; the limits
//! are `[behaviour.command]`'s (the loop clamps and counts anything beyond).

use std::io::{IsTerminal, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::bail;
use crossterm::event::{self, Event, KeyCode, KeyEvent, KeyEventKind, KeyModifiers};

use crate::control::command::{SharedCommand, VelocityCommand};

/// Forward speed change per key press, m/s.
pub const SPEED_STEP_MPS: f64 = 0.05;
/// Sideways speed change per key press, m/s.
pub const LATERAL_STEP_MPS: f64 = 0.02;
/// Turn rate change per key press, rad/s.
pub const TURN_STEP_RAD_S: f64 = 0.25;

/// The keys' help line.
pub const KEYS: &str =
    "teleop: ↑/W faster, ↓/S slower, ←/A turn left, →/D turn right, Z/X step left/right, space stop, Q end";

/// What a key does to the command `c` within the keyboard's limits; `None`: end the run.
pub fn apply_key(key: &KeyEvent, c: VelocityCommand, k: &Keyboard<'_>) -> Option<VelocityCommand> {
    let ctrl_c = key.modifiers.contains(KeyModifiers::CONTROL) && key.code == KeyCode::Char('c');
    let mut c = c;
    match key.code {
        _ if ctrl_c => return None,
        KeyCode::Char('q' | 'Q') | KeyCode::Esc => return None,
        KeyCode::Up | KeyCode::Char('w' | 'W') => c.vx += SPEED_STEP_MPS,
        KeyCode::Down | KeyCode::Char('s' | 'S') => c.vx -= SPEED_STEP_MPS,
        KeyCode::Left | KeyCode::Char('a' | 'A') => c.wz += TURN_STEP_RAD_S,
        KeyCode::Right | KeyCode::Char('d' | 'D') => c.wz -= TURN_STEP_RAD_S,
        KeyCode::Char('z' | 'Z') => c.vy += LATERAL_STEP_MPS,
        KeyCode::Char('x' | 'X') => c.vy -= LATERAL_STEP_MPS,
        KeyCode::Char(' ') => c = VelocityCommand::default(),
        _ => {}
    }
    // Round away the float steps' dust so that a step back lands on 0 exactly.
    let round = |v: f64| (v * 1e6).round() / 1e6;
    Some(VelocityCommand {
        vx: round(c.vx.clamp(0.0, k.max_forward)),
        vy: round(c.vy.clamp(-k.max_lateral, k.max_lateral)),
        wz: round(c.wz.clamp(-k.max_turn, k.max_turn)),
    })
}

/// Raw mode on the terminal while it lives.
struct RawMode;

impl RawMode {
    fn enable() -> anyhow::Result<Self> {
        crossterm::terminal::enable_raw_mode()
            .map_err(|e| anyhow::anyhow!("--teleop: cannot put the terminal into raw mode: {e}"))?;
        Ok(RawMode)
    }
}

impl Drop for RawMode {
    fn drop(&mut self) {
        // Best effort: nothing else can be done about a terminal that cannot be restored.
        let _ = crossterm::terminal::disable_raw_mode();
    }
}

/// Fails unless stdin is a terminal (the keyboard).
pub fn check_terminal() -> anyhow::Result<()> {
    if !std::io::stdin().is_terminal() {
        bail!("--teleop reads the keyboard, but stdin is not a terminal: run it in a terminal (for scripted commands use `synergait sim --cmd-at T=VX,VY,WZ` or [[schedule]] cmd entries)");
    }
    Ok(())
}

/// The keyboard's limits and hooks.
#[derive(Clone, Copy)]
pub struct Keyboard<'a> {
    /// Largest forward speed, m/s.
    pub max_forward: f64,
    /// Largest sideways speed, m/s (either way).
    pub max_lateral: f64,
    /// Largest turn rate, rad/s.
    pub max_turn: f64,
    /// Called on each Enter press (the start confirmation of `synergait run`).
    pub on_enter: Option<&'a (dyn Fn() + Sync)>,
}

/// Runs `body` with the keyboard driving `cmd` from a thread of its own (the command starts at
/// rest). The reader ends when `body` returns; the terminal is restored before this returns,
/// whatever `body` did.
pub fn with_keyboard<T>(cmd: &SharedCommand, k: Keyboard<'_>, body: impl FnOnce() -> T) -> anyhow::Result<T> {
    check_terminal()?;
    let raw = RawMode::enable()?;
    let done = AtomicBool::new(false);
    let out = std::thread::scope(|sc| {
        let reader = sc.spawn(|| read_keys(cmd, &done, k));
        let out = body();
        done.store(true, Ordering::SeqCst);
        let read = reader.join();
        (out, read)
    });
    drop(raw);
    eprintln!();
    match out {
        (value, Ok(Ok(()))) => Ok(value),
        (_, Ok(Err(e))) => Err(e),
        (_, Err(_)) => bail!("--teleop: the keyboard thread failed"),
    }
}

/// The reader thread: keys → commands, until `done` or an end key.
fn read_keys(cmd: &SharedCommand, done: &AtomicBool, k: Keyboard<'_>) -> anyhow::Result<()> {
    let mut c = VelocityCommand::default();
    status(&format!("{KEYS}\r\n"));
    while !done.load(Ordering::SeqCst) {
        if !event::poll(Duration::from_millis(100))
            .map_err(|e| anyhow::anyhow!("--teleop: reading the keyboard: {e}"))?
        {
            continue;
        }
        let ev = event::read().map_err(|e| anyhow::anyhow!("--teleop: reading the keyboard: {e}"))?;
        let Event::Key(key) = ev else {
            continue;
        };
        if key.kind == KeyEventKind::Release {
            continue;
        }
        if key.code == KeyCode::Enter {
            if let Some(f) = k.on_enter {
                f();
            }
            continue;
        }
        match apply_key(&key, c, &k) {
            Some(n) => {
                c = n;
                cmd.set(c);
                status(&format!(
                    "\rcommand: forward {:.2} m/s, sideways {:+.2} m/s, turn {:+.2} rad/s   ",
                    c.vx, c.vy, c.wz
                ));
            }
            None => {
                cmd.request_quit();
                status("\r\nteleop: ending the run\r\n");
                break;
            }
        }
    }
    Ok(())
}

fn status(s: &str) {
    let mut e = std::io::stderr();
    // Best effort: a closed stderr does not stop driving.
    let _ = e.write_all(s.as_bytes());
    let _ = e.flush();
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIM: Keyboard<'static> = Keyboard { max_forward: 0.25, max_lateral: 0.06, max_turn: 1.0, on_enter: None };

    fn key(code: KeyCode) -> KeyEvent {
        KeyEvent::new(code, KeyModifiers::NONE)
    }

    #[test]
    fn keys_step_the_command_within_the_limits() {
        let c = VelocityCommand::default();
        let c = apply_key(&key(KeyCode::Up), c, &LIM).unwrap();
        assert_eq!(c, VelocityCommand { vx: 0.05, vy: 0.0, wz: 0.0 });
        let c = apply_key(&key(KeyCode::Char('a')), c, &LIM).unwrap();
        assert_eq!(c, VelocityCommand { vx: 0.05, vy: 0.0, wz: 0.25 });
        let c = apply_key(&key(KeyCode::Right), c, &LIM).unwrap();
        assert_eq!(c.wz, 0.0);
        let c = apply_key(&key(KeyCode::Down), c, &LIM).unwrap();
        assert_eq!(c.vx, 0.0);
        let c = apply_key(&key(KeyCode::Down), c, &LIM).unwrap();
        assert_eq!(c.vx, 0.0, "no backward walking");
        let mut c = c;
        for _ in 0..10 {
            c = apply_key(&key(KeyCode::Char('w')), c, &LIM).unwrap();
            c = apply_key(&key(KeyCode::Char('d')), c, &LIM).unwrap();
        }
        assert_eq!(c, VelocityCommand { vx: 0.25, vy: 0.0, wz: -1.0 });
        assert_eq!(apply_key(&key(KeyCode::Char(' ')), c, &LIM).unwrap(), VelocityCommand::default());
    }

    #[test]
    fn z_and_x_step_sideways_within_the_limit() {
        let c = apply_key(&key(KeyCode::Char('z')), VelocityCommand::default(), &LIM).unwrap();
        assert_eq!(c, VelocityCommand { vx: 0.0, vy: 0.02, wz: 0.0 });
        let c = apply_key(&key(KeyCode::Char('X')), c, &LIM).unwrap();
        assert_eq!(c.vy, 0.0);
        let mut c = c;
        for _ in 0..10 {
            c = apply_key(&key(KeyCode::Char('x')), c, &LIM).unwrap();
        }
        assert_eq!(c, VelocityCommand { vx: 0.0, vy: -0.06, wz: 0.0 });
    }

    #[test]
    fn q_escape_and_ctrl_c_end_the_run() {
        let c = VelocityCommand::default();
        assert!(apply_key(&key(KeyCode::Char('q')), c, &LIM).is_none());
        assert!(apply_key(&key(KeyCode::Esc), c, &LIM).is_none());
        let ctrl_c = KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL);
        assert!(apply_key(&ctrl_c, c, &LIM).is_none());
        assert!(apply_key(&key(KeyCode::Char('c')), c, &LIM).is_some());
    }
}
