//! A camscroll client in Rust using only the protocol crate (camscroll-protocol: its types and
//! its Connection): subscribes to the scroll and status streams and prints each delta with the
//! running total.
//!
//! `cargo run --example client -- [SOCKET]` (default `$XDG_RUNTIME_DIR/camscroll.sock`).

use camscroll_protocol::{
    ClientCommand, ClientError, Connection, ScrollMode, ServerMessage, StreamKind,
};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

fn main() -> ExitCode {
    let path = std::env::args_os()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(std::env::var_os("XDG_RUNTIME_DIR").unwrap_or_else(|| "/run".into()))
                .join("camscroll.sock")
        });
    match run(&path) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // The error names the socket.
            eprintln!("client: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(path: &Path) -> Result<(), ClientError> {
    let mut conn = Connection::connect(path)?;
    conn.send(&ClientCommand::Subscribe {
        streams: vec![StreamKind::Scroll, StreamKind::Status],
        mode: ScrollMode::Stream,
    })?;
    let (mut x, mut y) = (0.0, 0.0);
    // Message types newer than this client are skipped.
    for msg in conn.messages() {
        match msg? {
            ServerMessage::Scroll(s) => {
                x += s.dx;
                y += s.dy;
                println!("scroll {:+.2} {:+.2} total {x:+.2} {y:+.2}", s.dx, s.dy);
            }
            ServerMessage::Status(s) => {
                println!("status {} {}", s.state.name(), s.reason.unwrap_or_default());
            }
            _ => {}
        }
    }
    Ok(())
}
