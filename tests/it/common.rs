//! Helpers shared by the integration tests: paths, the truth files, running replays.

#![allow(dead_code)]

use camscroll::config::{self, Overrides, Settings};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use tokio_util::sync::CancellationToken;

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn fixture(name: &str) -> PathBuf {
    root().join("fixtures").join(name)
}

/// The binary under test.
pub fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_camscroll"));
    c.env_remove("RUST_LOG");
    c
}

pub fn run_bin(args: &[&str]) -> Output {
    bin().args(args).output().expect("the binary runs")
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

/// Settings for replaying `file`, with `--set` overrides.
pub fn replay_settings(file: &Path, sets: &[&str]) -> Settings {
    let o = Overrides {
        replay: Some(file.to_path_buf()),
        set: sets.iter().map(|s| s.to_string()).collect(),
        ..Overrides::default()
    };
    config::from_str("", "test", &o).unwrap()
}

/// Replays in process through the production pipeline; returns every message.
pub fn replay_messages(settings: &Settings) -> Vec<Value> {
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
