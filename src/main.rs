//! The `camscroll` binary: parse the command line, set up logging, run, map errors to exit codes
//! (0 ok, 1 runtime failure, 2 usage or config error).

use clap::Parser;
use std::io::{IsTerminal, Write};
use std::process::ExitCode;
use tracing::Level;
use tracing_journald::{Priority, PriorityMappings};
use tracing_subscriber::EnvFilter;
use tracing_subscriber::fmt::FmtContext;
use tracing_subscriber::fmt::format::{FormatEvent, FormatFields, Writer};
use tracing_subscriber::layer::SubscriberExt;
use tracing_subscriber::registry::LookupSpan;
use tracing_subscriber::util::SubscriberInitExt;

fn main() -> ExitCode {
    let cli = camscroll::cli::Cli::parse();
    let filter = cli
        .log
        .clone()
        .map(EnvFilter::new)
        .or_else(|| EnvFilter::try_from_default_env().ok())
        .unwrap_or_else(|| EnvFilter::new("info"));
    let journal = init_logging(filter);
    match camscroll::cli::execute(cli) {
        Ok(code) => code,
        Err(e) => {
            let code = e.exit_code();
            if journal {
                // In the journal at priority 3 (error), not as an informational line.
                tracing::error!("{e}");
            } else {
                let _ = writeln!(std::io::stderr(), "camscroll: {e}");
            }
            ExitCode::from(code)
        }
    }
}

/// Logs to the journal, with fields, when systemd connected stderr to it (`JOURNAL_STREAM`
/// names stderr's device and inode); else to stderr as text. Either way at the priorities
/// daemons use (syslog(3)): ERROR 3, WARN 4, INFO 6 (informational, not 5, notice), DEBUG
/// and TRACE 7. On a journal stream without the journal's socket, each line starts with its
/// priority as `<6>` (sd-daemon(3)), which journald reads off the line. Returns whether
/// stderr is the journal.
fn init_logging(filter: EnvFilter) -> bool {
    let journal_stream = stderr_is_journal();
    if journal_stream && let Ok(journal) = tracing_journald::layer() {
        tracing_subscriber::registry()
            .with(filter)
            .with(
                journal
                    .with_syslog_identifier("camscroll".into())
                    .with_priority_mappings(priorities()),
            )
            .init();
        return true;
    }
    let text = tracing_subscriber::fmt::format().with_target(false);
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(!journal_stream && std::io::stderr().is_terminal())
        // A closed stderr (a journal gone, a pipe whose reader quit) must not panic a thread.
        .log_internal_errors(false);
    if journal_stream {
        // The journal stamps each line itself.
        builder.event_format(Prefixed(text.without_time())).init();
    } else {
        builder.event_format(text).init();
    }
    journal_stream
}

/// tracing's levels as journal priorities (see [`init_logging`]).
fn priorities() -> PriorityMappings {
    PriorityMappings {
        error: Priority::Error,
        warn: Priority::Warning,
        info: Priority::Informational,
        debug: Priority::Debug,
        trace: Priority::Debug,
    }
}

/// A text line prefixed with its priority, `<N>`, for a journal stream (sd-daemon(3)).
struct Prefixed<F>(F);

impl<S, N, F> FormatEvent<S, N> for Prefixed<F>
where
    S: tracing::Subscriber + for<'a> LookupSpan<'a>,
    N: for<'a> FormatFields<'a> + 'static,
    F: FormatEvent<S, N>,
{
    fn format_event(
        &self,
        ctx: &FmtContext<'_, S, N>,
        mut writer: Writer<'_>,
        event: &tracing::Event<'_>,
    ) -> std::fmt::Result {
        let level = *event.metadata().level();
        let m = priorities();
        let p = match level {
            Level::ERROR => m.error,
            Level::WARN => m.warn,
            Level::INFO => m.info,
            Level::DEBUG => m.debug,
            _ => m.trace,
        };
        write!(writer, "<{}>", p as u8 as char)?;
        self.0.format_event(ctx, writer, event)
    }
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
