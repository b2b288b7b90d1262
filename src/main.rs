//! The `camscroll` binary: parse the command line, set up logging, run, map errors to exit codes
//! (0 ok, 1 runtime failure, 2 usage or config error).

use clap::Parser;
use std::io::{IsTerminal, Write};
use std::process::ExitCode;
use tracing_subscriber::EnvFilter;

fn main() -> ExitCode {
    let cli = camscroll::cli::Cli::parse();
    let filter = cli
        .log
        .clone()
        .map(EnvFilter::new)
        .or_else(|| EnvFilter::try_from_default_env().ok())
        .unwrap_or_else(|| EnvFilter::new("info"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        // A closed stderr (a journal gone, a pipe whose reader quit) must not panic a thread.
        .log_internal_errors(false)
        .with_target(false)
        .init();
    match camscroll::cli::execute(cli) {
        Ok(code) => code,
        Err(e) => {
            let code = e.exit_code();
            let _ = writeln!(std::io::stderr(), "camscroll: {e}");
            ExitCode::from(code)
        }
    }
}
