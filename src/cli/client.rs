//! The client commands: `watch`, `ctl` and `view`, each a connection to a running daemon
//! (the protocol crate's [`Connection`] or [`AsyncConnection`]).

use super::signals::until_signal;
use super::{CliError, CtlAction, CtlArgs, ViewArgs, WatchArgs};
use crate::config::{self, Overrides};
use crate::protocol::{
    AsyncConnection, ClientCommand, ClientError, Connection, ScrollMode, ServerMessage,
};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;
use tokio::io::AsyncWriteExt;
use tokio_util::sync::CancellationToken;

/// The system daemon's socket (systemd/camscroll.socket; `run` as root).
pub(super) const SYSTEM_SOCKET: &str = "/run/camscroll.sock";

/// The daemon's socket for a client command (`watch`, `ctl`, `view`, `trial`): `--socket`;
/// else the user's (`$XDG_RUNTIME_DIR/camscroll.sock`, as `run` makes it) when it exists or
/// no system socket does; else the system daemon's, [`SYSTEM_SOCKET`] (also when there is no
/// `XDG_RUNTIME_DIR`: a login over ssh, a cron job).
pub(super) fn client_socket(socket: Option<PathBuf>) -> Result<PathBuf, CliError> {
    if let Some(path) = socket {
        return Ok(path);
    }
    let system = PathBuf::from(SYSTEM_SOCKET);
    let user = config::from_str("", "defaults", &Overrides::default())?
        .socket
        .filter(|p| *p != system);
    Ok(match user {
        Some(user) if user.symlink_metadata().is_ok() || system.symlink_metadata().is_err() => user,
        _ => system,
    })
}

/// `camscroll watch`: subscribes to the streams and prints every line (as received with
/// `--json`, else as words: [`crate::pretty`]) until the daemon closes the connection or a
/// signal comes. Connecting and `hello` are bounded by the protocol crate's
/// [`Limits`](crate::protocol::Limits)
/// (5 s each, a trusted listener, lines of at most 1 MiB); the stream itself may be quiet.
pub fn watch(args: WatchArgs) -> Result<ExitCode, CliError> {
    let path = client_socket(args.socket)?;
    until_signal(|cancel| async move {
        // A signal ends the wait for the daemon too (a listener that never greets).
        let greeted = async {
            let mut conn = AsyncConnection::connect(&path).await?;
            let hello = first_line(&mut conn).await?;
            Ok::<_, CliError>((conn, hello))
        };
        let (mut conn, hello) = tokio::select! {
            _ = cancel.cancelled() => return Ok(ExitCode::SUCCESS),
            greeted = greeted => greeted?,
        };
        print_line(&hello, args.json, &mut crate::pretty::Pretty::default()).await?;
        conn.send(&ClientCommand::Subscribe {
            streams: args.streams,
            mode: ScrollMode::Stream,
        })
        .await?;
        print_lines(&mut conn, args.json, cancel).await?;
        Ok(ExitCode::SUCCESS)
    })
}

/// The daemon's first line (`hello`, or the `error` of a refusal), within the reply timeout.
async fn first_line(conn: &mut AsyncConnection) -> Result<String, CliError> {
    let after = conn.limits().reply_timeout.unwrap_or(Duration::MAX);
    let path = conn.path().to_path_buf();
    match tokio::time::timeout(after, conn.read_line()).await {
        Ok(Ok(Some(line))) => Ok(line),
        Ok(Ok(None)) => Err(ClientError::NoReply { path }.into()),
        Ok(Err(e)) => Err(e.into()),
        Err(_) => Err(ClientError::Timeout { path, after }.into()),
    }
}

async fn print_line(
    line: &str,
    json: bool,
    pretty: &mut crate::pretty::Pretty,
) -> Result<(), CliError> {
    let mut out = tokio::io::stdout();
    let mut line = if json {
        line.to_string()
    } else {
        pretty.line(line)
    };
    line.push('\n');
    out.write_all(line.as_bytes())
        .await
        .map_err(CliError::Output)?;
    out.flush().await.map_err(CliError::Output)
}

async fn print_lines(
    conn: &mut AsyncConnection,
    json: bool,
    cancel: CancellationToken,
) -> Result<(), CliError> {
    let mut pretty = crate::pretty::Pretty::default();
    loop {
        let line = tokio::select! {
            _ = cancel.cancelled() => return Ok(()),
            l = conn.read_line() => l?,
        };
        let Some(line) = line else { return Ok(()) };
        print_line(&line, json, &mut pretty).await?;
    }
}

/// A `--set`-style value: JSON when it parses (2, true, "x", [1,2]), else a bare string.
fn ctl_value(raw: &str) -> serde_json::Value {
    serde_json::from_str(raw).unwrap_or_else(|_| serde_json::Value::String(raw.to_string()))
}

/// The command an action sends, and for `get KEY` the key to print.
fn ctl_command(action: CtlAction) -> Result<(ClientCommand, Option<String>), CliError> {
    Ok(match action {
        CtlAction::Pause => (ClientCommand::Pause, None),
        CtlAction::Resume => (ClientCommand::Resume, None),
        CtlAction::Toggle => (ClientCommand::Toggle, None),
        CtlAction::Recenter => (ClientCommand::Recenter, None),
        CtlAction::Status => (ClientCommand::Status, None),
        CtlAction::Get { key } => (ClientCommand::Get, key),
        CtlAction::Set { pairs } => {
            let mut settings = serde_json::Map::new();
            for pair in pairs {
                let (k, v) = pair
                    .split_once('=')
                    .filter(|(k, _)| !k.trim().is_empty())
                    .ok_or_else(|| CliError::Usage(format!("'{pair}': expected KEY=VALUE")))?;
                settings.insert(k.trim().to_string(), ctl_value(v.trim()));
            }
            (ClientCommand::Set { settings }, None)
        }
    })
}

/// `camscroll ctl ACTION`: one request, its reply on stdout, within the protocol crate's
/// [`Limits`](crate::protocol::Limits) (5 s to connect, 5 s for the reply, a trusted listener, lines of at most 1 MiB).
pub fn ctl(args: CtlArgs) -> Result<ExitCode, CliError> {
    let path = client_socket(args.socket)?;
    let (command, key) = ctl_command(args.action)?;
    let mut conn = Connection::connect(&path)?;
    let reply = conn.request(&command)?;
    if let ServerMessage::Error(e) = reply {
        return Err(CliError::Refused {
            code: e.code,
            message: e.message,
        });
    }
    let text = match (&reply, key) {
        (ServerMessage::Settings(s), Some(k)) => {
            let value = k
                .split('.')
                .try_fold(&s.settings, |v, part| v.get(part))
                .ok_or_else(|| CliError::Usage(format!("no setting named '{k}'")))?;
            value.to_string()
        }
        (ServerMessage::Ack(a), None) => format!("ok: {}", a.cmd),
        _ => reply.to_line().trim_end().to_string(),
    };
    writeln!(std::io::stdout().lock(), "{text}").map_err(CliError::Output)?;
    Ok(ExitCode::SUCCESS)
}

/// `camscroll view FILE`: the text under the daemon's scroll stream ([`crate::view`]).
pub fn view(args: ViewArgs) -> Result<ExitCode, CliError> {
    let path = client_socket(args.socket)?;
    let cell = crate::view::CellSize {
        row_px: args.row_px,
        col_px: args.col_px,
    };
    crate::view::view(&args.file, &path, cell)?;
    Ok(ExitCode::SUCCESS)
}
