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
    // yet; the runtime's handler replaces this). `EARLY` did so already, before the shared
    // libraries' initialisers ran (it is named here so that it is linked in).
    std::hint::black_box(EARLY);
    // SAFETY: SIG_IGN for SIGHUP has no memory preconditions.
    unsafe { libc::signal(libc::SIGHUP, libc::SIG_IGN) };
    // Before the config is read: its `server.max_clients` is checked against the limit raised.
    crate::descriptors::raise_soft_limit();
    block_on(runtime()?, async {
        let cancel = CancellationToken::new();
        daemon::cancel_on_signals(cancel.clone()).map_err(CliError::Runtime)?;
        let hangup = signal(SignalKind::hangup()).map_err(CliError::Runtime)?;
        work(cancel, hangup).await
    })
}

/// Run by the dynamic loader before any shared library's initialiser (OpenCV's take tens of
/// milliseconds): for `camscroll run`, SIGHUP is ignored from then on, so that a SIGHUP in the
/// daemon's first moments cannot kill it. The command is the first argument that is not an
/// option (or the value of `--log`).
#[used]
#[unsafe(link_section = ".preinit_array")]
static EARLY: extern "C" fn(libc::c_int, *const *const libc::c_char) = ignore_sighup_for_run;

extern "C" fn ignore_sighup_for_run(argc: libc::c_int, argv: *const *const libc::c_char) {
    if argv.is_null() {
        return;
    }
    let mut takes_value = false;
    for i in 1..argc.max(0) as usize {
        // SAFETY: the loader passes argc valid NUL-terminated strings in argv.
        let arg = unsafe { std::ffi::CStr::from_ptr(*argv.add(i)) }.to_bytes();
        // `--log FILTER` is the one global option, and it takes a value.
        if std::mem::take(&mut takes_value) || arg.starts_with(b"-") {
            takes_value = arg == b"--log";
            continue;
        }
        if arg == b"run" {
            // SAFETY: SIG_IGN for SIGHUP has no memory preconditions; no thread exists yet.
            unsafe { libc::signal(libc::SIGHUP, libc::SIG_IGN) };
        }
        return;
    }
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
