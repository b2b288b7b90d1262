//! Issue 13, part B, as a hostile local user and a flaky system would try it: clients that
//! defend themselves (a squatting server, an endless line, an impostor of another uid),
//! `record` against planted links and existing files, recordings that lie about their size,
//! cannot be rewound, grow while replayed or arrive through a FIFO, escape sequences in a
//! header, and a directory as the recording.

use crate::support::{WAIT, bin, camscroll, fixture};
use std::io::{Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// What a finished child did: its exit code, its stderr and stdout, its peak memory (kB;
/// 0 when /usr/bin/time is not there to measure it).
struct Ran {
    code: i32,
    stdout: String,
    stderr: String,
    max_rss_kb: i64,
}

/// The mark /usr/bin/time writes the peak memory after.
const RSS_MARK: &str = "camscroll-test-maxrss=";

/// Runs `cmd` to its end (a hang bound of [`WAIT`]), measuring its peak memory with
/// /usr/bin/time (its own rusage would count the test process's pages from before exec).
fn run_measured(cmd: &mut Command) -> Ran {
    let time = Path::new("/usr/bin/time");
    let mut measured;
    let cmd = if time.exists() {
        measured = Command::new(time);
        measured
            .arg("-f")
            .arg(format!("{RSS_MARK}%M"))
            .arg(cmd.get_program())
            .args(cmd.get_args())
            .env_remove("RUST_LOG");
        &mut measured
    } else {
        cmd
    };
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = child.stdout.take().unwrap();
    let mut err = child.stderr.take().unwrap();
    let stdout = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = out.read_to_string(&mut s);
        s
    });
    let stderr = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = err.read_to_string(&mut s);
        s
    });
    let deadline = Instant::now() + WAIT;
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{cmd:?} hangs");
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let mut stderr = stderr.join().unwrap();
    let mut max_rss_kb = 0;
    if let Some(at) = stderr.rfind(RSS_MARK) {
        max_rss_kb = stderr[at + RSS_MARK.len()..].trim().parse().unwrap();
        stderr.truncate(at);
    }
    Ran {
        code: status.code().unwrap_or_else(|| {
            -std::os::unix::process::ExitStatusExt::signal(&status).unwrap_or(0)
        }),
        stdout: stdout.join().unwrap(),
        stderr,
        max_rss_kb,
    }
}

fn ctl(socket: &Path, action: &str) -> Ran {
    run_measured(
        camscroll()
            .arg("ctl")
            .arg("--socket")
            .arg(socket)
            .arg(action),
    )
}

/// A y4m file of `frames` mono frames of `w` x `h`, with `header_extra` after the size tags.
fn y4m(w: u32, h: u32, frames: u32, header_extra: &str) -> Vec<u8> {
    let mut bytes = format!("YUV4MPEG2 W{w} H{h} F30:1 Cmono{header_extra}\n").into_bytes();
    for i in 0..frames {
        bytes.extend_from_slice(b"FRAME\n");
        bytes.extend((0..w * h).map(|p| ((p * 7 + p / w * 13 + i * 3) % 251) as u8));
    }
    bytes
}

fn mkfifo(path: &Path) {
    let c = std::ffi::CString::new(path.as_os_str().as_encoded_bytes()).unwrap();
    // SAFETY: a valid C string.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
}

/// Writes `bytes` into the FIFO at `path` on a thread (its end closed after them).
fn feed_fifo(path: &Path, bytes: Vec<u8>) -> std::thread::JoinHandle<()> {
    let path = path.to_path_buf();
    std::thread::spawn(move || {
        if let Ok(mut w) = std::fs::OpenOptions::new().write(true).open(path) {
            // The reader may leave early (a refusal): that is its business.
            let _ = w.write_all(&bytes);
        }
    })
}

fn count_type(stdout: &str, t: &str) -> usize {
    let needle = format!("{{\"type\":\"{t}\"");
    stdout.lines().filter(|l| l.starts_with(&needle)).count()
}

/// A server that accepts and never answers: ctl and watch give up with a timeout error.
#[test]
fn a_squatting_server_that_never_answers_does_not_hang_the_clients() {
    let dir = tempfile::tempdir().unwrap();
    let socket = dir.path().join("squat.sock");
    let listener = UnixListener::bind(&socket).unwrap();
    std::thread::spawn(move || {
        let mut held = Vec::new();
        for s in listener.incoming() {
            held.push(s);
        }
    });
    let ran = ctl(&socket, "status");
    assert_eq!(ran.code, 1, "{}", ran.stderr);
    assert!(ran.stderr.contains("no answer within 5s"), "{}", ran.stderr);
    let watch = run_measured(camscroll().args(["watch", "--socket"]).arg(&socket));
    assert_ne!(watch.code, 0, "{}", watch.stderr);
    assert!(
        watch.stderr.contains("no answer within"),
        "{}",
        watch.stderr
    );
}

/// One reply without a newline, endless: a clean error naming the cap, memory bounded.
#[test]
fn an_endless_reply_line_is_cut_at_the_cap() {
    let dir = tempfile::tempdir().unwrap();
    let socket = dir.path().join("endless.sock");
    let listener = UnixListener::bind(&socket).unwrap();
    std::thread::spawn(move || {
        for s in listener.incoming() {
            let Ok(mut s) = s else { return };
            std::thread::spawn(move || {
                let chunk = vec![b'x'; 1 << 16];
                // 2 GB at most, far more than the cap: the client must stop reading first.
                for _ in 0..32_768 {
                    if s.write_all(&chunk).is_err() {
                        return;
                    }
                }
            });
        }
    });
    let ran = ctl(&socket, "status");
    assert_eq!(ran.code, 1, "{}", ran.stderr);
    assert!(
        ran.stderr.contains("longer than 1048576 bytes"),
        "{}",
        ran.stderr
    );
    // The bug grew the client to 1.2 GB; a capped line keeps it near its baseline.
    assert!(
        ran.max_rss_kb < 64_000,
        "ctl peaked at {} kB",
        ran.max_rss_kb
    );
}

/// A socket whose listener runs as another uid (nobody): root's ctl refuses to talk to it.
#[test]
fn ctl_refuses_a_server_of_another_uid() {
    if !crate::support::needs_root(
        "ctl_refuses_a_server_of_another_uid",
        "an impostor server runs as nobody",
    ) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let nobody = dir.path().join("nobody");
    std::fs::create_dir(&nobody).unwrap();
    let c = std::ffi::CString::new(nobody.as_os_str().as_encoded_bytes()).unwrap();
    // SAFETY: a valid C string.
    assert_eq!(unsafe { libc::chown(c.as_ptr(), 65534, 65534) }, 0);
    let socket = nobody.join("camscroll.sock");
    let script = r#"
import socket, sys
s = socket.socket(socket.AF_UNIX)
s.bind(sys.argv[1])
s.listen(8)
print("ready", flush=True)
while True:
    c, _ = s.accept()
    try:
        c.sendall(b'{"type":"ack","cmd":"status"}\n')
    except OSError:
        pass
"#;
    let mut impostor = crate::support::Process::spawn(
        Command::new("setpriv")
            .args([
                "--reuid=nobody",
                "--regid=nogroup",
                "--clear-groups",
                "/usr/bin/python3",
                "-c",
                script,
            ])
            .arg(&socket)
            .stdout(Stdio::piped()),
    );
    let mut ready = [0u8; 6];
    impostor
        .child()
        .stdout
        .as_mut()
        .unwrap()
        .read_exact(&mut ready)
        .unwrap();
    assert_eq!(&ready, b"ready\n");
    let ran = ctl(&socket, "status");
    assert_eq!(ran.code, 1, "{}", ran.stderr);
    for needle in ["uid 65534", "refusing", socket.to_str().unwrap()] {
        assert!(ran.stderr.contains(needle), "{needle}: {}", ran.stderr);
    }
    assert!(!ran.stdout.contains("ack"), "{}", ran.stdout);
}

/// `record --output` through a planted link, or over an existing file: refused, the target
/// untouched; `--force` replaces the file.
#[test]
fn record_never_follows_a_link_nor_overwrites_without_force() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("precious.conf");
    std::fs::write(&target, "secret").unwrap();
    let link = dir.path().join("out.y4m");
    std::os::unix::fs::symlink(&target, &link).unwrap();
    let record = |out: &Path, force: bool| {
        let mut cmd = camscroll();
        cmd.args(["record", "--frames", "3", "--replay"])
            .arg(fixture("rest.y4m"))
            .arg("-o")
            .arg(out);
        if force {
            cmd.arg("--force");
        }
        run_measured(&mut cmd)
    };
    let ran = record(&link, false);
    assert_ne!(ran.code, 0);
    assert!(ran.stderr.contains("symbolic link"), "{}", ran.stderr);
    assert_eq!(std::fs::read_to_string(&target).unwrap(), "secret");

    let existing = dir.path().join("old.y4m");
    std::fs::write(&existing, "old").unwrap();
    let ran = record(&existing, false);
    assert_ne!(ran.code, 0);
    assert!(ran.stderr.contains("already exists"), "{}", ran.stderr);
    assert!(ran.stderr.contains("--force"), "{}", ran.stderr);
    assert_eq!(std::fs::read_to_string(&existing).unwrap(), "old");

    let ran = record(&existing, true);
    assert_eq!(ran.code, 0, "{}", ran.stderr);
    assert!(std::fs::read(&existing).unwrap().starts_with(b"YUV4MPEG2 "));
    // --force on the link replaces the link, never writes through it.
    let ran = record(&link, true);
    assert_eq!(ran.code, 0, "{}", ran.stderr);
    assert_eq!(std::fs::read_to_string(&target).unwrap(), "secret");
    assert!(!std::fs::symlink_metadata(&link).unwrap().is_symlink());
}

/// A 1 KB file whose header claims 16384x16384: an input error naming the file and the
/// size, without allocating the frame.
#[test]
fn a_header_claiming_a_huge_frame_is_checked_against_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("huge.y4m");
    let mut bytes = b"YUV4MPEG2 W16384 H16384 F30:1 C420jpeg\nFRAME\n".to_vec();
    bytes.resize(1024, 7);
    std::fs::write(&path, bytes).unwrap();
    let ran = run_measured(camscroll().arg("replay").arg(&path));
    assert_eq!(ran.code, 2, "{}", ran.stderr);
    for needle in ["huge.y4m", "16384x16384", "only 1024 bytes"] {
        assert!(ran.stderr.contains(needle), "{needle}: {}", ran.stderr);
    }
    assert!(
        ran.max_rss_kb < 100_000,
        "replay peaked at {} kB",
        ran.max_rss_kb
    );

    // Through a FIFO the length vouches for nothing: a cap on the frame size.
    let fifo = dir.path().join("huge.fifo");
    mkfifo(&fifo);
    let writer = feed_fifo(
        &fifo,
        b"YUV4MPEG2 W16384 H16384 F30:1 C444\nFRAME\n".to_vec(),
    );
    let ran = run_measured(camscroll().arg("replay").arg(&fifo));
    writer.join().unwrap();
    assert_eq!(ran.code, 2, "{}", ran.stderr);
    assert!(ran.stderr.contains("16384x16384"), "{}", ran.stderr);
    assert!(ran.stderr.contains("a FIFO"), "{}", ran.stderr);
    assert!(
        ran.max_rss_kb < 100_000,
        "replay peaked at {} kB",
        ran.max_rss_kb
    );
}

/// `--loop` on a FIFO: refused at start (exit 2), not after one pass.
#[test]
fn loop_on_a_fifo_is_refused_at_start() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("clip.y4m");
    mkfifo(&fifo);
    let writer = feed_fifo(&fifo, y4m(64, 48, 10, ""));
    let ran = run_measured(camscroll().args(["replay", "--loop"]).arg(&fifo));
    writer.join().unwrap();
    assert_eq!(ran.code, 2, "{}", ran.stderr);
    assert!(ran.stderr.contains("cannot be rewound"), "{}", ran.stderr);
    assert_eq!(count_type(&ran.stdout, "motion"), 0, "{}", ran.stdout);
}

/// A file written while it is replayed (frames cut anywhere, a pause between writes) is
/// followed to its end: every frame, no "truncated".
#[test]
fn a_growing_file_is_followed_to_its_end() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("growing.y4m");
    let all = y4m(64, 48, 30, "");
    // The header and two frames first, the rest in odd pieces while the replay runs.
    let first = all.len() / 15;
    std::fs::write(&path, &all[..first]).unwrap();
    let writer = {
        let path = path.clone();
        let rest = all[first..].to_vec();
        std::thread::spawn(move || {
            let mut f = std::fs::OpenOptions::new().append(true).open(path).unwrap();
            for piece in rest.chunks(1234) {
                std::thread::sleep(Duration::from_millis(5));
                f.write_all(piece).unwrap();
            }
        })
    };
    let ran = run_measured(camscroll().arg("replay").arg(&path));
    writer.join().unwrap();
    assert_eq!(ran.code, 0, "{}", ran.stderr);
    assert!(!ran.stderr.contains("truncated"), "{}", ran.stderr);
    assert_eq!(count_type(&ran.stdout, "motion"), 30, "{}", ran.stderr);
}

/// A raw .yuv replay through a FIFO delivers its frames (the length of a FIFO says nothing).
#[test]
fn raw_replay_of_a_fifo_delivers_frames() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("clip.yuv");
    mkfifo(&fifo);
    let frames = y4m(64, 48, 12, "");
    // The raw frames: the y4m's planes without its header and FRAME lines.
    let header = frames.iter().position(|&b| b == b'\n').unwrap() + 1;
    let raw: Vec<u8> = frames[header..]
        .chunks(6 + 64 * 48)
        .flat_map(|f| f[6..].to_vec())
        .collect();
    assert_eq!(raw.len(), 12 * 64 * 48);
    let writer = feed_fifo(&fifo, raw);
    let ran = run_measured(
        camscroll()
            .args(["replay", "--size", "64x48", "--pixel-format", "gray"])
            .arg(&fifo),
    );
    writer.join().unwrap();
    assert_eq!(ran.code, 0, "{}", ran.stderr);
    assert_eq!(count_type(&ran.stdout, "motion"), 12, "{}", ran.stderr);
}

/// Escape sequences in a header tag and in the file's name reach the terminal escaped.
#[test]
fn escape_sequences_in_a_header_are_shown_escaped() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("evil\x1b[2J.y4m");
    let mut bytes = y4m(64, 48, 2, " Q\x1b]0;pwned\x07");
    std::fs::write(&path, &bytes).unwrap();
    let ran = run_measured(camscroll().arg("replay").arg(&path));
    assert_eq!(ran.code, 2, "{}", ran.stderr);
    assert!(!ran.stderr.contains('\x1b'), "{:?}", ran.stderr);
    assert!(!ran.stderr.contains('\x07'), "{:?}", ran.stderr);
    assert!(
        ran.stderr.contains("Q\\u{1b}]0;pwned\\u{7}"),
        "{}",
        ran.stderr
    );
    assert!(ran.stderr.contains("evil\\u{1b}[2J.y4m"), "{}", ran.stderr);

    // A colour space tag, too.
    bytes = b"YUV4MPEG2 W64 H48 C\x1b[31mred\n".to_vec();
    std::fs::write(&path, &bytes).unwrap();
    let ran = run_measured(camscroll().arg("replay").arg(&path));
    assert_eq!(ran.code, 2, "{}", ran.stderr);
    assert!(!ran.stderr.contains('\x1b'), "{:?}", ran.stderr);
    assert!(ran.stderr.contains("C\\u{1b}[31mred"), "{}", ran.stderr);
}

/// A directory as --replay is an input error (exit 2), not a read error at frame 0.
#[test]
fn a_directory_as_the_recording_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let ran = run_measured(camscroll().arg("replay").arg(dir.path()));
    assert_eq!(ran.code, 2, "{}", ran.stderr);
    assert!(ran.stderr.contains("is a directory"), "{}", ran.stderr);
    let sock: PathBuf = dir.path().join("d.sock");
    let ran = run_measured(
        Command::new(bin())
            .args(["run", "--replay"])
            .arg(dir.path())
            .arg("--socket")
            .arg(&sock),
    );
    assert_eq!(ran.code, 2, "{}", ran.stderr);
    assert!(ran.stderr.contains("is a directory"), "{}", ran.stderr);
    assert!(UnixStream::connect(&sock).is_err());
}
