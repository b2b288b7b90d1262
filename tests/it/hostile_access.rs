//! Issue 13, part A: a hostile local user against the control plane. Who may steer (findings
//! 1 and 11), a fair share of the slots (finding 2), the socket's creation (finding 4) and a
//! daemon out of file descriptors (finding 14).
//!
//! The second user is `nobody` (uid 65534, group nogroup), reached by running the client
//! (the binary, or /usr/bin/python3 for raw connections) with `Command::uid`; that needs root,
//! and the tests that need it say they are skipped otherwise. The daemon under test gives its
//! socket to group nogroup so that nobody may open it.

use crate::support::{
    Client, Process, TestDaemon, TestSettings, WAIT, bin, camscroll, command, fixture, subscribed,
    wait_for,
};
use std::io::{BufRead, BufReader};
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Duration;
use tokio::io::{AsyncBufReadExt, AsyncWriteExt};

const NOBODY: u32 = 65534;
/// The socket's group: nobody's, so that the second user may connect.
const NOBODY_GROUP: &str = "server.socket_group=\"65534\"";

/// Whether the tests can act as a second user (root here), saying so when they cannot.
fn second_user_available(test: &str) -> bool {
    crate::support::needs_root(test, "only root can run a client as another user")
}

/// A directory nobody may traverse (not writable by others).
fn open_dir() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::set_permissions(dir.path(), PermissionsExt::from_mode(0o755)).unwrap();
    dir
}

/// `camscroll ctl --socket SOCK ARGS` as nobody.
fn ctl_as_nobody(sock: &Path, args: &[&str]) -> Output {
    camscroll()
        .args(["ctl", "--socket"])
        .arg(sock)
        .args(args)
        .uid(NOBODY)
        .gid(NOBODY)
        .output()
        .unwrap()
}

async fn ctl_as_nobody_async(sock: &Path, args: &[&str]) -> Output {
    let (sock, args) = (
        sock.to_path_buf(),
        args.iter().map(|a| a.to_string()).collect::<Vec<_>>(),
    );
    tokio::task::spawn_blocking(move || {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        ctl_as_nobody(&sock, &args)
    })
    .await
    .unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Finding 1: a client that may connect may not steer. nobody reads (status, get, a
/// subscription) but gets `forbidden` for pause and set, and nothing changes; the owner
/// (root here) steers.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_reading_client_cannot_steer_and_still_reads() {
    if !second_user_available("a_reading_client_cannot_steer_and_still_reads") {
        return;
    }
    let dir = open_dir();
    let sock = dir.path().join("cs.sock");
    let daemon = TestDaemon::live(&sock, "rest.y4m", &[NOBODY_GROUP]).await;
    for args in [
        &["pause"][..],
        &["set", "scroll.scale_x=3"],
        &["toggle"],
        &["recenter"],
    ] {
        let out = ctl_as_nobody_async(&sock, args).await;
        let stderr = text(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(stderr.contains("forbidden"), "{args:?}: {stderr}");
        assert!(
            stderr.contains(&format!("'{}'", args[0])),
            "{args:?}: {stderr}"
        );
    }
    let get = command(&sock, r#"{"cmd":"get"}"#).await;
    assert_eq!(get["settings"]["scroll"]["scale_x"], 1.0, "{get}");
    let status = command(&sock, r#"{"cmd":"status"}"#).await;
    assert_ne!(status["state"], "paused", "{status}");

    let out = ctl_as_nobody_async(&sock, &["status"]).await;
    assert!(out.status.success(), "{}", text(&out.stderr));
    let out = ctl_as_nobody_async(&sock, &["get", "scroll.scale_x"]).await;
    assert_eq!(text(&out.stdout).trim(), "1.0", "{}", text(&out.stderr));
    let line = watch_as_nobody(&sock).await;
    assert!(line.contains("\"type\":\"status\""), "{line}");

    let mut owner = Client::greeted(&sock).await;
    owner.request(r#"{"cmd":"pause"}"#).await;
    assert_eq!(owner.next_of("ack").await["cmd"], "pause");
    daemon.stop().await;
}

/// nobody's `camscroll watch --json --streams status`: its first status line.
async fn watch_as_nobody(sock: &Path) -> String {
    let sock = sock.to_path_buf();
    tokio::task::spawn_blocking(move || {
        let mut cmd = camscroll();
        cmd.args(["watch", "--json", "--streams", "status", "--socket"])
            .arg(&sock)
            .uid(NOBODY)
            .gid(NOBODY)
            .stdout(Stdio::piped());
        let mut watch = Process::spawn(&mut cmd);
        let out = watch.child().stdout.take().unwrap();
        let line = BufReader::new(out)
            .lines()
            .map_while(Result::ok)
            .find(|l| l.contains("\"type\":\"status\"") || l.contains("\"type\":\"error\""));
        line.unwrap_or_default()
    })
    .await
    .unwrap()
}

/// Findings 1 and 11: no client, root included, changes `server.*` live (limits, access
/// rules, the socket), in either spelling; a key pinned by `--set` is refused naming the pin
/// (it was `changed: []` with exit 0).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn server_settings_and_pinned_keys_never_change_from_a_client() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let daemon = TestDaemon::live(&sock, "rest.y4m", &["scroll.scale_x=2"]).await;
    for settings in [
        r#"{"server.allow_uids":[]}"#,
        r#"{"server.max_clients":1}"#,
        r#"{"server.client_queue":1048576}"#,
        r#"{"server":{"socket":"/tmp/x.sock"}}"#,
        r#"{"server":{"allow_gids":[1]}}"#,
    ] {
        let reply = command(&sock, &format!(r#"{{"cmd":"set","settings":{settings}}}"#)).await;
        assert_eq!(reply["code"], "invalid_setting", "{settings}: {reply}");
        let message = reply["message"].as_str().unwrap();
        assert!(message.contains("never change from a client"), "{message}");
        assert!(message.contains("SIGHUP"), "{message}");
    }
    let get = command(&sock, r#"{"cmd":"get"}"#).await;
    assert_eq!(get["settings"]["server"]["max_clients"], 256, "{get}");
    assert_eq!(
        get["settings"]["server"]["allow_uids"],
        serde_json::json!([])
    );

    let out = camscroll()
        .args(["ctl", "--socket"])
        .arg(&sock)
        .args(["set", "scroll.scale_x=3"])
        .output()
        .unwrap();
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("scroll.scale_x"), "{stderr}");
    assert!(stderr.contains("--set scroll.scale_x=2"), "{stderr}");
    let get = command(&sock, r#"{"cmd":"get"}"#).await;
    assert_eq!(get["settings"]["scroll"]["scale_x"], 2.0, "{get}");
    // Its neighbours still change live.
    let reply = command(&sock, r#"{"cmd":"set","settings":{"scroll.scale_y":3}}"#).await;
    assert_eq!(
        reply["changed"],
        serde_json::json!(["scroll.scale_y"]),
        "{reply}"
    );
    daemon.stop().await;
}

/// Finding 1: one setting cannot make the queues take unbounded memory.
#[test]
fn the_queues_are_bounded_in_validation() {
    use camscroll::config::{Overrides, from_str};
    for (text, key) in [
        ("[server]\nclient_queue = 1048576\n", "server.client_queue"),
        ("[server]\nmax_clients = 65536\n", "server.max_clients"),
        (
            "[server]\nclient_queue = 4096\nmax_clients = 256\n",
            "server.client_queue",
        ),
        ("[server]\nidle_timeout_s = 0\n", "server.idle_timeout_s"),
        (
            "[server]\nmax_clients_per_uid = 0\n",
            "server.max_clients_per_uid",
        ),
    ] {
        let e = from_str(text, "t.toml", &Overrides::default()).unwrap_err();
        assert!(e.to_string().contains(key), "{text}: {e}");
    }
    let ok = "[server]\nclient_queue = 1024\nmax_clients = 256\n";
    assert!(from_str(ok, "t.toml", &Overrides::default()).is_ok());
}

/// A python script run as nobody: `hold N` opens N connections, sends one byte on each,
/// prints how many got `hello` and how many `too_many_clients`, and holds them until its stdin
/// closes.
const HOLDER: &str = r#"
import json, socket, sys
path, n = sys.argv[1], int(sys.argv[2])
held = []
for _ in range(n):
    s = socket.socket(socket.AF_UNIX)
    s.settimeout(20)
    s.connect(path)
    try:
        s.sendall(b"{")
    except OSError:
        pass  # refused and closed already: its error is still to be read
    held.append((s, s.makefile("rb")))
firsts = [json.loads(f.readline() or b"{}") for s, f in held]
hello = sum(1 for m in firsts if m.get("type") == "hello")
full = sum(1 for m in firsts if m.get("code") == "too_many_clients")
print(hello, full, flush=True)
sys.stdin.read()
"#;

/// nobody holding `n` connections to `sock`: (the process, hellos, refusals).
fn hold_as_nobody(dir: &Path, sock: &Path, n: usize) -> Option<(Process, usize, usize)> {
    let python = Path::new("/usr/bin/python3");
    if !python.exists() {
        crate::support::skip(
            "hostile_access",
            "no /usr/bin/python3 to hold connections as nobody",
        );
        return None;
    }
    let script = dir.join("hold.py");
    std::fs::write(&script, HOLDER).unwrap();
    let mut cmd = Command::new(python);
    cmd.arg(&script)
        .arg(sock)
        .arg(n.to_string())
        .uid(NOBODY)
        .gid(NOBODY)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped());
    let mut holder = Process::spawn(&mut cmd);
    let mut line = String::new();
    BufReader::new(holder.child().stdout.as_mut().unwrap())
        .read_line(&mut line)
        .unwrap();
    let counts: Vec<usize> = line
        .split_whitespace()
        .map(|n| n.parse().unwrap())
        .collect();
    assert_eq!(counts.len(), 2, "the holder said {line:?}");
    Some((holder, counts[0], counts[1]))
}

/// The owner's `ctl status` (root here, the daemon's own user).
fn owner_status(sock: &Path) -> Output {
    camscroll()
        .args(["ctl", "--socket"])
        .arg(sock)
        .arg("status")
        .output()
        .unwrap()
}

/// Finding 2: 256 idle connections of one other user (one byte each) no longer fill every
/// slot: that user gets `server.max_clients_per_uid` of them; with a cap as large as the
/// slots, it still never gets the ones kept for control users; the owner's `ctl` works
/// throughout. The refusals are logged rate-limited (finding 14): one line, then a count.
#[test]
fn idle_connections_of_another_user_never_lock_the_owner_out() {
    if !second_user_available("idle_connections_of_another_user_never_lock_the_owner_out") {
        return;
    }
    for (per_uid, expect_hello) in [(None, 32), (Some(256), 252)] {
        let dir = open_dir();
        let sock = dir.path().join("cs.sock");
        let mut args = vec!["--replay", fixture_str("rest.y4m"), "--realtime", "--loop"];
        args.extend(["--set", NOBODY_GROUP, "--set", "server.idle_timeout_s=600"]);
        let cap = per_uid.map(|n| format!("server.max_clients_per_uid={n}"));
        if let Some(cap) = &cap {
            args.extend(["--set", cap.as_str()]);
        }
        let mut daemon = Process::daemon(&args, &sock, &[]);
        wait_for(&sock);
        let Some((holder, hello, full)) = hold_as_nobody(dir.path(), &sock, 256) else {
            return;
        };
        assert_eq!(
            (hello, full),
            (expect_hello, 256 - expect_hello),
            "cap {per_uid:?}"
        );
        let out = owner_status(&sock);
        assert!(out.status.success(), "{}", text(&out.stderr));
        assert!(text(&out.stdout).contains("\"type\":\"status\""));
        drop(holder);
        daemon.signal(libc::SIGTERM);
        assert!(daemon.wait_exit(WAIT).success());
        let log = daemon.stderr();
        let told: Vec<&str> = log.lines().filter(|l| l.contains("refused")).collect();
        let refusal_lines = told.len();
        eprintln!(
            "nobody's 256 connections, cap {per_uid:?}: {hello} served, {full} refused, told in {refusal_lines} lines: {told:#?}"
        );
        assert!(
            (1..=3).contains(&refusal_lines),
            "{refusal_lines} lines for {full} refusals:\n{log}"
        );
        assert!(
            log.contains(&format!("refused {} more clients", full - 1)),
            "{log}"
        );
    }
}

fn fixture_str(name: &str) -> &'static str {
    Box::leak(
        fixture(name)
            .into_os_string()
            .into_string()
            .unwrap()
            .into_boxed_str(),
    )
}

/// Finding 2: a connection without a subscription is closed after `server.idle_timeout_s`
/// without a request, even if it trickles a byte now and then; requests keep one open, and a
/// subscription keeps one open however quiet it is.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn idle_connections_without_a_subscription_are_closed() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let daemon = TestDaemon::live(&sock, "rest.y4m", &["server.idle_timeout_s=0.5"]).await;
    let mut subscriber = subscribed(&sock, r#"{"cmd":"subscribe","streams":["status"]}"#).await;
    let mut asking = Client::greeted(&sock).await;

    let trickle = tokio::net::UnixStream::connect(&sock).await.unwrap();
    let (read, mut write) = trickle.into_split();
    let mut read = tokio::io::BufReader::new(read);
    let mut hello = String::new();
    read.read_line(&mut hello).await.unwrap();
    assert!(hello.contains("\"type\":\"hello\""), "{hello}");
    let sent = tokio::time::timeout(WAIT, async {
        let mut sent = 0;
        let mut rest = String::new();
        loop {
            tokio::select! {
                // Closed: end of file, and nothing was said.
                n = read.read_line(&mut rest) => {
                    assert_eq!((n.unwrap(), rest.as_str()), (0, ""));
                    return sent;
                }
                // A byte every 0.1 s, never a whole line; the other client asks meanwhile.
                _ = tokio::time::sleep(Duration::from_millis(100)) => {
                    if write.write_all(b" ").await.is_err() {
                        return sent;
                    }
                    sent += 1;
                    asking.request(r#"{"cmd":"status"}"#).await;
                    asking.next_of("status").await;
                }
            }
        }
    })
    .await
    .expect("the trickling connection is closed (a hang bound)");
    assert!(sent >= 4, "closed after {sent} bytes only");
    // The quiet subscriber and the asking client are still served.
    asking.request(r#"{"cmd":"status"}"#).await;
    asking.next_of("status").await;
    subscriber.next_of("status").await;
    assert_eq!(daemon.hub().clients(), 2);

    // A silent connection: closed without a word.
    let mut silent = Client::greeted(&sock).await;
    let end = tokio::time::timeout(WAIT, silent.line())
        .await
        .expect("closed (a hang bound)");
    assert_eq!(end, None);
    daemon.stop().await;
}

/// Finding 4: the socket has its final mode from its creation (no chmod after bind: inotify
/// sees no attribute change on it), 0660 whatever the umask; with a group, only that change.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_socket_is_created_with_its_final_mode() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let watch = Inotify::on(dir.path());
    let daemon = TestDaemon::live(&sock, "rest.y4m", &[]).await;
    let meta = std::fs::symlink_metadata(&sock).unwrap();
    assert_eq!(meta.mode() & 0o7777, 0o660);
    let events = watch.events();
    assert!(
        events.contains(&("cs.sock".into(), libc::IN_CREATE)),
        "{events:?}"
    );
    assert!(
        !events.iter().any(|(_, mask)| mask & libc::IN_ATTRIB != 0),
        "the socket's attributes changed after bind: {events:?}"
    );
    daemon.stop().await;
}

/// Finding 4: a directory that everyone may write to without the sticky bit (where another
/// user could swap the socket for a link between bind and chmod) is refused with a clear
/// error and exit code 2; with the sticky bit (as /tmp) it is fine.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_socket_directory_others_may_write_to_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let shared = dir.path().join("shared");
    std::fs::create_dir(&shared).unwrap();
    std::fs::set_permissions(&shared, PermissionsExt::from_mode(0o777)).unwrap();
    let sock = shared.join("cs.sock");
    let settings = TestSettings::live_on(&sock, "rest.y4m", &[]);
    let err = camscroll::daemon::run(settings, tokio_util::sync::CancellationToken::new())
        .await
        .unwrap_err();
    assert_eq!(err.exit_code(), 2, "{err}");
    let message = err.to_string();
    assert!(message.contains(&shared.display().to_string()), "{message}");
    assert!(message.contains("sticky"), "{message}");
    assert!(message.contains("0777"), "{message}");
    assert!(!sock.exists());

    let out = camscroll()
        .args(["run", "--replay"])
        .arg(fixture("rest.y4m"))
        .arg("--socket")
        .arg(&sock)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("sticky"),
        "{}",
        text(&out.stderr)
    );

    std::fs::set_permissions(&shared, PermissionsExt::from_mode(0o1777)).unwrap();
    let daemon = TestDaemon::live(&sock, "rest.y4m", &[]).await;
    Client::greeted(&sock).await;
    daemon.stop().await;
}

/// Finding 14: with more clients than file descriptors, accept fails; the daemon backs off,
/// logs a bounded number of lines (not one per failure), and serves again once descriptors
/// are free.
#[test]
fn out_of_descriptors_the_daemon_backs_off_logs_little_and_recovers() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let mut cmd = Command::new(bin());
    cmd.env_remove("RUST_LOG")
        .args(["run", "--replay"])
        .arg(fixture("rest.y4m"))
        .args(["--realtime", "--loop", "--socket"])
        .arg(&sock)
        .stderr(Stdio::piped());
    // SAFETY: setrlimit is async-signal-safe; the closure touches nothing else.
    unsafe {
        cmd.pre_exec(|| {
            let limit = libc::rlimit {
                rlim_cur: 64,
                rlim_max: 64,
            };
            if libc::setrlimit(libc::RLIMIT_NOFILE, &limit) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let mut daemon = Process::spawn(&mut cmd);
    wait_for(&sock);
    let stderr = daemon.child().stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    let reader = std::thread::spawn(move || {
        let mut log = String::new();
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line.clone());
            log.push_str(&line);
            log.push('\n');
        }
        log
    });
    // More connections than the daemon has descriptors: the backlog holds the rest.
    let clients: Vec<std::os::unix::net::UnixStream> = (0..200)
        .map(|_| std::os::unix::net::UnixStream::connect(&sock).unwrap())
        .collect();
    let failed = rx
        .iter()
        .find(|l| l.contains("accept failed"))
        .expect("accept fails");
    assert!(failed.contains("Too many open files"), "{failed}");
    // Failures go on meanwhile (every 100 ms); the clients leave.
    std::thread::sleep(Duration::from_millis(1500));
    drop(clients);
    let mut served = None;
    for _ in 0..100 {
        let out = owner_status(&sock);
        if out.status.success() {
            served = Some(out);
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let served = served.expect("the daemon serves again once descriptors are free");
    assert!(text(&served.stdout).contains("\"type\":\"status\""));
    daemon.signal(libc::SIGTERM);
    assert!(daemon.wait_exit(WAIT).success());
    let log = reader.join().unwrap();
    let told: Vec<&str> = log
        .lines()
        .filter(|l| l.contains("accept failed"))
        .collect();
    let accept_lines = told.len();
    eprintln!("out of descriptors: {accept_lines} lines: {told:#?}");
    assert!(
        (1..=3).contains(&accept_lines),
        "{accept_lines} lines:\n{log}"
    );
    assert!(
        log.contains("more times"),
        "no count of the failures:\n{log}"
    );
}

/// An inotify watch on a directory, for the events on its entries.
struct Inotify(std::fs::File);

impl Inotify {
    fn on(dir: &Path) -> Inotify {
        use std::os::fd::FromRawFd;
        // SAFETY: inotify_init1 returns a new descriptor that we own.
        let fd = unsafe { libc::inotify_init1(libc::IN_NONBLOCK | libc::IN_CLOEXEC) };
        assert!(fd >= 0, "{}", std::io::Error::last_os_error());
        let path = std::ffi::CString::new(dir.as_os_str().as_encoded_bytes()).unwrap();
        let mask = libc::IN_CREATE | libc::IN_ATTRIB | libc::IN_MOVED_TO;
        // SAFETY: a valid descriptor and NUL-terminated path.
        let wd = unsafe { libc::inotify_add_watch(fd, path.as_ptr(), mask) };
        assert!(wd >= 0, "{}", std::io::Error::last_os_error());
        // SAFETY: `fd` is ours alone.
        Inotify(unsafe { std::fs::File::from_raw_fd(fd) })
    }

    /// The events so far: (entry name, mask).
    fn events(&self) -> Vec<(PathBuf, u32)> {
        use std::io::Read;
        let mut buf = vec![0u8; 65536];
        let n = (&self.0).read(&mut buf).unwrap_or(0);
        let mut events = Vec::new();
        let head = std::mem::size_of::<libc::inotify_event>();
        let mut at = 0;
        while at + head <= n {
            // SAFETY: the kernel wrote whole events; read_unaligned copes with the offset.
            let e: libc::inotify_event =
                unsafe { std::ptr::read_unaligned(buf[at..].as_ptr().cast()) };
            let name = &buf[at + head..at + head + e.len as usize];
            let name = name.split(|&b| b == 0).next().unwrap_or_default();
            events.push((PathBuf::from(text(name)), e.mask));
            at += head + e.len as usize;
        }
        events
    }
}
