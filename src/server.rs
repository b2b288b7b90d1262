//! The Unix-socket server: one tokio task per client, JSON lines both ways.
//!
//! Messages from the pipeline are serialised once and broadcast; each client filters them by
//! its subscription. A client never slows the pipeline or the other clients: the broadcast
//! never waits, and a client that falls behind is told how much it missed.

use crate::protocol::{self, ClientCommand, ServerMessage, StreamKind};
use std::collections::HashSet;
use std::io;
use std::os::unix::fs::{FileTypeExt, MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};
use tokio::net::{UnixListener, UnixStream};
use tokio::sync::broadcast;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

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
}

/// A listening socket file that is unlinked when dropped (if it is still ours).
pub struct BoundSocket {
    listener: Option<UnixListener>,
    path: PathBuf,
    identity: (u64, u64),
}

impl BoundSocket {
    /// Binds `path` with mode 0660. A stale socket file (nobody accepting) is replaced; a live
    /// one is never taken over; anything that is not a socket is never removed.
    pub fn bind(path: &Path) -> Result<BoundSocket, ServerError> {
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
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o660)).map_err(bind_err)?;
        let meta = std::fs::symlink_metadata(path).map_err(bind_err)?;
        Ok(BoundSocket {
            listener: Some(listener),
            path: path.to_path_buf(),
            identity: (meta.dev(), meta.ino()),
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Takes the listener out (to serve it); the file stays owned by this value.
    pub fn take_listener(&mut self) -> Option<UnixListener> {
        self.listener.take()
    }
}

impl Drop for BoundSocket {
    fn drop(&mut self) {
        self.listener = None;
        match std::fs::symlink_metadata(&self.path) {
            Ok(meta) if (meta.dev(), meta.ino()) == self.identity => {
                if let Err(e) = std::fs::remove_file(&self.path) {
                    tracing::warn!(socket = %self.path.display(), error = %e, "cannot remove the socket file");
                }
            }
            _ => {}
        }
    }
}

/// A serialised message and the stream it belongs to.
#[derive(Debug)]
pub struct Broadcast {
    pub stream: StreamKind,
    pub line: String,
}

/// What client tasks share: the broadcast, the hello line, counters and the status snapshot.
pub struct Hub {
    tx: broadcast::Sender<Arc<Broadcast>>,
    hello: String,
    clients: AtomicU64,
    max_line: usize,
    snapshot: Box<dyn Fn(u64) -> ServerMessage + Send + Sync>,
}

impl Hub {
    /// `snapshot(clients)` builds the reply to `{"cmd":"status"}`.
    pub fn new(
        hello: &ServerMessage,
        queue: usize,
        max_line: usize,
        snapshot: Box<dyn Fn(u64) -> ServerMessage + Send + Sync>,
    ) -> Arc<Hub> {
        let (tx, _) = broadcast::channel(queue.max(16));
        Arc::new(Hub {
            tx,
            hello: hello.to_line(),
            clients: AtomicU64::new(0),
            max_line,
            snapshot,
        })
    }

    /// Sends a pipeline message to every subscribed client. Never waits.
    pub fn publish(&self, msg: &ServerMessage) {
        if let Some(stream) = msg.stream() {
            // An error means no client is connected: nothing to do.
            let _ = self.tx.send(Arc::new(Broadcast {
                stream,
                line: msg.to_line(),
            }));
        }
    }

    /// Sends `msg` to the clients subscribed to `stream`, whatever its own kind.
    pub fn publish_as(&self, stream: StreamKind, msg: &ServerMessage) {
        let _ = self.tx.send(Arc::new(Broadcast {
            stream,
            line: msg.to_line(),
        }));
    }

    /// Clients connected now.
    pub fn clients(&self) -> u64 {
        self.clients.load(Ordering::Relaxed)
    }
}

/// Accepts clients until `cancel` fires; each client runs on `tasks`.
pub async fn serve(
    listener: UnixListener,
    hub: Arc<Hub>,
    cancel: CancellationToken,
    tasks: TaskTracker,
) {
    loop {
        let accepted = tokio::select! {
            _ = cancel.cancelled() => break,
            a = listener.accept() => a,
        };
        match accepted {
            Ok((stream, _)) => {
                let hub = hub.clone();
                let cancel = cancel.clone();
                tasks.spawn(async move {
                    hub.clients.fetch_add(1, Ordering::Relaxed);
                    if let Err(e) = client(stream, &hub, cancel).await {
                        tracing::debug!(error = %e, "client connection ended with an error");
                    }
                    hub.clients.fetch_sub(1, Ordering::Relaxed);
                });
            }
            Err(e) => {
                // EMFILE and friends: back off instead of spinning.
                tracing::warn!(error = %e, "accept failed");
                tokio::time::sleep(std::time::Duration::from_millis(100)).await;
            }
        }
    }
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

async fn client(stream: UnixStream, hub: &Hub, cancel: CancellationToken) -> io::Result<()> {
    if let Ok(cred) = stream.peer_cred() {
        tracing::info!(uid = cred.uid(), pid = ?cred.pid(), "client connected");
    }
    let (read, mut write) = stream.into_split();
    let mut reader = BufReader::new(read);
    let mut rx = hub.tx.subscribe();
    let mut streams: HashSet<StreamKind> = HashSet::new();
    let mut line = Vec::with_capacity(256);
    write.write_all(hub.hello.as_bytes()).await?;
    loop {
        tokio::select! {
            _ = cancel.cancelled() => {
                if streams.contains(&StreamKind::Status) {
                    let bye = ServerMessage::Status(protocol::Status {
                        state: protocol::State::Stopping,
                        seq: None,
                        t: None,
                        reason: Some("the daemon is shutting down".into()),
                        snapshot: None,
                    });
                    let _ = write.write_all(bye.to_line().as_bytes()).await;
                }
                let _ = write.shutdown().await;
                return Ok(());
            }
            read = read_line_limited(&mut reader, &mut line, hub.max_line) => {
                match read? {
                    LineRead::Eof => return Ok(()),
                    LineRead::TooLong => {
                        let msg = ServerMessage::error(
                            "line_too_long",
                            format!("request lines are limited to {} bytes; closing the connection", hub.max_line),
                        );
                        let _ = write.write_all(msg.to_line().as_bytes()).await;
                        let _ = write.shutdown().await;
                        return Ok(());
                    }
                    LineRead::Line => {
                        if line.iter().all(u8::is_ascii_whitespace) {
                            line.clear();
                            continue;
                        }
                        let parsed = protocol::parse_command(&line);
                        line.clear();
                        let reply = match parsed {
                            Ok(ClientCommand::Subscribe { streams: wanted }) => {
                                streams = wanted.iter().copied().collect();
                                ServerMessage::Ack(protocol::Ack {
                                    cmd: "subscribe".into(),
                                    streams: ordered(&streams),
                                })
                            }
                            Ok(ClientCommand::Unsubscribe) => {
                                streams.clear();
                                ServerMessage::Ack(protocol::Ack {
                                    cmd: "unsubscribe".into(),
                                    streams: Vec::new(),
                                })
                            }
                            Ok(ClientCommand::Status) => (hub.snapshot)(hub.clients()),
                            Err(e) => e.to_message(),
                        };
                        write.write_all(reply.to_line().as_bytes()).await?;
                    }
                }
            }
            msg = rx.recv() => {
                match msg {
                    Ok(b) => {
                        if streams.contains(&b.stream) {
                            write.write_all(b.line.as_bytes()).await?;
                        }
                    }
                    Err(broadcast::error::RecvError::Lagged(n)) => {
                        if !streams.is_empty() {
                            let msg = ServerMessage::error(
                                "lagged",
                                format!("this client fell behind and missed {n} messages"),
                            );
                            write.write_all(msg.to_line().as_bytes()).await?;
                        }
                    }
                    Err(broadcast::error::RecvError::Closed) => {
                        // The daemon is going away; the cancel branch says goodbye.
                        cancel.cancelled().await;
                    }
                }
            }
        }
    }
}

fn ordered(streams: &HashSet<StreamKind>) -> Vec<StreamKind> {
    StreamKind::ALL
        .into_iter()
        .filter(|s| streams.contains(s))
        .collect()
}

/// Connects to a daemon, subscribes to `streams` and copies every line to `out` until the
/// daemon closes the connection or `cancel` fires. Used by `camscroll watch`.
pub async fn watch<W: tokio::io::AsyncWrite + Unpin>(
    path: &Path,
    streams: &[StreamKind],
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
    loop {
        let line = tokio::select! {
            _ = cancel.cancelled() => return Ok(()),
            l = lines.next_line() => l.map_err(io_err)?,
        };
        match line {
            Some(l) => {
                out.write_all(l.as_bytes()).await.map_err(io_err)?;
                out.write_all(b"\n").await.map_err(io_err)?;
                out.flush().await.map_err(io_err)?;
            }
            None => return Ok(()),
        }
    }
}
