//! Wiring: the daemon ([`run`]) and file replay to a writer ([`replay`]), both over the same
//! [`Pipeline`].
//!
//! Shutdown is ordered: the pipeline stops (capture, then the worker drains), clients are told
//! and closed, tasks are joined, and the socket file is unlinked last.

use crate::config::{ConfigError, Settings};
use crate::pipeline::{Pipeline, PipelineError, PipelineStats, settings_view};
use crate::protocol::{self, Hello, PROTOCOL_VERSION, ServerMessage, StreamKind};
use crate::server::{BoundSocket, Hub, ServerError};
use crate::source::{self, SourceError};
use std::io::Write;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// How long clients get to receive their goodbye before they are dropped.
const CLIENT_DRAIN: Duration = Duration::from_millis(500);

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
}

impl DaemonError {
    /// 2 for what the user must fix in the command line, config or input; 1 for runtime failures.
    pub fn exit_code(&self) -> u8 {
        match self {
            DaemonError::Config(_) => 2,
            DaemonError::Source(e) | DaemonError::Pipeline(PipelineError::Source(e))
                if e.is_usage() =>
            {
                2
            }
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
}

impl RunSummary {
    fn from_stats(stats: &PipelineStats, started: Instant) -> RunSummary {
        RunSummary {
            frames: stats.frames.load(Ordering::Relaxed),
            scrolls: stats.scrolls.load(Ordering::Relaxed),
            lost_frames: stats.lost_frames.load(Ordering::Relaxed),
            dropped: stats.dropped(),
            elapsed: started.elapsed(),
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

/// Cancels `token` on SIGTERM or SIGINT. Must be called inside a tokio runtime.
pub fn cancel_on_signals(token: CancellationToken) -> std::io::Result<()> {
    use tokio::signal::unix::{SignalKind, signal};
    let mut term = signal(SignalKind::terminate())?;
    let mut int = signal(SignalKind::interrupt())?;
    tokio::spawn(async move {
        let name = tokio::select! {
            _ = term.recv() => "SIGTERM",
            _ = int.recv() => "SIGINT",
        };
        token.cancel();
        tracing::info!("{name}: shutting down");
    });
    Ok(())
}

/// Runs the daemon until `shutdown` is cancelled (or the source fails): opens the source,
/// serves the socket, streams the pipeline's messages to subscribed clients.
pub async fn run(
    settings: Settings,
    shutdown: CancellationToken,
) -> Result<RunSummary, DaemonError> {
    Daemon::start(settings, shutdown).await?.serve().await
}

/// A started daemon: socket bound and listening, source open, pipeline running.
pub struct Daemon {
    shutdown: CancellationToken,
    bound: BoundSocket,
    pipeline: Pipeline,
    rx: tokio::sync::mpsc::Receiver<ServerMessage>,
    stats: Arc<PipelineStats>,
    hub: Arc<Hub>,
    server_cancel: CancellationToken,
    tasks: TaskTracker,
    server: tokio::task::JoinHandle<()>,
    started: Instant,
}

impl Daemon {
    /// Binds the socket, opens the source and starts the pipeline and the accept loop.
    pub async fn start(
        settings: Settings,
        shutdown: CancellationToken,
    ) -> Result<Daemon, DaemonError> {
        let socket_path = settings.socket_path()?.to_path_buf();
        // The socket first: a second daemon must fail on it before it touches the camera.
        let mut bound = BoundSocket::bind(&socket_path)?;
        let listener = bound
            .take_listener()
            .expect("a fresh socket has its listener");
        let spec = settings.source.clone();
        let source = tokio::task::spawn_blocking(move || source::open(&spec))
            .await
            .map_err(|_| PipelineError::Panicked("open"))??;
        let info = source.info().clone();
        let started = Instant::now();
        let (pipeline, rx) = Pipeline::start(source, &settings, shutdown.clone())?;
        let stats = pipeline.stats().clone();
        let hub = {
            let stats = stats.clone();
            let info = info.clone();
            let view = settings_view(&settings);
            Hub::new(
                &hello(&info),
                settings.client_queue,
                settings.max_line,
                Box::new(move |clients| {
                    let (state, seq, t, fps) = stats.live();
                    ServerMessage::Status(protocol::Status {
                        state,
                        seq,
                        t,
                        reason: None,
                        snapshot: Some(protocol::Snapshot {
                            source: info.clone(),
                            fps,
                            frames: stats.frames.load(Ordering::Relaxed),
                            dropped: stats.dropped(),
                            clients,
                            uptime: started.elapsed().as_secs_f64(),
                            settings: view.clone(),
                        }),
                    })
                }),
            )
        };
        let server_cancel = CancellationToken::new();
        let tasks = TaskTracker::new();
        let server = tokio::spawn(crate::server::serve(
            listener,
            hub.clone(),
            server_cancel.clone(),
            tasks.clone(),
        ));
        tracing::info!(
            socket = %socket_path.display(),
            source = %info.path,
            "camscroll {} listening ({}x{} {} at {} fps)",
            env!("CARGO_PKG_VERSION"), info.width, info.height, info.pixel_format, info.fps
        );
        Ok(Daemon {
            shutdown,
            bound,
            pipeline,
            rx,
            stats,
            hub,
            server_cancel,
            tasks,
            server,
            started,
        })
    }

    /// The pipeline's live figures.
    pub fn stats(&self) -> &Arc<PipelineStats> {
        &self.stats
    }

    /// The socket the daemon serves.
    pub fn socket_path(&self) -> &std::path::Path {
        self.bound.path()
    }

    /// Streams messages to clients until shutdown (or a source failure), then shuts down in
    /// order: pipeline, clients, tasks, socket file.
    pub async fn serve(self) -> Result<RunSummary, DaemonError> {
        let Daemon {
            shutdown,
            bound,
            pipeline,
            mut rx,
            stats,
            hub,
            server_cancel,
            tasks,
            server,
            started,
        } = self;
        let mut pipeline = Some(pipeline);
        let mut failure = None;
        loop {
            let msg = tokio::select! {
                _ = shutdown.cancelled() => break,
                m = rx.recv() => m,
            };
            match msg {
                Some(ServerMessage::Error(e)) => {
                    tracing::error!(code = %e.code, "{}", e.message);
                    hub.publish_as(StreamKind::Status, &ServerMessage::Error(e));
                }
                Some(m) => hub.publish(&m),
                None => {
                    // The pipeline ended: a file without --loop, or a failure.
                    let p = pipeline.take().expect("joined once");
                    match tokio::task::spawn_blocking(move || p.join()).await {
                        Ok(Ok(())) => {
                            tracing::info!("the source ended; serving until stopped");
                            shutdown.cancelled().await;
                        }
                        Ok(Err(e)) => failure = Some(e),
                        Err(_) => failure = Some(PipelineError::Panicked("flow")),
                    }
                    break;
                }
            }
        }

        if let Some(p) = pipeline.take() {
            p.stop();
            match tokio::task::spawn_blocking(move || p.join()).await {
                Ok(Ok(())) => {}
                Ok(Err(e)) => failure = failure.or(Some(e)),
                Err(_) => failure = failure.or(Some(PipelineError::Panicked("flow"))),
            }
        }
        server_cancel.cancel();
        tasks.close();
        if tokio::time::timeout(CLIENT_DRAIN, tasks.wait())
            .await
            .is_err()
        {
            tracing::warn!("some clients did not take their goodbye in time");
        }
        let _ = server.await;
        drop(bound);
        let summary = RunSummary::from_stats(&stats, started);
        tracing::info!(
            frames = summary.frames,
            scrolls = summary.scrolls,
            dropped = summary.dropped,
            "stopped"
        );
        match failure {
            Some(e) => Err(e.into()),
            None => Ok(summary),
        }
    }
}

/// Replays the configured file through the pipeline, writing every message as a JSON line to
/// `out` (hello first). Blocking; stops early when `cancel` fires or `out` is closed.
pub fn replay(
    settings: &Settings,
    out: &mut dyn Write,
    cancel: CancellationToken,
) -> Result<RunSummary, DaemonError> {
    let source = source::open(&settings.source)?;
    let started = Instant::now();
    let line = hello(source.info()).to_line();
    let (pipeline, mut rx) = Pipeline::start(source, settings, cancel)?;
    let mut write = |line: &str| -> Result<bool, DaemonError> {
        match out.write_all(line.as_bytes()) {
            Ok(()) => Ok(true),
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(false),
            Err(e) => Err(DaemonError::Output(e)),
        }
    };
    let mut open = write(&line)?;
    while open {
        match rx.blocking_recv() {
            // The pipeline's own error is returned by join() below.
            Some(ServerMessage::Error(_)) => {}
            Some(msg) => open = write(&msg.to_line())?,
            None => break,
        }
    }
    drop(rx);
    if let Err(e) = out.flush()
        && e.kind() != std::io::ErrorKind::BrokenPipe
    {
        return Err(DaemonError::Output(e));
    }
    let stats: Arc<PipelineStats> = pipeline.stats().clone();
    if !open {
        pipeline.stop();
    }
    pipeline.join()?;
    Ok(RunSummary::from_stats(&stats, started))
}
