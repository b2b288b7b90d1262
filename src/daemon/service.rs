//! The daemon's machinery around its [`State`]: starting (socket, virtual wheel, source,
//! pipeline, accept task), the event loop (pipeline messages, client commands, SIGHUP,
//! the watchdog), sd_notify, and the ordered shutdown.

use super::demand::Demand;
use super::state::{State, timers};
use super::{DaemonError, RunSummary, hello};
use crate::config::{self, ConfigError, Settings};
use crate::frame::SourceInfo;
use crate::output::uinput::Uinput;
use crate::pipeline::{Pipeline, PipelineError, PipelineStats};
use crate::protocol::{self, ServerMessage};
use crate::server::{BoundSocket, ClientTokens, ControlRequest, Hub, Presence};
use crate::source::{self, FrameSource};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::net::UnixListener;
use tokio::signal::unix::{Signal, SignalKind, signal};
use tokio::sync::{mpsc, watch};
use tokio::task::JoinHandle;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// How long clients get to receive their goodbye before they are dropped.
const CLIENT_DRAIN: Duration = Duration::from_millis(500);

/// Cancels `token` on SIGTERM or SIGINT. Must be called inside a tokio runtime.
pub fn cancel_on_signals(token: CancellationToken) -> std::io::Result<()> {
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

/// Sends `states` to systemd when it supervises the daemon (a no-op otherwise).
fn notify(states: &[sd_notify::NotifyState<'_>]) {
    if let Err(e) = sd_notify::notify(states) {
        tracing::debug!(error = %e, "cannot notify the service manager");
    }
}

/// A started daemon: socket bound and listening, source open, pipeline running.
pub struct Daemon {
    shutdown: CancellationToken,
    state: State,
    bound: BoundSocket,
    rx: mpsc::Receiver<ServerMessage>,
    control_rx: mpsc::Receiver<ControlRequest>,
    /// Who is connected and who consumes motion, from the hub.
    presence: watch::Receiver<Presence>,
    server: Server,
    /// A SIGHUP's reload, read and validated on a blocking thread.
    reloading: Option<JoinHandle<Result<config::Reloaded, ConfigError>>>,
    /// Another SIGHUP came while a reload ran: read the file again after it.
    reload_again: bool,
}

impl Daemon {
    /// Binds the socket (or takes systemd's), opens the source and starts the pipeline and
    /// the accept loop; tells systemd READY=1 when `NOTIFY_SOCKET` is set.
    pub async fn start(
        settings: Settings,
        shutdown: CancellationToken,
    ) -> Result<Daemon, DaemonError> {
        // The socket first: a second daemon must fail on it before it touches the camera.
        let (bound, listener) = listen(&settings)?;
        // The virtual wheel next: asked for and impossible is fatal, before the camera opens.
        // Each step that can wait gives way to a shutdown (the socket file goes with `bound`).
        let uinput = until_cancelled(&shutdown, open_uinput(&settings)).await?;
        let source = until_cancelled(&shutdown, open_source(&settings, &shutdown)).await?;
        let info = source.info().clone();
        // The camera is closed and opened by demand; a file replayed as fast as possible is not.
        let gated = source.is_live() || settings.replay.realtime;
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
        let presence = hub.presence();
        let server = Server::spawn(listener, hub.clone());
        announce(&bound, &info, &settings);
        let demand = Demand::new(
            timers(&settings),
            gated,
            uinput.is_some(),
            settings.start_paused,
            started,
        );
        let state = State {
            settings,
            pipeline: Some(pipeline),
            hub,
            stats,
            info,
            started,
            uinput,
            demand,
            source_wanted: true,
        };
        Ok(Daemon {
            shutdown,
            state,
            bound,
            rx,
            control_rx,
            presence,
            server,
            reloading: None,
            reload_again: false,
        })
    }

    /// The pipeline's live figures.
    pub fn stats(&self) -> &Arc<PipelineStats> {
        &self.state.stats
    }

    /// The socket the daemon serves.
    pub fn socket_path(&self) -> &std::path::Path {
        self.bound.path()
    }

    /// The clients' side: connected clients, queued lines.
    pub fn hub(&self) -> &Arc<Hub> {
        &self.state.hub
    }

    /// Streams messages to clients and answers their commands until shutdown (or a source
    /// failure), then shuts down in order: stop accepting, tell clients `stopping`, stop
    /// capture, drain the worker, join the threads, deliver the clients' queues and close
    /// them, unlink the socket file.
    pub async fn serve(self) -> Result<RunSummary, DaemonError> {
        let hangup = signal(SignalKind::hangup()).map_err(DaemonError::Signal)?;
        self.serve_with(hangup).await
    }

    /// As [`Daemon::serve`], with SIGHUP taken by the caller before the start: a SIGHUP that
    /// came while the daemon started is acted on now, once.
    pub async fn serve_with(mut self, mut hangup: Signal) -> Result<RunSummary, DaemonError> {
        let early = tokio::select! {
            biased;
            _ = hangup.recv() => true,
            _ = std::future::ready(()) => false,
        };
        if early {
            tracing::info!("SIGHUP came while the daemon started: reloading now that it is ready");
            self.start_reload();
        }
        let failure = self.serve_until_stopped(hangup).await;
        self.shut_down(failure).await
    }

    /// The event loop, until `shutdown` fires (`None`) or the pipeline fails (its error).
    async fn serve_until_stopped(&mut self, mut hangup: Signal) -> Option<PipelineError> {
        let watchdog = sd_notify::watchdog_enabled();
        let mut watchdog_tick =
            tokio::time::interval(watchdog.map_or(Duration::from_secs(3600), |d| {
                (d / 2).max(Duration::from_millis(10))
            }));
        loop {
            let now = Instant::now();
            // A deadline may have passed while another branch ran: act on it now.
            if self.state.demand.exit_due(now) {
                tracing::info!("no client for server.idle_exit_s: exiting");
                return None;
            }
            self.state.follow_demand(now);
            let deadline = self.state.demand.next_deadline(now);
            let timer = tokio::time::sleep_until(deadline.unwrap_or(now).into());
            tokio::select! {
                _ = self.shutdown.cancelled() => return None,
                Ok(()) = self.presence.changed() => {
                    let p = *self.presence.borrow_and_update();
                    self.state.demand.set_presence(p, Instant::now());
                    self.state.follow_demand(Instant::now());
                }
                // The top of the loop acts on the deadline.
                _ = timer, if deadline.is_some() => {}
                _ = watchdog_tick.tick(), if watchdog.is_some() => {
                    notify(&[sd_notify::NotifyState::Watchdog]);
                }
                _ = hangup.recv() => self.start_reload(),
                done = reload_done(&mut self.reloading), if self.reloading.is_some() => {
                    self.finish_reload(done);
                }
                Some(req) = self.control_rx.recv() => {
                    let reply = self.state.answer(req.command);
                    let _ = req.reply.send(reply);
                }
                m = self.rx.recv(), if self.state.pipeline.is_some() => match m {
                    Some(m) => self.publish(&m),
                    None => {
                        if let Err(e) = self.pipeline_ended().await {
                            return Some(e);
                        }
                    }
                }
            }
        }
    }

    /// A pipeline message to the clients; a state change to systemd's status line too.
    fn publish(&self, m: &ServerMessage) {
        if let ServerMessage::Status(s) = m {
            notify(&[sd_notify::NotifyState::Status(&format!(
                "{}: {}{}",
                s.state.name(),
                self.state.info.path,
                s.reason
                    .as_ref()
                    .map(|r| format!(" ({r})"))
                    .unwrap_or_default()
            ))]);
        }
        self.state.publish(m);
    }

    /// SIGHUP, told to systemd as a reload: the file is read and validated on a blocking
    /// thread (the loop serves on meanwhile); one SIGHUP during a reload reads it again after.
    fn start_reload(&mut self) {
        if self.reloading.is_some() {
            self.reload_again = true;
            return;
        }
        // systemd 253 and later refuse RELOADING=1 without the time it started.
        match sd_notify::NotifyState::monotonic_usec_now() {
            Ok(now) => notify(&[sd_notify::NotifyState::Reloading, now]),
            Err(_) => notify(&[sd_notify::NotifyState::Reloading]),
        }
        let current = self.state.settings.clone();
        self.reloading = Some(tokio::task::spawn_blocking(move || {
            config::reload(&current)
        }));
    }

    /// The reload's outcome into effect (or refused, the running settings kept).
    fn finish_reload(&mut self, done: Result<config::Reloaded, ConfigError>) {
        self.reloading = None;
        self.state.reload(done);
        notify(&[sd_notify::NotifyState::Ready]);
        if std::mem::take(&mut self.reload_again) {
            self.start_reload();
        }
    }

    /// The pipeline ended: a file without --loop (the daemon serves on), or a failure.
    async fn pipeline_ended(&mut self) -> Result<(), PipelineError> {
        let p = self.state.pipeline.take().expect("joined once");
        join(p).await?;
        tracing::info!("the source ended; serving until stopped");
        Ok(())
    }

    /// The ordered shutdown; `failure` (the pipeline's) is the result if there is one.
    async fn shut_down(
        self,
        mut failure: Option<PipelineError>,
    ) -> Result<RunSummary, DaemonError> {
        let Daemon {
            mut state,
            bound,
            mut rx,
            mut server,
            ..
        } = self;
        notify(&[sd_notify::NotifyState::Stopping]);
        // 1. No new clients.
        server.stop_accepting().await;
        // 2. Everyone connected hears that the daemon stops.
        state.hub.tell_everyone(&stopping());
        // 3. Capture stops and the worker drains; `stopping` stays the last line clients get.
        if let Some(p) = state.pipeline.take() {
            p.stop();
            while rx.recv().await.is_some() {}
            if let Err(e) = join(p).await {
                failure = failure.or(Some(e));
            }
        }
        // The virtual wheel sends what is pending and goes away.
        if let Some(u) = state.uinput.take() {
            let _ = tokio::task::spawn_blocking(move || u.close()).await;
        }
        // 4. Clients get what is queued, then their connection closes.
        server.close(&state.hub).await;
        // 5. The socket file goes last (systemd's own stays).
        drop(bound);
        let summary = RunSummary::from_stats(&state.stats, state.started);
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

/// `step`, unless `shutdown` comes first ([`DaemonError::Cancelled`]).
async fn until_cancelled<T>(
    shutdown: &CancellationToken,
    step: impl Future<Output = Result<T, DaemonError>>,
) -> Result<T, DaemonError> {
    tokio::select! {
        biased;
        _ = shutdown.cancelled() => Err(DaemonError::Cancelled),
        r = step => r,
    }
}

/// The outcome of the reload running in `reloading` (which is `Some`).
async fn reload_done(
    reloading: &mut Option<JoinHandle<Result<config::Reloaded, ConfigError>>>,
) -> Result<config::Reloaded, ConfigError> {
    match reloading.as_mut() {
        Some(task) => task
            .await
            .unwrap_or_else(|e| Err(ConfigError::Usage(format!("the reload failed: {e}")))),
        None => std::future::pending().await,
    }
}

/// The socket file bound (or systemd's listener taken) and its listener.
fn listen(settings: &Settings) -> Result<(BoundSocket, UnixListener), DaemonError> {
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
    Ok((bound, listener))
}

/// The virtual wheel, if `--uinput` asks for one.
async fn open_uinput(settings: &Settings) -> Result<Option<Uinput>, DaemonError> {
    let Some(params) = &settings.uinput else {
        return Ok(None);
    };
    let params = params.clone();
    let u = tokio::task::spawn_blocking(move || Uinput::open(&params))
        .await
        .map_err(|_| PipelineError::Panicked("uinput"))??;
    tracing::info!(
        node = %u.node().map(|p| p.display().to_string()).unwrap_or_default(),
        "virtual scroll wheel created"
    );
    Ok(Some(u))
}

/// Opens the source on a blocking thread; a FIFO still waiting for its writer gives way to
/// `shutdown` (so that the thread ends too).
async fn open_source(
    settings: &Settings,
    shutdown: &CancellationToken,
) -> Result<Box<dyn FrameSource>, DaemonError> {
    let spec = settings.source.clone();
    let cancel = shutdown.clone();
    let source = tokio::task::spawn_blocking(move || source::open_cancellable(&spec, &cancel))
        .await
        .map_err(|_| PipelineError::Panicked("open"))??;
    Ok(source)
}

/// Logs that the daemon listens and tells systemd it is ready.
fn announce(bound: &BoundSocket, info: &SourceInfo, settings: &Settings) {
    let config = match &settings.origin.file {
        Some(p) => p.display().to_string(),
        None => "none (built-in defaults)".into(),
    };
    tracing::info!(
        socket = %bound.path().display(),
        activated = bound.is_activated(),
        source = %info.path,
        config = %config,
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
}

/// Joins the pipeline's threads without blocking the runtime.
async fn join(p: Pipeline) -> Result<(), PipelineError> {
    tokio::task::spawn_blocking(move || p.join())
        .await
        .unwrap_or(Err(PipelineError::Panicked("flow")))
}

/// The goodbye every client gets.
fn stopping() -> ServerMessage {
    ServerMessage::Status(protocol::Status {
        state: protocol::State::Stopping,
        seq: None,
        t: None,
        reason: Some("the daemon is shutting down".into()),
        snapshot: None,
    })
}

/// The accept task and the client tasks it started.
struct Server {
    /// Stops the accept loop.
    cancel: CancellationToken,
    tokens: ClientTokens,
    tasks: TaskTracker,
    accept: JoinHandle<()>,
}

impl Server {
    fn spawn(listener: UnixListener, hub: Arc<Hub>) -> Server {
        let cancel = CancellationToken::new();
        let tokens = ClientTokens {
            stop: CancellationToken::new(),
            kill: CancellationToken::new(),
        };
        let tasks = TaskTracker::new();
        let accept = tokio::spawn(crate::server::serve(
            listener,
            hub,
            cancel.clone(),
            tokens.clone(),
            tasks.clone(),
        ));
        Server {
            cancel,
            tokens,
            tasks,
            accept,
        }
    }

    /// Ends the accept loop (and waits for it).
    async fn stop_accepting(&mut self) {
        self.cancel.cancel();
        let _ = (&mut self.accept).await;
    }

    /// Lets every client's writer deliver its queue and close, within `CLIENT_DRAIN`; then
    /// cuts the ones that are left.
    async fn close(self, hub: &Hub) {
        self.tokens.stop.cancel();
        hub.close_all();
        self.tasks.close();
        if tokio::time::timeout(CLIENT_DRAIN, self.tasks.wait())
            .await
            .is_err()
        {
            tracing::warn!("some clients did not take their goodbye in time");
            self.tokens.kill.cancel();
            let _ = tokio::time::timeout(Duration::from_millis(100), self.tasks.wait()).await;
        }
    }
}
