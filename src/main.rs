//! The `camscroll` binary: parse the command line, set up logging, run, map errors to exit codes
//! (0 ok, 1 runtime failure, 2 usage or config error).

use clap::Parser;
use std::io::{IsTerminal, Write};
use std::process::ExitCode;
use tracing_subscriber::EnvFilter;
use tracing_subscriber::layer::SubscriberExt;
use tracing_subscriber::util::SubscriberInitExt;

fn main() -> ExitCode {
    let cli = camscroll::cli::Cli::parse();
    let filter = cli
        .log
        .clone()
        .map(EnvFilter::new)
        .or_else(|| EnvFilter::try_from_default_env().ok())
        .unwrap_or_else(|| EnvFilter::new("info"));
    init_logging(filter);
    match camscroll::cli::execute(cli) {
        Ok(code) => code,
        Err(e) => {
            let code = e.exit_code();
            let _ = writeln!(std::io::stderr(), "camscroll: {e}");
            ExitCode::from(code)
        }
    }
}

/// Logs to the journal, with fields, when systemd connected stderr to it (`JOURNAL_STREAM`
/// names stderr's device and inode); else to stderr as text.
fn init_logging(filter: EnvFilter) {
    if stderr_is_journal()
        && let Ok(journal) = tracing_journald::layer()
    {
        tracing_subscriber::registry()
            .with(filter)
            .with(journal.with_syslog_identifier("camscroll".into()))
            .init();
        return;
    }
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        // A closed stderr (a journal gone, a pipe whose reader quit) must not panic a thread.
        .log_internal_errors(false)
        .with_target(false)
        .init();
}

/// Whether stderr is the journal stream systemd set up (systemd.exec(5), `$JOURNAL_STREAM`).
fn stderr_is_journal() -> bool {
    let Some(stream) = std::env::var_os("JOURNAL_STREAM") else {
        return false;
    };
    let Some((dev, ino)) = stream.to_str().and_then(|s| s.split_once(':')) else {
        return false;
    };
    // SAFETY: fstat only writes into the zeroed stat buffer we own; fd 2 may be closed, which
    // it reports as an error.
    let mut st: libc::stat = unsafe { std::mem::zeroed() };
    if unsafe { libc::fstat(2, &mut st) } != 0 {
        return false;
    }
    dev.parse::<u64>().ok() == Some(st.st_dev) && ino.parse::<u64>().ok() == Some(st.st_ino)
}
