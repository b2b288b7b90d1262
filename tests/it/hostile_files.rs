//! Issue 28, findings 1, 2, 3 and 11c: the files camscroll writes and reads, against a hostile
//! second local user and a full disk. Root (the tests run as root here) calibrates a config
//! that lives in a directory another user owns, writes trial results onto a planted link,
//! records onto a full file system; bad photographs; a looked-up config in a directory another
//! uid controls.
//!
//! The second user is `nobody` (uid 65534), or a uid with no name (4242) as an owner; the
//! tests that need root say they are skipped otherwise. The full disk is a tmpfs of 64 KiB
//! mounted for the test (skipped, saying so, where mounting is not allowed).

use crate::support::{WAIT, camscroll, fixture};
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

const NOBODY: u32 = 65534;
/// An owner with no name: another local user.
const OTHER: u32 = 4242;

/// Whether the test runs as root, saying so when it does not.
fn as_root(test: &str) -> bool {
    // SAFETY: geteuid has no preconditions.
    let root = unsafe { libc::geteuid() } == 0;
    if !root {
        eprintln!("{test}: skipped: needs root (other owners, a second user, a mount)");
    }
    root
}

/// A finished run: its exit code (-1: killed by a signal) and its stderr.
struct Ran {
    code: i32,
    stderr: String,
}

/// Runs `cmd` to its end, killed after [`WAIT`] (a hang bound, not a timing).
fn run(cmd: &mut Command) -> Ran {
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if started.elapsed() > WAIT {
            let _ = child.kill();
            panic!("{cmd:?} did not end within {WAIT:?}");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut stderr).unwrap();
    Ran {
        code: status.code().unwrap_or(-1),
        stderr,
    }
}

/// A root-owned directory others may traverse.
fn open_dir() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::set_permissions(dir.path(), PermissionsExt::from_mode(0o755)).unwrap();
    dir
}

fn chown(path: &Path, uid: u32) {
    std::os::unix::fs::lchown(path, Some(uid), Some(uid)).unwrap();
}

fn mode(path: &Path) -> u32 {
    std::fs::symlink_metadata(path).unwrap().mode() & 0o7777
}

/// The names in `dir`, sorted.
fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// A root-only file, as a hostile user's target.
fn secret(dir: &Path) -> PathBuf {
    let p = dir.join("secret");
    std::fs::write(&p, "root only").unwrap();
    std::fs::set_permissions(&p, PermissionsExt::from_mode(0o600)).unwrap();
    p
}

const CONFIG: &str = "# my settings\n[scroll]\nscale_y = 1.0\n";

/// `camscroll calibrate --write` of `config` on the sweep clip at `clip`.
fn calibrate_write(clip: &Path, config: &Path) -> Ran {
    run(camscroll()
        .args(["calibrate", "--distance", "900", "--write", "--replay"])
        .arg(clip)
        .arg("--config")
        .arg(config))
}

/// The sweep clip of tests/it/calibrate.rs, in a directory of its own.
fn sweep() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let clip = dir.path().join("sweep.y4m");
    crate::calibrate::sweep_clip(&clip);
    (dir, clip)
}

/// Finding 1: root calibrating a config in a directory another user owns, who planted a link
/// to a root-only file at the old fixed temporary name: the write is refused, naming the path
/// and the owner (that user could swap any file there), and neither the link's target nor the
/// config is touched.
#[test]
fn calibrate_write_refuses_a_directory_another_uid_owns_and_follows_no_link() {
    if !as_root("calibrate_write_refuses...") {
        return;
    }
    let d = open_dir();
    let secret = secret(d.path());
    let theirs = d.path().join("theirs");
    std::fs::create_dir(&theirs).unwrap();
    chown(&theirs, NOBODY);
    let config = theirs.join("camscroll.toml");
    std::fs::write(&config, CONFIG).unwrap();
    chown(&config, NOBODY);
    let planted = theirs.join("camscroll.toml.calibrate-tmp");
    std::os::unix::fs::symlink(&secret, &planted).unwrap();
    chown(&planted, NOBODY);
    let (_clip_dir, clip) = sweep();

    let ran = calibrate_write(&clip, &config);
    assert_eq!(ran.code, 2, "{}", ran.stderr);
    for needle in [config.to_str().unwrap(), "owned by uid 65534", "refusing"] {
        assert!(ran.stderr.contains(needle), "{needle}: {}", ran.stderr);
    }
    assert_eq!(std::fs::read_to_string(&secret).unwrap(), "root only");
    assert_eq!(mode(&secret), 0o600);
    assert_eq!(std::fs::read_to_string(&config).unwrap(), CONFIG);
    assert_eq!(
        entries(&theirs),
        ["camscroll.toml", "camscroll.toml.calibrate-tmp"]
    );
}

/// Finding 1: a config rewritten by root keeps its owner, group and mode (it was root's and
/// 0644), its comments, and leaves nothing beside it.
#[test]
fn calibrate_write_keeps_the_configs_owner_and_mode() {
    if !as_root("calibrate_write_keeps...") {
        return;
    }
    let d = open_dir();
    let config = d.path().join("camscroll.toml");
    std::fs::write(&config, CONFIG).unwrap();
    chown(&config, NOBODY);
    std::fs::set_permissions(&config, PermissionsExt::from_mode(0o640)).unwrap();
    let (_clip_dir, clip) = sweep();

    let ran = calibrate_write(&clip, &config);
    assert_eq!(ran.code, 0, "{}", ran.stderr);
    let m = std::fs::metadata(&config).unwrap();
    assert_eq!(
        (m.uid(), m.gid(), m.mode() & 0o7777),
        (NOBODY, NOBODY, 0o640)
    );
    let text = std::fs::read_to_string(&config).unwrap();
    assert!(text.starts_with("# my settings\n"), "{text}");
    assert!(text.contains("threshold_x = "), "{text}");
    assert_eq!(entries(d.path()), ["camscroll.toml"]);
}

/// `camscroll trial --simulate` of one target, its results to `output`.
fn trial_to(output: &Path) -> Ran {
    run(camscroll()
        .args([
            "trial",
            "--simulate",
            "--targets",
            "1",
            "--sessions",
            "default",
        ])
        .arg("--output")
        .arg(output))
}

/// Finding 2: `trial --output` onto a planted link is refused (the link's target untouched,
/// nothing written beside it); into a directory another uid owns too; an existing results
/// file is rewritten with its mode kept.
#[test]
fn trial_output_is_refused_onto_a_link_and_into_a_directory_another_uid_owns() {
    let d = tempfile::tempdir().unwrap();
    let secret = secret(d.path());
    let link = d.path().join("out.json");
    std::os::unix::fs::symlink(&secret, &link).unwrap();
    let ran = trial_to(&d.path().join("out"));
    assert_eq!(ran.code, 2, "{}", ran.stderr);
    for needle in [link.to_str().unwrap(), "symbolic link"] {
        assert!(ran.stderr.contains(needle), "{needle}: {}", ran.stderr);
    }
    assert_eq!(std::fs::read_to_string(&secret).unwrap(), "root only");
    assert_eq!(entries(d.path()), ["out.json", "secret"]);

    let kept = d.path().join("kept");
    std::fs::write(kept.with_extension("json"), "old").unwrap();
    std::fs::set_permissions(
        kept.with_extension("json"),
        PermissionsExt::from_mode(0o640),
    )
    .unwrap();
    let ran = trial_to(&kept);
    assert_eq!(ran.code, 0, "{}", ran.stderr);
    assert_eq!(mode(&kept.with_extension("json")), 0o640);
    assert!(
        std::fs::read_to_string(kept.with_extension("json"))
            .unwrap()
            .starts_with('{')
    );

    if !as_root("trial_output_is_refused... (another uid's directory)") {
        return;
    }
    let theirs = d.path().join("theirs");
    std::fs::create_dir(&theirs).unwrap();
    chown(&theirs, NOBODY);
    let ran = trial_to(&theirs.join("out"));
    assert_eq!(ran.code, 2, "{}", ran.stderr);
    for needle in [theirs.to_str().unwrap(), "owned by uid 65534"] {
        assert!(ran.stderr.contains(needle), "{needle}: {}", ran.stderr);
    }
    assert!(entries(&theirs).is_empty(), "{:?}", entries(&theirs));
}

/// `camscroll record --frames N` of the rest fixture to `out`, with `extra` flags.
fn record(out: &Path, frames: u32, extra: &[&str]) -> Ran {
    run(camscroll()
        .args(["record", "--frames", &frames.to_string(), "--replay"])
        .arg(fixture("rest.y4m"))
        .arg("-o")
        .arg(out)
        .args(extra))
}

/// Finding 2: a recording is the owner's only (0600), unless `--mode` asks.
#[test]
fn recordings_are_0600_unless_asked() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("a.y4m");
    let ran = record(&out, 3, &[]);
    assert_eq!(ran.code, 0, "{}", ran.stderr);
    assert_eq!(mode(&out), 0o600);
    let shared = d.path().join("b.y4m");
    let ran = record(&shared, 3, &["--mode", "0644"]);
    assert_eq!(ran.code, 0, "{}", ran.stderr);
    assert_eq!(mode(&shared), 0o644);
    let ran = record(&d.path().join("c.y4m"), 3, &["--mode", "999"]);
    assert_eq!(ran.code, 2, "{}", ran.stderr);
    assert!(ran.stderr.contains("octal"), "{}", ran.stderr);
    assert_eq!(entries(d.path()), ["a.y4m", "b.y4m"]);
}

/// A tmpfs of 64 KiB, unmounted on drop.
struct SmallDisk {
    path: PathBuf,
    _dir: tempfile::TempDir,
}

impl SmallDisk {
    fn mount(test: &str) -> Option<SmallDisk> {
        if !as_root(test) {
            return None;
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("disk");
        std::fs::create_dir(&path).unwrap();
        let out = Command::new("mount")
            .args(["-t", "tmpfs", "-o", "size=64k,mode=0755", "tmpfs"])
            .arg(&path)
            .output()
            .unwrap();
        if !out.status.success() {
            eprintln!(
                "{test}: skipped: cannot mount a tmpfs here: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            return None;
        }
        Some(SmallDisk { path, _dir: dir })
    }

    /// Fills what is left with a file of its own (`filler`).
    fn fill(&self) {
        use std::io::Write;
        let mut f = std::fs::File::create(self.path.join("filler")).unwrap();
        let e = loop {
            if let Err(e) = f.write_all(&[1; 4096]) {
                break e;
            }
        };
        assert_eq!(e.raw_os_error(), Some(libc::ENOSPC), "{e}");
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.path).status();
    }
}

/// Finding 2: a full disk leaves no partial file and a clear error naming the path and the
/// cause (exit 1): a recording larger than the disk, trial results and a calibrated config on
/// a full disk (the old config whole).
#[test]
fn a_full_disk_leaves_no_partial_file_and_a_clear_error() {
    let Some(disk) = SmallDisk::mount("a_full_disk_leaves...") else {
        return;
    };
    // 30 frames of 160 x 120 are 576 KB.
    let out = disk.path.join("big.y4m");
    let ran = record(&out, 30, &[]);
    assert_eq!(ran.code, 1, "{}", ran.stderr);
    for needle in [out.to_str().unwrap(), "No space left on device"] {
        assert!(ran.stderr.contains(needle), "{needle}: {}", ran.stderr);
    }
    assert!(entries(&disk.path).is_empty(), "{:?}", entries(&disk.path));

    let config = disk.path.join("camscroll.toml");
    std::fs::write(&config, CONFIG).unwrap();
    disk.fill();
    let ran = trial_to(&disk.path.join("results"));
    assert_eq!(ran.code, 1, "{}", ran.stderr);
    assert!(ran.stderr.contains("No space left"), "{}", ran.stderr);
    assert!(ran.stderr.contains("results.json"), "{}", ran.stderr);

    let (_clip_dir, clip) = sweep();
    let ran = calibrate_write(&clip, &config);
    assert_eq!(ran.code, 1, "{}", ran.stderr);
    for needle in [config.to_str().unwrap(), "No space left on device"] {
        assert!(ran.stderr.contains(needle), "{needle}: {}", ran.stderr);
    }
    assert_eq!(std::fs::read_to_string(&config).unwrap(), CONFIG);
    assert_eq!(entries(&disk.path), ["camscroll.toml", "filler"]);
}

/// Finding 3: bad photographs are an input error (exit 2) naming the file, never a panic or
/// a read without end: a 0x0 PGM, /dev/zero, a FIFO without a writer, a directory, a header
/// claiming 100000 x 100000 over ten bytes.
#[test]
fn bad_photographs_exit_2_naming_the_file() {
    let d = tempfile::tempdir().unwrap();
    let write = |name: &str, bytes: &[u8]| {
        let p = d.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    };
    let fifo = d.path().join("fifo.pgm");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: mkfifo with a NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    let cases = [
        (write("empty.pgm", b"P5\n0 0\n255\n"), "no pixels (0x0)"),
        (write("flat.pgm", b"P5\n0 240\n255\n"), "no pixels (0x240)"),
        (PathBuf::from("/dev/zero"), "a character device"),
        (fifo, "a FIFO"),
        (d.path().to_path_buf(), "a directory"),
        (
            write("huge.pgm", b"P5\n100000 100000\n255\n0123456789"),
            "truncated PGM data",
        ),
    ];
    for (photo, why) in cases {
        let ran = run(camscroll()
            .args(["trial", "--simulate", "--targets", "1", "--photo"])
            .arg(&photo));
        assert_eq!(ran.code, 2, "{}: {}", photo.display(), ran.stderr);
        for needle in [photo.to_str().unwrap(), why] {
            assert!(ran.stderr.contains(needle), "{needle}: {}", ran.stderr);
        }
    }
}

/// `camscroll replay` of the rest fixture as nobody, with `home` as HOME (the lookup finds
/// `home/.config/camscroll/camscroll.toml`).
fn replay_as_nobody(home: &Path) -> Ran {
    run(camscroll()
        .arg("replay")
        .arg(fixture("rest.y4m"))
        .env("HOME", home)
        .env_remove("XDG_CONFIG_HOME")
        .uid(NOBODY)
        .gid(NOBODY))
}

/// Finding 11c: the config lookup checks the file's owner and its directories'. nobody's
/// config in a directory another uid owns, or writable by every user, is refused (exit 2,
/// naming the file and why); made nobody's own, it is read (its syntax error is reported).
#[test]
fn a_looked_up_config_another_uid_controls_is_refused() {
    if !as_root("a_looked_up_config...") {
        return;
    }
    let d = open_dir();
    let home = d.path().join("home");
    let dir = home.join(".config").join("camscroll");
    std::fs::create_dir_all(&dir).unwrap();
    for p in [&home, &home.join(".config")] {
        chown(p, NOBODY);
    }
    chown(&dir, OTHER);
    let config = dir.join("camscroll.toml");
    std::fs::write(&config, "this is not toml").unwrap();
    chown(&config, NOBODY);

    let ran = replay_as_nobody(&home);
    assert_eq!(ran.code, 2, "{}", ran.stderr);
    for needle in [
        "refusing the config file",
        config.to_str().unwrap(),
        "is owned by uid 4242",
    ] {
        assert!(ran.stderr.contains(needle), "{needle}: {}", ran.stderr);
    }

    chown(&dir, NOBODY);
    let ran = replay_as_nobody(&home);
    assert_eq!(ran.code, 2, "{}", ran.stderr);
    assert!(!ran.stderr.contains("refusing"), "{}", ran.stderr);
    assert!(
        ran.stderr
            .contains(&format!("config file {}", config.display())),
        "{}",
        ran.stderr
    );

    std::fs::set_permissions(&config, PermissionsExt::from_mode(0o666)).unwrap();
    let ran = replay_as_nobody(&home);
    assert_eq!(ran.code, 2, "{}", ran.stderr);
    assert!(
        ran.stderr.contains("it is writable by every user"),
        "{}",
        ran.stderr
    );
}
