//! A camscroll client in Rust using the library's protocol types: subscribes to the scroll and
//! status streams and prints each delta with the running total.
//!
//! `cargo run --example client -- [SOCKET]` (default `$XDG_RUNTIME_DIR/camscroll.sock`).

use camscroll::protocol::{ClientCommand, ScrollMode, ServerMessage, StreamKind};
use std::io::{BufRead, BufReader, Write};
use std::os::unix::net::UnixStream;
use std::path::PathBuf;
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
            eprintln!("client: {}: {e}", path.display());
            ExitCode::FAILURE
        }
    }
}

fn run(path: &std::path::Path) -> std::io::Result<()> {
    let mut stream = UnixStream::connect(path)?;
    let subscribe = ClientCommand::Subscribe {
        streams: vec![StreamKind::Scroll, StreamKind::Status],
        mode: ScrollMode::Stream,
    };
    writeln!(stream, "{}", serde_json::to_string(&subscribe)?)?;
    let (mut x, mut y) = (0.0, 0.0);
    for line in BufReader::new(stream).lines() {
        match serde_json::from_str::<ServerMessage>(&line?) {
            Ok(ServerMessage::Scroll(s)) => {
                x += s.dx;
                y += s.dy;
                println!("scroll {:+.2} {:+.2} total {x:+.2} {y:+.2}", s.dx, s.dy);
            }
            Ok(ServerMessage::Status(s)) => {
                println!("status {} {}", s.state.name(), s.reason.unwrap_or_default());
            }
            Ok(_) => {}
            // A message type newer than this client: skip it.
            Err(_) => {}
        }
    }
    Ok(())
}
