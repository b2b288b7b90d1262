//! The binary under a service manager's protocols: readiness and watchdog through
//! NOTIFY_SOCKET, socket activation through systemd-socket-activate, SIGHUP reload, SIGTERM
//! with a client that does not read; and the shipped units through systemd-analyze verify.

use crate::support::*;
use std::os::unix::net::{UnixDatagram, UnixStream};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn ctl(sock: &Path, args: &[&str]) -> std::process::Output {
    camscroll()
        .arg("ctl")
        .arg("--socket")
        .arg(sock)
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn the_shipped_units_pass_systemd_analyze_verify() {
    let dir = tempfile::tempdir().unwrap();
    let exe = bin();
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

/// Issue 28 finding 11d: the user units are hardened as far as a user manager allows
/// (`systemd-analyze --user security` rated them 8.3-8.5 EXPOSED), at most 5.0, and the figure
/// their comment gives is the one measured.
#[test]
fn the_user_units_are_hardened_as_far_as_a_user_manager_allows() {
    let dir = tempfile::tempdir().unwrap();
    let runtime = dir.path().join("run");
    std::fs::create_dir(&runtime).unwrap();
    for name in ["camscroll.service", "camscroll-wheel.service"] {
        let text = std::fs::read_to_string(root().join("systemd/user").join(name)).unwrap();
        let unit = dir.path().join(name);
        std::fs::write(
            &unit,
            text.replace("/usr/bin/camscroll", bin().to_str().unwrap()),
        )
        .unwrap();
        let out = Command::new("systemd-analyze")
            .args(["security", "--offline=yes", "--user", "--no-pager"])
            .arg(&unit)
            .env("XDG_RUNTIME_DIR", &runtime)
            .output()
            .expect("systemd-analyze (Debian package systemd) must be installed");
        let report = String::from_utf8_lossy(&out.stdout);
        let mark = format!("Overall exposure level for {name}: ");
        let score: f64 = report
            .lines()
            .find_map(|l| l.split_once(&mark))
            .and_then(|(_, rest)| rest.split_whitespace().next())
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| {
                panic!(
                    "{name}: no exposure level in: {report}{}",
                    String::from_utf8_lossy(&out.stderr)
                )
            });
        assert!(score <= 5.0, "{name}: exposure {score}: {report}");
        assert!(
            text.contains(&format!("security: {score:.1};")),
            "{name}: its comment does not give the measured exposure {score:.1}"
        );
        for line in [
            "PrivateUsers=yes",
            "ProtectSystem=strict",
            "CapabilityBoundingSet=",
        ] {
            assert!(text.contains(line), "{name} lacks {line}");
        }
    }
}

#[test]
fn readiness_status_watchdog_reload_and_stopping_reach_the_notify_socket() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let notify_path = dir.path().join("notify.sock");
    let notify = UnixDatagram::bind(&notify_path).unwrap();
    notify.set_read_timeout(Some(WAIT)).unwrap();
    let mut daemon = Process::daemon(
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

    daemon.signal(libc::SIGHUP);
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
    daemon.signal(libc::SIGTERM);
    let mut seen = String::new();
    while !seen.contains("STOPPING=1") {
        seen.push_str(&recv());
    }
    let status = daemon.wait_exit(WAIT);
    assert!(status.success(), "{status:?}: {}", daemon.stderr());
}

#[test]
fn socket_activation_serves_the_passed_socket_and_leaves_it_to_its_owner() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("activated.sock");
    let mut activator = Process::spawn(
        Command::new("systemd-socket-activate")
            .arg("-l")
            .arg(&sock)
            .arg(bin())
            .args([
                "run",
                "--replay",
                fixture("rectangle.y4m").to_str().unwrap(),
                "--realtime",
                "--loop",
            ])
            .stderr(Stdio::piped()),
    );
    wait_for(&sock);
    // The first connection starts the daemon on the passed listener.
    let mut c = BlockingClient::connect(&sock);
    let hello = c.next().unwrap();
    assert_eq!(hello["type"], "hello", "{hello}");
    c.request(r#"{"cmd":"subscribe","streams":["scroll"]}"#);
    c.next_of("scroll");
    let status = ctl(&sock, &["status"]);
    assert!(status.status.success(), "{status:?}");
    activator.signal(libc::SIGTERM);
    let exit = activator.wait_exit(WAIT);
    let log = activator.stderr();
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
    let mut daemon = Process::daemon(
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
    let mut watcher = BlockingClient::connect(&sock);
    watcher.request(r#"{"cmd":"subscribe","streams":["status"]}"#);
    watcher.next_of("ack");
    let get = |key: &str| {
        let out = ctl(&sock, &["get", key]);
        assert!(out.status.success(), "{out:?}");
        String::from_utf8(out.stdout).unwrap().trim().to_string()
    };
    assert_eq!(get("scroll.scale_x"), "1.0");

    // A valid change, and one that needs a restart (kept at its running value).
    std::fs::write(&config, "[scroll]\nscale_x = 2.5\n[source]\nwidth = 320\n").unwrap();
    daemon.signal(libc::SIGHUP);
    let m = watcher.next_where("the reload", |m| m["type"] == "settings");
    assert_eq!(m["reason"], "reload", "{m}");
    assert_eq!(m["changed"], serde_json::json!(["scroll.scale_x"]), "{m}");
    assert_eq!(get("scroll.scale_x"), "2.5");
    assert_eq!(get("source.width"), "640");

    // An invalid file: the reason is told, the running settings stay.
    std::fs::write(&config, "[scroll]\nscale_x = \"fast\"\n").unwrap();
    daemon.signal(libc::SIGHUP);
    let e = watcher.next_where("the rejection", |m| m["type"] == "error");
    assert_eq!(e["code"], "config_error", "{e}");
    assert!(
        e["message"].as_str().unwrap().contains("scroll.scale_x"),
        "{e}"
    );
    assert_eq!(get("scroll.scale_x"), "2.5");
    std::fs::remove_file(&config).unwrap();
    daemon.signal(libc::SIGHUP);
    watcher.next_where("the rejection", |m| m["type"] == "error");
    assert_eq!(get("scroll.scale_x"), "2.5");

    daemon.signal(libc::SIGTERM);
    let status = daemon.wait_exit(WAIT);
    let log = daemon.stderr();
    assert!(status.success(), "{status:?}: {log}");
    assert!(log.contains("take effect on restart only"), "{log}");
    assert!(log.contains("configuration rejected"), "{log}");
}

/// A client that never reads does not hold up the shutdown (its goodbye has a deadline).
/// (How long SIGTERM to exit takes: `cargo bench --bench perf`.)
#[test]
fn sigterm_stops_even_with_a_client_that_never_reads() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let rect = fixture("rectangle.y4m");
    let mut daemon = Process::daemon(&["--replay", rect.to_str().unwrap(), "--loop"], &sock, &[]);
    wait_for(&sock);
    // Subscribed to everything at full replay speed, never reading: its socket fills.
    let mut stuck = BlockingClient::connect(&sock);
    stuck.request(r#"{"cmd":"subscribe"}"#);
    let mut watcher = BlockingClient::connect(&sock);
    watcher.request(r#"{"cmd":"subscribe","streams":["status"]}"#);
    watcher.next_of("ack");
    // The stuck client's queue has overflowed once the daemon has sent it more lines than its
    // socket and queue hold: wait for a thousand frames.
    let deadline = Instant::now() + WAIT;
    loop {
        let mut c = BlockingClient::connect(&sock);
        c.request(r#"{"cmd":"status"}"#);
        let st = c.next_of("status");
        if st["frames"].as_u64().unwrap() >= 1000 {
            break;
        }
        assert!(Instant::now() < deadline, "the replay stalled: {st}");
        std::thread::sleep(Duration::from_millis(20));
    }
    daemon.signal(libc::SIGTERM);
    // A hang bound only.
    let status = daemon.wait_exit(Duration::from_secs(10));
    assert!(status.success(), "{status:?}: {}", daemon.stderr());
    // Whatever statuses came first, `stopping` is the last line.
    watcher.next_state("stopping");
    assert!(watcher.next().is_none(), "closed after stopping");
    assert!(!sock.exists(), "socket file removed");
    drop(stuck);
}
