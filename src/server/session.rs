//! Clients' sessions: one task per admitted client with a reader (line limit, rate limit, the
//! idle timeout, the control role, subscriptions and `poll` answered here, other commands
//! passed to the daemon) and a writer draining the client's queue.

use super::access::{self, Peer, Role};
use super::fanout::ClientSlot;
use super::hub::{ControlRequest, Hub};
use super::socket::{self, Reader, Socket};
use crate::protocol::{
    self, ClientCommand, ErrorCode, RequestError, ScrollMode, ServerMessage, StreamKind,
};
use std::io;
use std::net::Shutdown;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::io::{AsyncBufReadExt, BufReader};
use tokio::net::UnixStream;
use tokio::sync::oneshot;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// Requests a second one client may send (bursts of as many); more get `rate_limited`.
pub(super) const MAX_REQUESTS_PER_SECOND: u32 = 100;

/// Replies a client may have queued (not yet taken by its writer) before its requests wait.
const REPLY_RESERVE: usize = 64;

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

/// Runs a session for an admitted `stream` of `peer` (admitted as `role` under the rules of
/// generation `rules`) on `tasks`: counted in at once (for the next admission), counted out
/// when it ends.
pub(super) fn start(
    stream: UnixStream,
    (peer, role, rules): (Peer, Role, u64),
    hub: &Arc<Hub>,
    tokens: &ClientTokens,
    tasks: &TaskTracker,
) {
    let id = hub.connect(peer.uid);
    // Attached before the accept loop goes on: once it has stopped, every client it admitted
    // hears the goodbye.
    let slot = hub.attach(id, (&peer, role, rules), &tokens.stop);
    let (hub, tokens) = (hub.clone(), tokens.clone());
    tasks.spawn(async move {
        if let Err(e) = client(stream, &peer, &hub, &slot, &tokens).await {
            tracing::debug!(error = %e, "client connection ended with an error");
        }
        hub.detach(id, peer.uid);
    });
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
    peer: &Peer,
    hub: &Hub,
    slot: &ClientSlot,
    tokens: &ClientTokens,
) -> Result<(), SessionError> {
    let (write, read) = socket::split(stream).map_err(SessionError::Read)?;
    let session = Session {
        peer,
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
        slot.lock().out.closing = true;
        slot.ready.notify_one();
        hub.refresh_presence(slot);
        result
    };
    let (w, r) = tokio::join!(writer, reader);
    w.and(r)
}

/// One client's connection, as its reader and writer share it.
struct Session<'a> {
    peer: &'a Peer,
    hub: &'a Hub,
    slot: &'a ClientSlot,
    tokens: &'a ClientTokens,
    /// Cancelled when the writer ends (the client is gone, or the daemon cut it).
    dead: CancellationToken,
}

impl Session<'_> {
    /// Writes what the publisher left (the socket had no room) and what else is queued, one
    /// write for all of it, until the client is closing (then shuts the connection down) or
    /// `kill` fires.
    async fn write(&self, socket: Socket) -> Result<(), SessionError> {
        self.slot.lock().write.attach(socket.clone());
        let result = self.write_queued(&socket).await;
        // Nobody writes any more (publishers write under the lock): the client sees the end.
        self.slot.lock().write.detach();
        let _ = socket.shutdown(Shutdown::Write);
        result
    }

    async fn write_queued(&self, socket: &Socket) -> Result<(), SessionError> {
        let kill = self.tokens.kill.cancelled();
        tokio::pin!(kill);
        let mut buf = Vec::new();
        loop {
            if let Some(closing) = self.take_batch(&mut buf) {
                if !buf.is_empty() {
                    let written = tokio::select! {
                        _ = &mut kill => return Ok(()),
                        r = socket::write_all(socket, &buf) => r.map_err(SessionError::Write),
                    };
                    self.slot.lock().write.put_back();
                    written?;
                    continue;
                }
                if closing {
                    return Ok(());
                }
                self.slot.lock().write.put_back();
            }
            tokio::select! {
                _ = &mut kill => return Ok(()),
                _ = self.slot.ready.notified() => {}
            }
        }
    }

    /// Takes the socket, what is left over and the queue for the writer into `buf`, waking a
    /// reader that waits for room; whether the client is closing. `None` while the publisher
    /// writes (it wakes the writer if it leaves something).
    fn take_batch(&self, buf: &mut Vec<u8>) -> Option<bool> {
        buf.clear();
        let mut c = self.slot.lock();
        let left = c.write.take()?;
        let (batch, closing) = c.out.take_batch();
        drop(c);
        self.slot.space.notify_one();
        buf.extend_from_slice(&left);
        for item in &batch {
            buf.extend_from_slice(item.as_bytes());
        }
        Some(closing)
    }

    /// Answers the client's requests until it closes, sends a line too long, stays idle
    /// without a subscription, the daemon stops or the writer ends.
    async fn read(&self, read: Reader) -> Result<(), SessionError> {
        let mut reader = BufReader::new(read);
        let mut line = Vec::with_capacity(256);
        let mut rate = RateLimit::new(MAX_REQUESTS_PER_SECOND);
        let mut last_request = Instant::now();
        loop {
            let limits = self.hub.limits();
            let idle = self.idle_deadline(last_request, limits.idle_timeout);
            let read = tokio::select! {
                _ = self.tokens.stop.cancelled() => return Ok(()),
                _ = self.dead.cancelled() => return Ok(()),
                _ = until(idle) => {
                    tracing::debug!(uid = self.peer.uid, "closing a connection idle without a subscription");
                    return Ok(());
                }
                r = self.next_line(&mut reader, &mut line, limits.max_line) => {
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
            last_request = Instant::now();
            if !rate.allow(MAX_REQUESTS_PER_SECOND) {
                line.clear();
                self.slot.push_own(&rate_limited());
                continue;
            }
            let parsed = protocol::parse_command(&line);
            line.clear();
            match self.answer(parsed).await {
                Answer::Reply(reply) => self.slot.push_own(&reply),
                Answer::Queued => {}
                Answer::Stop => return Ok(()),
            }
        }
    }

    /// When this connection is closed for being idle: `timeout` after its last request, unless
    /// it is subscribed to something.
    fn idle_deadline(&self, last_request: Instant, timeout: Duration) -> Option<Instant> {
        let subscribed = !self.slot.lock().out.subscriptions().is_empty();
        (!subscribed).then(|| last_request + timeout)
    }

    /// The next request line, once the client has room for its reply. Cancel-safe.
    async fn next_line(
        &self,
        reader: &mut BufReader<Reader>,
        line: &mut Vec<u8>,
        max_line: usize,
    ) -> io::Result<LineRead> {
        self.wait_for_room().await;
        read_line_limited(reader, line, max_line).await
    }

    /// Waits while this client leaves its replies unread (no more requests are read
    /// meanwhile): its replies beyond `REPLY_RESERVE`, or its queue beyond its size and the
    /// reserve.
    async fn wait_for_room(&self) {
        loop {
            let waiting = self.slot.space.notified();
            {
                let c = self.slot.lock();
                let cap = self.hub.limits().client_queue + REPLY_RESERVE;
                if c.out.own < REPLY_RESERVE && c.out.queue.len() < cap {
                    return;
                }
            }
            waiting.await;
        }
    }

    /// The reply to one request.
    async fn answer(&self, parsed: Result<ClientCommand, RequestError>) -> Answer {
        Answer::Reply(match parsed {
            Ok(ClientCommand::Subscribe { streams, mode }) => {
                self.subscribe(&streams, mode);
                return Answer::Queued;
            }
            Ok(ClientCommand::Unsubscribe) => {
                self.slot.lock().out.unsubscribe();
                self.hub.refresh_presence(self.slot);
                ServerMessage::Ack(protocol::Ack {
                    cmd: protocol::CommandName::Unsubscribe,
                    streams: Some(Vec::new()),
                    mode: None,
                })
            }
            Ok(ClientCommand::Poll) => self.poll(),
            Ok(command) => match access::steering(&command) {
                Some(name) if self.hub.role(self.peer) == Role::Read => forbidden(name, self.peer),
                _ => match self.forward(command).await {
                    Some(reply) => reply,
                    None => return Answer::Stop,
                },
            },
            Err(e) => e.to_message(),
        })
    }

    /// Subscribes and queues the `ack` under the same lock, so that no line of the new
    /// subscription can come before it.
    fn subscribe(&self, streams: &[StreamKind], mode: ScrollMode) {
        let mut c = self.slot.lock();
        c.out.subscribe(streams, mode);
        let ack = ServerMessage::Ack(protocol::Ack {
            cmd: protocol::CommandName::Subscribe,
            streams: Some(c.out.subscriptions()),
            mode: Some(mode),
        });
        c.out.push_own(&ack);
        drop(c);
        self.slot.ready.notify_one();
        self.hub.refresh_presence(self.slot);
    }

    /// Accumulate mode: the sum since the last `poll` (an empty sum at the last frame if
    /// nothing scrolled).
    fn poll(&self) -> ServerMessage {
        let mut c = self.slot.lock();
        if !c.out.polling() {
            return ServerMessage::error(
                ErrorCode::InvalidRequest,
                "'poll' needs a subscription to scroll with \"mode\":\"accumulate\"",
            );
        }
        c.out.take_accumulated().unwrap_or_else(|| {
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

/// What answering a request leaves to the reader.
enum Answer {
    /// This reply to queue.
    Reply(ServerMessage),
    /// The reply is queued already.
    Queued,
    /// The daemon stops before it answers.
    Stop,
}

/// Sleeps until `t`, or forever.
pub(super) async fn until(t: Option<Instant>) {
    match t {
        Some(t) => tokio::time::sleep_until(t.into()).await,
        None => std::future::pending().await,
    }
}

/// The reply to a control command from a client that may only read.
fn forbidden(command: &str, peer: &Peer) -> ServerMessage {
    tracing::debug!(
        uid = peer.uid,
        "refused '{command}': the client may only read"
    );
    ServerMessage::error(
        ErrorCode::Forbidden,
        format!(
            "'{command}' steers the daemon: uid {} may only read (control: the daemon's own user, root, server.control_uids, server.control_gids)",
            peer.uid
        ),
    )
}

fn line_too_long(max_line: usize) -> ServerMessage {
    ServerMessage::error(
        ErrorCode::LineTooLong,
        format!(
            "request lines are limited to {max_line} bytes (server.max_line); closing the connection"
        ),
    )
}

fn rate_limited() -> ServerMessage {
    ServerMessage::error(
        ErrorCode::RateLimited,
        format!("more than {MAX_REQUESTS_PER_SECOND} requests per second; request ignored"),
    )
}
