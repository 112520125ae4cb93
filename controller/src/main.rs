//! The `synergait` command-line program. Parsing and dispatch only; each subcommand lives in
//! `synergait::cli::<name>`.

use clap::Parser;

fn main() -> std::process::ExitCode {
    let cli = synergait::cli::Cli::parse();
    match synergait::cli::run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
