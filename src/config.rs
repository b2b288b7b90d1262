//! Settings: built-in defaults, a TOML file (config/camscroll.toml documents every key), and
//! `--set key=value` overrides, validated into [`Settings`].
//!
//! Parsing works on a string apart from file reading; unknown keys are rejected with their
//! full dotted name, and every invalid value names its key.

use crate::frame::PixelFormat;
use crate::gesture::{
    AccelerationParams, AutoPauseParams, AxisLockParams, InertiaParams, ScrollParams,
    SmoothingParams,
};
use crate::motion::{Aggregate, QualityRules};
use crate::output::uinput::UinputParams;
use crate::protocol::DEFAULT_MAX_LINE;
use crate::source::{DeviceSpec, RawParams, SourceSpec};
use crate::tracker::TrackerParams;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Errors in configuration: always the user's to fix (exit code 2).
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read config file {path}: {source}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{origin}: {message}")]
    Syntax { origin: String, message: String },
    #[error("{origin}: {key}: {message}")]
    Key {
        origin: String,
        key: String,
        message: String,
    },
    #[error("--set {arg}: expected key=value")]
    SetSyntax { arg: String },
    #[error("{0}")]
    Usage(String),
}

/// The file's layout. Every section and key is optional; defaults are built in.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ConfigFile {
    pub source: SourceSection,
    pub replay: ReplaySection,
    pub tracker: TrackerSection,
    pub scroll: ScrollSection,
    pub server: ServerSection,
    pub output: OutputSection,
}

/// `[output]`: outputs besides the socket.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSection {
    pub uinput: UinputSection,
}

/// `[output.uinput]`: the virtual scroll wheel.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct UinputSection {
    pub enabled: bool,
    /// Scroll pixels per wheel notch (120 high-resolution units).
    pub pixels_per_notch: f64,
    /// The virtual device's name.
    pub name: String,
}

impl Default for UinputSection {
    fn default() -> Self {
        UinputSection {
            enabled: false,
            pixels_per_notch: 60.0,
            name: "camscroll wheel".into(),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SourceSection {
    /// Camera device node or stable path (/dev/v4l/by-id/...).
    pub device: Option<PathBuf>,
    pub width: u32,
    pub height: u32,
    pub fps: u32,
    /// Pixel formats in order of preference.
    pub formats: Vec<PixelFormat>,
    pub buffers: u32,
    pub timeout_ms: u64,
}

impl Default for SourceSection {
    fn default() -> Self {
        SourceSection {
            device: None,
            width: 640,
            height: 480,
            fps: 30,
            formats: vec![
                PixelFormat::Gray,
                PixelFormat::Nv12,
                PixelFormat::Yuv420p,
                PixelFormat::Yvu420p,
                PixelFormat::Yuyv,
                PixelFormat::Uyvy,
                PixelFormat::Mjpeg,
            ],
            buffers: 4,
            timeout_ms: 200,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ReplaySection {
    /// A recording to replay instead of a camera.
    pub file: Option<PathBuf>,
    /// Pace frames at the file's rate instead of as fast as possible.
    pub realtime: bool,
    /// Start over at the end of the file.
    #[serde(rename = "loop")]
    pub looped: bool,
    /// Raw .yuv only: "WxH", pixel format and rate.
    pub size: Option<String>,
    pub pixel_format: Option<PixelFormat>,
    pub fps: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackerSection {
    pub features: u32,
    pub window: u32,
    pub pyramid_levels: u32,
    pub quality: f64,
    pub min_distance: f64,
    pub max_iterations: u32,
    pub epsilon: f64,
    pub min_eigen: f64,
    pub aggregate: Aggregate,
    pub fb_threshold: f64,
    pub redetect_below: f64,
    pub min_tracked: u32,
    pub inlier_radius: f64,
    pub inlier_relative: f64,
    pub min_inlier_ratio: f64,
    pub threads: u32,
    pub max_width: u32,
    pub detect_level: u32,
    pub spread_grid: u32,
}

impl Default for TrackerSection {
    fn default() -> Self {
        let d = TrackerParams::default();
        TrackerSection {
            features: d.features as u32,
            window: d.window,
            pyramid_levels: d.pyramid_levels,
            quality: d.quality,
            min_distance: d.min_distance,
            max_iterations: d.max_iterations,
            epsilon: d.epsilon,
            min_eigen: d.min_eigen,
            aggregate: d.aggregate,
            fb_threshold: shortest_f64(d.fb_threshold),
            redetect_below: d.redetect_below,
            min_tracked: d.rules.min_tracked as u32,
            inlier_radius: shortest_f64(d.rules.inlier_radius),
            inlier_relative: shortest_f64(d.rules.inlier_relative),
            min_inlier_ratio: shortest_f64(d.rules.min_inlier_ratio),
            threads: d.threads,
            max_width: d.max_width,
            detect_level: d.detect_level,
            spread_grid: d.spread_grid,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScrollSection {
    pub scale_x: f64,
    pub scale_y: f64,
    pub threshold_x: f64,
    pub threshold_y: f64,
    pub invert_x: bool,
    pub invert_y: bool,
    /// An axis starts scrolling above threshold * (1 + hysteresis), stops at threshold.
    pub hysteresis: f64,
    /// Start with scrolling paused (the clutch out) until a client sends `resume`.
    pub start_paused: bool,
    /// `[scroll.smoothing]`, `[scroll.acceleration]`, ...: each gesture stage's settings, as
    /// `gesture.rs` defines and documents them.
    pub smoothing: SmoothingParams,
    pub acceleration: AccelerationParams,
    pub axis_lock: AxisLockParams,
    pub inertia: InertiaParams,
    pub auto_pause: AutoPauseParams,
}

impl Default for ScrollSection {
    fn default() -> Self {
        let d = ScrollParams::default();
        ScrollSection {
            scale_x: d.scale_x,
            scale_y: d.scale_y,
            threshold_x: d.threshold_x,
            threshold_y: d.threshold_y,
            invert_x: d.invert_x,
            invert_y: d.invert_y,
            hysteresis: d.hysteresis,
            start_paused: false,
            smoothing: d.smoothing,
            acceleration: d.acceleration,
            axis_lock: d.axis_lock,
            inertia: d.inertia,
            auto_pause: d.auto_pause,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServerSection {
    /// Socket path; default `$XDG_RUNTIME_DIR/camscroll.sock`, or `/run/camscroll.sock` for root.
    pub socket: Option<PathBuf>,
    /// Longest request line, bytes.
    pub max_line: usize,
    /// Messages queued per client; beyond it, its scroll deltas are merged and its motion
    /// lines dropped (and counted) until it catches up.
    pub client_queue: usize,
    /// Clients connected at once; one more gets an error line and is closed.
    pub max_clients: usize,
    /// Requests per second per client (a burst of as many is allowed); more get an error.
    pub max_requests_per_second: u32,
    /// Group of the socket file (a name or a number); default: the daemon's own group.
    pub socket_group: Option<String>,
    /// When either list is non-empty, only these users (uids) and groups (gids, primary or
    /// supplementary) may connect; the daemon's own uid always may.
    pub allow_uids: Vec<u32>,
    pub allow_gids: Vec<u32>,
}

impl Default for ServerSection {
    fn default() -> Self {
        ServerSection {
            socket: None,
            max_line: DEFAULT_MAX_LINE,
            client_queue: 256,
            max_clients: 256,
            max_requests_per_second: 100,
            socket_group: None,
            allow_uids: Vec::new(),
            allow_gids: Vec::new(),
        }
    }
}

/// Limits the socket server applies to each client.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    pub max_line: usize,
    pub client_queue: usize,
    pub max_clients: usize,
    pub max_requests_per_second: u32,
}

/// Who may connect, and the socket file's group.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Access {
    pub socket_group: Option<String>,
    pub allow_uids: Vec<u32>,
    pub allow_gids: Vec<u32>,
}

/// Where settings came from, so that they can be changed live (`set`) or reloaded (SIGHUP)
/// with exactly the validation of the start.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Origin {
    /// The config file, if any.
    pub file: Option<PathBuf>,
    /// The command line's overrides.
    pub overrides: Overrides,
    /// The file's table with every live `set` applied (the overrides are applied on top).
    pub table: toml::Table,
}

/// How frames are paced and repeated when replaying a file.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ReplayMode {
    pub realtime: bool,
    pub looped: bool,
}

/// Validated settings: what the daemon and replay run with.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    pub source: SourceSpec,
    pub replay: ReplayMode,
    pub tracker: TrackerParams,
    pub scroll: ScrollParams,
    /// Socket path; `None` when no default exists (not root and no `XDG_RUNTIME_DIR`).
    pub socket: Option<PathBuf>,
    pub limits: Limits,
    pub access: Access,
    /// Start with scrolling paused.
    pub start_paused: bool,
    /// The virtual scroll wheel, when on.
    pub uinput: Option<UinputParams>,
    /// Every key's effective value (defaults filled in), as `get` reports them.
    pub effective: ConfigFile,
    /// A listening socket passed by systemd (socket activation), set by the command line.
    pub listen_fd: Option<i32>,
    pub origin: Origin,
}

impl Settings {
    /// The socket path, or a usage error saying how to choose one.
    pub fn socket_path(&self) -> Result<&Path, ConfigError> {
        self.socket.as_deref().ok_or_else(|| {
            ConfigError::Usage(
                "no socket path: XDG_RUNTIME_DIR is not set and camscroll is not root; pass --socket PATH or set server.socket".into(),
            )
        })
    }
}

/// Overrides that the command line applies on top of the file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    /// `key=value` pairs from `--set`, applied in order.
    pub set: Vec<String>,
    pub device: Option<PathBuf>,
    pub replay: Option<PathBuf>,
    pub socket: Option<PathBuf>,
    pub realtime: bool,
    pub looped: bool,
    pub size: Option<String>,
    pub pixel_format: Option<PixelFormat>,
    pub fps: Option<f64>,
    /// `--uinput`: the virtual scroll wheel on, whatever the file says.
    pub uinput: bool,
}

/// Loads settings: the file (if any), then the overrides.
pub fn load(path: Option<&Path>, overrides: &Overrides) -> Result<Settings, ConfigError> {
    let (text, origin) = match path {
        Some(p) => (
            std::fs::read_to_string(p).map_err(|source| ConfigError::Read {
                path: p.to_path_buf(),
                source,
            })?,
            format!("config file {}", p.display()),
        ),
        None => (String::new(), "built-in defaults".to_string()),
    };
    let mut settings = from_str(&text, &origin, overrides)?;
    settings.origin.file = path.map(Path::to_path_buf);
    Ok(settings)
}

/// Parses settings from TOML text. `origin` names the text in errors.
pub fn from_str(text: &str, origin: &str, overrides: &Overrides) -> Result<Settings, ConfigError> {
    let table: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| ConfigError::Syntax {
            origin: origin.to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
    from_table(table, origin, overrides)
}

fn from_table(
    base: toml::Table,
    origin: &str,
    overrides: &Overrides,
) -> Result<Settings, ConfigError> {
    let mut table = base.clone();
    for arg in &overrides.set {
        apply_set(&mut table, arg)?;
    }
    let origin_with_sets = if overrides.set.is_empty() {
        origin.to_string()
    } else {
        format!("{origin} with --set")
    };
    let file: ConfigFile =
        serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
            let key = e.path().to_string();
            let message = e.into_inner().to_string();
            ConfigError::Key {
                origin: origin_with_sets.clone(),
                key: if key == "." {
                    "(top level)".into()
                } else {
                    key
                },
                // The first line: toml adds "in `key`", which the key already says.
                message: message.lines().next().unwrap_or("").trim_end().to_string(),
            }
        })?;
    let mut settings = validate(file, &origin_with_sets, overrides)?;
    settings.origin = Origin {
        file: None,
        overrides: overrides.clone(),
        table: base,
    };
    Ok(settings)
}

/// Reads the config file again (SIGHUP) with the same command-line overrides. Live `set`
/// changes are forgotten: the file is the truth again.
pub fn reload(current: &Settings) -> Result<Settings, ConfigError> {
    load(current.origin.file.as_deref(), &current.origin.overrides)
}

/// `current` with `changes` (dotted key, JSON value) applied, validated as at start. Keys that
/// only take effect on restart are refused. The command line's overrides still win, as they do
/// over the file.
pub fn with_changes(
    current: &Settings,
    changes: &[(String, serde_json::Value)],
) -> Result<Settings, ConfigError> {
    let mut table = current.origin.table.clone();
    for (key, value) in changes {
        if let Some(section) = RESTART_ONLY
            .iter()
            .find(|s| key == *s || key.starts_with(&format!("{s}.")))
        {
            return Err(ConfigError::Key {
                origin: "set".into(),
                key: key.clone(),
                message: format!(
                    "'{section}' takes effect on restart only; edit the config file and restart"
                ),
            });
        }
        let value = json_to_toml(value).ok_or_else(|| ConfigError::Key {
            origin: "set".into(),
            key: key.clone(),
            message: "null has no meaning here; give a number, boolean, string or list".into(),
        })?;
        set_value(&mut table, key, value, &format!("{key}=..."))?;
    }
    let mut settings = from_table(table, "set", &current.origin.overrides)?;
    settings.origin.file = current.origin.file.clone();
    Ok(settings)
}

/// An f32 as the f64 with the same shortest decimal form (0.1f32 as 0.1, not 0.10000000149).
fn shortest_f64(x: f32) -> f64 {
    x.to_string().parse().unwrap_or(f64::from(x))
}

/// Gives `new` the running values of everything only a restart can change (the source, the
/// replay mode, the socket), in its settings, its effective view and its table.
pub fn keep_restart_only(new: &mut Settings, running: &Settings) {
    new.source = running.source.clone();
    new.replay = running.replay;
    new.socket = running.socket.clone();
    new.listen_fd = running.listen_fd;
    new.access.socket_group = running.access.socket_group.clone();
    new.effective.source = running.effective.source.clone();
    new.effective.replay = running.effective.replay.clone();
    new.uinput = running.uinput.clone();
    new.effective.output = running.effective.output.clone();
    new.effective.server.socket = running.effective.server.socket.clone();
    new.effective.server.socket_group = running.effective.server.socket_group.clone();
    let (table, old) = (&mut new.origin.table, &running.origin.table);
    for section in ["source", "replay", "output"] {
        match old.get(section) {
            Some(v) => table.insert(section.into(), v.clone()),
            None => table.remove(section),
        };
    }
    let old_server = old.get("server").and_then(|v| v.as_table());
    if let Some(toml::Value::Table(server)) = table.get_mut("server") {
        for key in ["socket", "socket_group"] {
            match old_server.and_then(|s| s.get(key)) {
                Some(v) => server.insert(key.into(), v.clone()),
                None => server.remove(key),
            };
        }
    }
}

/// Keys (sections or single keys) a running daemon cannot change.
pub const RESTART_ONLY: [&str; 5] = [
    "source",
    "replay",
    "server.socket",
    "server.socket_group",
    "output",
];

fn json_to_toml(v: &serde_json::Value) -> Option<toml::Value> {
    Some(match v {
        serde_json::Value::Null => return None,
        serde_json::Value::Bool(b) => toml::Value::Boolean(*b),
        serde_json::Value::Number(n) => match n.as_i64() {
            Some(i) => toml::Value::Integer(i),
            None => toml::Value::Float(n.as_f64()?),
        },
        serde_json::Value::String(s) => toml::Value::String(s.clone()),
        serde_json::Value::Array(a) => {
            toml::Value::Array(a.iter().map(json_to_toml).collect::<Option<_>>()?)
        }
        serde_json::Value::Object(o) => toml::Value::Table(
            o.iter()
                .map(|(k, v)| Some((k.clone(), json_to_toml(v)?)))
                .collect::<Option<_>>()?,
        ),
    })
}

/// Applies one `key=value`: the value is TOML (`40`, `true`, `"median"`, `[1, 2]`), or a bare
/// string when it does not parse as TOML (`median`, `/dev/video0`).
fn apply_set(table: &mut toml::Table, arg: &str) -> Result<(), ConfigError> {
    let (key, raw) = arg
        .split_once('=')
        .filter(|(k, _)| !k.trim().is_empty())
        .ok_or_else(|| ConfigError::SetSyntax { arg: arg.into() })?;
    let key = key.trim();
    let raw = raw.trim();
    let value = format!("v = {raw}")
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()));
    set_value(table, key, value, arg)
}

/// Sets dotted `key` in `table`; `arg` names the request in errors.
fn set_value(
    table: &mut toml::Table,
    key: &str,
    value: toml::Value,
    arg: &str,
) -> Result<(), ConfigError> {
    let parts: Vec<&str> = key.split('.').collect();
    let mut node = table;
    for (i, part) in parts.iter().enumerate() {
        if part.is_empty() {
            return Err(ConfigError::SetSyntax { arg: arg.into() });
        }
        if i + 1 == parts.len() {
            node.insert(part.to_string(), value);
            return Ok(());
        }
        let entry = node
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        node = match entry {
            toml::Value::Table(t) => t,
            _ => {
                return Err(ConfigError::Key {
                    origin: "--set".into(),
                    key: parts[..=i].join("."),
                    message: "is a value, not a section".into(),
                });
            }
        };
    }
    unreachable!("split always yields at least one part")
}

/// `text` (a config file) with the dotted `values` set, its comments and layout kept; the
/// result is validated as a config file is. `origin` names the text in errors.
pub fn edit_text(text: &str, origin: &str, values: &[(&str, f64)]) -> Result<String, ConfigError> {
    let mut doc: toml_edit::DocumentMut =
        text.parse()
            .map_err(|e: toml_edit::TomlError| ConfigError::Syntax {
                origin: origin.to_string(),
                message: e.to_string().trim_end().to_string(),
            })?;
    for (key, value) in values {
        let parts: Vec<&str> = key.split('.').collect();
        let (last, sections) = parts.split_last().expect("a key has a name");
        let mut table = doc.as_table_mut();
        for (i, part) in sections.iter().enumerate() {
            let entry = table
                .entry(part)
                .or_insert_with(|| toml_edit::Item::Table(toml_edit::Table::new()));
            table = entry.as_table_mut().ok_or_else(|| ConfigError::Key {
                origin: origin.to_string(),
                key: parts[..=i].join("."),
                message: "is a value, not a section".into(),
            })?;
        }
        match table.get_mut(last).and_then(|i| i.as_value_mut()) {
            Some(v) => {
                // The new value with the old one's comments and spacing.
                let decor = v.decor().clone();
                *v = toml_edit::Value::from(*value);
                *v.decor_mut() = decor;
            }
            None => {
                table.insert(last, toml_edit::value(*value));
            }
        }
    }
    let out = doc.to_string();
    from_str(&out, origin, &Overrides::default())?;
    Ok(out)
}

/// Parses "WxH".
pub fn parse_size(s: &str) -> Option<(u32, u32)> {
    let (w, h) = s.split_once(['x', 'X'])?;
    Some((w.trim().parse().ok()?, h.trim().parse().ok()?))
}

fn default_socket() -> Option<PathBuf> {
    match std::env::var_os("XDG_RUNTIME_DIR") {
        Some(dir) if !dir.is_empty() => Some(PathBuf::from(dir).join("camscroll.sock")),
        _ if unsafe { libc::geteuid() } == 0 => Some(PathBuf::from("/run/camscroll.sock")),
        _ => None,
    }
}

fn validate(file: ConfigFile, origin: &str, o: &Overrides) -> Result<Settings, ConfigError> {
    let key_err = |key: &str, message: String| ConfigError::Key {
        origin: origin.to_string(),
        key: key.to_string(),
        message,
    };
    let range = |key: &str, v: f64, lo: f64, hi: f64| -> Result<(), ConfigError> {
        if v.is_finite() && v >= lo && v <= hi {
            Ok(())
        } else {
            Err(key_err(
                key,
                format!("{v} is out of range (expected {lo} to {hi})"),
            ))
        }
    };

    let t = &file.tracker;
    range("tracker.features", f64::from(t.features), 4.0, 2000.0)?;
    range("tracker.window", f64::from(t.window), 5.0, 101.0)?;
    range(
        "tracker.pyramid_levels",
        f64::from(t.pyramid_levels),
        0.0,
        8.0,
    )?;
    if !(t.quality > 0.0 && t.quality < 1.0) {
        return Err(key_err(
            "tracker.quality",
            format!(
                "{} is out of range (expected more than 0 and less than 1)",
                t.quality
            ),
        ));
    }
    range("tracker.min_distance", t.min_distance, 0.0, 1000.0)?;
    range(
        "tracker.max_iterations",
        f64::from(t.max_iterations),
        1.0,
        1000.0,
    )?;
    range("tracker.epsilon", t.epsilon, 1e-9, 10.0)?;
    range("tracker.min_eigen", t.min_eigen, 0.0, 1.0)?;
    range("tracker.fb_threshold", t.fb_threshold, 1e-3, 100.0)?;
    range("tracker.redetect_below", t.redetect_below, 0.0, 1.0)?;
    range(
        "tracker.min_tracked",
        f64::from(t.min_tracked),
        1.0,
        f64::from(t.features),
    )?;
    range("tracker.inlier_radius", t.inlier_radius, 1e-3, 100.0)?;
    range("tracker.inlier_relative", t.inlier_relative, 0.0, 1.0)?;
    range("tracker.min_inlier_ratio", t.min_inlier_ratio, 0.0, 1.0)?;
    range("tracker.threads", f64::from(t.threads), 0.0, 64.0)?;
    if t.max_width != 0 && t.max_width < 64 {
        return Err(key_err(
            "tracker.max_width",
            format!(
                "{} is out of range (expected 0 for full resolution, or at least 64)",
                t.max_width
            ),
        ));
    }
    range("tracker.spread_grid", f64::from(t.spread_grid), 0.0, 16.0)?;
    range(
        "tracker.detect_level",
        f64::from(t.detect_level),
        0.0,
        f64::from(t.pyramid_levels),
    )?;
    let tracker = TrackerParams {
        features: t.features as usize,
        window: t.window,
        pyramid_levels: t.pyramid_levels,
        quality: t.quality,
        min_distance: t.min_distance,
        max_iterations: t.max_iterations,
        epsilon: t.epsilon,
        min_eigen: t.min_eigen,
        aggregate: t.aggregate,
        fb_threshold: t.fb_threshold as f32,
        redetect_below: t.redetect_below,
        rules: QualityRules {
            min_tracked: t.min_tracked as usize,
            inlier_radius: t.inlier_radius as f32,
            inlier_relative: t.inlier_relative as f32,
            min_inlier_ratio: t.min_inlier_ratio as f32,
        },
        threads: t.threads,
        max_width: t.max_width,
        detect_level: t.detect_level,
        spread_grid: t.spread_grid,
    };

    let s = &file.scroll;
    range("scroll.scale_x", s.scale_x, -1e6, 1e6)?;
    range("scroll.scale_y", s.scale_y, -1e6, 1e6)?;
    range("scroll.threshold_x", s.threshold_x, 0.0, 1e6)?;
    range("scroll.threshold_y", s.threshold_y, 0.0, 1e6)?;
    range("scroll.hysteresis", s.hysteresis, 0.0, 10.0)?;
    let sm = &s.smoothing;
    range("scroll.smoothing.min_cutoff", sm.min_cutoff, 0.01, 1000.0)?;
    range("scroll.smoothing.beta", sm.beta, 0.0, 1000.0)?;
    range("scroll.smoothing.d_cutoff", sm.d_cutoff, 0.01, 1000.0)?;
    let ac = &s.acceleration;
    range("scroll.acceleration.speed_low", ac.speed_low, 0.0, 1e6)?;
    range("scroll.acceleration.speed_high", ac.speed_high, 0.0, 1e6)?;
    range("scroll.acceleration.max_gain", ac.max_gain, 0.01, 100.0)?;
    if ac.speed_high <= ac.speed_low {
        return Err(key_err(
            "scroll.acceleration.speed_high",
            format!(
                "{} is not above scroll.acceleration.speed_low ({})",
                ac.speed_high, ac.speed_low
            ),
        ));
    }
    range(
        "scroll.axis_lock.angle_deg",
        s.axis_lock.angle_deg,
        0.0,
        44.0,
    )?;
    let ie = &s.inertia;
    range("scroll.inertia.friction", ie.friction, 0.01, 1000.0)?;
    range("scroll.inertia.min_speed", ie.min_speed, 0.0, 1e6)?;
    range("scroll.inertia.stop_speed", ie.stop_speed, 0.001, 1e6)?;
    range("scroll.inertia.window_s", ie.window, 0.01, 2.0)?;
    let ap = &s.auto_pause;
    range("scroll.auto_pause.after_s", ap.after, 0.05, 3600.0)?;
    range(
        "scroll.auto_pause.resume_after_s",
        ap.resume_after,
        0.0,
        3600.0,
    )?;
    let scroll = ScrollParams {
        scale_x: s.scale_x,
        scale_y: s.scale_y,
        threshold_x: s.threshold_x,
        threshold_y: s.threshold_y,
        invert_x: s.invert_x,
        invert_y: s.invert_y,
        hysteresis: s.hysteresis,
        smoothing: s.smoothing,
        acceleration: s.acceleration,
        axis_lock: s.axis_lock,
        inertia: s.inertia,
        auto_pause: s.auto_pause,
    };

    let src = &file.source;
    range("source.width", f64::from(src.width), 16.0, 16384.0)?;
    range("source.height", f64::from(src.height), 16.0, 16384.0)?;
    range("source.fps", f64::from(src.fps), 1.0, 1000.0)?;
    range("source.buffers", f64::from(src.buffers), 2.0, 32.0)?;
    range("source.timeout_ms", src.timeout_ms as f64, 10.0, 60_000.0)?;
    if src.formats.is_empty() {
        return Err(key_err("source.formats", "the list is empty".into()));
    }
    if let Some(bad) = src
        .formats
        .iter()
        .find(|f| crate::source::v4l2::fourcc_of(**f).is_none())
    {
        return Err(key_err(
            "source.formats",
            format!(
                "{bad} is not a camera format (expected gray, nv12, yuv420p, yvu420p, yuyv, uyvy, mjpeg)"
            ),
        ));
    }

    let r = &file.replay;
    let replay_file = o.replay.clone().or_else(|| r.file.clone());
    let device = o.device.clone().or_else(|| src.device.clone());
    let source = if let Some(path) = replay_file {
        if o.device.is_some() && o.replay.is_some() {
            return Err(ConfigError::Usage(
                "--device and --replay exclude each other".into(),
            ));
        }
        let size = o.size.clone().or_else(|| r.size.clone());
        let pixel_format = o.pixel_format.or(r.pixel_format);
        let fps = o.fps.or(r.fps);
        let is_raw = size.is_some()
            || pixel_format.is_some()
            || path
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("yuv"));
        let raw = if is_raw {
            let size = size.ok_or_else(|| {
                ConfigError::Usage(format!(
                    "{}: a raw .yuv file needs --size WxH (and --pixel-format, --fps)",
                    path.display()
                ))
            })?;
            let (width, height) = parse_size(&size)
                .ok_or_else(|| key_err("replay.size", format!("'{size}' is not WxH")))?;
            let fps = fps.unwrap_or(30.0);
            range("replay.fps", fps, 0.1, 1000.0)?;
            let pixel_format = pixel_format.unwrap_or(PixelFormat::Gray);
            if !pixel_format.is_raw() {
                return Err(key_err(
                    "replay.pixel_format",
                    format!(
                        "{pixel_format} frames have no fixed size; a raw .yuv file cannot hold them"
                    ),
                ));
            }
            Some(RawParams {
                width,
                height,
                pixel_format,
                fps,
            })
        } else {
            if fps.is_some() {
                return Err(ConfigError::Usage(format!(
                    "{}: --fps is for raw .yuv files; a .y4m file carries its own rate",
                    path.display()
                )));
            }
            None
        };
        SourceSpec::File { path, raw }
    } else {
        SourceSpec::Device(DeviceSpec {
            path: device.unwrap_or_else(|| PathBuf::from("/dev/video0")),
            width: src.width,
            height: src.height,
            fps: src.fps,
            formats: src.formats.clone(),
            buffers: src.buffers,
            timeout: Duration::from_millis(src.timeout_ms),
        })
    };

    let sv = &file.server;
    range("server.max_line", sv.max_line as f64, 64.0, 1_048_576.0)?;
    range(
        "server.client_queue",
        sv.client_queue as f64,
        16.0,
        1_048_576.0,
    )?;
    range("server.max_clients", sv.max_clients as f64, 1.0, 65_536.0)?;
    range(
        "server.max_requests_per_second",
        f64::from(sv.max_requests_per_second),
        1.0,
        1_000_000.0,
    )?;
    if let Some(g) = &sv.socket_group
        && g.trim().is_empty()
    {
        return Err(key_err("server.socket_group", "the name is empty".into()));
    }
    let u = &file.output.uinput;
    range(
        "output.uinput.pixels_per_notch",
        u.pixels_per_notch,
        0.1,
        100_000.0,
    )?;
    if u.name.trim().is_empty() || u.name.len() > 79 {
        return Err(key_err(
            "output.uinput.name",
            "must be 1 to 79 bytes (the kernel's limit)".into(),
        ));
    }
    let uinput = (o.uinput || u.enabled).then(|| UinputParams {
        pixels_per_notch: u.pixels_per_notch,
        name: u.name.clone(),
    });
    let replay = ReplayMode {
        realtime: o.realtime || r.realtime,
        looped: o.looped || r.looped,
    };
    let mut settings = Settings {
        source,
        replay,
        tracker,
        scroll,
        socket: o
            .socket
            .clone()
            .or_else(|| sv.socket.clone())
            .or_else(default_socket),
        limits: Limits {
            max_line: sv.max_line,
            client_queue: sv.client_queue,
            max_clients: sv.max_clients,
            max_requests_per_second: sv.max_requests_per_second,
        },
        access: Access {
            socket_group: sv.socket_group.clone(),
            allow_uids: sv.allow_uids.clone(),
            allow_gids: sv.allow_gids.clone(),
        },
        start_paused: file.scroll.start_paused,
        uinput,
        origin: Origin::default(),
        listen_fd: None,
        effective: file,
    };
    settings.effective.output.uinput.enabled = settings.uinput.is_some();
    Ok(settings)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str, sets: &[&str]) -> Result<Settings, ConfigError> {
        let o = Overrides {
            set: sets.iter().map(|s| s.to_string()).collect(),
            ..Overrides::default()
        };
        from_str(text, "test.toml", &o)
    }

    #[test]
    fn defaults_are_the_papers_and_ours() {
        let s = parse("", &[]).unwrap();
        assert_eq!(s.tracker.features, 40);
        assert_eq!(s.tracker.aggregate, Aggregate::Consensus);
        assert_eq!(s.scroll, ScrollParams::default());
        match s.source {
            SourceSpec::Device(d) => assert_eq!(d.path, PathBuf::from("/dev/video0")),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn the_shipped_example_is_valid_and_complete() {
        let text = include_str!("../config/camscroll.toml");
        let s = parse(text, &[]).unwrap();
        assert_eq!(s.tracker, TrackerParams::default());
        // Every key is written out (commented or not) in the example.
        for key in [
            "device",
            "width",
            "height",
            "fps",
            "formats",
            "buffers",
            "timeout_ms",
            "file",
            "realtime",
            "loop",
            "size",
            "pixel_format",
            "features",
            "window",
            "pyramid_levels",
            "quality",
            "min_distance",
            "max_iterations",
            "epsilon",
            "min_eigen",
            "aggregate",
            "fb_threshold",
            "redetect_below",
            "min_tracked",
            "inlier_radius",
            "inlier_relative",
            "min_inlier_ratio",
            "threads",
            "max_width",
            "detect_level",
            "spread_grid",
            "scale_x",
            "scale_y",
            "threshold_x",
            "threshold_y",
            "invert_x",
            "invert_y",
            "socket",
            "max_line",
            "client_queue",
        ] {
            assert!(
                text.contains(&format!("{key} =")),
                "config/camscroll.toml lacks {key}"
            );
        }
    }

    #[test]
    fn unknown_keys_are_named() {
        let e = parse("[tracker]\nfeaturs = 3\n", &[])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("tracker.featurs") && e.contains("unknown field"),
            "{e}"
        );
        let e = parse("[trackr]\n", &[]).unwrap_err().to_string();
        assert!(e.contains("trackr"), "{e}");
        let e = parse("", &["scroll.speed=2"]).unwrap_err().to_string();
        assert!(e.contains("scroll.speed") && e.contains("--set"), "{e}");
    }

    #[test]
    fn bad_values_name_their_key() {
        let e = parse("[tracker]\nfeatures = \"many\"\n", &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("tracker.features"), "{e}");
        let e = parse("", &["tracker.window=2"]).unwrap_err().to_string();
        assert!(
            e.contains("tracker.window") && e.contains("out of range"),
            "{e}"
        );
        let e = parse("", &["tracker.aggregate=average"])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("tracker.aggregate") && e.contains("average"),
            "{e}"
        );
        let e = parse("[scroll\n", &[]).unwrap_err().to_string();
        assert!(e.contains("test.toml"), "{e}");
        let e = parse("", &["novalue"]).unwrap_err().to_string();
        assert!(e.contains("novalue") && e.contains("key=value"), "{e}");
        let e = parse("", &["source.formats=[\"yuv444p\"]"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("source.formats"), "{e}");
    }

    #[test]
    fn set_overrides_the_file() {
        let s = parse(
            "[scroll]\nscale_x = 2.0\n",
            &[
                "scroll.scale_x=3.5",
                "tracker.aggregate=mean",
                "scroll.invert_y=true",
            ],
        )
        .unwrap();
        assert_eq!(s.scroll.scale_x, 3.5);
        assert!(s.scroll.invert_y);
        assert_eq!(s.tracker.aggregate, Aggregate::Mean);
    }

    #[test]
    fn raw_files_need_a_size() {
        let o = Overrides {
            replay: Some("clip.yuv".into()),
            ..Overrides::default()
        };
        let e = from_str("", "t", &o).unwrap_err().to_string();
        assert!(e.contains("clip.yuv") && e.contains("--size"), "{e}");
        let o = Overrides {
            replay: Some("clip.yuv".into()),
            size: Some("320x240".into()),
            pixel_format: Some(PixelFormat::Nv12),
            ..Overrides::default()
        };
        match from_str("", "t", &o).unwrap().source {
            SourceSpec::File { raw: Some(r), .. } => {
                assert_eq!(
                    (r.width, r.height, r.pixel_format),
                    (320, 240, PixelFormat::Nv12)
                )
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn edits_keep_comments_and_are_validated() {
        let text =
            "# mine\n[scroll]\n# lambda\nscale_x = 1.0 # per axis\n\n[tracker]\nfeatures = 50\n";
        let out = edit_text(
            text,
            "t.toml",
            &[("scroll.scale_x", 2.5), ("scroll.threshold_y", 0.04)],
        )
        .unwrap();
        assert!(out.contains("# mine") && out.contains("# lambda"), "{out}");
        assert!(out.contains("scale_x = 2.5 # per axis"), "{out}");
        assert!(out.contains("features = 50"), "{out}");
        let s = parse(&out, &[]).unwrap();
        assert_eq!((s.scroll.scale_x, s.scroll.threshold_y), (2.5, 0.04));
        // A new section when the file has none; an invalid result is refused.
        let out = edit_text("", "t.toml", &[("scroll.scale_y", 3.0)]).unwrap();
        assert_eq!(parse(&out, &[]).unwrap().scroll.scale_y, 3.0);
        let e = edit_text("", "t.toml", &[("scroll.threshold_x", -1.0)]).unwrap_err();
        assert!(e.to_string().contains("scroll.threshold_x"), "{e}");
        let e = edit_text("scroll = 1\n", "t.toml", &[("scroll.scale_x", 1.0)]).unwrap_err();
        assert!(e.to_string().contains("not a section"), "{e}");
    }
}
