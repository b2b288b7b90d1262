//! Bad input of every kind: a clear message naming the input, the right exit code, no panic.

use crate::support::*;
use std::path::Path;
use std::process::Output;

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Asserts the exit code, that stderr names `needles`, and that nothing panicked.
fn assert_fails(out: &Output, code: i32, needles: &[&str]) {
    let err = stderr(out);
    assert_eq!(out.status.code(), Some(code), "stderr: {err}");
    for n in needles {
        assert!(err.contains(n), "stderr lacks {n:?}: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> String {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p.to_str().unwrap().to_string()
}

#[test]
fn a_missing_file_is_named() {
    let out = run_bin(&["replay", "/nonexistent/clip.y4m"]);
    assert_fails(&out, 2, &["/nonexistent/clip.y4m", "No such file"]);
}

#[test]
fn a_truncated_file_names_the_frame_after_delivering_the_others() {
    let dir = tempfile::tempdir().unwrap();
    let full = std::fs::read(fixture("rectangle.y4m")).unwrap();
    // Header, 10 whole frames of 160x120 mono, then half a frame.
    let header = full.iter().position(|&b| b == b'\n').unwrap() + 1;
    let frame = 6 + 160 * 120;
    let cut = header + 10 * frame + frame / 2;
    let path = write(dir.path(), "cut.y4m", &full[..cut]);
    let out = run_bin(&["replay", &path]);
    assert_fails(&out, 1, &[&path, "frame 10 is truncated"]);
    let msgs = parse_lines(&out.stdout);
    assert_eq!(
        of_type(&msgs, "motion").len(),
        10,
        "the ten whole frames were processed"
    );
    // A frame header cut short is truncation too.
    let path = write(dir.path(), "cut2.y4m", &full[..header + 3 * frame + 3]);
    assert_fails(&run_bin(&["replay", &path]), 1, &["frame 3 is truncated"]);
    // Raw files too.
    let raw = write(dir.path(), "cut.yuv", &vec![7u8; 160 * 120 * 2 + 100]);
    let out = run_bin(&[
        "replay",
        &raw,
        "--size",
        "160x120",
        "--pixel-format",
        "gray",
    ]);
    assert_fails(&out, 1, &[&raw, "frame 2 is truncated"]);
}

#[test]
fn malformed_y4m_files_say_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, &[u8], &str); 9] = [
        ("empty.y4m", b"", "the file is empty"),
        ("riff.y4m", b"RIFF\0\0\0\0WAVE", "not a YUV4MPEG2 file"),
        (
            "c411.y4m",
            b"YUV4MPEG2 W64 H64 C411\nFRAME\n",
            "unsupported YUV4MPEG2 colour space 'C411'",
        ),
        (
            "size.y4m",
            b"YUV4MPEG2 W0 H64 Cmono\nFRAME\n",
            "impossible frame size 0x64",
        ),
        (
            "huge.y4m",
            b"YUV4MPEG2 W100000 H100000 Cmono\nFRAME\n",
            "impossible frame size 100000x100000",
        ),
        (
            "noframe.y4m",
            b"YUV4MPEG2 W64 H64 Cmono\n",
            "holds no frame",
        ),
        (
            "rate.y4m",
            b"YUV4MPEG2 W64 H64 F30:0 Cmono\nFRAME\n",
            "bad frame rate",
        ),
        (
            // Found by fuzzing: the timestamps of so slow a rate overflow.
            "slow.y4m",
            b"YUV4MPEG2 W64 H64 F1:1000000 Cmono\nFRAME\n",
            "expected 0.01 to 100000",
        ),
        (
            // Found by fuzzing: a tag that starts with a multi-byte character.
            "tag.y4m",
            "YUV4MPEG2 W64 H64 \u{3dc}x Cmono\nFRAME\n".as_bytes(),
            "not ASCII",
        ),
    ];
    for (name, bytes, needle) in cases {
        let path = write(dir.path(), name, bytes);
        assert_fails(&run_bin(&["replay", &path]), 2, &[&path, needle]);
    }
    // A bad frame marker mid-stream is a runtime error naming the frame.
    let mut bytes = b"YUV4MPEG2 W16 H16 Cmono\nFRAME\n".to_vec();
    bytes.extend([9u8; 256]);
    bytes.extend(b"FRAMX\n");
    bytes.extend([9u8; 256]);
    let path = write(dir.path(), "marker.y4m", &bytes);
    assert_fails(
        &run_bin(&["replay", &path]),
        1,
        &[&path, "frame 1", "expected 'FRAME'"],
    );
    // A header without a newline.
    let path = write(
        dir.path(),
        "long.y4m",
        &[b"YUV4MPEG2 ".as_slice(), &[b'X'; 2000]].concat(),
    );
    assert_fails(&run_bin(&["replay", &path]), 2, &[&path, "newline"]);
}

#[test]
fn raw_files_need_their_parameters() {
    let dir = tempfile::tempdir().unwrap();
    let raw = write(dir.path(), "clip.yuv", &[0u8; 64 * 64]);
    assert_fails(&run_bin(&["replay", &raw]), 2, &[&raw, "--size"]);
    assert_fails(
        &run_bin(&["replay", &raw, "--size", "64by64"]),
        2,
        &["replay.size", "64by64"],
    );
    assert_fails(
        &run_bin(&["replay", &raw, "--size", "8x8"]),
        2,
        &["impossible frame size 8x8"],
    );
    assert_fails(
        &run_bin(&["replay", &raw, "--size", "63x64", "--pixel-format", "yuyv"]),
        2,
        &["even width"],
    );
    let out = run_bin(&["replay", &raw, "--size", "64x64", "--pixel-format", "rgb24"]);
    assert_fails(&out, 2, &["rgb24"]);
    let y4m = fixture("rest.y4m");
    assert_fails(
        &run_bin(&["replay", y4m.to_str().unwrap(), "--fps", "10"]),
        2,
        &["--fps"],
    );
}

#[test]
fn config_errors_name_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let clip = fixture("rest.y4m");
    let clip = clip.to_str().unwrap();
    let cfg = write(
        dir.path(),
        "c.toml",
        b"[tracker]\nfeatures = 40\nwindw = 21\n",
    );
    assert_fails(
        &run_bin(&["replay", clip, "--config", &cfg]),
        2,
        &[&cfg, "tracker.windw", "unknown field"],
    );
    let cfg = write(dir.path(), "bad.toml", b"[tracker\n");
    assert_fails(&run_bin(&["replay", clip, "--config", &cfg]), 2, &[&cfg]);
    assert_fails(
        &run_bin(&["replay", clip, "--config", "/nonexistent.toml"]),
        2,
        &["/nonexistent.toml"],
    );
    assert_fails(
        &run_bin(&["replay", clip, "--set", "scroll.scale_x=fast"]),
        2,
        &["scroll.scale_x"],
    );
    assert_fails(
        &run_bin(&["replay", clip, "--set", "tracker.features=1"]),
        2,
        &["tracker.features", "out of range"],
    );
    // The shipped example config is accepted as it is.
    let example = root().join("config/camscroll.toml");
    let out = run_bin(&["replay", clip, "--config", example.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
}

#[test]
fn usage_errors_exit_2() {
    assert_fails(
        &run_bin(&["run", "--device", "/dev/video0", "--replay", "x.y4m"]),
        2,
        &["cannot be used with"],
    );
    assert_fails(&run_bin(&["frobnicate"]), 2, &["frobnicate"]);
    assert_fails(&run_bin(&["watch", "--streams", "video"]), 2, &["video"]);
}

#[test]
fn a_missing_device_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("s.sock");
    let run = |device: &str| {
        run_bin(&[
            "run",
            "--device",
            device,
            "--socket",
            sock.to_str().unwrap(),
        ])
    };
    let out = run("/dev/video-missing");
    assert_fails(&out, 2, &["/dev/video-missing", "No such file"]);
    // A file that is not a V4L2 device.
    let out = run("/dev/null");
    let err = stderr(&out);
    assert!(
        out.status.code() == Some(1) || out.status.code() == Some(2),
        "{err}"
    );
    assert!(
        err.contains("/dev/null") && !err.contains("panicked"),
        "{err}"
    );
    assert!(!sock.exists());
}

#[test]
fn devices_without_cameras_says_so() {
    // The config is checked first: a bad key is the user's to fix, whatever the cameras.
    assert_fails(
        &run_bin(&["devices", "--set", "source.formats=[\"bayer\"]"]),
        2,
        &["source.formats"],
    );
    // A camera node that cannot exist, whatever this machine has: named, exit 2.
    let missing = "/dev/video4242";
    assert!(!Path::new(missing).exists());
    assert_fails(
        &run_bin(&["calibrate", "--device", missing]),
        2,
        &[missing, "No such file"],
    );
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rec.y4m");
    assert_fails(
        &run_bin(&[
            "record",
            "--device",
            missing,
            "--output",
            out.to_str().unwrap(),
            "--frames",
            "1",
        ]),
        2,
        &[missing, "No such file"],
    );
    assert!(!out.exists(), "nothing recorded");
    let nodes: Vec<String> = std::fs::read_dir("/dev")
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| {
            n.strip_prefix("video")
                .is_some_and(|k| k.parse::<u32>().is_ok())
        })
        .collect();
    let out = run_bin(&["devices"]);
    if nodes.is_empty() {
        assert_fails(&out, 1, &["no capture devices found"]);
        return;
    }
    // A machine with video nodes: each device listed is one of them, and a node that cannot
    // be opened is named on stderr (exit 1); none at all is said so.
    let err = stderr(&out);
    assert!(!err.contains("panicked"), "{err}");
    let listed: Vec<&str> = std::str::from_utf8(&out.stdout)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with(' '))
        .collect();
    for l in &listed {
        let node = l.split(':').next().unwrap();
        assert!(
            nodes.iter().any(|n| node == format!("/dev/{n}")),
            "{l} in {nodes:?}"
        );
    }
    match out.status.code() {
        Some(0) => assert!(!listed.is_empty(), "exit 0 without a device"),
        Some(1) => assert!(
            err.contains("/dev/video") || err.contains("no capture devices found"),
            "{err}"
        ),
        other => panic!("exit {other:?}: {err}"),
    }
}

#[test]
fn a_socket_served_by_a_live_daemon_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("s.sock");
    let _listener = std::os::unix::net::UnixListener::bind(&sock).unwrap();
    let out = run_bin(&[
        "run",
        "--replay",
        fixture("rest.y4m").to_str().unwrap(),
        "--socket",
        sock.to_str().unwrap(),
    ]);
    assert_fails(&out, 1, &[sock.to_str().unwrap(), "already served"]);
    assert!(sock.exists(), "the live socket was left alone");
}

#[test]
fn watch_without_a_daemon_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("none.sock");
    let out = run_bin(&["watch", "--socket", sock.to_str().unwrap()]);
    assert_fails(&out, 1, &[sock.to_str().unwrap(), "cannot connect"]);
}

#[test]
fn uinput_without_the_module_says_how_to_load_it() {
    // This machine has no /dev/uinput (no uinput module); the VM test covers a present but
    // unwritable one, and a working one.
    if Path::new("/dev/uinput").exists() {
        crate::support::skip(
            "uinput_without_the_module_says_how_to_load_it",
            "/dev/uinput exists here",
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("s.sock");
    let clip = fixture("rectangle.y4m");
    let run = |extra: &[&str]| {
        let mut args = vec!["run"];
        args.extend_from_slice(extra);
        args.extend([
            "--replay",
            clip.to_str().unwrap(),
            "--socket",
            sock.to_str().unwrap(),
        ]);
        run_bin(&args)
    };
    let out = run(&["--uinput"]);
    assert_fails(&out, 1, &["/dev/uinput does not exist", "modprobe uinput"]);
    assert!(!sock.exists(), "the socket file is removed");
    // The same from the config file's key, and a bad value there is a config error.
    let out = run(&["--set", "output.uinput.enabled=true"]);
    assert_fails(&out, 1, &["/dev/uinput does not exist"]);
    let out = run(&["--set", "output.uinput.pixels_per_notch=0"]);
    assert_fails(&out, 2, &["output.uinput.pixels_per_notch"]);
}
