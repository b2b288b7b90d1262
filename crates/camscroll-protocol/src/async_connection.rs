//! The async client (feature `tokio`): [`AsyncConnection`] over tokio's `UnixStream`, with the
//! same calls and the same [`Limits`] as the blocking [`Connection`](crate::Connection).

use crate::command::ClientCommand;
use crate::connection::{
    ClientError, Scan, command_line, line_text, message_of, reply_of, scan_line,
};
use crate::message::ServerMessage;
use crate::peer::{Limits, untrusted_peer};
use std::future::Future;
use std::os::fd::AsFd;
use std::path::{Path, PathBuf};
use std::time::Duration;
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};
use tokio::net::UnixStream;
use tokio::net::unix::{OwnedReadHalf, OwnedWriteHalf};

/// A connection to a daemon, async. `connect`, `hello` and `request` are bounded by its
/// [`Limits`]; reading a stream of events is not (wrap a call in `tokio::time::timeout` to
/// bound it).
///
/// ```no_run
/// # async fn run() -> Result<(), camscroll_protocol::ClientError> {
/// use camscroll_protocol::{AsyncConnection, ClientCommand};
///
/// let mut conn = AsyncConnection::connect("/run/user/1000/camscroll.sock").await?;
/// let status = conn.request(&ClientCommand::Status).await?;
/// println!("{}", status.to_line());
/// # Ok(())
/// # }
/// ```
#[derive(Debug)]
pub struct AsyncConnection {
    path: PathBuf,
    reader: BufReader<OwnedReadHalf>,
    /// The line being read (kept across cancelled reads).
    partial: Vec<u8>,
    write: OwnedWriteHalf,
    limits: Limits,
}

impl AsyncConnection {
    /// Connects to the daemon's socket with the default [`Limits`]. The daemon sends `hello`
    /// first (or, refusing the connection, an `error`).
    pub async fn connect(path: impl AsRef<Path>) -> Result<AsyncConnection, ClientError> {
        AsyncConnection::connect_with(path, Limits::default()).await
    }

    /// Connects as [`AsyncConnection::connect`] does, within `limits`.
    pub async fn connect_with(
        path: impl AsRef<Path>,
        limits: Limits,
    ) -> Result<AsyncConnection, ClientError> {
        let path = path.as_ref().to_path_buf();
        let connect_error = |source| ClientError::Connect {
            path: path.clone(),
            source,
        };
        let connect = UnixStream::connect(&path);
        let stream = match limits.connect_timeout {
            None => connect.await,
            Some(after) => tokio::time::timeout(after, connect)
                .await
                .unwrap_or_else(|_| {
                    Err(std::io::Error::new(
                        std::io::ErrorKind::TimedOut,
                        format!("the socket accepted no connection within {after:?}"),
                    ))
                }),
        }
        .map_err(connect_error)?;
        if let Some((uid, own)) = untrusted_peer(stream.as_fd(), &limits).map_err(connect_error)? {
            return Err(ClientError::Untrusted { path, uid, own });
        }
        let (read, write) = stream.into_split();
        Ok(AsyncConnection {
            path,
            reader: BufReader::new(read),
            partial: Vec::new(),
            write,
            limits,
        })
    }

    /// The socket's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The limits the connection lives by.
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    fn io_error(&self, source: std::io::Error) -> ClientError {
        ClientError::Io {
            path: self.path.clone(),
            source,
        }
    }

    /// `work` within the reply timeout.
    async fn within_reply_timeout<T>(
        path: &Path,
        after: Option<Duration>,
        work: impl Future<Output = Result<T, ClientError>>,
    ) -> Result<T, ClientError> {
        match after {
            None => work.await,
            Some(after) => tokio::time::timeout(after, work).await.unwrap_or_else(|_| {
                Err(ClientError::Timeout {
                    path: path.to_path_buf(),
                    after,
                })
            }),
        }
    }

    /// Sends one command.
    pub async fn send(&mut self, command: &ClientCommand) -> Result<(), ClientError> {
        let line = command_line(command);
        let written = self.write.write_all(line.as_bytes()).await;
        written.map_err(|e| self.io_error(e))
    }

    /// The next line as received (without its newline), or `None` when the daemon closed
    /// the connection. A line longer than [`Limits::max_line`] is
    /// [`ClientError::LineTooLong`] and closes the connection. Cancel-safe: in a `select!`,
    /// no line is lost.
    pub async fn read_line(&mut self) -> Result<Option<String>, ClientError> {
        loop {
            let available = match self.reader.fill_buf().await {
                Ok(b) => b,
                Err(e) => return Err(self.io_error(e)),
            };
            if available.is_empty() {
                if self.partial.is_empty() {
                    return Ok(None);
                }
                break;
            }
            match scan_line(&mut self.partial, available, self.limits.max_line) {
                Scan::Take(n, done) => {
                    self.reader.consume(n);
                    if done {
                        break;
                    }
                }
                Scan::TooLong => {
                    self.partial = Vec::new();
                    let _ = self.write.shutdown().await;
                    return Err(ClientError::LineTooLong {
                        path: self.path.clone(),
                        cap: self.limits.max_line,
                    });
                }
            }
        }
        let line = std::mem::take(&mut self.partial);
        line_text(line).map(Some).map_err(|e| self.io_error(e))
    }

    /// The next message, or `None` when the daemon closed the connection. A line that is not
    /// a message this version knows is [`ClientError::NotProtocol`] (the connection stays
    /// usable).
    pub async fn read_message(&mut self) -> Result<Option<ServerMessage>, ClientError> {
        match self.read_line().await? {
            Some(line) => message_of(&self.path, &line).map(Some),
            None => Ok(None),
        }
    }

    /// The first message, `hello` (or the `error` of a daemon that refuses the connection),
    /// within the reply timeout.
    pub async fn hello(&mut self) -> Result<ServerMessage, ClientError> {
        let (path, after) = (self.path.clone(), self.limits.reply_timeout);
        Self::within_reply_timeout(&path, after, async {
            match self.read_message().await? {
                Some(msg) => Ok(msg),
                None => Err(ClientError::NoReply {
                    path: self.path.clone(),
                }),
            }
        })
        .await
    }

    /// Sends one command and returns the daemon's reply within the reply timeout, as
    /// [`Connection::request`](crate::Connection::request) does.
    pub async fn request(&mut self, command: &ClientCommand) -> Result<ServerMessage, ClientError> {
        let (path, after) = (self.path.clone(), self.limits.reply_timeout);
        Self::within_reply_timeout(&path, after, self.request_now(command)).await
    }

    async fn request_now(&mut self, command: &ClientCommand) -> Result<ServerMessage, ClientError> {
        let sent = self.send(command).await;
        while let Some(line) = self.read_line().await? {
            if let Some(msg) = reply_of(&self.path, &line, sent.is_ok())? {
                return Ok(msg);
            }
        }
        sent?;
        Err(ClientError::NoReply {
            path: self.path.clone(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn runtime() -> tokio::runtime::Runtime {
        tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap()
    }

    fn listener(name: &str) -> (PathBuf, std::os::unix::net::UnixListener) {
        let path = std::env::temp_dir().join(format!(
            "camscroll-async-{}-{name}.sock",
            std::process::id()
        ));
        let _ = std::fs::remove_file(&path);
        let l = std::os::unix::net::UnixListener::bind(&path).unwrap();
        (path, l)
    }

    #[test]
    fn a_silent_daemon_times_hello_and_request_out() {
        let (path, l) = listener("silent");
        let limits = Limits {
            reply_timeout: Some(Duration::from_millis(100)),
            ..Limits::default()
        };
        runtime().block_on(async {
            let mut conn = AsyncConnection::connect_with(&path, limits).await.unwrap();
            let held = l.accept().unwrap();
            let e = conn.hello().await.unwrap_err();
            assert!(matches!(e, ClientError::Timeout { .. }), "{e}");
            let e = conn.request(&ClientCommand::Status).await.unwrap_err();
            assert!(matches!(e, ClientError::Timeout { .. }), "{e}");
            drop(held);
        });
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn a_line_over_the_cap_is_an_error_and_lines_under_it_arrive() {
        let (path, l) = listener("long");
        let limits = Limits {
            max_line: 1000,
            ..Limits::default()
        };
        let daemon = std::thread::spawn(move || {
            let (mut s, _) = l.accept().unwrap();
            let ok = format!("{{\"type\":\"x\",\"pad\":\"{}\"}}\n", "a".repeat(900));
            s.write_all(ok.as_bytes()).unwrap();
            // A line without a newline, much longer than the cap, until the client closes.
            let chunk = vec![b'b'; 4096];
            for _ in 0..10_000 {
                if s.write_all(&chunk).is_err() {
                    return;
                }
            }
            panic!("the client read 40 MB of one line");
        });
        runtime().block_on(async {
            let mut conn = AsyncConnection::connect_with(&path, limits).await.unwrap();
            let first = conn.read_line().await.unwrap().unwrap();
            assert_eq!(first.len(), 921);
            let e = conn.read_line().await.unwrap_err();
            assert!(
                matches!(e, ClientError::LineTooLong { cap: 1000, .. }),
                "{e}"
            );
            assert!(e.to_string().contains("longer than 1000 bytes"), "{e}");
            drop(conn);
        });
        daemon.join().unwrap();
        let _ = std::fs::remove_file(&path);
    }
}
