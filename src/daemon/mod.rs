//! Wiring: the daemon ([`run`]) and file replay to a writer ([`replay`]), both over the same
//! [`Pipeline`](crate::pipeline::Pipeline).
//!
//! Shutdown is ordered: the pipeline stops (capture, then the worker drains), clients are told
//! and closed, tasks are joined, and the socket file is unlinked last.
//!
//! - `state`: what answers commands, applies settings, takes snapshots and publishes.
//! - `service`: the machinery around it ([`Daemon`]): start, event loop, signals, sd_notify,
//!   shutdown.
//! - `replay`: the pipeline to a writer ([`replay`], [`record`]).

mod demand;
mod replay;
mod service;
mod state;

pub use replay::{RecordLimit, record, replay};
pub use service::{Daemon, cancel_on_signals};

use crate::config::{ConfigError, Settings};
use crate::pipeline::{PipelineError, PipelineStats};
use crate::protocol::{Hello, PROTOCOL_VERSION, ServerMessage};
use crate::server::ServerError;
use crate::source::SourceError;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};
use tokio::signal::unix::{Signal, SignalKind, signal};
use tokio_util::sync::CancellationToken;

/// Errors that end the daemon or a replay.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Source(#[from] SourceError),
    #[error(transparent)]
    Server(#[from] ServerError),
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    #[error("cannot write the output: {0}")]
    Output(#[source] std::io::Error),
    #[error("cannot listen for SIGHUP: {0}")]
    Signal(#[source] std::io::Error),
    #[error(transparent)]
    Uinput(#[from] crate::output::uinput::OutputError),
    /// Shutdown came while the daemon was starting (the socket file is removed again).
    #[error("stopped while starting")]
    Cancelled,
}

impl DaemonError {
    /// 2 for what the user must fix in the command line, config or input; 1 for runtime failures.
    pub fn exit_code(&self) -> u8 {
        match self {
            DaemonError::Config(_) => 2,
            DaemonError::Server(e) if e.is_usage() => 2,
            DaemonError::Source(e) | DaemonError::Pipeline(PipelineError::Source(e))
                if e.is_usage() =>
            {
                2
            }
            DaemonError::Pipeline(PipelineError::Record(e)) => e.exit_code(),
            _ => 1,
        }
    }
}

/// What a daemon or replay run did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunSummary {
    pub frames: u64,
    pub scrolls: u64,
    pub lost_frames: u64,
    pub dropped: u64,
    pub elapsed: Duration,
    /// The rolling readout the tracker corrected for at the end.
    pub readout: Option<crate::protocol::ReadoutInfo>,
}

impl RunSummary {
    fn from_stats(stats: &PipelineStats, started: Instant) -> RunSummary {
        RunSummary {
            frames: stats.frames.load(Ordering::Relaxed),
            scrolls: stats.scrolls.load(Ordering::Relaxed),
            lost_frames: stats.lost_frames.load(Ordering::Relaxed),
            dropped: stats.dropped(),
            elapsed: started.elapsed(),
            readout: stats.readout(),
        }
    }
}

fn hello(info: &crate::frame::SourceInfo) -> ServerMessage {
    ServerMessage::Hello(Hello {
        protocol: PROTOCOL_VERSION,
        version: env!("CARGO_PKG_VERSION").into(),
        source: info.clone(),
    })
}

/// Runs the daemon until `shutdown` is cancelled (or the source fails): opens the source,
/// serves the socket, streams the pipeline's messages to subscribed clients.
pub async fn run(
    settings: Settings,
    shutdown: CancellationToken,
) -> Result<RunSummary, DaemonError> {
    let hangup = signal(SignalKind::hangup()).map_err(DaemonError::Signal)?;
    run_with_hangup(settings, shutdown, hangup).await
}

/// As [`run`] with SIGHUP taken by the caller (before anything that takes time: one that
/// came during start-up is acted on once the daemon is ready). A shutdown during start-up
/// ends it at once, with an empty summary.
pub async fn run_with_hangup(
    settings: Settings,
    shutdown: CancellationToken,
    hangup: Signal,
) -> Result<RunSummary, DaemonError> {
    match Daemon::start(settings, shutdown).await {
        Ok(d) => d.serve_with(hangup).await,
        Err(DaemonError::Cancelled) => {
            tracing::info!("stopped while starting");
            Ok(RunSummary::default())
        }
        Err(e) => Err(e),
    }
}
