//! The async client (feature `tokio`): [`AsyncConnection`] over tokio's `UnixStream`, with the
//! same calls as the blocking [`Connection`](crate::Connection).

use crate::command::ClientCommand;
use crate::connection::{ClientError, command_line, message_of, reply_of};
use crate::message::ServerMessage;
use std::path::{Path, PathBuf};
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader, Lines};
use tokio::net::UnixStream;
use tokio::net::unix::{OwnedReadHalf, OwnedWriteHalf};

/// A connection to a daemon, async. It has no timeout of its own: wrap a call in
/// `tokio::time::timeout` to bound it.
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
    lines: Lines<BufReader<OwnedReadHalf>>,
    write: OwnedWriteHalf,
}

impl AsyncConnection {
    /// Connects to the daemon's socket. The daemon sends `hello` first (or, refusing the
    /// connection, an `error`).
    pub async fn connect(path: impl AsRef<Path>) -> Result<AsyncConnection, ClientError> {
        let path = path.as_ref().to_path_buf();
        match UnixStream::connect(&path).await {
            Ok(stream) => {
                let (read, write) = stream.into_split();
                Ok(AsyncConnection {
                    path,
                    lines: BufReader::new(read).lines(),
                    write,
                })
            }
            Err(source) => Err(ClientError::Connect { path, source }),
        }
    }

    /// The socket's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn io_error(&self, source: std::io::Error) -> ClientError {
        ClientError::Io {
            path: self.path.clone(),
            source,
        }
    }

    /// Sends one command.
    pub async fn send(&mut self, command: &ClientCommand) -> Result<(), ClientError> {
        let line = command_line(command);
        let written = self.write.write_all(line.as_bytes()).await;
        written.map_err(|e| self.io_error(e))
    }

    /// The next line as received (without its newline), or `None` when the daemon closed
    /// the connection. Cancel-safe: in a `select!`, no line is lost.
    pub async fn read_line(&mut self) -> Result<Option<String>, ClientError> {
        let line = self.lines.next_line().await;
        line.map_err(|e| self.io_error(e))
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

    /// Sends one command and returns the daemon's reply, as
    /// [`Connection::request`](crate::Connection::request) does.
    pub async fn request(&mut self, command: &ClientCommand) -> Result<ServerMessage, ClientError> {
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
