//! Accepting clients: the peer's credentials, the allow-lists, a fair share of the slots
//! (`fairness`), then a session on the task tracker. A failed accept (EMFILE: no descriptor
//! left) pauses accepting instead of spinning; failed accepts and refused clients are logged
//! rate-limited (`tally`): the first of an interval as it happens, the rest as one count. Each
//! uid that is not a control user connects at a bounded rate, and connections are logged as
//! one line per uid per interval with their counts (`arrivals`); a connection alone is a debug
//! line.

use super::access::{Peer, Role};
use super::arrivals::{self, ACCEPTS_PER_SECOND, Arrivals};
use super::fairness;
use super::hub::Hub;
use super::session::{self, ClientTokens, until};
use super::tally::Tally;
use crate::protocol::{ErrorCode, ServerMessage};
use std::io;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::io::AsyncWriteExt;
use tokio::net::{UnixListener, UnixStream};
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// How long accepting pauses after a failed accept.
const ACCEPT_BACKOFF: Duration = Duration::from_millis(100);
/// Failed accepts and refusals: one line as they start, then one count per interval.
const LOG_INTERVAL: Duration = Duration::from_secs(10);
/// How long a refused client gets to read why.
const REFUSE_TIMEOUT: Duration = Duration::from_secs(1);
/// Refused clients told why at once at most (each holds a descriptor while it is told); the
/// ones beyond are closed without a word.
pub(super) const MAX_REFUSING: usize = 32;

/// Accepts clients until `cancel` fires; each client runs on `tasks`.
pub async fn serve(
    listener: UnixListener,
    hub: Arc<Hub>,
    cancel: CancellationToken,
    tokens: ClientTokens,
    tasks: TaskTracker,
) {
    let mut acceptor = Acceptor {
        hub,
        tokens,
        tasks,
        failures: Tally::new(LOG_INTERVAL),
        refusals: Tally::new(LOG_INTERVAL),
        arrivals: Arrivals::new(LOG_INTERVAL),
        refusing: Arc::default(),
    };
    loop {
        let due = acceptor.due();
        let accepted = tokio::select! {
            _ = cancel.cancelled() => break,
            _ = until(due) => {
                acceptor.tell(Instant::now());
                continue;
            }
            a = listener.accept() => a,
        };
        match accepted {
            Ok((stream, _)) => acceptor.admit(stream),
            Err(e) => {
                acceptor.failed(&e);
                tokio::select! {
                    _ = cancel.cancelled() => break,
                    _ = tokio::time::sleep(ACCEPT_BACKOFF) => {}
                }
            }
        }
    }
    acceptor.finish();
}

/// The accept loop's state: where sessions go, and the rate-limited logs.
struct Acceptor {
    hub: Arc<Hub>,
    tokens: ClientTokens,
    tasks: TaskTracker,
    failures: Tally,
    refusals: Tally,
    /// Each uid's rate and counts.
    arrivals: Arrivals,
    /// Refused clients being told why now.
    refusing: Arc<()>,
}

impl Acceptor {
    /// When a log interval is over, if one is open.
    fn due(&self) -> Option<Instant> {
        [
            self.failures.due(),
            self.refusals.due(),
            self.arrivals.due(),
        ]
        .into_iter()
        .flatten()
        .min()
    }

    /// Logs the counts of the intervals that are over at `now`.
    fn tell(&mut self, now: Instant) {
        let s = self.failures.interval().as_secs();
        if let Some(n) = self.failures.close(now) {
            tracing::warn!("accept failed {n} more times in the last {s} s");
        }
        if let Some(n) = self.refusals.close(now) {
            tracing::warn!("refused {n} more clients in the last {s} s");
        }
        for c in self.arrivals.close(now, false) {
            log_arrivals(c, &format!(" in the last {s} s"));
        }
    }

    /// Logs what is still counted (the server stops).
    fn finish(&mut self) {
        if let Some(n) = self.failures.finish() {
            tracing::warn!("accept failed {n} more times");
        }
        if let Some(n) = self.refusals.finish() {
            tracing::warn!("refused {n} more clients");
        }
        for c in self.arrivals.close(Instant::now(), true) {
            log_arrivals(c, "");
        }
    }

    fn failed(&mut self, e: &io::Error) {
        let now = Instant::now();
        self.tell(now);
        if self.failures.note(now) {
            tracing::warn!(
                error = %e,
                "accept failed; accepting again every {} ms until it works (further failures are counted)",
                ACCEPT_BACKOFF.as_millis()
            );
        }
    }

    /// Starts a session for `stream`, or tells the peer why it is refused.
    fn admit(&mut self, stream: UnixStream) {
        let peer = match Peer::of(&stream) {
            Ok(p) => p,
            Err(e) => {
                let message = format!("the peer's credentials are unknown: {e}");
                return self.refuse(stream, None, ErrorCode::Forbidden, message);
            }
        };
        let hub = &self.hub;
        // Before the rules are read: a reload from here on has the session checked again.
        let rules = hub.rules();
        if !hub.may_connect(&peer) {
            let message = format!(
                "uid {} is not allowed to use this socket (server.allow_uids, server.allow_gids)",
                peer.uid
            );
            return self.refuse(stream, Some(&peer), ErrorCode::Forbidden, message);
        }
        let role = hub.role(&peer);
        let limits = hub.limits();
        if let Err(full) = fairness::admit(hub.load(peer.uid), peer.uid, role, &limits) {
            let (code, message) = full.reply();
            return self.refuse(stream, Some(&peer), code, message);
        }
        if !self
            .arrivals
            .arrive(peer.uid, role == Role::Control, Instant::now())
        {
            let message = format!(
                "uid {} connects more than {ACCEPTS_PER_SECOND} times a second; try again later",
                peer.uid
            );
            // Counted for the uid's line (`arrivals`), not logged on its own.
            return self.tell_why(stream, ErrorCode::RateLimited, message);
        }
        tracing::debug!(uid = peer.uid, gid = peer.gid, pid = ?peer.pid, ?role, "client connected");
        session::start(stream, (peer, role, rules), hub, &self.tokens, &self.tasks);
    }

    fn refuse(
        &mut self,
        stream: UnixStream,
        peer: Option<&Peer>,
        code: ErrorCode,
        message: String,
    ) {
        let now = Instant::now();
        self.tell(now);
        if self.refusals.note(now) {
            tracing::warn!(
                uid = peer.map(|p| p.uid),
                pid = peer.and_then(|p| p.pid),
                "refused a client: {message} (further refusals are counted)"
            );
        }
        self.tell_why(stream, code, message);
    }

    /// Sends the refused `stream` its `error` line and closes it: at once where the socket has
    /// room (a new connection's always has), else by a task, unless [`MAX_REFUSING`] are being
    /// told already (then closed without a word).
    fn tell_why(&mut self, mut stream: UnixStream, code: ErrorCode, message: String) {
        let line = ServerMessage::error(code, message).to_line();
        let sent = stream.try_write(line.as_bytes()).unwrap_or(0);
        if sent == line.len() {
            return;
        }
        // The holders of the token: this loop and each refusal in flight.
        if Arc::strong_count(&self.refusing) > MAX_REFUSING {
            return;
        }
        let token = self.refusing.clone();
        self.tasks.spawn(async move {
            let _token = token;
            let _ = tokio::time::timeout(REFUSE_TIMEOUT, async {
                let _ = stream.write_all(&line.as_bytes()[sent..]).await;
                let _ = stream.shutdown().await;
            })
            .await;
        });
    }
}

/// One uid's line for an interval.
fn log_arrivals(c: arrivals::Counts, when: &str) {
    if c.refused == 0 {
        tracing::info!(
            uid = c.uid,
            "uid {}: {} connections{when}",
            c.uid,
            c.accepted
        );
    } else {
        tracing::warn!(
            uid = c.uid,
            "uid {}: {} connections, {} more refused for connecting more than {ACCEPTS_PER_SECOND} times a second{when}",
            c.uid,
            c.accepted,
            c.refused
        );
    }
}
