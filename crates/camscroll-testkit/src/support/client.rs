//! JSON-lines clients of the daemon's socket: one async (tokio), one blocking, both with the
//! hang bound [`WAIT`] on every read.

use super::{WAIT, f};
use serde_json::Value;
use std::io::{BufRead, BufReader as StdBufReader, Write};
use std::path::Path;
use std::time::Duration;
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};
use tokio::net::UnixStream;
use tokio::net::unix::{OwnedReadHalf, OwnedWriteHalf};

/// An async client: connects (retrying until the socket serves), sends raw bytes or request
/// lines, reads one JSON message a line.
pub struct Client {
    lines: tokio::io::Lines<BufReader<OwnedReadHalf>>,
    write: OwnedWriteHalf,
}

impl Client {
    pub async fn connect(path: &Path) -> Client {
        let deadline = tokio::time::Instant::now() + WAIT;
        let stream = loop {
            match UnixStream::connect(path).await {
                Ok(s) => break s,
                Err(_) if tokio::time::Instant::now() < deadline => {
                    tokio::time::sleep(Duration::from_millis(20)).await
                }
                Err(e) => panic!("cannot connect to {}: {e}", path.display()),
            }
        };
        let (r, w) = stream.into_split();
        Client {
            lines: BufReader::new(r).lines(),
            write: w,
        }
    }

    /// Connected, with the hello read.
    pub async fn greeted(path: &Path) -> Client {
        let mut c = Client::connect(path).await;
        c.next_of("hello").await;
        c
    }

    /// Sends `bytes` as they are.
    pub async fn send(&mut self, bytes: &[u8]) {
        self.write.write_all(bytes).await.unwrap();
    }

    /// Sends one request line (the newline added).
    pub async fn request(&mut self, line: &str) {
        self.send(format!("{line}\n").as_bytes()).await;
    }

    /// The next line as it came, or None when the connection closed; no time bound (for a
    /// caller that sets its own).
    pub async fn line(&mut self) -> Option<String> {
        self.lines.next_line().await.ok()?
    }

    /// The next message, or None when the server closed the connection.
    pub async fn next(&mut self) -> Option<Value> {
        let line = tokio::time::timeout(WAIT, self.line())
            .await
            .expect("a message within the timeout")?;
        Some(serde_json::from_str(&line).unwrap_or_else(|e| panic!("{line:?}: {e}")))
    }

    /// The next message for which `pred` holds (the others skipped).
    pub async fn next_where(&mut self, what: &str, pred: impl Fn(&Value) -> bool) -> Value {
        loop {
            let m = self
                .next()
                .await
                .unwrap_or_else(|| panic!("closed before {what}"));
            if pred(&m) {
                return m;
            }
        }
    }

    /// The next message of type `t`.
    pub async fn next_of(&mut self, t: &str) -> Value {
        self.next_where(t, |m| m["type"] == t).await
    }

    /// The next `status` in state `state`.
    pub async fn next_state(&mut self, state: &str) -> Value {
        self.next_where(state, |m| m["type"] == "status" && m["state"] == state)
            .await
    }

    /// Reads everything until the `ended` status; what came.
    pub async fn read_until_ended(mut self) -> Received {
        let mut r = Received::default();
        loop {
            let m = self.next().await.expect("connection open until ended");
            match m["type"].as_str() {
                Some("scroll") => {
                    r.dx += f(&m, "dx");
                    r.dy += f(&m, "dy");
                    r.deltas += m["merged"].as_u64().unwrap_or(1);
                }
                Some("motion") => r.motion_seqs.push(m["seq"].as_u64().unwrap()),
                Some("lagged") => {
                    r.lagged += 1;
                    r.motion_dropped += m["motion_dropped"].as_u64().unwrap();
                    r.scroll_merged += m["scroll_merged"].as_u64().unwrap();
                }
                Some("status") if m["state"] == "ended" => return r,
                _ => {}
            }
        }
    }
}

/// What one client received until `ended`.
#[derive(Default)]
pub struct Received {
    /// The sum of the scroll deltas.
    pub dx: f64,
    pub dy: f64,
    /// Scroll deltas, each counted once (a merged scroll counts all it holds).
    pub deltas: u64,
    /// The seq of every motion line, in order.
    pub motion_seqs: Vec<u64>,
    /// What the `lagged` notices said was dropped or merged, and how many came.
    pub motion_dropped: u64,
    pub scroll_merged: u64,
    pub lagged: u64,
}

impl Received {
    pub fn motion(&self) -> u64 {
        self.motion_seqs.len() as u64
    }
}

impl std::fmt::Debug for Received {
    // The seqs summed up: 2600 numbers say less than their range.
    fn fmt(&self, fm: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        fm.debug_struct("Received")
            .field("dx", &self.dx)
            .field("dy", &self.dy)
            .field("deltas", &self.deltas)
            .field("motion", &self.motion())
            .field(
                "motion_seqs",
                &format_args!(
                    "{:?}..={:?}",
                    self.motion_seqs.first(),
                    self.motion_seqs.last()
                ),
            )
            .field("motion_dropped", &self.motion_dropped)
            .field("scroll_merged", &self.scroll_merged)
            .field("lagged", &self.lagged)
            .finish()
    }
}

/// A client that has read its hello and had `request` (a subscribe) acknowledged.
pub async fn subscribed(sock: &Path, request: &str) -> Client {
    let mut c = Client::greeted(sock).await;
    c.request(request).await;
    let ack = c.next_of("ack").await;
    assert_eq!(ack["cmd"], "subscribe", "{ack}");
    c
}

/// One request on a connection of its own; the reply.
pub async fn command(sock: &Path, request: &str) -> Value {
    let mut c = Client::greeted(sock).await;
    c.request(request).await;
    c.next().await.expect("a reply")
}

/// Resumes a daemon started paused.
pub async fn resume(sock: &Path) {
    let reply = command(sock, r#"{"cmd":"resume"}"#).await;
    assert_eq!(reply["type"], "ack", "{reply}");
}

/// A blocking client (for tests without a runtime), reads bounded by [`WAIT`].
pub struct BlockingClient {
    reader: StdBufReader<std::os::unix::net::UnixStream>,
    stream: std::os::unix::net::UnixStream,
}

impl BlockingClient {
    pub fn connect(path: &Path) -> BlockingClient {
        let stream = std::os::unix::net::UnixStream::connect(path)
            .unwrap_or_else(|e| panic!("cannot connect to {}: {e}", path.display()));
        stream.set_read_timeout(Some(WAIT)).unwrap();
        BlockingClient {
            reader: StdBufReader::new(stream.try_clone().unwrap()),
            stream,
        }
    }

    /// Sends one request line (the newline added).
    pub fn request(&mut self, line: &str) {
        self.stream
            .write_all(format!("{line}\n").as_bytes())
            .unwrap();
    }

    /// The next message for which `pred` holds (the others skipped).
    pub fn next_where(&mut self, what: &str, pred: impl Fn(&Value) -> bool) -> Value {
        loop {
            let m = self
                .next()
                .unwrap_or_else(|| panic!("closed before {what}"));
            if pred(&m) {
                return m;
            }
        }
    }

    /// The next message of type `t`.
    pub fn next_of(&mut self, t: &str) -> Value {
        self.next_where(t, |m| m["type"] == t)
    }

    /// The next `status` in state `state`.
    pub fn next_state(&mut self, state: &str) -> Value {
        self.next_where(state, |m| m["type"] == "status" && m["state"] == state)
    }
}

/// The messages as they come; None when the server closed the connection (a read that times
/// out panics: it is a hang).
impl Iterator for BlockingClient {
    type Item = Value;

    fn next(&mut self) -> Option<Value> {
        let mut line = String::new();
        match self.reader.read_line(&mut line) {
            Ok(0) => None,
            Ok(_) => Some(serde_json::from_str(&line).unwrap_or_else(|e| panic!("{line:?}: {e}"))),
            Err(e) => panic!("no message within the timeout: {e}"),
        }
    }
}
