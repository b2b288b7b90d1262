//! Work that SIGINT and SIGTERM cancel: a fresh tokio runtime, a cancellation token the
//! signals fire, and the work (async, or blocking on a thread of its own).

use super::CliError;
use crate::daemon;
use tokio_util::sync::CancellationToken;

fn runtime() -> Result<tokio::runtime::Runtime, CliError> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(CliError::Runtime)
}

/// Runs `work(cancel)` to its end in a new runtime; SIGINT and SIGTERM cancel `cancel`.
pub fn until_signal<T, F>(work: impl FnOnce(CancellationToken) -> F) -> Result<T, CliError>
where
    F: Future<Output = Result<T, CliError>>,
{
    runtime()?.block_on(async {
        let cancel = CancellationToken::new();
        daemon::cancel_on_signals(cancel.clone()).map_err(CliError::Runtime)?;
        work(cancel).await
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
