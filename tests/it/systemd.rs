//! The binary under a service manager's protocols: readiness and watchdog through
//! NOTIFY_SOCKET, socket activation through systemd-socket-activate, SIGHUP reload, SIGTERM
//! with a client that does not read; and the shipped units through systemd-analyze verify.

use crate::common::*;
use crate::socket::{Killer, wait_for};
use serde_json::Value;
use std::io::{BufRead, BufReader, Read, Write};
use std::os::unix::net::{UnixDatagram, UnixStream};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const WAIT: Duration = Duration::from_secs(20);

fn exe() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_camscroll"))
}

fn signal(child: &mut std::process::Child, sig: i32) {
    // SAFETY: kill has no memory preconditions; the pid is our live child.
    unsafe { libc::kill(child.id() as i32, sig) };
}

fn wait_exit(child: &mut std::process::Child, within: Duration) -> std::process::ExitStatus {
    let deadline = Instant::now() + within;
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        assert!(Instant::now() < deadline, "the daemon did not exit");
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn stderr_of(child: &mut std::process::Child) -> String {
    let mut s = String::new();
    if let Some(mut e) = child.stderr.take() {
        let _ = e.read_to_string(&mut s);
    }
    s
}

/// A line-reading client of the daemon's socket (blocking, with a timeout).
struct LineClient {
    reader: BufReader<UnixStream>,
    stream: UnixStream,
}

impl LineClient {
    fn connect(path: &Path) -> LineClient {
        let stream = UnixStream::connect(path).unwrap();
        stream.set_read_timeout(Some(WAIT)).unwrap();
        LineClient {
            reader: BufReader::new(stream.try_clone().unwrap()),
            stream,
        }
    }

    fn send(&mut self, line: &str) {
        self.stream
            .write_all(format!("{line}\n").as_bytes())
            .unwrap();
    }

    fn next(&mut self) -> Option<Value> {
        let mut line = String::new();
        match self.reader.read_line(&mut line) {
            Ok(0) => None,
            Ok(_) => Some(serde_json::from_str(&line).unwrap()),
            Err(e) => panic!("no message within the timeout: {e}"),
        }
    }

    fn next_where(&mut self, what: &str, pred: impl Fn(&Value) -> bool) -> Value {
        loop {
            let m = self
                .next()
                .unwrap_or_else(|| panic!("closed before {what}"));
            if pred(&m) {
                return m;
            }
        }
    }
}

fn ctl(sock: &Path, args: &[&str]) -> std::process::Output {
    Command::new(exe())
        .arg("ctl")
        .arg("--socket")
        .arg(sock)
        .args(args)
        .output()
        .unwrap()
}

fn spawn_daemon(args: &[&str], sock: &Path, envs: &[(&str, &str)]) -> Killer {
    let mut cmd = Command::new(exe());
    cmd.arg("run")
        .args(args)
        .arg("--socket")
        .arg(sock)
        .stderr(Stdio::piped());
    for (k, v) in envs {
        cmd.env(k, v);
    }
    Killer(Some(cmd.spawn().unwrap()))
}

#[test]
fn the_shipped_units_pass_systemd_analyze_verify() {
    let dir = tempfile::tempdir().unwrap();
    let exe = exe();
    let copy = |from: &Path, to: &Path| {
        let text = std::fs::read_to_string(from).unwrap();
        assert!(text.contains("/usr/bin/camscroll") || from.extension().unwrap() == "socket");
        // verify checks that ExecStart's program exists: point it at the built binary.
        std::fs::write(
            to,
            text.replace("/usr/bin/camscroll", exe.to_str().unwrap()),
        )
        .unwrap();
    };
    let verify = |args: &[&str], units: &[PathBuf], runtime: &Path| {
        let out = Command::new("systemd-analyze")
            .args(args)
            .arg("verify")
            .arg("--man=no")
            .args(units)
            .env("XDG_RUNTIME_DIR", runtime)
            .output()
            .expect("systemd-analyze (Debian package systemd) must be installed");
        let text = format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(out.status.success(), "{units:?}: {text}");
        // verify only warns about unknown keys and bad values: any output is a finding.
        assert!(text.trim().is_empty(), "{units:?}: {text}");
    };
    let runtime = dir.path().join("run");
    std::fs::create_dir(&runtime).unwrap();
    for (sub, flags) in [("", &[][..]), ("user", &["--user"][..])] {
        let out = dir.path().join(if sub.is_empty() { "system" } else { sub });
        std::fs::create_dir(&out).unwrap();
        let mut units = Vec::new();
        for name in ["camscroll.socket", "camscroll.service"] {
            let to = out.join(name);
            copy(&root().join("systemd").join(sub).join(name), &to);
            units.push(to);
        }
        verify(flags, &units, &runtime);
    }
    // The hardening the issue asks for is really there.
    let unit = std::fs::read_to_string(root().join("systemd/camscroll.service")).unwrap();
    for line in [
        "Type=notify",
        "DynamicUser=yes",
        "SupplementaryGroups=video",
        "DeviceAllow=char-video4linux rw",
        "After=modprobe@videodev.service",
        "ProtectSystem=strict",
        "WatchdogSec=",
        "ExecReload=",
    ] {
        assert!(unit.contains(line), "camscroll.service lacks {line}");
    }
    assert!(!unit.contains("PrivateDevices=yes"));
    let socket = std::fs::read_to_string(root().join("systemd/camscroll.socket")).unwrap();
    assert!(socket.contains("SocketMode=0660") && socket.contains("SocketGroup=camscroll"));
}

#[test]
fn readiness_status_watchdog_reload_and_stopping_reach_the_notify_socket() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let notify_path = dir.path().join("notify.sock");
    let notify = UnixDatagram::bind(&notify_path).unwrap();
    notify.set_read_timeout(Some(WAIT)).unwrap();
    let mut daemon = spawn_daemon(
        &[
            "--replay",
            fixture("rectangle.y4m").to_str().unwrap(),
            "--realtime",
            "--loop",
        ],
        &sock,
        &[
            ("NOTIFY_SOCKET", notify_path.to_str().unwrap()),
            ("WATCHDOG_USEC", "100000"),
        ],
    );
    let recv = || {
        let mut buf = [0u8; 4096];
        let n = notify.recv(&mut buf).expect("a notification");
        String::from_utf8_lossy(&buf[..n]).into_owned()
    };
    // READY=1 comes once the socket accepts connections.
    let first = recv();
    assert!(first.contains("READY=1\n"), "{first:?}");
    UnixStream::connect(&sock).expect("listening when READY=1 is sent");
    let (mut watchdog, mut tracking) = (0, false);
    let deadline = Instant::now() + WAIT;
    while (watchdog < 5 || !tracking) && Instant::now() < deadline {
        let m = recv();
        watchdog += m.matches("WATCHDOG=1").count();
        tracking |= m.contains("STATUS=tracking");
    }
    assert!(
        watchdog >= 5 && tracking,
        "{watchdog} pings, tracking {tracking}"
    );

    signal(daemon.child(), libc::SIGHUP);
    let mut seen = String::new();
    while !seen.contains("RELOADING=1")
        || !seen
            .split("RELOADING=1")
            .nth(1)
            .unwrap()
            .contains("READY=1")
    {
        seen.push_str(&recv());
    }
    signal(daemon.child(), libc::SIGTERM);
    let mut seen = String::new();
    while !seen.contains("STOPPING=1") {
        seen.push_str(&recv());
    }
    let status = wait_exit(daemon.child(), WAIT);
    assert!(
        status.success(),
        "{status:?}: {}",
        stderr_of(daemon.child())
    );
}

#[test]
fn socket_activation_serves_the_passed_socket_and_leaves_it_to_its_owner() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("activated.sock");
    let mut activator = Killer(Some(
        Command::new("systemd-socket-activate")
            .arg("-l")
            .arg(&sock)
            .arg(exe())
            .args([
                "run",
                "--replay",
                fixture("rectangle.y4m").to_str().unwrap(),
                "--realtime",
                "--loop",
            ])
            .stderr(Stdio::piped())
            .spawn()
            .expect("systemd-socket-activate (Debian package systemd) must be installed"),
    ));
    wait_for(&sock);
    // The first connection starts the daemon on the passed listener.
    let mut c = LineClient::connect(&sock);
    let hello = c.next().unwrap();
    assert_eq!(hello["type"], "hello", "{hello}");
    c.send(r#"{"cmd":"subscribe","streams":["scroll"]}"#);
    c.next_where("a scroll", |m| m["type"] == "scroll");
    let status = ctl(&sock, &["status"]);
    assert!(status.status.success(), "{status:?}");
    signal(activator.child(), libc::SIGTERM);
    let exit = wait_exit(activator.child(), WAIT);
    let log = stderr_of(activator.child());
    assert!(exit.success(), "{exit:?}: {log}");
    assert!(log.contains("activated=true"), "{log}");
    // systemd owns the socket file: the daemon does not remove it.
    assert!(sock.exists());
}

#[test]
fn sighup_reloads_the_config_and_a_bad_one_is_rejected() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let config = dir.path().join("camscroll.toml");
    std::fs::write(&config, "[scroll]\nscale_x = 1.0\n").unwrap();
    let mut daemon = spawn_daemon(
        &[
            "--config",
            config.to_str().unwrap(),
            "--replay",
            fixture("rectangle.y4m").to_str().unwrap(),
            "--realtime",
            "--loop",
        ],
        &sock,
        &[],
    );
    wait_for(&sock);
    let mut watcher = LineClient::connect(&sock);
    watcher.send(r#"{"cmd":"subscribe","streams":["status"]}"#);
    watcher.next_where("the ack", |m| m["type"] == "ack");
    let get = |key: &str| {
        let out = ctl(&sock, &["get", key]);
        assert!(out.status.success(), "{out:?}");
        String::from_utf8(out.stdout).unwrap().trim().to_string()
    };
    assert_eq!(get("scroll.scale_x"), "1.0");

    // A valid change, and one that needs a restart (kept at its running value).
    std::fs::write(&config, "[scroll]\nscale_x = 2.5\n[source]\nwidth = 320\n").unwrap();
    signal(daemon.child(), libc::SIGHUP);
    let m = watcher.next_where("the reload", |m| m["type"] == "settings");
    assert_eq!(m["reason"], "reload", "{m}");
    assert_eq!(m["changed"], serde_json::json!(["scroll.scale_x"]), "{m}");
    assert_eq!(get("scroll.scale_x"), "2.5");
    assert_eq!(get("source.width"), "640");

    // An invalid file: the reason is told, the running settings stay.
    std::fs::write(&config, "[scroll]\nscale_x = \"fast\"\n").unwrap();
    signal(daemon.child(), libc::SIGHUP);
    let e = watcher.next_where("the rejection", |m| m["type"] == "error");
    assert_eq!(e["code"], "config_error", "{e}");
    assert!(
        e["message"].as_str().unwrap().contains("scroll.scale_x"),
        "{e}"
    );
    assert_eq!(get("scroll.scale_x"), "2.5");
    std::fs::remove_file(&config).unwrap();
    signal(daemon.child(), libc::SIGHUP);
    watcher.next_where("the rejection", |m| m["type"] == "error");
    assert_eq!(get("scroll.scale_x"), "2.5");

    signal(daemon.child(), libc::SIGTERM);
    let status = wait_exit(daemon.child(), WAIT);
    let log = stderr_of(daemon.child());
    assert!(status.success(), "{status:?}: {log}");
    assert!(log.contains("take effect on restart only"), "{log}");
    assert!(log.contains("configuration rejected"), "{log}");
}

#[test]
fn sigterm_stops_within_a_second_even_with_a_client_that_never_reads() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let mut daemon = spawn_daemon(
        &[
            "--replay",
            fixture("rectangle.y4m").to_str().unwrap(),
            "--loop",
        ],
        &sock,
        &[],
    );
    wait_for(&sock);
    // Subscribed to everything at full replay speed, never reading: its socket fills.
    let mut stuck = UnixStream::connect(&sock).unwrap();
    stuck.write_all(b"{\"cmd\":\"subscribe\"}\n").unwrap();
    let mut watcher = LineClient::connect(&sock);
    watcher.send(r#"{"cmd":"subscribe","streams":["status"]}"#);
    watcher.next_where("the ack", |m| m["type"] == "ack");
    std::thread::sleep(Duration::from_millis(500));
    let t0 = Instant::now();
    signal(daemon.child(), libc::SIGTERM);
    let status = wait_exit(daemon.child(), Duration::from_secs(10));
    let took = t0.elapsed();
    assert!(
        status.success(),
        "{status:?}: {}",
        stderr_of(daemon.child())
    );
    assert!(took < Duration::from_secs(1), "took {took:?}");
    let bye = watcher.next_where("stopping", |m| m["type"] == "status");
    assert_eq!(bye["state"], "stopping", "{bye}");
    assert!(watcher.next().is_none(), "closed after stopping");
    assert!(!sock.exists(), "socket file removed");
    drop(stuck);
}
