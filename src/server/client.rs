//! The client side of the protocol: `camscroll watch` and `camscroll ctl` (moved verbatim from
//! the server module; another change replaces them with a protocol crate).

use super::ServerError;
use crate::protocol::{ClientCommand, ServerMessage, StreamKind};
use std::io;
use std::path::Path;
use std::time::Duration;
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};
use tokio::net::UnixStream;
use tokio_util::sync::CancellationToken;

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
