//! MuJoCo's messages in the project's own output, instead of MuJoCo's `MUJOCO_LOG.TXT` in the
//! working directory.
//!
//! [`install`] (once per process, done by [`crate::World::new`]; a program that runs worlds on
//! several threads calls it first, before they start) routes every MuJoCo warning and error
//! to stderr as one line, `warning: MuJoCo (CONTEXT): MESSAGE`, where CONTEXT is what
//! the thread is doing ([`set_context`]: the world sets its scene's robot files while it builds
//! the scene, then the simulated time is added by [`note_time`]) and counts the warnings of
//! the thread ([`warnings`]; [`crate::World::mujoco_warnings`] counts those of one world). An
//! error ends the process (MuJoCo cannot continue after one), after printing it the same way.
//!
//! MuJoCo's instability warnings (`Nan, Inf or huge value in QACC at DOF …. The simulation is
//! unstable.`, and the same for QPOS/QVEL), after each of which it resets the world's state, are
//! counted apart ([`instabilities`], the message in [`last_instability`]): a run that meets one
//! has not simulated what it reports, and the controller ends it as a fault.
//!
//! Nothing here runs per physics step unless MuJoCo warns (a warning is rare and allocates to
//! print; MuJoCo reports each kind of simulation warning once per world).

use std::cell::{Cell, RefCell};
use std::sync::Once;

use mujoco_rs::wrappers::mj_logging::{MjLogMessage, MjtLogLevel};

static INSTALLED: Once = Once::new();

thread_local! {
    /// What this thread's MuJoCo work is about (see [`set_context`]).
    static CONTEXT: RefCell<String> = const { RefCell::new(String::new()) };
    /// Simulated time of this thread's world at its last tick, s (NaN: none yet).
    static TIME_S: Cell<f64> = const { Cell::new(f64::NAN) };
    /// MuJoCo warnings raised on this thread.
    static WARNINGS: Cell<u64> = const { Cell::new(0) };
    /// Of those, MuJoCo's instability warnings (each followed by a reset of the state).
    static INSTABILITIES: Cell<u64> = const { Cell::new(0) };
    /// The last instability warning's line.
    static LAST_INSTABILITY: RefCell<String> = const { RefCell::new(String::new()) };
}

/// The start of MuJoCo's warning for a bad (NaN, infinite or huge) position, velocity or
/// acceleration, after which it resets the state (`mjWARN_BADQPOS`, `BADQVEL`, `BADQACC`).
pub const INSTABILITY_PREFIX: &str = "Nan, Inf or huge value in";

/// True if `text` is MuJoCo's instability warning (see [`INSTABILITY_PREFIX`]).
pub fn is_instability(text: &str) -> bool {
    text.trim_start().starts_with(INSTABILITY_PREFIX)
}

/// MuJoCo instability warnings raised on this thread so far (each one reset a world's state).
pub fn instabilities() -> u64 {
    INSTABILITIES.with(Cell::get)
}

/// MuJoCo's text of the last instability warning raised on this thread (empty: none yet).
pub fn last_instability() -> String {
    LAST_INSTABILITY.with(|l| l.borrow().clone())
}

/// Routes MuJoCo's messages to stderr and the counters (idempotent). Call it before threads
/// that use MuJoCo start; [`crate::World::new`] calls it too.
pub fn install() {
    INSTALLED.call_once(|| {
        // SAFETY: `Once` makes this the only call; the project calls `install` before it starts
        // threads that use MuJoCo (the CLI at start-up, `World::new` on the first world), and
        // `handler` is thread-safe (thread-locals and stderr only).
        unsafe {
            mujoco_rs::logging::set_log_handler(handler);
            // The hook switches every info topic on (e.g. compile times); warnings and errors
            // are what a run needs to see.
            let c = mujoco_rs::wrappers::mj_logging::log_config();
            mujoco_rs::wrappers::mj_logging::set_log_config(c.with_topics(0));
        }
    });
}

/// Sets what this thread's MuJoCo work is about, printed with each message (e.g. the scene's
/// robot files); clears the simulated time.
pub fn set_context(context: impl Into<String>) {
    CONTEXT.with(|c| *c.borrow_mut() = context.into());
    TIME_S.with(|t| t.set(f64::NAN));
}

/// Records the simulated time of this thread's world, s (no allocation; called every tick).
pub fn note_time(t_s: f64) {
    TIME_S.with(|t| t.set(t_s));
}

/// MuJoCo warnings raised on this thread so far.
pub fn warnings() -> u64 {
    WARNINGS.with(Cell::get)
}

/// The line printed for a message of `level` with `text`, in this thread's context.
pub fn format_line(level: &str, text: &str) -> String {
    let ctx = CONTEXT.with(|c| c.borrow().clone());
    let t = TIME_S.with(Cell::get);
    let mut where_ = ctx;
    if t.is_finite() {
        if !where_.is_empty() {
            where_.push_str(", ");
        }
        where_.push_str(&format!("t = {t:.3} s"));
    }
    let text = text.trim().replace('\n', "; ");
    match where_.is_empty() {
        true => format!("{level}: MuJoCo: {text}"),
        false => format!("{level}: MuJoCo ({where_}): {text}"),
    }
}

fn handler(m: &MjLogMessage) {
    let mut text = m.subject().to_string();
    if let Some(b) = m.body().filter(|b| !b.trim().is_empty()) {
        text.push_str("; ");
        text.push_str(b);
    }
    let level = match m.level() {
        MjtLogLevel::mjLOG_ERROR => "error",
        MjtLogLevel::mjLOG_WARNING => {
            WARNINGS.with(|w| w.set(w.get() + 1));
            "warning"
        }
        MjtLogLevel::mjLOG_INFO | MjtLogLevel::mjLOG_DEBUG => return,
    };
    let line = format_line(level, &text);
    if level == "warning" && is_instability(&text) {
        INSTABILITIES.with(|n| n.set(n.get() + 1));
        LAST_INSTABILITY.with(|l| *l.borrow_mut() = text.trim().replace('\n', "; "));
    }
    eprintln!("{line}");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_names_the_context_and_the_time() {
        set_context("scene config/robots/op3.xml");
        assert_eq!(format_line("warning", "x\ny"), "warning: MuJoCo (scene config/robots/op3.xml): x; y");
        note_time(1.5);
        assert_eq!(format_line("warning", "z"), "warning: MuJoCo (scene config/robots/op3.xml, t = 1.500 s): z");
        set_context("");
        assert_eq!(format_line("note", "z"), "note: MuJoCo: z");
    }

    #[test]
    fn an_instability_warning_is_counted_apart() {
        install();
        let (w, u) = (warnings(), instabilities());
        mujoco_rs::wrappers::mj_logging::log_warning("synergait test: nothing unstable");
        assert_eq!((warnings(), instabilities()), (w + 1, u));
        mujoco_rs::wrappers::mj_logging::log_warning(
            "Nan, Inf or huge value in QACC at DOF 6. The simulation is unstable. Time = 0.0100.",
        );
        assert_eq!((warnings(), instabilities()), (w + 2, u + 1));
        assert!(last_instability().contains("QACC at DOF 6"), "{}", last_instability());
    }

    #[test]
    fn a_warning_is_printed_and_counted() {
        install();
        let before = warnings();
        mujoco_rs::wrappers::mj_logging::log_warning("synergait test warning");
        assert_eq!(warnings(), before + 1);
    }
}
