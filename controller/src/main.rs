//! The `synergait` command-line program. Parsing and dispatch only; each subcommand lives in
//! `synergait::cli::<name>`.

use clap::Parser;
use synergait::cli::output::{err_line, error_chain, Exit, EXIT_INTERRUPTED};

fn main() -> std::process::ExitCode {
    let cli = synergait::cli::Cli::parse();
    match synergait::cli::run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            let exit = e.downcast_ref::<Exit>();
            // An interruption is how the operator ends a run, not an error.
            let label = if exit.is_some_and(|x| x.code == EXIT_INTERRUPTED) { "stopped" } else { "error" };
            err_line(&format!("{label}: {}", error_chain(&e)));
            match exit {
                Some(x) => std::process::ExitCode::from(x.code),
                None => std::process::ExitCode::FAILURE,
            }
        }
    }
}
