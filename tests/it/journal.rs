//! The daemon's log lines at the journal priorities daemons use (INFO 6, ERROR 3), in
//! both ways it reaches the journal: the native protocol (a journald socket of this test's
//! own, in a private /run) and, without that socket, text on the journal stream, each line
//! prefixed with `<N>` (sd-daemon(3)).

use crate::support::{bin, fixture, skip};
use std::process::Command;

fn is_root() -> bool {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() == 0 }
}

/// Runs `script` in a mount namespace with a tmpfs over /run (root only), the daemon as
/// $CAMSCROLL, the clip as $CLIP; `run_daemon` (defined for the script) runs it for a moment
/// with stderr to $1 named as the journal stream (JOURNAL_STREAM), then stops it, and then
/// once more on a recording that does not exist (a fatal error).
fn in_private_run(script: &str) -> std::process::Output {
    let prelude = r#"
        mount -t tmpfs camscroll-test /run
        run_daemon() {
            : > "$1"
            JOURNAL_STREAM=$(stat -c '%d:%i' "$1") "$CAMSCROLL" run --replay "$CLIP" \
                --socket /run/cs.sock 2>>"$1" &
            pid=$!
            i=0; while [ ! -S /run/cs.sock ] && [ $i -lt 200 ]; do sleep 0.1; i=$((i+1)); done
            kill -TERM $pid; wait $pid || true
            JOURNAL_STREAM=$(stat -c '%d:%i' "$1") "$CAMSCROLL" run --replay /run/no-such.y4m \
                --socket /run/cs2.sock 2>>"$1" || true
        }
    "#;
    Command::new("unshare")
        .args(["--mount", "--propagation", "private", "sh", "-euc"])
        .arg(format!("{prelude}\n{script}"))
        .env("CAMSCROLL", bin())
        .env("CLIP", fixture("rectangle.y4m"))
        .env_remove("RUST_LOG")
        .output()
        .expect("unshare runs")
}

/// PRIORITY of the first journal entry (export-like "KEY=VALUE" lines, entries split by an
/// empty line) whose MESSAGE contains `what`.
fn priority_of<'a>(entries: &'a str, what: &str) -> Option<&'a str> {
    entries.split("\n\n").find_map(|e| {
        e.lines()
            .any(|l| l.starts_with("MESSAGE=") && l.contains(what))
            .then(|| e.lines().find_map(|l| l.strip_prefix("PRIORITY=")))
            .flatten()
    })
}

#[test]
fn info_is_priority_6_through_the_journals_socket() {
    if !is_root() {
        skip(
            "info_is_priority_6_through_the_journals_socket",
            "a private /run needs root",
        );
        return;
    }
    // A journald of the test's own: every datagram's fields, one entry per datagram.
    let out = in_private_run(
        r#"
        mkdir -p /run/systemd/journal
        python3 -c '
import socket, sys
s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
s.bind("/run/systemd/journal/socket")
open("/run/ready", "w").close()
s.settimeout(30)
with open("/run/entries", "wb") as out:
    while True:
        data = s.recv(1 << 20)
        if data == b"END":
            break
        # The native protocol: KEY=VALUE lines, or KEY, newline, a 64-bit little-endian
        # length and the value (for values with newlines); one entry per datagram.
        i = 0
        while i < len(data):
            nl = data.index(b"\n", i)
            eq = data.find(b"=", i, nl)
            if eq >= 0:
                out.write(data[i:nl] + b"\n")
                i = nl + 1
            else:
                n = int.from_bytes(data[nl + 1:nl + 9], "little")
                value = data[nl + 9:nl + 9 + n].replace(b"\n", b" ")
                out.write(data[i:nl] + b"=" + value + b"\n")
                i = nl + 9 + n + 1
        if data:
            out.write(b"\n")
            out.flush()
' &
        j=$!
        i=0; while [ ! -e /run/ready ] && [ $i -lt 200 ]; do sleep 0.1; i=$((i+1)); done
        run_daemon /run/stderr
        python3 -c 'import socket; s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM); s.sendto(b"END", "/run/systemd/journal/socket")'
        wait $j
        cat /run/entries
        echo "== stderr"
        cat /run/stderr
        "#,
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stdout}\n{stderr}");
    let (entries, text) = stdout.split_once("== stderr").unwrap();
    assert!(entries.contains("SYSLOG_IDENTIFIER=camscroll"), "{entries}");
    assert_eq!(priority_of(entries, "listening"), Some("6"), "{entries}");
    assert_eq!(
        priority_of(entries, "shutting down"),
        Some("6"),
        "{entries}"
    );
    assert_eq!(priority_of(entries, "no-such.y4m"), Some("3"), "{entries}");
    // Nothing went to the text stream besides.
    assert!(!text.contains("listening"), "{text}");
}

#[test]
fn without_the_journals_socket_each_line_starts_with_its_priority() {
    if !is_root() {
        skip(
            "without_the_journals_socket_each_line_starts_with_its_priority",
            "a private /run needs root",
        );
        return;
    }
    let out = in_private_run("run_daemon /run/stderr\ncat /run/stderr");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let line = |what: &str| {
        text.lines()
            .find(|l| l.contains(what))
            .unwrap_or_else(|| panic!("no line with {what}: {text}"))
    };
    assert!(line("listening").starts_with("<6>"), "{text}");
    assert!(line("no-such.y4m").starts_with("<3>"), "{text}");
    // No colours, no timestamp of its own (the journal stamps lines).
    assert!(!text.contains('\x1b'), "{text}");
    assert!(!line("listening").starts_with("<6>20"), "{text}");
}
