//! camscroll's socket protocol, version 1: the JSON lines exchanged on the daemon's Unix socket
//! (and printed by `camscroll replay`), and a small client.
//!
//! One JSON object per line, UTF-8, `\n`-terminated. Every server message ([`ServerMessage`])
//! has a `"type"`, every client command ([`ClientCommand`]) a `"cmd"`. Optional fields are left
//! out rather than sent as `null`. A client learns the protocol version from `hello` and must
//! ignore fields it does not know. camscroll's docs/protocol.md is the reference; each type here
//! shows one line of it.
//!
//! A client connects with [`Connection`] (blocking, over std's `UnixStream`) or, with the
//! `tokio` feature, [`AsyncConnection`]:
//!
//! ```no_run
//! use camscroll_protocol::{ClientCommand, Connection, ServerMessage};
//!
//! let mut conn = Connection::connect("/run/user/1000/camscroll.sock")?;
//! if let ServerMessage::Status(s) = conn.request(&ClientCommand::Status)? {
//!     println!("the daemon is {}", s.state.name());
//! }
//! # Ok::<(), camscroll_protocol::ClientError>(())
//! ```
//!
//! A connection defends itself ([`Limits`]): it gives up connecting after 5 s and waiting for
//! `hello` or a reply after 5 s, refuses lines over 1 MiB, and refuses a socket whose listener
//! runs as another user than the client's or root (SO_PEERCRED).
//!
//! Its only dependencies are serde, serde_json and libc (and tokio, for the feature).

#[cfg(feature = "tokio")]
mod async_connection;
mod command;
mod connection;
mod message;
mod peer;
mod source;

#[cfg(feature = "tokio")]
pub use async_connection::AsyncConnection;
pub use command::{ClientCommand, CommandName, RequestError, parse_command};
pub use connection::{ClientError, Connection, Lines, Messages, Sender};
pub use message::{
    Ack, ErrorCode, ErrorMessage, Hello, Lagged, Motion, ReadoutInfo, ReadoutMode, Scroll,
    ScrollMode, ServerMessage, SettingsMessage, SettingsView, Snapshot, State, Status, StreamKind,
};
pub use message::{Rotate, Zoom};
pub use peer::{
    DEFAULT_CONNECT_TIMEOUT, DEFAULT_MAX_REPLY_LINE, DEFAULT_REPLY_TIMEOUT, Limits,
    peer_credentials, unix_socket_address,
};
pub use source::{PixelFormat, SourceInfo};

/// The protocol version sent in `hello`. It changes only when a change would break a client
/// written for the previous version; added fields and message types do not change it.
pub const PROTOCOL_VERSION: u32 = 1;

/// Longest request line a client may send (bytes, newline excluded); a longer line closes
/// the connection.
pub const DEFAULT_MAX_LINE: usize = 4096;

#[cfg(test)]
mod documented {
    use super::*;

    /// The sources whose docs show protocol lines.
    const SOURCES: [&str; 4] = [
        include_str!("lib.rs"),
        include_str!("message.rs"),
        include_str!("command.rs"),
        include_str!("source.rs"),
    ];

    /// The JSON objects quoted (between backquotes) in doc comments, starting with `start`.
    fn examples(start: &str) -> Vec<&'static str> {
        SOURCES
            .iter()
            .flat_map(|s| s.lines())
            .map(str::trim_start)
            .filter(|l| l.starts_with("///") || l.starts_with("//!"))
            .flat_map(|l| l.split('`').skip(1).step_by(2))
            .filter(|quoted| quoted.starts_with(start))
            .collect()
    }

    fn value(json: &str) -> serde_json::Value {
        serde_json::from_str(json).unwrap_or_else(|e| panic!("{json}: {e}"))
    }

    /// Every message line in the docs parses into a message and serializes back to the same
    /// JSON.
    #[test]
    fn message_examples_parse() {
        let lines = examples("{\"type\"");
        assert!(lines.len() >= 13, "{lines:?}");
        for line in lines {
            let msg: ServerMessage =
                serde_json::from_str(line).unwrap_or_else(|e| panic!("{line}: {e}"));
            assert_eq!(value(msg.to_line().trim_end()), value(line), "{line}");
        }
    }

    /// The readout's documented example parses and serializes back to the same JSON.
    #[test]
    fn readout_example_parses() {
        let lines = examples("{\"mode\"");
        assert_eq!(lines.len(), 1, "{lines:?}");
        let r: ReadoutInfo = serde_json::from_str(lines[0]).unwrap();
        assert_eq!(
            (r.mode, r.fraction, r.ms),
            (ReadoutMode::Auto, 0.9, Some(30.0))
        );
        assert_eq!(value(&serde_json::to_string(&r).unwrap()), value(lines[0]));
    }

    /// Every command line in the docs is accepted by the daemon's parser and serializes back
    /// to the same JSON.
    #[test]
    fn command_examples_parse() {
        let lines = examples("{\"cmd\"");
        assert!(lines.len() >= 9, "{lines:?}");
        for line in lines {
            let cmd = parse_command(line.as_bytes()).unwrap_or_else(|e| panic!("{line}: {e:?}"));
            assert_eq!(value(&serde_json::to_string(&cmd).unwrap()), value(line));
        }
    }
}
