//! Work that SIGINT and SIGTERM cancel: a fresh tokio runtime, a cancellation token the
//! signals fire, and the work (async, or blocking on a thread of its own). The daemon's
//! variant also takes SIGHUP from the first moment, so that a SIGHUP during start-up waits
//! for the daemon to be ready instead of killing it.

use super::CliError;
use crate::daemon;
use std::time::Duration;
use tokio::signal::unix::{Signal, SignalKind, signal};
use tokio_util::sync::CancellationToken;

/// How long the end of a command waits for blocking work that is still running (a source
/// whose open never returns): the process exits without it.
const BLOCKING_GRACE: Duration = Duration::from_millis(100);

fn runtime() -> Result<tokio::runtime::Runtime, CliError> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(CliError::Runtime)
}

/// Runs `fut` to its end on `rt`, then shuts `rt` down without waiting for a blocking task
/// that cannot end (the process is about to exit).
fn block_on<T>(rt: tokio::runtime::Runtime, fut: impl Future<Output = T>) -> T {
    let out = rt.block_on(fut);
    rt.shutdown_timeout(BLOCKING_GRACE);
    out
}

/// Runs `work(cancel)` to its end in a new runtime; SIGINT and SIGTERM cancel `cancel`.
pub fn until_signal<T, F>(work: impl FnOnce(CancellationToken) -> F) -> Result<T, CliError>
where
    F: Future<Output = Result<T, CliError>>,
{
    block_on(runtime()?, async {
        let cancel = CancellationToken::new();
        daemon::cancel_on_signals(cancel.clone()).map_err(CliError::Runtime)?;
        work(cancel).await
    })
}

/// As [`until_signal`] for the daemon: SIGHUP is taken too, before `work` starts, and handed
/// to it (it reloads once it is ready; one that came during start-up waits for then).
pub fn daemon_until_signal<T, F>(
    work: impl FnOnce(CancellationToken, Signal) -> F,
) -> Result<T, CliError>
where
    F: Future<Output = Result<T, CliError>>,
{
    // Until the runtime can take it, a SIGHUP is ignored rather than fatal (no thread exists
    // yet; the runtime's handler replaces this).
    // SAFETY: SIG_IGN for SIGHUP has no memory preconditions.
    unsafe { libc::signal(libc::SIGHUP, libc::SIG_IGN) };
    block_on(runtime()?, async {
        let cancel = CancellationToken::new();
        daemon::cancel_on_signals(cancel.clone()).map_err(CliError::Runtime)?;
        let hangup = signal(SignalKind::hangup()).map_err(CliError::Runtime)?;
        work(cancel, hangup).await
    })
}

/// Runs the blocking `work(cancel)` on a thread of the runtime's blocking pool (in its
/// context: it may spawn tasks); SIGINT and SIGTERM cancel `cancel`.
pub fn blocking_until_signal<T, W>(work: W) -> Result<T, CliError>
where
    T: Send + 'static,
    W: FnOnce(CancellationToken) -> Result<T, CliError> + Send + 'static,
{
    until_signal(|cancel| async move {
        tokio::task::spawn_blocking(move || work(cancel))
            .await
            .map_err(|e| CliError::Runtime(std::io::Error::other(e)))?
    })
}
