//! The Unix-socket server: one tokio task per client, JSON lines both ways.
//!
//! Each message from the pipeline is serialised once and routed into every subscribed client's
//! own bounded queue; a writer per client drains it. Nothing here ever waits for a client:
//! when a client falls behind, its scroll deltas are merged into one exact sum (seq range
//! kept), its motion lines are dropped and counted, and it gets a `lagged` notice before the
//! merged `scroll`. Commands that concern the daemon (status, pause, settings...) are passed to
//! it over a channel; subscriptions and `poll` are answered here.

use crate::config::{Access, Limits};
use crate::protocol::{self, ClientCommand, ScrollMode, ServerMessage, StreamKind};
use std::collections::{HashMap, VecDeque};
use std::io;
use std::os::unix::fs::{FileTypeExt, MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};
use tokio::net::{UnixListener, UnixStream};
use tokio::sync::{Notify, mpsc, oneshot};
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// Status lines a lagging client may still queue beyond its queue (state changes are rare
/// and worth more than motion).
const STATUS_RESERVE: usize = 64;
/// Replies a client may have queued beyond its queue before its requests wait.
const REPLY_RESERVE: usize = 64;
/// How long a refused client gets to read why.
const REFUSE_TIMEOUT: Duration = Duration::from_secs(1);

/// Errors of the socket server.
#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    #[error(
        "{path} is already served by a running camscroll (or another program); stop it or choose another --socket"
    )]
    InUse { path: PathBuf },
    #[error("{path} exists and is not a socket; refusing to replace it")]
    NotASocket { path: PathBuf },
    #[error("cannot bind the socket {path}: {source}")]
    Bind {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    #[error("server.socket_group: {reason}")]
    Group { reason: String },
    #[error("the socket passed by systemd (LISTEN_FDS) is unusable: {source}")]
    Activation {
        #[source]
        source: io::Error,
    },
    #[error("cannot connect to {path}: {source}")]
    Connect {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    #[error("socket {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    #[error("{path}: the daemon closed the connection before it answered")]
    NoReply { path: PathBuf },
    #[error(
        "{path}: no answer within {after:?} (is the daemon starting, or stuck? a socket systemd holds answers only once the service runs)"
    )]
    Timeout { path: PathBuf, after: Duration },
}

impl ServerError {
    /// Whether the user must fix the configuration (exit code 2).
    pub fn is_usage(&self) -> bool {
        matches!(self, ServerError::Group { .. })
    }
}

/// A listening socket file that is unlinked when dropped (if it is still ours), or a listener
/// passed by systemd (whose file systemd owns).
pub struct BoundSocket {
    listener: Option<UnixListener>,
    path: PathBuf,
    /// (dev, ino) of the file we created; `None` for a passed listener.
    identity: Option<(u64, u64)>,
}

impl BoundSocket {
    /// Binds `path` with mode 0660 (and `group`, if given). A stale socket file (nobody
    /// accepting) is replaced; a live one is never taken over; anything that is not a socket
    /// is never removed.
    pub fn bind(path: &Path, group: Option<&str>) -> Result<BoundSocket, ServerError> {
        let gid = group.map(resolve_group).transpose()?;
        if let Ok(meta) = std::fs::symlink_metadata(path) {
            if !meta.file_type().is_socket() {
                return Err(ServerError::NotASocket {
                    path: path.to_path_buf(),
                });
            }
            match std::os::unix::net::UnixStream::connect(path) {
                Ok(_) => {
                    return Err(ServerError::InUse {
                        path: path.to_path_buf(),
                    });
                }
                Err(e) if e.kind() == io::ErrorKind::ConnectionRefused => {
                    tracing::info!(socket = %path.display(), "removing a stale socket file");
                    std::fs::remove_file(path).map_err(|source| ServerError::Bind {
                        path: path.to_path_buf(),
                        source,
                    })?;
                }
                Err(source) => {
                    return Err(ServerError::Bind {
                        path: path.to_path_buf(),
                        source,
                    });
                }
            }
        }
        let bind_err = |source| ServerError::Bind {
            path: path.to_path_buf(),
            source,
        };
        let listener = UnixListener::bind(path).map_err(bind_err)?;
        let meta = std::fs::symlink_metadata(path).map_err(bind_err)?;
        let bound = BoundSocket {
            listener: Some(listener),
            path: path.to_path_buf(),
            identity: Some((meta.dev(), meta.ino())),
        };
        // From here on, an error drops `bound`, which removes the file again.
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o660)).map_err(bind_err)?;
        if let Some(gid) = gid {
            std::os::unix::fs::lchown(path, None, Some(gid)).map_err(bind_err)?;
        }
        Ok(bound)
    }

    /// Takes over a listening socket passed by systemd as file descriptor `fd` (socket
    /// activation). The file is systemd's: it is not removed on exit.
    pub fn from_fd(fd: i32) -> Result<BoundSocket, ServerError> {
        use std::os::fd::FromRawFd;
        let err = |source| ServerError::Activation { source };
        // SAFETY: systemd passes `fd` to this process for it to own (sd_listen_fds(3)); it is
        // taken exactly once, by the caller that read LISTEN_FDS.
        let std_listener = unsafe { std::os::unix::net::UnixListener::from_raw_fd(fd) };
        std_listener.set_nonblocking(true).map_err(err)?;
        let path = std_listener
            .local_addr()
            .ok()
            .and_then(|a| a.as_pathname().map(Path::to_path_buf))
            .unwrap_or_else(|| PathBuf::from(format!("(fd {fd})")));
        let listener = UnixListener::from_std(std_listener).map_err(err)?;
        Ok(BoundSocket {
            listener: Some(listener),
            path,
            identity: None,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Whether systemd passed this listener.
    pub fn is_activated(&self) -> bool {
        self.identity.is_none()
    }

    /// Takes the listener out (to serve it); the file stays owned by this value.
    pub fn take_listener(&mut self) -> Option<UnixListener> {
        self.listener.take()
    }
}

impl Drop for BoundSocket {
    fn drop(&mut self) {
        self.listener = None;
        let Some(identity) = self.identity else {
            return;
        };
        match std::fs::symlink_metadata(&self.path) {
            Ok(meta) if (meta.dev(), meta.ino()) == identity => {
                if let Err(e) = std::fs::remove_file(&self.path) {
                    tracing::warn!(socket = %self.path.display(), error = %e, "cannot remove the socket file");
                }
            }
            _ => {}
        }
    }
}

/// A group name or number to a gid.
fn resolve_group(group: &str) -> Result<u32, ServerError> {
    if let Ok(gid) = group.parse::<u32>() {
        return Ok(gid);
    }
    let name = std::ffi::CString::new(group).map_err(|_| ServerError::Group {
        reason: format!("'{group}' contains a NUL byte"),
    })?;
    let mut buf = vec![0u8; 16384];
    // SAFETY: an all-zero `group` is a valid value to be filled in by getgrnam_r.
    let mut grp: libc::group = unsafe { std::mem::zeroed() };
    let mut result: *mut libc::group = std::ptr::null_mut();
    // SAFETY: every pointer is valid for the call; buf outlives its use by grp.
    let rc = unsafe {
        libc::getgrnam_r(
            name.as_ptr(),
            &mut grp,
            buf.as_mut_ptr().cast(),
            buf.len(),
            &mut result,
        )
    };
    if rc != 0 || result.is_null() {
        return Err(ServerError::Group {
            reason: format!("no group named '{group}' on this system"),
        });
    }
    Ok(grp.gr_gid)
}

/// A request the daemon answers (everything but subscriptions and `poll`).
pub struct ControlRequest {
    pub command: ClientCommand,
    pub reply: oneshot::Sender<ServerMessage>,
}

/// A running sum of scroll deltas.
#[derive(Debug, Clone, Copy)]
struct ScrollSum {
    first_seq: u64,
    seq: u64,
    t: f64,
    dx: f64,
    dy: f64,
    count: u64,
}

impl ScrollSum {
    fn add(sum: &mut Option<ScrollSum>, s: &protocol::Scroll) {
        let n = s.merged.unwrap_or(1);
        match sum {
            Some(acc) => {
                acc.seq = s.seq;
                acc.t = s.t;
                acc.dx += s.dx;
                acc.dy += s.dy;
                acc.count += n;
            }
            None => {
                *sum = Some(ScrollSum {
                    first_seq: s.first_seq.unwrap_or(s.seq),
                    seq: s.seq,
                    t: s.t,
                    dx: s.dx,
                    dy: s.dy,
                    count: n,
                })
            }
        }
    }

    fn message(&self) -> ServerMessage {
        ServerMessage::Scroll(protocol::Scroll {
            seq: self.seq,
            t: self.t,
            dx: self.dx,
            dy: self.dy,
            first_seq: Some(self.first_seq),
            merged: Some(self.count),
        })
    }
}

/// A line waiting for a client's writer.
enum Item {
    Shared(Arc<str>),
    Own(String),
}

/// One client's subscription and pending output.
#[derive(Default)]
struct Outbox {
    streams: [bool; 3],
    mode: ScrollMode,
    queue: VecDeque<Item>,
    /// Deltas merged while the queue was full; delivered (after a `lagged`) when it drains.
    merged: Option<ScrollSum>,
    motion_dropped: u64,
    status_dropped: u64,
    /// Accumulate mode: deltas summed until `poll`.
    accumulated: Option<ScrollSum>,
    /// Write what is queued, then close.
    closing: bool,
}

fn stream_index(s: StreamKind) -> usize {
    match s {
        StreamKind::Scroll => 0,
        StreamKind::Motion => 1,
        StreamKind::Status => 2,
    }
}

impl Outbox {
    fn subscribed(&self, s: StreamKind) -> bool {
        self.streams[stream_index(s)]
    }

    fn lagging(&self) -> bool {
        self.merged.is_some() || self.motion_dropped > 0 || self.status_dropped > 0
    }

    /// The `lagged` notice and the merged scroll, if any, taking the counters.
    fn take_lag(&mut self) -> Vec<Item> {
        if !self.lagging() {
            return Vec::new();
        }
        let merged = self.merged.take();
        let notice = ServerMessage::Lagged(protocol::Lagged {
            motion_dropped: std::mem::take(&mut self.motion_dropped),
            status_dropped: std::mem::take(&mut self.status_dropped),
            scroll_merged: merged.map_or(0, |m| m.count),
        });
        std::iter::once(notice)
            .chain(merged.map(|m| m.message()))
            .map(|m| Item::Own(m.to_line()))
            .collect()
    }

    /// Queues the `lagged` notice and the merged scroll now.
    fn flush_lag(&mut self) {
        let items = self.take_lag();
        self.queue.extend(items);
    }
}

struct ClientSlot {
    out: Mutex<Outbox>,
    /// Wakes the writer.
    ready: Notify,
    /// Wakes the reader when the writer has taken the queue.
    space: Notify,
}

impl ClientSlot {
    fn lock(&self) -> std::sync::MutexGuard<'_, Outbox> {
        self.out.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn push_own(&self, msg: &ServerMessage) {
        self.lock().queue.push_back(Item::Own(msg.to_line()));
        self.ready.notify_one();
    }
}

/// What client tasks share: the clients' queues, the hello line, limits and counters.
pub struct Hub {
    clients: Mutex<HashMap<u64, Arc<ClientSlot>>>,
    next_id: AtomicU64,
    connected: AtomicU64,
    hello: String,
    limits: Mutex<Limits>,
    access: Mutex<Access>,
    own_uid: u32,
    control: mpsc::Sender<ControlRequest>,
    /// The last frame seen (seq, t), for an empty `poll`.
    last_frame: Mutex<(u64, f64)>,
    /// Connections refused (limit or access).
    refused: AtomicU64,
}

impl Hub {
    /// `control` receives the commands the daemon answers.
    pub fn new(
        hello: &ServerMessage,
        limits: Limits,
        access: Access,
        control: mpsc::Sender<ControlRequest>,
    ) -> Arc<Hub> {
        Arc::new(Hub {
            clients: Mutex::new(HashMap::new()),
            next_id: AtomicU64::new(1),
            connected: AtomicU64::new(0),
            hello: hello.to_line(),
            limits: Mutex::new(limits),
            access: Mutex::new(access),
            // SAFETY: geteuid has no preconditions.
            own_uid: unsafe { libc::geteuid() },
            control,
            last_frame: Mutex::new((0, 0.0)),
            refused: AtomicU64::new(0),
        })
    }

    fn limits(&self) -> Limits {
        *self.limits.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Applies new limits; connected clients get them from their next message on.
    pub fn set_limits(&self, limits: Limits) {
        *self.limits.lock().unwrap_or_else(|e| e.into_inner()) = limits;
    }

    /// Applies a new allow-list; it is checked on each new connection.
    pub fn set_access(&self, access: Access) {
        *self.access.lock().unwrap_or_else(|e| e.into_inner()) = access;
    }

    fn restricted(&self) -> bool {
        let a = self.access.lock().unwrap_or_else(|e| e.into_inner());
        !a.allow_uids.is_empty() || !a.allow_gids.is_empty()
    }

    fn slots(&self) -> Vec<Arc<ClientSlot>> {
        self.clients
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .values()
            .cloned()
            .collect()
    }

    /// Routes a pipeline message to every subscribed client. Never waits for a client.
    pub fn publish(&self, msg: &ServerMessage) {
        let Some(stream) = msg.stream() else {
            return;
        };
        self.publish_as(stream, msg);
    }

    /// Routes `msg` to the clients subscribed to `stream`, whatever its own kind.
    pub fn publish_as(&self, stream: StreamKind, msg: &ServerMessage) {
        match msg {
            ServerMessage::Motion(m) => {
                *self.last_frame.lock().unwrap_or_else(|e| e.into_inner()) = (m.seq, m.t)
            }
            ServerMessage::Scroll(s) => {
                *self.last_frame.lock().unwrap_or_else(|e| e.into_inner()) = (s.seq, s.t)
            }
            _ => {}
        }
        let cap = self.limits().client_queue;
        let mut line: Option<Arc<str>> = None;
        for slot in self.slots() {
            let mut out = slot.lock();
            if !out.subscribed(stream) || out.closing {
                continue;
            }
            let full = out.queue.len() >= cap;
            match (stream, msg) {
                (StreamKind::Scroll, ServerMessage::Scroll(s)) => {
                    if out.mode == ScrollMode::Accumulate {
                        ScrollSum::add(&mut out.accumulated, s);
                        continue;
                    }
                    if full || out.merged.is_some() {
                        ScrollSum::add(&mut out.merged, s);
                        drop(out);
                        slot.ready.notify_one();
                        continue;
                    }
                }
                (StreamKind::Status, _) if out.queue.len() >= cap + STATUS_RESERVE => {
                    out.status_dropped += 1;
                    continue;
                }
                (StreamKind::Status, _) => {
                    // Scroll merged so far happened before this status: it goes first, so
                    // that a client sees every scroll before, say, `ended`.
                    out.flush_lag();
                }
                _ if full => {
                    out.motion_dropped += 1;
                    continue;
                }
                _ => {}
            }
            let line = line.get_or_insert_with(|| msg.to_line().into()).clone();
            out.queue.push_back(Item::Shared(line));
            drop(out);
            slot.ready.notify_one();
        }
    }

    /// Queues `msg` for every connected client, subscribed or not (the goodbye).
    pub fn tell_everyone(&self, msg: &ServerMessage) {
        for slot in self.slots() {
            slot.push_own(msg);
        }
    }

    /// Asks every client's writer to deliver what is queued and close.
    pub fn close_all(&self) {
        for slot in self.slots() {
            slot.lock().closing = true;
            slot.ready.notify_one();
        }
    }

    /// Clients connected now.
    pub fn clients(&self) -> u64 {
        self.connected.load(Ordering::Relaxed)
    }

    /// Connections refused since start (too many clients, or not allowed).
    pub fn refused(&self) -> u64 {
        self.refused.load(Ordering::Relaxed)
    }

    /// Lines queued for all clients now (for memory accounting).
    pub fn queued(&self) -> usize {
        self.slots().iter().map(|s| s.lock().queue.len()).sum()
    }

    fn allowed(&self, cred: &tokio::net::unix::UCred) -> bool {
        let a = self
            .access
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone();
        if a.allow_uids.is_empty() && a.allow_gids.is_empty() {
            return true;
        }
        if cred.uid() == self.own_uid || a.allow_uids.contains(&cred.uid()) {
            return true;
        }
        if a.allow_gids.contains(&cred.gid()) {
            return true;
        }
        cred.pid().is_some_and(|pid| {
            supplementary_groups(pid)
                .iter()
                .any(|g| a.allow_gids.contains(g))
        })
    }
}

/// The supplementary groups of process `pid` (from /proc; empty if it is gone).
fn supplementary_groups(pid: i32) -> Vec<u32> {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|s| {
            s.lines().find_map(|l| l.strip_prefix("Groups:")).map(|g| {
                g.split_whitespace()
                    .filter_map(|n| n.parse().ok())
                    .collect()
            })
        })
        .unwrap_or_default()
}

/// Shutdown signals for client tasks.
#[derive(Clone)]
pub struct ClientTokens {
    /// Stop reading requests (the daemon is stopping).
    pub stop: CancellationToken,
    /// Abandon writes too (a client did not take its goodbye in time).
    pub kill: CancellationToken,
}

/// Accepts clients until `cancel` fires; each client runs on `tasks`.
pub async fn serve(
    listener: UnixListener,
    hub: Arc<Hub>,
    cancel: CancellationToken,
    tokens: ClientTokens,
    tasks: TaskTracker,
) {
    loop {
        let accepted = tokio::select! {
            _ = cancel.cancelled() => break,
            a = listener.accept() => a,
        };
        match accepted {
            Ok((stream, _)) => {
                let cred = stream.peer_cred().ok();
                let refusal = match &cred {
                    Some(c) if !hub.allowed(c) => Some((
                        "forbidden",
                        format!(
                            "uid {} is not allowed to use this socket (server.allow_uids, server.allow_gids)",
                            c.uid()
                        ),
                    )),
                    None if hub.restricted() => Some((
                        "forbidden",
                        "the peer's credentials are unknown".to_string(),
                    )),
                    _ if hub.clients() >= hub.limits().max_clients as u64 => Some((
                        "too_many_clients",
                        format!(
                            "the daemon serves at most {} clients (server.max_clients)",
                            hub.limits().max_clients
                        ),
                    )),
                    _ => None,
                };
                if let Some((code, message)) = refusal {
                    hub.refused.fetch_add(1, Ordering::Relaxed);
                    tracing::warn!(
                        uid = cred.as_ref().map(|c| c.uid()),
                        pid = cred.as_ref().and_then(|c| c.pid()),
                        "refused a client: {message}"
                    );
                    tasks.spawn(refuse(stream, ServerMessage::error(code, message)));
                    continue;
                }
                if let Some(c) = &cred {
                    tracing::info!(uid = c.uid(), gid = c.gid(), pid = ?c.pid(), "client connected");
                }
                hub.connected.fetch_add(1, Ordering::Relaxed);
                let hub = hub.clone();
                let tokens = tokens.clone();
                tasks.spawn(async move {
                    let id = hub.next_id.fetch_add(1, Ordering::Relaxed);
                    let slot = Arc::new(ClientSlot {
                        out: Mutex::new(Outbox::default()),
                        ready: Notify::new(),
                        space: Notify::new(),
                    });
                    slot.lock()
                        .queue
                        .push_back(Item::Shared(hub.hello.as_str().into()));
                    hub.clients
                        .lock()
                        .unwrap_or_else(|e| e.into_inner())
                        .insert(id, slot.clone());
                    if tokens.stop.is_cancelled() {
                        slot.lock().closing = true;
                    }
                    if let Err(e) = client(stream, &hub, &slot, &tokens).await {
                        tracing::debug!(error = %e, "client connection ended with an error");
                    }
                    hub.clients
                        .lock()
                        .unwrap_or_else(|e| e.into_inner())
                        .remove(&id);
                    hub.connected.fetch_sub(1, Ordering::Relaxed);
                });
            }
            Err(e) => {
                // EMFILE and friends: back off instead of spinning.
                tracing::warn!(error = %e, "accept failed");
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
        }
    }
}

async fn refuse(mut stream: UnixStream, msg: ServerMessage) {
    let _ = tokio::time::timeout(REFUSE_TIMEOUT, async {
        let _ = stream.write_all(msg.to_line().as_bytes()).await;
        let _ = stream.shutdown().await;
    })
    .await;
}

/// Outcome of reading one request line.
enum LineRead {
    Line,
    Eof,
    TooLong,
}

/// Reads one `\n`-terminated line into `buf` (newline removed), refusing lines over `max`.
/// A last line without a newline still counts as a line.
///
/// Cancel-safe: bytes are moved into `buf` only after the await, so a call dropped by
/// `select!` loses nothing; the caller clears `buf` once it has handled a line.
async fn read_line_limited<R: tokio::io::AsyncBufRead + Unpin>(
    r: &mut R,
    buf: &mut Vec<u8>,
    max: usize,
) -> io::Result<LineRead> {
    loop {
        let available = r.fill_buf().await?;
        if available.is_empty() {
            return Ok(if buf.is_empty() {
                LineRead::Eof
            } else {
                LineRead::Line
            });
        }
        if let Some(pos) = available.iter().position(|&b| b == b'\n') {
            if buf.len() + pos > max {
                return Ok(LineRead::TooLong);
            }
            buf.extend_from_slice(&available[..pos]);
            r.consume(pos + 1);
            if buf.last() == Some(&b'\r') {
                buf.pop();
            }
            return Ok(LineRead::Line);
        }
        let n = available.len();
        if buf.len() + n > max {
            return Ok(LineRead::TooLong);
        }
        buf.extend_from_slice(available);
        r.consume(n);
    }
}

/// A token bucket: `rate` requests per second, bursts of `rate`.
struct RateLimit {
    tokens: f64,
    last: Instant,
}

impl RateLimit {
    fn allow(&mut self, rate: u32) -> bool {
        let now = Instant::now();
        let rate = f64::from(rate);
        self.tokens = (self.tokens + now.duration_since(self.last).as_secs_f64() * rate).min(rate);
        self.last = now;
        if self.tokens >= 1.0 {
            self.tokens -= 1.0;
            true
        } else {
            false
        }
    }
}

async fn client(
    stream: UnixStream,
    hub: &Hub,
    slot: &ClientSlot,
    tokens: &ClientTokens,
) -> io::Result<()> {
    let (read, write) = stream.into_split();
    // Ends the reader when the writer fails (the client is gone).
    let dead = CancellationToken::new();
    let writer = async {
        let result = writer(write, slot, &tokens.kill).await;
        dead.cancel();
        result
    };
    let reader = async {
        let result = reader(read, hub, slot, tokens, &dead).await;
        // Whatever ended the reader, the writer delivers what is queued and closes.
        slot.lock().closing = true;
        slot.ready.notify_one();
        result
    };
    let (w, r) = tokio::join!(writer, reader);
    w.and(r)
}

async fn writer(
    mut write: tokio::net::unix::OwnedWriteHalf,
    slot: &ClientSlot,
    kill: &CancellationToken,
) -> io::Result<()> {
    loop {
        let (batch, closing) = {
            let mut out = slot.lock();
            // The lag since the queue filled is newer than everything queued: it goes last.
            out.flush_lag();
            (std::mem::take(&mut out.queue), out.closing)
        };
        slot.space.notify_one();
        if batch.is_empty() {
            if closing {
                let _ = write.shutdown().await;
                return Ok(());
            }
            tokio::select! {
                _ = kill.cancelled() => return Ok(()),
                _ = slot.ready.notified() => continue,
            }
        }
        for item in &batch {
            let bytes = match item {
                Item::Shared(l) => l.as_bytes(),
                Item::Own(l) => l.as_bytes(),
            };
            tokio::select! {
                _ = kill.cancelled() => return Ok(()),
                r = write.write_all(bytes) => r?,
            }
        }
    }
}

async fn reader(
    read: tokio::net::unix::OwnedReadHalf,
    hub: &Hub,
    slot: &ClientSlot,
    tokens: &ClientTokens,
    dead: &CancellationToken,
) -> io::Result<()> {
    let mut reader = BufReader::new(read);
    let mut line = Vec::with_capacity(256);
    let mut rate = RateLimit {
        tokens: f64::from(hub.limits().max_requests_per_second),
        last: Instant::now(),
    };
    loop {
        // Do not read more requests while this client leaves its replies unread.
        loop {
            let waiting = slot.space.notified();
            if slot.lock().queue.len() < hub.limits().client_queue + REPLY_RESERVE {
                break;
            }
            tokio::select! {
                _ = tokens.stop.cancelled() => return Ok(()),
                _ = dead.cancelled() => return Ok(()),
                _ = waiting => {}
            }
        }
        let limits = hub.limits();
        let read = tokio::select! {
            _ = tokens.stop.cancelled() => return Ok(()),
            _ = dead.cancelled() => return Ok(()),
            r = read_line_limited(&mut reader, &mut line, limits.max_line) => r?,
        };
        match read {
            LineRead::Eof => return Ok(()),
            LineRead::TooLong => {
                slot.push_own(&ServerMessage::error(
                    "line_too_long",
                    format!(
                        "request lines are limited to {} bytes (server.max_line); closing the connection",
                        limits.max_line
                    ),
                ));
                return Ok(());
            }
            LineRead::Line => {}
        }
        if line.iter().all(u8::is_ascii_whitespace) {
            line.clear();
            continue;
        }
        if !rate.allow(limits.max_requests_per_second) {
            line.clear();
            slot.push_own(&ServerMessage::error(
                "rate_limited",
                format!(
                    "more than {} requests per second (server.max_requests_per_second); request ignored",
                    limits.max_requests_per_second
                ),
            ));
            continue;
        }
        let parsed = protocol::parse_command(&line);
        line.clear();
        let reply = match parsed {
            Ok(ClientCommand::Subscribe { streams, mode }) => {
                let mut out = slot.lock();
                out.streams = [false; 3];
                for s in &streams {
                    out.streams[stream_index(*s)] = true;
                }
                if mode != ScrollMode::Accumulate
                    && let Some(acc) = out.accumulated.take()
                {
                    // Leaving accumulate mode: what was summed is delivered, not lost.
                    out.queue.push_back(Item::Own(acc.message().to_line()));
                }
                out.mode = mode;
                ServerMessage::Ack(protocol::Ack {
                    cmd: "subscribe".into(),
                    streams: Some(ordered(&out.streams)),
                    mode: Some(mode),
                })
            }
            Ok(ClientCommand::Unsubscribe) => {
                slot.lock().streams = [false; 3];
                ServerMessage::Ack(protocol::Ack {
                    cmd: "unsubscribe".into(),
                    streams: Some(Vec::new()),
                    mode: None,
                })
            }
            Ok(ClientCommand::Poll) => {
                let mut out = slot.lock();
                if out.mode != ScrollMode::Accumulate || !out.subscribed(StreamKind::Scroll) {
                    ServerMessage::error(
                        "invalid_request",
                        "'poll' needs a subscription to scroll with \"mode\":\"accumulate\"",
                    )
                } else {
                    match out.accumulated.take() {
                        Some(acc) => acc.message(),
                        None => {
                            let (seq, t) =
                                *hub.last_frame.lock().unwrap_or_else(|e| e.into_inner());
                            ServerMessage::Scroll(protocol::Scroll {
                                seq,
                                t,
                                dx: 0.0,
                                dy: 0.0,
                                first_seq: None,
                                merged: Some(0),
                            })
                        }
                    }
                }
            }
            Ok(command) => {
                let (tx, rx) = oneshot::channel();
                let sent = hub
                    .control
                    .send(ControlRequest { command, reply: tx })
                    .await;
                match sent {
                    Ok(()) => tokio::select! {
                        _ = tokens.stop.cancelled() => return Ok(()),
                        r = rx => r.unwrap_or_else(|_| ServerMessage::error("internal", "the daemon did not answer")),
                    },
                    Err(_) => ServerMessage::error("internal", "the daemon is not taking commands"),
                }
            }
            Err(e) => e.to_message(),
        };
        slot.push_own(&reply);
    }
}

fn ordered(streams: &[bool; 3]) -> Vec<StreamKind> {
    StreamKind::ALL
        .into_iter()
        .filter(|s| streams[stream_index(*s)])
        .collect()
}

/// Connects to a daemon, subscribes to `streams` and writes every line to `out` (as received
/// with `json`, else as words: [`crate::pretty`]) until the daemon closes the connection or
/// `cancel` fires. Used by `camscroll watch`.
pub async fn watch<W: tokio::io::AsyncWrite + Unpin>(
    path: &Path,
    streams: &[StreamKind],
    json: bool,
    mut out: W,
    cancel: CancellationToken,
) -> Result<(), ServerError> {
    let io_err = |source| ServerError::Io {
        path: path.to_path_buf(),
        source,
    };
    let stream = UnixStream::connect(path)
        .await
        .map_err(|source| ServerError::Connect {
            path: path.to_path_buf(),
            source,
        })?;
    let (read, mut write) = stream.into_split();
    let request = serde_json::json!({"cmd": "subscribe", "streams": streams.iter().map(|s| s.name()).collect::<Vec<_>>()});
    write
        .write_all(format!("{request}\n").as_bytes())
        .await
        .map_err(io_err)?;
    let mut lines = BufReader::new(read).lines();
    let mut pretty = crate::pretty::Pretty::default();
    loop {
        let line = tokio::select! {
            _ = cancel.cancelled() => return Ok(()),
            l = lines.next_line() => l.map_err(io_err)?,
        };
        match line {
            Some(l) => {
                let l = if json { l } else { pretty.line(&l) };
                out.write_all(l.as_bytes()).await.map_err(io_err)?;
                out.write_all(b"\n").await.map_err(io_err)?;
                out.flush().await.map_err(io_err)?;
            }
            None => return Ok(()),
        }
    }
}

/// How long `camscroll ctl` waits for an answer.
const REQUEST_TIMEOUT: Duration = Duration::from_secs(10);

/// Sends one command to a daemon and returns its reply (the first line after `hello` that is
/// not a broadcast), within 10 s. Used by `camscroll ctl`.
pub async fn request(path: &Path, command: &ClientCommand) -> Result<ServerMessage, ServerError> {
    tokio::time::timeout(REQUEST_TIMEOUT, request_inner(path, command))
        .await
        .unwrap_or_else(|_| {
            Err(ServerError::Timeout {
                path: path.to_path_buf(),
                after: REQUEST_TIMEOUT,
            })
        })
}

async fn request_inner(path: &Path, command: &ClientCommand) -> Result<ServerMessage, ServerError> {
    let io_err = |source| ServerError::Io {
        path: path.to_path_buf(),
        source,
    };
    let stream = UnixStream::connect(path)
        .await
        .map_err(|source| ServerError::Connect {
            path: path.to_path_buf(),
            source,
        })?;
    let (read, mut write) = stream.into_split();
    let line = serde_json::to_string(command).expect("commands serialize");
    // A daemon that refuses the connection writes why and closes: read that line even
    // when the request could not be written.
    let sent = write.write_all(format!("{line}\n").as_bytes()).await;
    let mut lines = BufReader::new(read).lines();
    while let Some(l) = lines.next_line().await.map_err(io_err)? {
        match serde_json::from_str::<ServerMessage>(&l) {
            Ok(ServerMessage::Hello(_)) => continue,
            Ok(msg) if sent.is_err() && !matches!(msg, ServerMessage::Error(_)) => continue,
            Ok(msg) => return Ok(msg),
            Err(e) => {
                return Err(io_err(io::Error::new(
                    io::ErrorKind::InvalidData,
                    format!("the daemon sent a line that is not protocol v1: {e}"),
                )));
            }
        }
    }
    sent.map_err(io_err)?;
    Err(ServerError::NoReply {
        path: path.to_path_buf(),
    })
}
