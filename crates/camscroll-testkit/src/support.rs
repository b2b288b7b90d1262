//! Helpers shared by the integration tests (tests/it) and the benchmarks (benches/): paths and
//! the binary, one settings builder, an in-process daemon and the binary as a child process,
//! JSON-lines clients (async and blocking), and the replays' messages.

mod client;
mod daemon;
mod relay;
mod settings;
mod tmux;

pub use client::{BlockingClient, Client, Received, command, resume, subscribed};
pub use daemon::{Process, TestDaemon, wait_for};
pub use relay::Relay;
pub use settings::TestSettings;
pub use tmux::Tmux;

use camscroll::frame::Frame;
use camscroll::source::y4m::Y4mSource;
use camscroll::source::{Fetched, FrameSource};
use camscroll::synth::{ClipSpec, GrayImage, path_with_legs, write_clip};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;
use std::time::Duration;
use tokio_util::sync::CancellationToken;

/// How long a test waits for what must come (a message, a connection, an exit) before it
/// calls it a hang. Only a hang bound: nothing is asserted about how fast things are.
pub const WAIT: Duration = Duration::from_secs(20);

/// The repository's root (this crate lives in crates/camscroll-testkit).
pub fn root() -> PathBuf {
    let kit = Path::new(env!("CARGO_MANIFEST_DIR"));
    kit.parent()
        .and_then(Path::parent)
        .expect("the testkit lives two levels below the root")
        .to_path_buf()
}

/// A benchmark input of the testkit (crates/camscroll-testkit/data/: the Python reference and
/// its requirements, the rendered scene and its renderer, the stress table's baseline).
pub fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("data")
        .join(name)
}

pub fn fixture(name: &str) -> PathBuf {
    root().join("fixtures").join(name)
}

/// The directory of the build profile that runs this test or benchmark (target/release): a
/// test binary runs from its `deps` folder, beside which cargo puts the crate's binaries.
fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the test binary knows its path");
    let deps = exe.parent().expect("the test binary is in a folder");
    deps.parent().unwrap_or(deps).to_path_buf()
}

/// The path of the built camscroll binary (cargo builds it before the package's integration
/// tests and benchmarks; `CAMSCROLL_BIN` names another).
pub fn bin() -> PathBuf {
    match std::env::var_os("CAMSCROLL_BIN") {
        Some(path) => PathBuf::from(path),
        None => profile_dir().join("camscroll"),
    }
}

/// A scratch folder for what the tests generate and keep between runs (inputs made once per
/// build), under the build's own folder.
pub fn scratch() -> PathBuf {
    let dir = profile_dir().join("testkit-tmp");
    std::fs::create_dir_all(&dir).expect("the scratch folder can be made");
    dir
}

/// Whether the tests run as root (they can then act as a second user, `nobody`).
pub fn is_root() -> bool {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() == 0 }
}

/// Says that `test` cannot run here and why, and counts it: the line goes to stderr and to
/// the file `CAMSCROLL_SKIP_LOG` names (scripts/test.sh prints them in its summary), so that a
/// test that did not run never passes silently.
pub fn skip(test: &str, why: &str) {
    eprintln!("{test}: skipped: {why}");
    if let Some(log) = std::env::var_os("CAMSCROLL_SKIP_LOG") {
        use std::io::Write;
        let line = format!("{test}: {why}\n");
        let appended = std::fs::OpenOptions::new()
            .append(true)
            .create(true)
            .open(&log)
            .and_then(|mut f| f.write_all(line.as_bytes()));
        if let Err(e) = appended {
            eprintln!("{test}: the skip could not be counted in {log:?}: {e}");
        }
    }
}

/// Skips `test` (counted, see [`skip`]) unless the tests run as root; true when it may run.
pub fn needs_root(test: &str, why: &str) -> bool {
    if !is_root() {
        skip(test, &format!("needs root: {why}"));
    }
    is_root()
}

/// The binary as a command, without the caller's RUST_LOG.
pub fn camscroll() -> Command {
    let mut c = Command::new(bin());
    c.env_remove("RUST_LOG");
    c
}

pub fn run_bin(args: &[&str]) -> Output {
    camscroll().args(args).output().expect("the binary runs")
}

/// True device motion per frame from a fixture's truth file.
pub fn truth(name: &str) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(fixture(&format!("{name}.truth.json"))).unwrap();
    let v: Value = serde_json::from_str(&text).unwrap();
    v["motion"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| (p[0].as_f64().unwrap(), p[1].as_f64().unwrap()))
        .collect()
}

/// Replays in process through the production pipeline; returns every message.
pub fn replay_messages(settings: &camscroll::config::Settings) -> Vec<Value> {
    let mut out = Vec::new();
    camscroll::daemon::replay(settings, &mut out, CancellationToken::new()).unwrap();
    parse_lines(&out)
}

pub fn parse_lines(bytes: &[u8]) -> Vec<Value> {
    std::str::from_utf8(bytes)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("bad line {l:?}: {e}")))
        .collect()
}

pub fn of_type<'a>(msgs: &'a [Value], t: &str) -> Vec<&'a Value> {
    msgs.iter().filter(|m| m["type"] == t).collect()
}

pub fn f(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing in {v}"))
}

pub fn seq(v: &Value) -> u64 {
    v["seq"].as_u64().unwrap()
}

/// Reads every luma frame of a y4m file.
pub fn read_frames(path: &Path) -> Vec<Frame> {
    let mut src = Y4mSource::open(path).unwrap();
    let mut frames = Vec::new();
    loop {
        let mut f = Frame::default();
        match src.read_frame(&mut f).unwrap() {
            Fetched::Frame => frames.push(f),
            Fetched::End => return frames,
            Fetched::Idle => unreachable!("a file is never idle"),
        }
    }
}

/// The angle between two directions (radians, 0 to pi).
pub fn angle_diff(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(std::f64::consts::TAU);
    d.min(std::f64::consts::TAU - d)
}

/// A long clip (2633 frames of 128x96), enough output (about 5000 lines, 650 kB) to overflow
/// what a client that never reads can hold (its socket's kernel buffer and its queue): made
/// once per run.
pub fn long_clip() -> &'static Path {
    static CLIP: OnceLock<PathBuf> = OnceLock::new();
    CLIP.get_or_init(|| {
        let dir = scratch();
        let path = dir.join("service-long.y4m");
        let photo = GrayImage::load_pgm(&fixture("photos/gravel.pgm")).unwrap();
        let mut legs = Vec::new();
        for _ in 0..48 {
            legs.extend_from_slice(&[(15, 0), (0, 12), (-15, 0), (0, -12)]);
        }
        let spec = ClipSpec {
            width: 128,
            height: 96,
            zoom: 1.0,
            path: path_with_legs((40.0, 40.0), 2.0, &legs, 20),
            blur_samples: 2,
            exposure: 0.5,
            noise_sigma: 2.0,
            seed: 5,
            fps: 30.0,
        };
        let tmp = dir.join(format!("service-long.{}.tmp", std::process::id()));
        write_clip(&photo, &spec, camscroll::frame::PixelFormat::Gray, &tmp).unwrap();
        std::fs::rename(&tmp, &path).unwrap();
        path
    })
}

/// What the pipeline emits on a clip: its frames, and the exact sum and count of its scroll
/// deltas.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    pub frames: u64,
    pub dx: f64,
    pub dy: f64,
    pub deltas: u64,
}

impl Reference {
    /// Replays `clip` in process (on a blocking thread).
    pub async fn of(clip: &Path) -> Reference {
        let clip = clip.to_path_buf();
        tokio::task::spawn_blocking(move || Reference::of_blocking(&clip))
            .await
            .unwrap()
    }

    pub fn of_blocking(clip: &Path) -> Reference {
        let msgs = replay_messages(&TestSettings::replay(clip).build());
        let scrolls = of_type(&msgs, "scroll");
        let (dx, dy) = scrolls
            .iter()
            .fold((0.0, 0.0), |(x, y), s| (x + f(s, "dx"), y + f(s, "dy")));
        Reference {
            frames: of_type(&msgs, "motion").len() as u64,
            dx,
            dy,
            deltas: scrolls.len() as u64,
        }
    }

    /// True when (`x`, `y`) is this sum, to rounding.
    pub fn same_sum(&self, x: f64, y: f64, tol: f64) -> bool {
        (x - self.dx).abs() < tol && (y - self.dy).abs() < tol
    }
}
