//! Issue 13, part C: signals honoured in every phase (start-up, the source opening, a reload,
//! the steady state with the costliest settings), bounded cost, and the config file read
//! safely (regular files only, at most 1 MiB, never blocking the daemon). Time bounds here only
//! catch hangs; the shutdown times themselves are measured, not asserted.

use crate::support::{BlockingClient, Process, WAIT, camscroll, fixture, wait_for};
use std::path::Path;
use std::time::{Duration, Instant};

/// A FIFO (named pipe) at `path`.
fn mkfifo(path: &Path) {
    let c = std::ffi::CString::new(path.as_os_str().as_encoded_bytes()).unwrap();
    // SAFETY: `c` is a valid NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0, "mkfifo");
}

/// Whether process `pid` catches or ignores SIGHUP (its SigCgt or SigIgn mask has it).
fn takes_sighup(pid: u32) -> bool {
    let Ok(status) = std::fs::read_to_string(format!("/proc/{pid}/status")) else {
        return false;
    };
    status
        .lines()
        .filter(|l| l.starts_with("SigCgt:") || l.starts_with("SigIgn:"))
        .filter_map(|l| u64::from_str_radix(l.split_whitespace().nth(1)?, 16).ok())
        .any(|mask| mask & 1 << (libc::SIGHUP - 1) != 0)
}

/// `status` answered on a connection of its own.
fn status_answers(sock: &Path) -> bool {
    let mut c = BlockingClient::connect(sock);
    c.next_of("hello");
    c.request(r#"{"cmd":"status"}"#);
    let m = c.next_of("status");
    m.get("uptime").is_some()
}

/// A status subscriber.
fn watcher(sock: &Path) -> BlockingClient {
    let mut w = BlockingClient::connect(sock);
    w.request(r#"{"cmd":"subscribe","streams":["status"]}"#);
    w.next_of("ack");
    w
}

/// SIGTERM, then the exit: a success, the socket file gone. Returns how long it took and the
/// log.
fn terminate(daemon: &mut Process, sock: &Path) -> (Duration, String) {
    let t = Instant::now();
    daemon.signal(libc::SIGTERM);
    let status = daemon.wait_exit(WAIT);
    let took = t.elapsed();
    let log = daemon.stderr();
    assert!(status.success(), "{status:?}: {log}");
    assert!(!sock.exists(), "the socket file is left behind: {log}");
    (took, log)
}

fn realtime_loop(clip: &Path) -> Vec<String> {
    ["--replay", clip.to_str().unwrap(), "--realtime", "--loop"]
        .map(String::from)
        .to_vec()
}

fn args(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

/// Finding 12: a SIGHUP in the first moments of a start (once the process runs its own code:
/// before that, no program can catch a signal) never kills the daemon; it serves, and a
/// SIGTERM still stops it cleanly.
#[test]
fn sighup_during_start_up_never_kills_the_daemon() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("camscroll.toml");
    std::fs::write(&config, "[scroll]\nscale_x = 1.0\n").unwrap();
    let mut a = realtime_loop(&fixture("rest.y4m"));
    a.extend(["--config".into(), config.to_str().unwrap().into()]);
    let mut before_the_socket = 0;
    for i in 0..20u64 {
        let sock = dir.path().join(format!("cs{i}.sock"));
        let mut daemon = Process::daemon(&args(&a), &sock, &[]);
        let pid = daemon.child().id();
        let deadline = Instant::now() + WAIT;
        while !takes_sighup(pid) {
            assert!(daemon.child().try_wait().unwrap().is_none(), "it ended");
            assert!(Instant::now() < deadline, "SIGHUP is never taken");
            std::thread::yield_now();
        }
        // Taken before the daemon listens (a test descheduled for the whole start may see it
        // late, so once in twenty starts is enough).
        if std::os::unix::net::UnixStream::connect(&sock).is_err() {
            before_the_socket += 1;
        }
        std::thread::sleep(Duration::from_micros(i * 1500));
        daemon.signal(libc::SIGHUP);
        daemon.signal(libc::SIGHUP);
        wait_for(&sock);
        assert!(status_answers(&sock), "start {i}");
        let status = daemon.child().try_wait().unwrap();
        assert!(status.is_none(), "start {i}: SIGHUP ended it: {status:?}");
        terminate(&mut daemon, &sock);
    }
    assert!(
        before_the_socket > 0,
        "SIGHUP is taken only once the daemon listens"
    );
}

/// Findings 12 and 13: while the source is a FIFO nobody writes to (its open waits), SIGHUP is
/// harmless and SIGTERM ends the daemon, the socket file removed.
#[test]
fn sigterm_while_the_source_opens_exits_and_removes_the_socket() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("never.y4m");
    mkfifo(&fifo);
    let sock = dir.path().join("cs.sock");
    let mut daemon = Process::daemon(&["--replay", fifo.to_str().unwrap()], &sock, &[]);
    let deadline = Instant::now() + WAIT;
    // The socket is bound before the source opens.
    while !sock.exists() {
        assert!(Instant::now() < deadline, "no socket");
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_millis(300));
    daemon.signal(libc::SIGHUP);
    std::thread::sleep(Duration::from_millis(300));
    assert!(
        daemon.child().try_wait().unwrap().is_none(),
        "SIGHUP ended it"
    );
    terminate(&mut daemon, &sock);
}

/// A 640x480 clip (textured, moving) made once per run.
fn vga_clip() -> &'static Path {
    use camscroll::synth::{ClipSpec, GrayImage, path_with_legs, write_clip};
    static CLIP: std::sync::OnceLock<std::path::PathBuf> = std::sync::OnceLock::new();
    CLIP.get_or_init(|| {
        let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
        let path = dir.join("phases-640x480.y4m");
        let photo = GrayImage::load_pgm(&fixture("photos/gravel.pgm")).unwrap();
        let spec = ClipSpec {
            width: 640,
            height: 480,
            zoom: 1.0,
            path: path_with_legs((8.0, 8.0), 3.0, &[(10, 0), (0, 10)], 2),
            blur_samples: 1,
            exposure: 0.5,
            noise_sigma: 2.0,
            seed: 13,
            fps: 30.0,
        };
        let big = photo.mirror_tiled(720, 560);
        let tmp = dir.join(format!("phases-640x480.{}.tmp", std::process::id()));
        write_clip(&big, &spec, camscroll::frame::PixelFormat::Gray, &tmp).unwrap();
        std::fs::rename(&tmp, &path).unwrap();
        path
    })
}

/// The costliest settings the ranges allow, one combination per line (each at the edge of the
/// budget).
pub const COSTLIEST: [&str; 3] = [
    r#"{"tracker.features":320,"tracker.window":5,"tracker.pyramid_levels":5,"tracker.max_iterations":52,"tracker.epsilon":0.0001,"tracker.max_width":640,"tracker.detect_level":2,"tracker.redetect_below":1.0,"tracker.quality":0.000001,"tracker.min_distance":0.0,"tracker.spread_grid":16}"#,
    r#"{"tracker.features":200,"tracker.window":31,"tracker.pyramid_levels":5,"tracker.max_iterations":7,"tracker.max_width":640,"tracker.detect_level":2,"tracker.redetect_below":1.0}"#,
    r#"{"tracker.features":64,"tracker.window":13,"tracker.pyramid_levels":5,"tracker.max_iterations":100,"tracker.epsilon":0.0001,"tracker.max_width":640,"tracker.detect_level":2}"#,
];

/// Finding 3: the settings the issue used are refused, and after the costliest allowed ones
/// the daemon still answers and SIGTERM ends it promptly (no frame takes long).
#[test]
fn sigterm_after_the_costliest_allowed_settings_exits_promptly() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let mut daemon = Process::daemon(&args(&realtime_loop(vga_clip())), &sock, &[]);
    wait_for(&sock);
    let mut motion = BlockingClient::connect(&sock);
    motion.request(r#"{"cmd":"subscribe","streams":["motion","status"]}"#);
    motion.next_of("ack");
    let set = |settings: &str| {
        let mut c = BlockingClient::connect(&sock);
        c.next_of("hello");
        c.request(&format!(r#"{{"cmd":"set","settings":{settings}}}"#));
        c.next_where("the reply", |m| m["type"] != "status")
    };
    let refused = set(
        r#"{"tracker.features":2000,"tracker.window":101,"tracker.pyramid_levels":8,"tracker.max_iterations":1000,"tracker.epsilon":1e-9,"tracker.max_width":0}"#,
    );
    assert_eq!(refused["type"], "error", "{refused}");
    for costly in COSTLIEST {
        let m = set(costly);
        assert_eq!(m["type"], "settings", "{costly}: {m}");
        // Frames are tracked with them (a new track starts).
        motion.next_where("a tracked frame", |m| m["type"] == "motion");
        motion.next_where("another", |m| m["type"] == "motion");
    }
    assert!(status_answers(&sock));
    let (took, log) = terminate(&mut daemon, &sock);
    eprintln!("SIGTERM to exit with the costliest settings: {took:?}");
    drop(log);
}

/// What a config file is replaced with: a word of the refusal, and how to make it.
type Replacement<'a> = (&'a str, &'a dyn Fn(&Path));

/// Finding 7: SIGHUP with the config file replaced by a FIFO, a device, a directory or a
/// 2 MiB file: each is refused with a reason naming the file, the running settings stay, and
/// the daemon keeps serving.
#[test]
fn a_config_that_is_no_regular_small_file_is_refused_on_sighup() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let config = dir.path().join("camscroll.toml");
    std::fs::write(&config, "[scroll]\nscale_x = 2.0\n").unwrap();
    let mut a = realtime_loop(&fixture("rest.y4m"));
    a.extend(["--config".into(), config.to_str().unwrap().into()]);
    let mut daemon = Process::daemon(&args(&a), &sock, &[]);
    wait_for(&sock);
    let mut w = watcher(&sock);
    let replace: [Replacement<'_>; 4] = [
        ("FIFO", &|p| mkfifo(p)),
        ("character device", &|p| {
            std::os::unix::fs::symlink("/dev/zero", p).unwrap()
        }),
        ("directory", &|p| std::fs::create_dir(p).unwrap()),
        ("larger than the limit", &|p| {
            std::fs::write(p, format!("# {}\n", "x".repeat(2 << 20))).unwrap()
        }),
    ];
    for (what, make) in replace {
        if config.is_dir() {
            std::fs::remove_dir(&config).unwrap();
        } else {
            std::fs::remove_file(&config).unwrap();
        }
        make(&config);
        daemon.signal(libc::SIGHUP);
        let e = w.next_where("the refusal", |m| m["type"] == "error");
        let message = e["message"].as_str().unwrap();
        assert_eq!(e["code"], "config_error", "{e}");
        assert!(message.contains(what), "{what}: {message}");
        assert!(message.contains("camscroll.toml"), "{message}");
        assert!(status_answers(&sock), "{what}");
    }
    let mut c = BlockingClient::connect(&sock);
    c.next_of("hello");
    c.request(r#"{"cmd":"get"}"#);
    let s = c.next_of("settings");
    assert_eq!(s["settings"]["scroll"]["scale_x"], 2.0, "{s}");
    let (_, log) = terminate(&mut daemon, &sock);
    assert!(log.contains("configuration rejected"), "{log}");
}

/// Finding 7 at start-up: a config that is a device, a FIFO or too large ends the start with
/// status 2 and a reason, at once (nothing is read from /dev/zero; the FIFO's open does not
/// wait for a writer).
#[test]
fn a_config_that_is_no_regular_small_file_is_refused_at_start() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("fifo.toml");
    mkfifo(&fifo);
    let big = dir.path().join("big.toml");
    std::fs::write(&big, format!("# {}\n", "x".repeat(2 << 20))).unwrap();
    let rest = fixture("rest.y4m");
    for (config, what) in [
        (Path::new("/dev/zero"), "character device"),
        (fifo.as_path(), "FIFO"),
        (big.as_path(), "larger than the limit"),
        (dir.path(), "directory"),
    ] {
        let sock = dir.path().join("cs.sock");
        let mut daemon = Process::spawn(
            camscroll()
                .arg("run")
                .arg("--config")
                .arg(config)
                .arg("--replay")
                .arg(&rest)
                .arg("--socket")
                .arg(&sock)
                .stderr(std::process::Stdio::piped()),
        );
        let status = daemon.wait_exit(WAIT);
        let log = daemon.stderr();
        assert_eq!(status.code(), Some(2), "{}: {log}", config.display());
        assert!(log.contains(what), "{what}: {log}");
        assert!(log.contains(&config.display().to_string()), "{log}");
        assert!(!sock.exists());
    }
}

/// SIGTERM while a reload runs (SIGHUP and SIGTERM back to back, at different spacings): the
/// daemon exits cleanly and removes its socket.
#[test]
fn sigterm_during_a_reload_exits_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("camscroll.toml");
    std::fs::write(&config, "[scroll]\nscale_x = 1.5\n").unwrap();
    let mut a = realtime_loop(&fixture("rest.y4m"));
    a.extend(["--config".into(), config.to_str().unwrap().into()]);
    for i in 0..5u64 {
        let sock = dir.path().join(format!("cs{i}.sock"));
        let mut daemon = Process::daemon(&args(&a), &sock, &[]);
        wait_for(&sock);
        daemon.signal(libc::SIGHUP);
        std::thread::sleep(Duration::from_micros(i * 500));
        terminate(&mut daemon, &sock);
    }
}

/// After SIGKILL the socket file stays; the next start finds it stale, replaces it and serves.
#[test]
fn a_socket_left_by_sigkill_is_replaced_by_the_next_start() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let a = realtime_loop(&fixture("rest.y4m"));
    let mut first = Process::daemon(&args(&a), &sock, &[]);
    wait_for(&sock);
    first.signal(libc::SIGKILL);
    first.wait_exit(WAIT);
    assert!(sock.exists());
    let mut second = Process::daemon(&args(&a), &sock, &[]);
    wait_for(&sock);
    assert!(status_answers(&sock));
    let (_, log) = terminate(&mut second, &sock);
    assert!(log.contains("stale"), "{log}");
}
