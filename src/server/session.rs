//! Clients' sessions: accepting a connection (peer credentials, allow-lists, the client
//! limit), then one task per client with a reader (line limit, rate limit, subscriptions and
//! `poll` answered here, other commands passed to the daemon) and a writer draining the
//! client's queue.

use super::hub::{ClientSlot, ControlRequest, Hub, Item};
use crate::config::Access;
use crate::protocol::{
    self, ClientCommand, ErrorCode, RequestError, ScrollMode, ServerMessage, StreamKind,
};
use std::collections::VecDeque;
use std::io;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};
use tokio::net::unix::{OwnedReadHalf, OwnedWriteHalf, UCred};
use tokio::net::{UnixListener, UnixStream};
use tokio::sync::oneshot;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// Replies a client may have queued beyond its queue before its requests wait.
const REPLY_RESERVE: usize = 64;
/// How long a refused client gets to read why.
const REFUSE_TIMEOUT: Duration = Duration::from_secs(1);

/// Why a client's connection ended before the client or the daemon closed it.
#[derive(Debug, thiserror::Error)]
pub(super) enum SessionError {
    #[error("cannot read the client's requests: {0}")]
    Read(#[source] io::Error),
    #[error("cannot write to the client: {0}")]
    Write(#[source] io::Error),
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
            Ok((stream, _)) => admit(stream, &hub, &tokens, &tasks),
            Err(e) => {
                // EMFILE and friends: back off instead of spinning.
                tracing::warn!(error = %e, "accept failed");
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
        }
    }
}

/// Starts a session for `stream` on `tasks`, or tells the peer why it is refused.
fn admit(stream: UnixStream, hub: &Arc<Hub>, tokens: &ClientTokens, tasks: &TaskTracker) {
    let cred = stream.peer_cred().ok();
    if let Some((code, message)) = refusal(hub, cred.as_ref()) {
        tracing::warn!(
            uid = cred.as_ref().map(|c| c.uid()),
            pid = cred.as_ref().and_then(|c| c.pid()),
            "refused a client: {message}"
        );
        tasks.spawn(refuse(stream, ServerMessage::error(code, message)));
        return;
    }
    if let Some(c) = &cred {
        tracing::info!(uid = c.uid(), gid = c.gid(), pid = ?c.pid(), "client connected");
    }
    let id = hub.connect();
    let (hub, tokens) = (hub.clone(), tokens.clone());
    tasks.spawn(async move {
        let slot = hub.attach(id, &tokens.stop);
        if let Err(e) = client(stream, &hub, &slot, &tokens).await {
            tracing::debug!(error = %e, "client connection ended with an error");
        }
        hub.detach(id);
    });
}

/// Why a peer may not connect (error code, message), if it may not.
fn refusal(hub: &Hub, cred: Option<&UCred>) -> Option<(ErrorCode, String)> {
    let access = hub.access();
    let max_clients = hub.limits().max_clients;
    match cred {
        Some(c) if !allowed(&access, c) => Some((
            ErrorCode::Forbidden,
            format!(
                "uid {} is not allowed to use this socket (server.allow_uids, server.allow_gids)",
                c.uid()
            ),
        )),
        None if restricted(&access) => Some((
            ErrorCode::Forbidden,
            "the peer's credentials are unknown".to_string(),
        )),
        _ if hub.clients() >= max_clients as u64 => Some((
            ErrorCode::TooManyClients,
            format!("the daemon serves at most {max_clients} clients (server.max_clients)"),
        )),
        _ => None,
    }
}

fn restricted(a: &Access) -> bool {
    !a.allow_uids.is_empty() || !a.allow_gids.is_empty()
}

/// Whether the allow-lists let `cred` in: no lists, the daemon's own user, an allowed user,
/// or an allowed group (primary or supplementary).
fn allowed(a: &Access, cred: &UCred) -> bool {
    if !restricted(a) {
        return true;
    }
    // SAFETY: geteuid has no preconditions.
    let own_uid = unsafe { libc::geteuid() };
    if cred.uid() == own_uid || a.allow_uids.contains(&cred.uid()) {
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
    /// A full bucket.
    fn new(rate: u32) -> RateLimit {
        RateLimit {
            tokens: f64::from(rate),
            last: Instant::now(),
        }
    }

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

/// Runs one client's connection: its writer and its reader, until both end.
async fn client(
    stream: UnixStream,
    hub: &Hub,
    slot: &ClientSlot,
    tokens: &ClientTokens,
) -> Result<(), SessionError> {
    let (read, write) = stream.into_split();
    let session = Session {
        hub,
        slot,
        tokens,
        dead: CancellationToken::new(),
    };
    let writer = async {
        let result = session.write(write).await;
        // Ends the reader when the writer fails (the client is gone).
        session.dead.cancel();
        result
    };
    let reader = async {
        let result = session.read(read).await;
        // Whatever ended the reader, the writer delivers what is queued and closes.
        slot.lock().closing = true;
        slot.ready.notify_one();
        result
    };
    let (w, r) = tokio::join!(writer, reader);
    w.and(r)
}

/// One client's connection, as its reader and writer share it.
struct Session<'a> {
    hub: &'a Hub,
    slot: &'a ClientSlot,
    tokens: &'a ClientTokens,
    /// Cancelled when the writer ends (the client is gone, or the daemon cut it).
    dead: CancellationToken,
}

impl Session<'_> {
    /// Writes the client's queue as it fills until it is closing (then shuts the connection
    /// down) or `kill` fires.
    async fn write(&self, mut write: OwnedWriteHalf) -> Result<(), SessionError> {
        let kill = &self.tokens.kill;
        loop {
            let (batch, closing) = self.take_batch();
            if batch.is_empty() {
                if closing {
                    let _ = write.shutdown().await;
                    return Ok(());
                }
                tokio::select! {
                    _ = kill.cancelled() => return Ok(()),
                    _ = self.slot.ready.notified() => continue,
                }
            }
            for item in &batch {
                tokio::select! {
                    _ = kill.cancelled() => return Ok(()),
                    r = write.write_all(item.as_bytes()) => r.map_err(SessionError::Write)?,
                }
            }
        }
    }

    /// Takes the queue for the writer, waking a reader that waits for room.
    fn take_batch(&self) -> (VecDeque<Item>, bool) {
        let batch = self.slot.lock().take_batch();
        self.slot.space.notify_one();
        batch
    }

    /// Answers the client's requests until it closes, sends a line too long, the daemon
    /// stops or the writer ends.
    async fn read(&self, read: OwnedReadHalf) -> Result<(), SessionError> {
        let mut reader = BufReader::new(read);
        let mut line = Vec::with_capacity(256);
        let mut rate = RateLimit::new(self.hub.limits().max_requests_per_second);
        loop {
            if !self.wait_for_room().await {
                return Ok(());
            }
            let limits = self.hub.limits();
            let read = tokio::select! {
                _ = self.tokens.stop.cancelled() => return Ok(()),
                _ = self.dead.cancelled() => return Ok(()),
                r = read_line_limited(&mut reader, &mut line, limits.max_line) => {
                    r.map_err(SessionError::Read)?
                }
            };
            match read {
                LineRead::Eof => return Ok(()),
                LineRead::TooLong => {
                    self.slot.push_own(&line_too_long(limits.max_line));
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
                self.slot
                    .push_own(&rate_limited(limits.max_requests_per_second));
                continue;
            }
            let parsed = protocol::parse_command(&line);
            line.clear();
            let Some(reply) = self.answer(parsed).await else {
                return Ok(());
            };
            self.slot.push_own(&reply);
        }
    }

    /// Waits while this client leaves its replies unread (no more requests are read
    /// meanwhile); false when the session is to end instead.
    async fn wait_for_room(&self) -> bool {
        loop {
            let waiting = self.slot.space.notified();
            if self.slot.lock().queue.len() < self.hub.limits().client_queue + REPLY_RESERVE {
                return true;
            }
            tokio::select! {
                _ = self.tokens.stop.cancelled() => return false,
                _ = self.dead.cancelled() => return false,
                _ = waiting => {}
            }
        }
    }

    /// The reply to one request; `None` when the daemon stops before it answers.
    async fn answer(&self, parsed: Result<ClientCommand, RequestError>) -> Option<ServerMessage> {
        Some(match parsed {
            Ok(ClientCommand::Subscribe { streams, mode }) => self.subscribe(&streams, mode),
            Ok(ClientCommand::Unsubscribe) => {
                self.slot.lock().unsubscribe();
                self.hub.refresh_presence();
                ServerMessage::Ack(protocol::Ack {
                    cmd: "unsubscribe".into(),
                    streams: Some(Vec::new()),
                    mode: None,
                })
            }
            Ok(ClientCommand::Poll) => self.poll(),
            Ok(command) => return self.forward(command).await,
            Err(e) => e.to_message(),
        })
    }

    fn subscribe(&self, streams: &[StreamKind], mode: ScrollMode) -> ServerMessage {
        let subscribed = {
            let mut out = self.slot.lock();
            out.subscribe(streams, mode);
            out.subscriptions()
        };
        self.hub.refresh_presence();
        ServerMessage::Ack(protocol::Ack {
            cmd: "subscribe".into(),
            streams: Some(subscribed),
            mode: Some(mode),
        })
    }

    /// Accumulate mode: the sum since the last `poll` (an empty sum at the last frame if
    /// nothing scrolled).
    fn poll(&self) -> ServerMessage {
        let mut out = self.slot.lock();
        if !out.polling() {
            return ServerMessage::error(
                ErrorCode::InvalidRequest,
                "'poll' needs a subscription to scroll with \"mode\":\"accumulate\"",
            );
        }
        out.take_accumulated().unwrap_or_else(|| {
            let (seq, t) = self.hub.last_frame();
            ServerMessage::Scroll(protocol::Scroll {
                seq,
                t,
                dx: 0.0,
                dy: 0.0,
                first_seq: None,
                merged: Some(0),
            })
        })
    }

    /// Passes a command to the daemon and waits for its answer; `None` if the daemon stops
    /// meanwhile.
    async fn forward(&self, command: ClientCommand) -> Option<ServerMessage> {
        let (tx, rx) = oneshot::channel();
        let sent = self
            .hub
            .control()
            .send(ControlRequest { command, reply: tx })
            .await;
        Some(match sent {
            Ok(()) => tokio::select! {
                _ = self.tokens.stop.cancelled() => return None,
                r = rx => r.unwrap_or_else(|_| {
                    ServerMessage::error(ErrorCode::Internal, "the daemon did not answer")
                }),
            },
            Err(_) => {
                ServerMessage::error(ErrorCode::Internal, "the daemon is not taking commands")
            }
        })
    }
}

fn line_too_long(max_line: usize) -> ServerMessage {
    ServerMessage::error(
        ErrorCode::LineTooLong,
        format!(
            "request lines are limited to {max_line} bytes (server.max_line); closing the connection"
        ),
    )
}

fn rate_limited(max_requests_per_second: u32) -> ServerMessage {
    ServerMessage::error(
        ErrorCode::RateLimited,
        format!(
            "more than {max_requests_per_second} requests per second (server.max_requests_per_second); request ignored"
        ),
    )
}
