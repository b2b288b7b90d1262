//! The server's errors: binding the socket (the client side's are the protocol crate's
//! `ClientError`).

use std::io;
use std::path::PathBuf;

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
    #[error(
        "refusing to create the socket in {dir}: {reason}; choose another directory (--socket), or remove others' write access or set its sticky bit (chmod +t)"
    )]
    UnsafeDirectory { dir: PathBuf, reason: String },
    #[error("server.socket_group: {reason}")]
    Group { reason: String },
    #[error("the socket passed by systemd (LISTEN_FDS) is unusable: {source}")]
    Activation {
        #[source]
        source: io::Error,
    },
}

impl ServerError {
    /// Whether the user must fix the configuration (exit code 2).
    pub fn is_usage(&self) -> bool {
        matches!(
            self,
            ServerError::Group { .. } | ServerError::UnsafeDirectory { .. }
        )
    }
}
