//! The client commands as a newcomer meets them (issue 31): what they say with no daemon or
//! without the group, where they look for the socket, a reader that quits early, `--socket`
//! on either side of `ctl`'s action, progress on a terminal only, and what the shells
//! complete.

use crate::support::*;
use std::io::Read;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

const HINT: &str = "is camscroll run going?";

fn stderr_of(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn is_root() -> bool {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() == 0 }
}

/// A daemon replaying the rectangle clip in a loop on `sock`, ready.
fn replaying(sock: &Path, extra: &[&str]) -> Process {
    let clip = fixture("rectangle.y4m");
    let mut args = vec!["--replay", clip.to_str().unwrap(), "--realtime", "--loop"];
    args.extend_from_slice(extra);
    let p = Process::daemon(&args, sock, &[]);
    wait_for(sock);
    p
}

#[test]
fn every_client_says_how_to_start_a_daemon_when_none_runs() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("none.sock");
    let s = sock.to_str().unwrap();
    let text = dir.path().join("t.txt");
    std::fs::write(&text, "hello\n").unwrap();
    let t = text.to_str().unwrap();
    // A socket file nobody listens on: refused, the same hint.
    let stale = dir.path().join("stale.sock");
    drop(std::os::unix::net::UnixListener::bind(&stale).unwrap());
    let st = stale.to_str().unwrap();
    for args in [
        vec!["watch", "--socket", s],
        vec!["ctl", "--socket", s, "status"],
        vec!["ctl", "pause", "--socket", s],
        vec!["view", t, "--socket", s],
        vec!["watch", "--socket", st],
    ] {
        let out = camscroll()
            .args(&args)
            .stdin(Stdio::null())
            .output()
            .unwrap();
        let err = stderr_of(&out);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(HINT), "{args:?}: {err}");
        assert!(err.contains("cannot connect to"), "{args:?}: {err}");
        assert_eq!(err.matches(HINT).count(), 1, "{args:?}: said twice: {err}");
    }
}

#[test]
fn permission_denied_names_the_group_to_join() {
    if !is_root() {
        skip(
            "permission_denied_names_the_group_to_join",
            "only root can run a client as another user",
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mut perm = std::fs::metadata(dir.path()).unwrap().permissions();
    std::os::unix::fs::PermissionsExt::set_mode(&mut perm, 0o755);
    std::fs::set_permissions(dir.path(), perm).unwrap();
    let sock = dir.path().join("cs.sock");
    // The socket is group daemon's (gid 1, in Debian's base passwd), mode 0660.
    let _daemon = replaying(&sock, &["--set", "server.socket_group=\"daemon\""]);
    let out = camscroll()
        .args(["ctl", "status", "--socket"])
        .arg(&sock)
        .uid(65534)
        .gid(65534)
        .output()
        .unwrap();
    let err = stderr_of(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("Permission denied"), "{err}");
    assert!(err.contains("group daemon"), "{err}");
    assert!(err.contains("usermod -aG daemon"), "{err}");
}

/// A shell script run in a mount namespace of its own, with a tmpfs over /run: the system
/// socket (/run/camscroll.sock) of this test alone.
fn in_private_run(script: &str) -> std::process::Output {
    Command::new("unshare")
        .args(["--mount", "--propagation", "private", "sh", "-euc"])
        .arg(format!("mount -t tmpfs camscroll-test /run\n{script}"))
        .env("CAMSCROLL", bin())
        .env("CLIP", fixture("rectangle.y4m"))
        .env_remove("RUST_LOG")
        .output()
        .expect("unshare runs")
}

#[test]
fn without_the_users_socket_the_clients_try_the_system_one() {
    if !is_root() {
        skip(
            "without_the_users_socket_the_clients_try_the_system_one",
            "a private /run needs root",
        );
        return;
    }
    // The system daemon on /run/camscroll.sock (nobody may connect: its group).
    let out = in_private_run(
        r#"
        "$CAMSCROLL" run --replay "$CLIP" --realtime --loop --socket /run/camscroll.sock \
            --set 'server.socket_group="65534"' 2>/dev/null &
        daemon=$!
        trap 'kill $daemon' EXIT
        i=0; while [ ! -S /run/camscroll.sock ] && [ $i -lt 200 ]; do sleep 0.1; i=$((i+1)); done
        empty=$(mktemp -d)
        # No XDG_RUNTIME_DIR, not root: the system socket, not "no socket path".
        env -u XDG_RUNTIME_DIR setpriv --reuid=65534 --regid=65534 --clear-groups \
            "$CAMSCROLL" ctl status | head -c 200; echo
        # XDG_RUNTIME_DIR without a daemon's socket in it: the system socket.
        XDG_RUNTIME_DIR=$empty "$CAMSCROLL" ctl get scroll.invert_y
        rmdir "$empty"
        "#,
    );
    let (stdout, err) = (String::from_utf8_lossy(&out.stdout), stderr_of(&out));
    assert!(out.status.success(), "{stdout}\n{err}");
    let mut lines = stdout.lines();
    assert!(
        lines.next().unwrap_or("").contains("\"status\""),
        "{stdout}\n{err}"
    );
    let invert = lines.next().unwrap_or("");
    assert!(invert == "true" || invert == "false", "{stdout}\n{err}");
}

#[test]
fn watch_into_a_reader_that_quits_ends_quietly() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let _daemon = replaying(&sock, &[]);
    let mut watch = camscroll()
        .args(["watch", "--json", "--socket"])
        .arg(&sock)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // `| head -n 3`: three lines read, then the pipe closed.
    let mut stdout = watch.stdout.take().unwrap();
    let mut got = Vec::new();
    let mut byte = [0u8; 1];
    while got.iter().filter(|&&b| b == b'\n').count() < 3 {
        assert_eq!(stdout.read(&mut byte).unwrap(), 1, "watch ended early");
        got.push(byte[0]);
    }
    drop(stdout);
    let deadline = std::time::Instant::now() + WAIT;
    let status = loop {
        if let Some(s) = watch.try_wait().unwrap() {
            break s;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "watch kept going into a closed pipe"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut err = String::new();
    watch
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert!(status.success(), "{status:?}: {err}");
    assert!(!err.contains("Broken pipe") && err.is_empty(), "{err}");
}

#[test]
fn ctl_takes_the_socket_before_or_after_its_action() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let _daemon = replaying(&sock, &[]);
    let s = sock.to_str().unwrap();
    for args in [
        ["ctl", "--socket", s, "status"],
        ["ctl", "status", "--socket", s],
    ] {
        let out = camscroll().args(args).output().unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{args:?}: {}", stderr_of(&out));
        assert!(stdout.contains("\"status\""), "{args:?}: {stdout}");
    }
    let out = camscroll()
        .args(["ctl", "get", "scroll.invert_y", "--socket", s])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr_of(&out));
}

#[test]
fn record_shows_progress_on_a_terminal_and_nothing_on_a_pipe() {
    let dir = tempfile::tempdir().unwrap();
    let clip = fixture("rectangle.y4m");
    // Piped: the summary line only, no bar, no carriage return.
    let out = camscroll()
        .args(["record", "--realtime", "--seconds", "1", "--replay"])
        .arg(&clip)
        .arg("-o")
        .arg(dir.path().join("piped.y4m"))
        .stdout(Stdio::null())
        .output()
        .unwrap();
    let err = stderr_of(&out);
    assert!(out.status.success(), "{err}");
    assert!(!err.contains('\r') && !err.contains('['), "{err:?}");
    assert!(err.contains("camscroll record:"), "{err}");
    // On a terminal (tmux): the bar, counting up to the seconds asked for.
    let tmux = Tmux::new(format!("camscroll-progress-{}", std::process::id()), "p");
    let cmd = format!(
        "{} record --realtime --seconds 4 --replay {} -o {} >/dev/null; sleep 30",
        bin().display(),
        clip.display(),
        dir.path().join("tty.y4m").display()
    );
    let out = tmux.cmd(&[
        "new-session",
        "-d",
        "-s",
        "p",
        "-x",
        "120",
        "-y",
        "10",
        &cmd,
    ]);
    assert!(out.status.success(), "{out:?}");
    let pane = tmux.wait_for("record [#");
    assert!(pane.contains("/4 s"), "{pane}");
    // Then erased, the summary in its place.
    let pane = tmux.wait_for("camscroll record:");
    assert!(!pane.contains("record [#"), "{pane}");
}

#[test]
fn the_shells_complete_option_values() {
    let bash = String::from_utf8(run_bin(&["completions", "bash"]).stdout).unwrap();
    for value in [
        "scroll", "rotate", "yuyv", "mjpeg", "paper", "keyboard", "debug",
    ] {
        assert!(bash.contains(value), "bash completion lacks {value}");
    }
    // --device completes camera nodes, not any file.
    let device = bash
        .split("--device)")
        .nth(1)
        .and_then(|arm| arm.split(";;").next())
        .expect("bash completes --device");
    assert!(device.contains("/dev/video"), "{device}");
    assert!(!device.contains("compgen -f"), "{device}");
    // And bash runs it: in a directory holding other files, no file name is offered.
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("notacamera"), "").unwrap();
    let script = dir.path().join("camscroll.bash");
    std::fs::write(&script, &bash).unwrap();
    let out = Command::new("bash")
        .current_dir(dir.path())
        .arg("-c")
        .arg(format!(
            "source {}; COMP_WORDS=(camscroll run --device ''); COMP_CWORD=3; \
             COMP_LINE='camscroll run --device '; COMP_POINT=${{#COMP_LINE}}; \
             _camscroll camscroll '' --device; printf '%s\\n' \"${{COMPREPLY[@]}}\"; \
             COMP_WORDS=(camscroll watch --streams ''); COMP_CWORD=3; \
             _camscroll camscroll '' --streams; printf '%s\\n' \"${{COMPREPLY[@]}}\"",
            script.display()
        ))
        .output()
        .unwrap();
    let offered = String::from_utf8_lossy(&out.stdout);
    assert!(!offered.contains("notacamera"), "{offered}");
    assert!(
        offered.lines().any(|l| l == "motion"),
        "{offered}\n{}",
        stderr_of(&out)
    );
    for shell in ["zsh", "fish"] {
        let text = String::from_utf8(run_bin(&["completions", shell]).stdout).unwrap();
        assert!(text.contains("/dev/video"), "{shell}: --device");
        assert!(text.contains("yuv420p"), "{shell}: --pixel-format");
    }
}
