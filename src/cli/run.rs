//! The commands that run the pipeline on a source: `run` (the daemon), `replay` and `record`.

use super::signals::{blocking_until_signal, daemon_until_signal};
use super::{CliError, RecordArgs, ReplayArgs, RunArgs};
use crate::config::{self, Overrides};
use crate::daemon;
use std::io::Write;
use std::process::ExitCode;

/// `camscroll run`: the daemon, until SIGINT or SIGTERM. The signals are taken first (a
/// SIGHUP during start-up waits for the daemon to be ready; SIGINT or SIGTERM end the start at
/// once, exit status 0), then the config is read off the runtime's threads.
pub fn run(args: RunArgs) -> Result<ExitCode, CliError> {
    let o = Overrides {
        socket: args.socket.clone(),
        uinput: args.uinput,
        ..args.settings.source_overrides(&args.source, &args.file)
    };
    // Before the runtime starts its threads.
    let listen_fd = activation_fd()?;
    let explicit = args.settings.config.clone();
    daemon_until_signal(|shutdown, hangup| async move {
        let load = tokio::task::spawn_blocking(move || config::load_found(explicit.as_deref(), &o));
        let mut settings = tokio::select! {
            loaded = load => loaded.map_err(|e| CliError::Runtime(std::io::Error::other(e)))??,
            _ = shutdown.cancelled() => return Ok(ExitCode::SUCCESS),
        };
        settings.listen_fd = listen_fd;
        daemon::run_with_hangup(settings, shutdown, hangup).await?;
        Ok(ExitCode::SUCCESS)
    })
}

/// The listening socket systemd passed (socket activation), if any. Reads and clears
/// LISTEN_PID/LISTEN_FDS, so it must run before any thread starts.
fn activation_fd() -> Result<Option<i32>, CliError> {
    // SAFETY: called from `run` on the main thread before the runtime (or any other thread)
    // starts, as listen_fds_and_unset_env requires.
    let fds = unsafe { sd_notify::listen_fds_and_unset_env() }.map_err(|e| {
        CliError::Usage(format!(
            "LISTEN_FDS/LISTEN_PID from the service manager are invalid: {e}"
        ))
    })?;
    let fds: Vec<i32> = fds.collect();
    if fds.len() > 1 {
        tracing::warn!(
            count = fds.len(),
            "systemd passed several sockets; serving the first only"
        );
    }
    Ok(fds.first().copied())
}

/// Messages on stdout, buffered (one line per frame or more).
fn buffered_stdout() -> std::io::BufWriter<std::io::StdoutLock<'static>> {
    std::io::BufWriter::with_capacity(1 << 16, std::io::stdout().lock())
}

/// `camscroll replay FILE`: every message on stdout, a summary on stderr.
pub fn replay(args: ReplayArgs) -> Result<ExitCode, CliError> {
    let o = Overrides {
        replay: Some(args.file.clone()),
        ..args.settings.overrides(&args.file_args)
    };
    let settings = config::load_found(args.settings.config.as_deref(), &o)?;
    let s = blocking_until_signal(move |cancel| {
        Ok(daemon::replay(&settings, &mut buffered_stdout(), cancel)?)
    })?;
    let secs = s.elapsed.as_secs_f64();
    let _ = writeln!(
        std::io::stderr(),
        "camscroll replay: {} frames of {} in {:.3} s ({:.0} frames/s): {} scroll events, {} frames lost, {} dropped",
        s.frames,
        args.file.display(),
        secs,
        if secs > 0.0 {
            s.frames as f64 / secs
        } else {
            0.0
        },
        s.scrolls,
        s.lost_frames,
        s.dropped
    );
    if let Some(r) = s.readout {
        let _ = writeln!(
            std::io::stderr(),
            "camscroll replay: {}",
            describe_readout(&r)
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// How much `record` records, or why the flags say nothing sensible.
fn record_limit(args: &RecordArgs) -> Result<daemon::RecordLimit, CliError> {
    if args.frames.is_none() && args.seconds.is_none() {
        return Err(CliError::Usage(
            "record: say how much, with --frames N or --seconds S".into(),
        ));
    }
    if let Some(s) = args.seconds
        && !(s.is_finite() && s > 0.0)
    {
        return Err(CliError::Usage(format!(
            "record: --seconds {s}: expected a positive number"
        )));
    }
    if args.frames == Some(0) {
        return Err(CliError::Usage("record: --frames 0 records nothing".into()));
    }
    Ok(match args.frames {
        Some(n) => daemon::RecordLimit::Frames(n),
        // --seconds: the work is cancelled when they have passed.
        None => daemon::RecordLimit::Unlimited,
    })
}

/// `camscroll record -o FILE.y4m`: the frames to a file, the messages on stdout.
pub fn record(args: RecordArgs) -> Result<ExitCode, CliError> {
    let limit = record_limit(&args)?;
    let o = args.settings.source_overrides(&args.source, &args.file);
    let settings = config::load_found(args.settings.config.as_deref(), &o)?;
    let (output, seconds) = (args.output.clone(), args.seconds);
    let how = (args.force, args.mode);
    let (summary, frames) = blocking_until_signal(move |cancel| {
        let bar = seconds.map(|s| {
            let c = cancel.clone();
            tokio::spawn(async move {
                tokio::time::sleep(std::time::Duration::from_secs_f64(s)).await;
                c.cancel();
            });
            seconds_bar(s, cancel.clone())
        });
        let recorded = daemon::record(
            &settings,
            &output,
            how,
            limit,
            &mut buffered_stdout(),
            cancel,
        );
        if let Some((done, bar)) = bar {
            done.cancel();
            // The bar is erased before the summary is written.
            let _ = tokio::runtime::Handle::current().block_on(bar);
        }
        Ok(recorded?)
    })?;
    let _ = writeln!(
        std::io::stderr(),
        "camscroll record: {frames} frames to {} in {:.1} s ({} dropped by camscroll, {} lost)",
        args.output.display(),
        summary.elapsed.as_secs_f64(),
        summary.dropped,
        summary.lost_frames
    );
    Ok(ExitCode::SUCCESS)
}

/// `record --seconds S`'s progress bar on a terminal (stderr), until `cancel` or the
/// returned token ends it; the handle ends once the bar is erased.
fn seconds_bar(
    seconds: f64,
    cancel: tokio_util::sync::CancellationToken,
) -> (
    tokio_util::sync::CancellationToken,
    tokio::task::JoinHandle<()>,
) {
    let done = cancel.child_token();
    let stop = done.clone();
    let task = tokio::spawn(async move {
        let Some(mut bar) = super::progress::Progress::on_terminal("record", seconds, "s") else {
            return;
        };
        let start = std::time::Instant::now();
        let mut tick = tokio::time::interval(std::time::Duration::from_millis(200));
        loop {
            tokio::select! {
                _ = stop.cancelled() => return,
                _ = tick.tick() => bar.set(start.elapsed().as_secs_f64(), ""),
            }
        }
    });
    (done, task)
}

/// The rolling readout in words, for the replay's summary.
fn describe_readout(r: &crate::protocol::ReadoutInfo) -> String {
    let ms = r.ms.map_or(String::new(), |ms| format!(" ({ms:.1} ms)"));
    match (r.mode, r.in_use) {
        (crate::protocol::ReadoutMode::Set, _) => {
            format!(
                "rolling readout set: {:.3} of the frame period{ms}",
                r.fraction
            )
        }
        (_, true) => format!(
            "rolling readout estimated: {:.3} of the frame period{ms}, from {} starts and stops",
            r.fraction, r.events
        ),
        (_, false) => format!(
            "rolling readout: none measured ({} starts and stops seen)",
            r.events
        ),
    }
}
