//! The command line: clap definitions (args.rs) and the dispatch behind `main`, one function
//! per subcommand.

mod args;
mod calibrate;
mod client;
mod devices;
mod progress;
mod run;
mod signals;
mod trial;
mod values;

pub use args::*;

use crate::config::ConfigError;
use crate::daemon::DaemonError;
use crate::protocol::{ClientError, ErrorCode};
use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Scroll by moving the camera: camscroll estimates the camera's own motion from its video and
/// streams scroll deltas to client apps over a Unix socket.
#[derive(Debug, Parser)]
#[command(name = "camscroll", version, about, max_term_width = 100)]
pub struct Cli {
    /// Log filter (error, warn, info, debug, trace, or a tracing filter); RUST_LOG also works.
    #[arg(long, global = true, value_name = "FILTER", value_parser = values::Named::new(
        ["error", "warn", "info", "debug", "trace"], |s| Ok(s.to_string())))]
    pub log: Option<String>,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run the daemon: read the camera (or a recording) and serve scroll events on the socket.
    Run(RunArgs),
    /// Run the pipeline on a recording and print every message as a JSON line on stdout.
    Replay(ReplayArgs),
    /// Record what the camera (or a recording) shows into a .y4m file, printing the messages
    /// as `replay` does; replaying the file gives the same motion, frame for frame.
    Record(RecordArgs),
    /// Connect to a running daemon and print its messages.
    Watch(WatchArgs),
    /// Control a running daemon: pause, resume, toggle, recenter, status, get, set.
    Ctl(CtlArgs),
    /// List the V4L2 capture devices with their formats, sizes and frame rates, and what
    /// camscroll would pick (with the given config).
    Devices(SettingsArgs),
    /// Measure the noise floor (camera held still) and one deliberate sweep; propose
    /// scroll.threshold_* and scroll.scale_* (and write them to the config with --write).
    Calibrate(CalibrateArgs),
    /// Show a large text in the terminal and move over it with the daemon's scroll stream
    /// (q quits, r recenters, arrows move by hand).
    View(ViewArgs),
    /// The paper's usability test: hit targets on a page with the camera, the keyboard or the
    /// mouse and compare t_hit and t_prox/t_hit; or --simulate it with a simulated hand.
    Trial(TrialArgs),
    /// Print the shell completion script for SHELL (bash, zsh, fish, elvish, powershell), e.g.
    /// `camscroll completions bash > ~/.local/share/bash-completion/completions/camscroll`.
    Completions {
        #[arg(value_enum)]
        shell: clap_complete::Shell,
    },
}

/// Errors of the command line layer.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    #[error(transparent)]
    Daemon(#[from] DaemonError),
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Client(#[from] ClientError),
    #[error("no capture devices found (no /dev/video* node is a video capture device)")]
    NoDevices,
    #[error("cannot start: {0}")]
    Runtime(#[source] std::io::Error),
    #[error("{0}")]
    Usage(String),
    #[error("the daemon refused: {code}: {message}")]
    Refused { code: ErrorCode, message: String },
    #[error("cannot write the output: {0}")]
    Output(#[source] std::io::Error),
    #[error(transparent)]
    View(#[from] crate::view::ViewError),
    #[error(transparent)]
    Calibrate(#[from] crate::calibrate::CalibrateError),
    #[error(transparent)]
    Trial(#[from] crate::trial::TrialError),
    #[error(transparent)]
    Write(#[from] crate::safe_write::WriteError),
}

impl CliError {
    pub fn exit_code(&self) -> u8 {
        use crate::view::ViewError;
        match self {
            CliError::Daemon(e) => e.exit_code(),
            CliError::Calibrate(crate::calibrate::CalibrateError::Daemon(e)) => e.exit_code(),
            CliError::View(ViewError::Read { .. } | ViewError::NotText { .. }) => 2,
            CliError::Config(_) | CliError::Usage(_) => 2,
            CliError::Trial(e) => e.exit_code(),
            CliError::Write(e) => e.exit_code(),
            CliError::Refused {
                code: ErrorCode::InvalidSetting,
                ..
            } => 2,
            _ => 1,
        }
    }
}

/// Runs one parsed command line; returns the process exit code on success. A reader of
/// stdout that went away (`camscroll watch | head`) ends the command quietly, as it ends `cat`.
pub fn execute(cli: Cli) -> Result<ExitCode, CliError> {
    match dispatch(cli) {
        Err(CliError::Output(e)) if e.kind() == std::io::ErrorKind::BrokenPipe => {
            Ok(ExitCode::SUCCESS)
        }
        result => result,
    }
}

fn dispatch(cli: Cli) -> Result<ExitCode, CliError> {
    match cli.command {
        Command::Run(args) => run::run(args),
        Command::Replay(args) => run::replay(args),
        Command::Record(args) => run::record(args),
        Command::Watch(args) => client::watch(args),
        Command::Ctl(args) => client::ctl(args),
        Command::Devices(args) => devices::devices(args),
        Command::Calibrate(args) => calibrate::calibrate(args),
        Command::View(args) => client::view(args),
        Command::Trial(args) => trial::trial(args),
        Command::Completions { shell } => completions(shell),
    }
}

/// `camscroll completions SHELL`: the completion script on stdout.
fn completions(shell: clap_complete::Shell) -> Result<ExitCode, CliError> {
    let out = completion_script(shell);
    std::io::Write::write_all(&mut std::io::stdout().lock(), &out).map_err(CliError::Output)?;
    Ok(ExitCode::SUCCESS)
}

/// The completion script for `shell` (`camscroll completions`, and the package's, written by
/// the xtask): option values completed where they are a known set (streams, pixel formats,
/// sessions, log levels) or camera devices (`/dev/video*`).
pub fn completion_script(shell: clap_complete::Shell) -> Vec<u8> {
    values::script(shell, &mut <Cli as clap::CommandFactory>::command())
}
