//! Wiring: the daemon ([`run`]) and file replay to a writer ([`replay`]), both over the same
//! [`Pipeline`].
//!
//! Shutdown is ordered: the pipeline stops (capture, then the worker drains), clients are told
//! and closed, tasks are joined, and the socket file is unlinked last.

use crate::config::{self, ConfigError, Settings};
use crate::frame::SourceInfo;
use crate::output::uinput::Uinput;
use crate::pipeline::{Control, Pipeline, PipelineError, PipelineStats};
use crate::protocol::{self, ClientCommand, Hello, PROTOCOL_VERSION, ServerMessage, StreamKind};
use crate::server::{BoundSocket, ClientTokens, ControlRequest, Hub, ServerError};
use crate::source::{self, SourceError};
use std::io::Write;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};
use tokio::sync::mpsc;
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
    #[error("cannot listen for SIGHUP: {0}")]
    Signal(#[source] std::io::Error),
    #[error(transparent)]
    Uinput(#[from] crate::output::uinput::OutputError),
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
    settings: Settings,
    bound: BoundSocket,
    info: SourceInfo,
    pipeline: Pipeline,
    rx: mpsc::Receiver<ServerMessage>,
    control_rx: mpsc::Receiver<ControlRequest>,
    stats: Arc<PipelineStats>,
    hub: Arc<Hub>,
    server_cancel: CancellationToken,
    tokens: ClientTokens,
    tasks: TaskTracker,
    server: tokio::task::JoinHandle<()>,
    started: Instant,
    uinput: Option<Uinput>,
}

impl Daemon {
    /// Binds the socket (or takes systemd's), opens the source and starts the pipeline and
    /// the accept loop; tells systemd READY=1 when `NOTIFY_SOCKET` is set.
    pub async fn start(
        settings: Settings,
        shutdown: CancellationToken,
    ) -> Result<Daemon, DaemonError> {
        // The socket first: a second daemon must fail on it before it touches the camera.
        let mut bound = match settings.listen_fd {
            Some(fd) => BoundSocket::from_fd(fd)?,
            None => BoundSocket::bind(
                settings.socket_path()?,
                settings.access.socket_group.as_deref(),
            )?,
        };
        let listener = bound
            .take_listener()
            .expect("a fresh socket has its listener");
        // The virtual wheel next: asked for and impossible is fatal, before the camera opens.
        let uinput = match &settings.uinput {
            Some(params) => {
                let params = params.clone();
                let u = tokio::task::spawn_blocking(move || Uinput::open(&params))
                    .await
                    .map_err(|_| PipelineError::Panicked("uinput"))??;
                tracing::info!(
                    node = %u.node().map(|p| p.display().to_string()).unwrap_or_default(),
                    "virtual scroll wheel created"
                );
                Some(u)
            }
            None => None,
        };
        let spec = settings.source.clone();
        let source = tokio::task::spawn_blocking(move || source::open(&spec))
            .await
            .map_err(|_| PipelineError::Panicked("open"))??;
        let info = source.info().clone();
        let started = Instant::now();
        let (pipeline, rx) = Pipeline::start(source, &settings, shutdown.clone())?;
        let stats = pipeline.stats().clone();
        let (control_tx, control_rx) = mpsc::channel(64);
        let hub = Hub::new(
            &hello(&info),
            settings.limits,
            settings.access.clone(),
            control_tx,
        );
        let server_cancel = CancellationToken::new();
        let tokens = ClientTokens {
            stop: CancellationToken::new(),
            kill: CancellationToken::new(),
        };
        let tasks = TaskTracker::new();
        let server = tokio::spawn(crate::server::serve(
            listener,
            hub.clone(),
            server_cancel.clone(),
            tokens.clone(),
            tasks.clone(),
        ));
        tracing::info!(
            socket = %bound.path().display(),
            activated = bound.is_activated(),
            source = %info.path,
            "camscroll {} listening ({}x{} {} at {} fps)",
            env!("CARGO_PKG_VERSION"), info.width, info.height, info.pixel_format, info.fps
        );
        notify(&[
            sd_notify::NotifyState::Ready,
            sd_notify::NotifyState::Status(&format!(
                "starting: {} {}x{} {}",
                info.path, info.width, info.height, info.pixel_format
            )),
        ]);
        Ok(Daemon {
            shutdown,
            settings,
            bound,
            info,
            pipeline,
            rx,
            control_rx,
            stats,
            hub,
            server_cancel,
            tokens,
            tasks,
            server,
            started,
            uinput,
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

    /// The clients' side: connected clients, queued lines.
    pub fn hub(&self) -> &Arc<Hub> {
        &self.hub
    }

    /// Streams messages to clients and answers their commands until shutdown (or a source
    /// failure), then shuts down in order: stop accepting, tell clients `stopping`, stop
    /// capture, drain the worker, join the threads, deliver the clients' queues and close
    /// them, unlink the socket file.
    pub async fn serve(self) -> Result<RunSummary, DaemonError> {
        let Daemon {
            shutdown,
            mut settings,
            bound,
            info,
            pipeline,
            mut rx,
            mut control_rx,
            stats,
            hub,
            server_cancel,
            tokens,
            tasks,
            server,
            started,
            uinput,
        } = self;
        let mut pipeline = Some(pipeline);
        let mut failure = None;
        let mut hangup = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::hangup())
            .map_err(DaemonError::Signal)?;
        let watchdog = sd_notify::watchdog_enabled();
        let mut watchdog_tick =
            tokio::time::interval(watchdog.map_or(Duration::from_secs(3600), |d| {
                (d / 2).max(Duration::from_millis(10))
            }));
        let mut pipeline_done = false;
        loop {
            tokio::select! {
                _ = shutdown.cancelled() => break,
                _ = watchdog_tick.tick(), if watchdog.is_some() => {
                    notify(&[sd_notify::NotifyState::Watchdog]);
                }
                _ = hangup.recv() => {
                    let ctx = Ctx { settings: &mut settings, pipeline: pipeline.as_ref(), hub: &hub, stats: &stats, info: &info, started };
                    reload(ctx);
                }
                Some(req) = control_rx.recv() => {
                    let ctx = Ctx { settings: &mut settings, pipeline: pipeline.as_ref(), hub: &hub, stats: &stats, info: &info, started };
                    let reply = answer(ctx, req.command);
                    let _ = req.reply.send(reply);
                }
                m = rx.recv(), if !pipeline_done => match m {
                    Some(ServerMessage::Error(e)) => {
                        tracing::error!(code = %e.code, "{}", e.message);
                        hub.publish_as(StreamKind::Status, &ServerMessage::Error(e));
                    }
                    Some(m) => {
                        if let ServerMessage::Status(s) = &m {
                            notify(&[sd_notify::NotifyState::Status(&format!(
                                "{}: {}{}", s.state.name(), info.path,
                                s.reason.as_ref().map(|r| format!(" ({r})")).unwrap_or_default()
                            ))]);
                        }
                        if let (ServerMessage::Scroll(d), Some(u)) = (&m, &uinput) {
                            u.push(d.dx, d.dy);
                        }
                        hub.publish(&m);
                    }
                    None => {
                        // The pipeline ended: a file without --loop, or a failure.
                        pipeline_done = true;
                        let p = pipeline.take().expect("joined once");
                        match tokio::task::spawn_blocking(move || p.join()).await {
                            Ok(Ok(())) => {
                                tracing::info!("the source ended; serving until stopped");
                            }
                            Ok(Err(e)) => {
                                failure = Some(e);
                                break;
                            }
                            Err(_) => {
                                failure = Some(PipelineError::Panicked("flow"));
                                break;
                            }
                        }
                    }
                }
            }
        }

        notify(&[sd_notify::NotifyState::Stopping]);
        // 1. No new clients.
        server_cancel.cancel();
        let _ = server.await;
        // 2. Everyone connected hears that the daemon stops.
        hub.tell_everyone(&ServerMessage::Status(protocol::Status {
            state: protocol::State::Stopping,
            seq: None,
            t: None,
            reason: Some("the daemon is shutting down".into()),
            snapshot: None,
        }));
        // 3. Capture stops and the worker drains; `stopping` stays the last line clients get.
        if let Some(p) = pipeline.take() {
            p.stop();
            while rx.recv().await.is_some() {}
            match tokio::task::spawn_blocking(move || p.join()).await {
                Ok(Ok(())) => {}
                Ok(Err(e)) => failure = failure.or(Some(e)),
                Err(_) => failure = failure.or(Some(PipelineError::Panicked("flow"))),
            }
        }
        // The virtual wheel sends what is pending and goes away.
        if let Some(u) = uinput {
            let _ = tokio::task::spawn_blocking(move || u.close()).await;
        }
        // 4. Clients get what is queued, then their connection closes.
        tokens.stop.cancel();
        hub.close_all();
        tasks.close();
        if tokio::time::timeout(CLIENT_DRAIN, tasks.wait())
            .await
            .is_err()
        {
            tracing::warn!("some clients did not take their goodbye in time");
            tokens.kill.cancel();
            let _ = tokio::time::timeout(Duration::from_millis(100), tasks.wait()).await;
        }
        // 5. The socket file goes last (systemd's own stays).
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

/// What answering a command needs.
struct Ctx<'a> {
    settings: &'a mut Settings,
    pipeline: Option<&'a Pipeline>,
    hub: &'a Hub,
    stats: &'a PipelineStats,
    info: &'a SourceInfo,
    started: Instant,
}

/// Sends `states` to systemd when it supervises the daemon (a no-op otherwise).
fn notify(states: &[sd_notify::NotifyState]) {
    if let Err(e) = sd_notify::notify(states) {
        tracing::debug!(error = %e, "cannot notify the service manager");
    }
}

fn snapshot(ctx: &Ctx) -> ServerMessage {
    let (state, seq, t, fps) = ctx.stats.live();
    ServerMessage::Status(protocol::Status {
        state,
        seq,
        t,
        reason: None,
        snapshot: Some(protocol::Snapshot {
            source: ctx.info.clone(),
            fps,
            frames: ctx.stats.frames.load(Ordering::Relaxed),
            dropped: ctx.stats.dropped(),
            driver_dropped: ctx.stats.driver_dropped(),
            clients: ctx.hub.clients(),
            lost_frames: ctx.stats.lost_frames.load(Ordering::Relaxed),
            scrolls: ctx.stats.scrolls.load(Ordering::Relaxed),
            uptime: ctx.started.elapsed().as_secs_f64(),
            settings: ctx.settings.status_view(),
        }),
    })
}

/// Puts `new` into effect: the worker's tracker and scroll settings, the server's limits.
fn apply(ctx: &mut Ctx, new: Settings) {
    if let Some(p) = ctx.pipeline
        && (new.tracker != ctx.settings.tracker || new.scroll != ctx.settings.scroll)
    {
        p.control(Control::Settings {
            tracker: Box::new(new.tracker.clone()),
            scroll: Box::new(new.scroll),
        });
    }
    ctx.hub.set_limits(new.limits);
    ctx.hub.set_access(new.access.clone());
    *ctx.settings = new;
}

fn answer(mut ctx: Ctx, command: ClientCommand) -> ServerMessage {
    let control = |ctx: &Ctx, c: Control, cmd: &str| match ctx.pipeline {
        Some(p) => {
            p.control(c);
            protocol::Ack::of(cmd)
        }
        None => ServerMessage::error(
            "invalid_request",
            format!("'{cmd}': the source has ended; nothing to control"),
        ),
    };
    match command {
        ClientCommand::Status => snapshot(&ctx),
        ClientCommand::Pause => control(&ctx, Control::Pause, "pause"),
        ClientCommand::Resume => control(&ctx, Control::Resume, "resume"),
        ClientCommand::Recenter => control(&ctx, Control::Recenter, "recenter"),
        ClientCommand::Get => ctx.settings.message(None, None),
        ClientCommand::Set { settings: changes } => {
            let changes: Vec<(String, serde_json::Value)> = changes.into_iter().collect();
            match config::with_changes(ctx.settings, &changes) {
                Ok(new) => {
                    let changed = ctx.settings.changed_keys(&new);
                    tracing::info!(keys = ?changed, "settings changed by a client");
                    apply(&mut ctx, new);
                    let msg = ctx.settings.message(Some(changed), Some("set"));
                    ctx.hub.publish_as(StreamKind::Status, &msg);
                    msg
                }
                Err(e) => ServerMessage::error("invalid_setting", e.to_string()),
            }
        }
        // Answered by the server itself.
        ClientCommand::Subscribe { .. } | ClientCommand::Unsubscribe | ClientCommand::Poll => {
            ServerMessage::error("internal", "the server answers this command itself")
        }
    }
}

/// SIGHUP: reads the config file again. An invalid file is rejected (the reason logged and
/// sent to status subscribers) and the running settings stay.
fn reload(mut ctx: Ctx) {
    notify(&[sd_notify::NotifyState::Reloading]);
    match config::reload(ctx.settings) {
        Ok(config::Reloaded {
            settings: new,
            ignored,
        }) => {
            // What only a restart can change keeps its running value.
            if !ignored.is_empty() {
                tracing::warn!(keys = ?ignored, "SIGHUP: these settings take effect on restart only");
            }
            let changed = ctx.settings.changed_keys(&new);
            tracing::info!(keys = ?changed, "SIGHUP: configuration reloaded");
            apply(&mut ctx, new);
            ctx.hub.publish_as(
                StreamKind::Status,
                &ctx.settings.message(Some(changed), Some("reload")),
            );
        }
        Err(e) => {
            tracing::error!("SIGHUP: configuration rejected, the running one stays: {e}");
            ctx.hub.publish_as(
                StreamKind::Status,
                &ServerMessage::error(
                    "config_error",
                    format!("reload rejected, the running configuration stays: {e}"),
                ),
            );
        }
    }
    notify(&[sd_notify::NotifyState::Ready]);
}

/// Replays the configured file through the pipeline, writing every message as a JSON line to
/// `out` (hello first). Blocking; stops early when `cancel` fires or `out` is closed.
pub fn replay(
    settings: &Settings,
    out: &mut dyn Write,
    cancel: CancellationToken,
) -> Result<RunSummary, DaemonError> {
    let source = source::open(&settings.source)?;
    to_writer(source, settings, out, cancel, None)
}

/// How much `record` records.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RecordLimit {
    Frames(u64),
    /// Until `cancel` fires (the caller times it).
    Unlimited,
}

/// Runs the pipeline on the configured source (a camera, or a file) and records every frame
/// it processes into `output` (mono `.y4m`), writing the messages to `out` as `replay` does.
/// Replaying `output` gives the same motion, frame for frame.
pub fn record(
    settings: &Settings,
    output: &std::path::Path,
    limit: RecordLimit,
    out: &mut dyn Write,
    cancel: CancellationToken,
) -> Result<(RunSummary, u64), DaemonError> {
    let source = source::open(&settings.source)?;
    let info = source.info();
    let frames = match limit {
        RecordLimit::Frames(n) => Some(n),
        RecordLimit::Unlimited => None,
    };
    let recorder =
        crate::record::Recorder::create(output, info.width, info.height, info.fps, frames)
            .map_err(|e| DaemonError::Pipeline(e.into()))?;
    let summary = to_writer(source, settings, out, cancel, Some(recorder))?;
    Ok((summary.clone(), summary.frames))
}

fn to_writer(
    source: Box<dyn crate::source::FrameSource>,
    settings: &Settings,
    out: &mut dyn Write,
    cancel: CancellationToken,
    recorder: Option<crate::record::Recorder>,
) -> Result<RunSummary, DaemonError> {
    let started = Instant::now();
    let line = hello(source.info()).to_line();
    let (pipeline, mut rx) = Pipeline::start_recording(source, settings, cancel, recorder)?;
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
