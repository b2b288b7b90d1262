//! Settings: built-in defaults, a TOML file (config/camscroll.toml documents every key), and
//! `--set key=value` overrides, validated into [`Settings`].
//!
//! Parsing works on a string apart from file reading; unknown keys are rejected with their
//! full dotted name, and every invalid value names its key. Each section's type is in
//! [`file`] (the tracker's and the scroll's are the runtime parameter types themselves,
//! [`TrackerParams`] and `ScrollParams`) and checks its own keys with a [`Section`](crate::settings::Section).

mod edit;
mod file;
mod live;
mod owner;
mod removed;
mod table;
mod validate;

pub use edit::edit_text;
pub use file::{
    CONFIG_READ_TIMEOUT, ConfigFile, IoUringMode, MAX_CONFIG_BYTES, MAX_QUEUED, OutputSection,
    ReplaySection, ServerSection, SourceSection, UinputSection, read_config,
};
pub use live::{Reloaded, reload, with_changes};
pub use removed::{REMOVED, why_removed};

use crate::frame::PixelFormat;
use crate::gesture::ScrollParams;
use crate::output::uinput::UinputParams;
use crate::pretty::clip_lines;
use crate::protocol::{self, ServerMessage};
use crate::source::SourceSpec;
use crate::tracker::TrackerParams;
use std::path::{Path, PathBuf};

/// Errors in configuration: always the user's to fix (exit code 2).
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read config file {path}: {source}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: {}", clip_lines(.origin), clip_lines(.message))]
    Syntax { origin: String, message: String },
    #[error("{}: {}: {}", clip_lines(.origin), clip_lines(.key), clip_lines(.message))]
    Key {
        origin: String,
        key: String,
        message: String,
    },
    #[error("--set {}: expected key=value", clip_lines(.arg))]
    SetSyntax { arg: String },
    #[error("{}", clip_lines(.0))]
    Usage(String),
    #[error(
        "refusing the config file {path}: {what}, so another user could change camscroll's settings (make it and its directories yours and writable by you alone, or name a file with --config)"
    )]
    Untrusted { path: PathBuf, what: String },
}

/// Limits the socket server applies to each client.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    pub max_line: usize,
    pub client_queue: usize,
    pub max_clients: usize,
    /// `server.max_clients_per_uid`: connections one uid may hold (control users aside).
    pub max_clients_per_uid: usize,
    /// Of `max_clients`, the slots only control users may take (derived from it).
    pub reserved_slots: usize,
    /// `server.idle_timeout_s`: a connection with no subscription is closed after this long
    /// without a request.
    pub idle_timeout: std::time::Duration,
    /// `server.io_uring`: whether the fan-out batches its sends with io_uring.
    pub io_uring: IoUringMode,
}

/// The on-demand timers (zero turns one off).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Idle {
    /// `source.idle_close_s`: the source stays open this long after its last consumer.
    pub close: std::time::Duration,
    /// `server.idle_exit_s`: the daemon exits after this long with no client.
    pub exit: std::time::Duration,
}

/// Who may connect, who may steer, and the socket file's group.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Access {
    pub socket_group: Option<String>,
    pub allow_uids: Vec<u32>,
    pub allow_gids: Vec<u32>,
    /// Users and groups that may use the control commands besides the daemon's own uid and
    /// root (`server.control_uids`, `server.control_gids`).
    pub control_uids: Vec<u32>,
    pub control_gids: Vec<u32>,
}

/// Where settings came from, so that they can be changed live (`set`) or reloaded (SIGHUP)
/// with exactly the validation of the start.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Origin {
    /// The config file, if any.
    pub file: Option<PathBuf>,
    /// Whether the lookup found it (not `--config`): its owner is checked on every read.
    pub found: bool,
    /// The command line's overrides.
    pub overrides: Overrides,
    /// The file's table with every live `set` applied (the overrides are applied on top).
    pub table: toml::Table,
    /// One line for each removed setting the file or `--set` still gave (each is ignored, and
    /// logged as a warning when read).
    pub removed: Vec<String>,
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
    /// The zoom gesture (`[zoom]`).
    pub zoom: crate::zoom::ZoomParams,
    /// Socket path; `None` when no default exists (not root and no `XDG_RUNTIME_DIR`).
    pub socket: Option<PathBuf>,
    pub limits: Limits,
    pub access: Access,
    pub idle: Idle,
    /// Start with scrolling paused: `scroll.start_paused`, unless the caller decides otherwise
    /// (calibration never starts paused).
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

    /// Every key's effective value, by section, as clients see them (`get`, `settings`).
    pub fn view(&self) -> serde_json::Value {
        serde_json::to_value(&self.effective).expect("settings serialize")
    }

    /// The `settings` message: the [`view`](Settings::view), and, after a change, the keys
    /// that changed and why (`set`, `reload`).
    pub fn message(&self, changed: Option<Vec<String>>, reason: Option<&str>) -> ServerMessage {
        ServerMessage::Settings(protocol::SettingsMessage {
            settings: self.view(),
            changed,
            reason: reason.map(str::to_string),
        })
    }

    /// The full dotted keys (`scroll.smoothing.min_cutoff`) whose effective values differ
    /// between `self` and `other`, in key order.
    pub fn changed_keys(&self, other: &Settings) -> Vec<String> {
        let mut keys = Vec::new();
        diff_keys("", &self.view(), &other.view(), &mut keys);
        keys
    }

    /// The summary of the live scroll and tracker settings that `status` reports.
    pub fn status_view(&self) -> protocol::SettingsView {
        protocol::SettingsView {
            scale_x: self.scroll.scale_x,
            scale_y: self.scroll.scale_y,
            threshold_x: self.scroll.threshold_x,
            threshold_y: self.scroll.threshold_y,
            invert_x: self.scroll.invert_x,
            invert_y: self.scroll.invert_y,
            aggregate: self.tracker.aggregate.name().into(),
            features: self.tracker.features as u32,
        }
    }
}

/// Pushes to `out` the dotted key (under `prefix`) of every leaf where `a` and `b` differ.
fn diff_keys(prefix: &str, a: &serde_json::Value, b: &serde_json::Value, out: &mut Vec<String>) {
    match (a.as_object(), b.as_object()) {
        (Some(a), Some(b)) => {
            // A key may be in either alone (an optional one left out, `server.max_clients`).
            let only_b = b.keys().filter(|k| !a.contains_key(*k));
            let keys: Vec<&String> = a.keys().chain(only_b).collect();
            let null = serde_json::Value::Null;
            for k in keys {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                diff_keys(
                    &key,
                    a.get(k).unwrap_or(&null),
                    b.get(k).unwrap_or(&null),
                    out,
                );
            }
        }
        _ if a != b => out.push(prefix.to_string()),
        _ => {}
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
/// The system-wide config file (the package's conffile).
pub const SYSTEM_CONFIG: &str = "/etc/camscroll/camscroll.toml";

/// Which config file to read: `explicit` (`--config`) if given; else, for a user (not root),
/// `$XDG_CONFIG_HOME/camscroll/camscroll.toml` (`~/.config/...`) if it exists; else
/// [`SYSTEM_CONFIG`] if it exists; else none (the built-in defaults).
///
/// A file found by the lookup (not `explicit`) must be the user's or root's and writable by
/// no one else, as must every directory above it ([`ConfigError::Untrusted`] otherwise).
pub fn find(explicit: Option<&Path>) -> Result<Option<PathBuf>, ConfigError> {
    if let Some(p) = explicit {
        return Ok(Some(p.to_path_buf()));
    }
    // SAFETY: geteuid has no preconditions and cannot fail.
    let root = unsafe { libc::geteuid() } == 0;
    let env = |k| std::env::var_os(k);
    let found = candidates(root, env("XDG_CONFIG_HOME"), env("HOME"))
        .into_iter()
        .find(|p| p.is_file());
    if let Some(p) = &found {
        owner::check(p)?;
    }
    Ok(found)
}

/// Where to look for a config file, in order: the user's (not for root), then the system's.
/// Relative `XDG_CONFIG_HOME` or `HOME` values are ignored, as the XDG spec says.
fn candidates(
    root: bool,
    xdg_config_home: Option<std::ffi::OsString>,
    home: Option<std::ffi::OsString>,
) -> Vec<PathBuf> {
    let absolute = |v: std::ffi::OsString| Some(PathBuf::from(v)).filter(|p| p.is_absolute());
    let user = xdg_config_home
        .and_then(absolute)
        .or_else(|| home.and_then(absolute).map(|h| h.join(".config")))
        .filter(|_| !root)
        .map(|base| base.join("camscroll").join("camscroll.toml"));
    user.into_iter()
        .chain([PathBuf::from(SYSTEM_CONFIG)])
        .collect()
}

/// Loads the config [`find`] picks for `explicit`, with `overrides`.
pub fn load_found(explicit: Option<&Path>, overrides: &Overrides) -> Result<Settings, ConfigError> {
    let mut settings = load(find(explicit)?.as_deref(), overrides)?;
    settings.origin.found = explicit.is_none() && settings.origin.file.is_some();
    Ok(settings)
}

pub fn load(path: Option<&Path>, overrides: &Overrides) -> Result<Settings, ConfigError> {
    let text = match path {
        Some(p) => file::read_config(p)?,
        None => String::new(),
    };
    let mut settings = from_str(&text, &origin_of(path), overrides)?;
    settings.origin.file = path.map(Path::to_path_buf);
    Ok(settings)
}

/// How errors name the settings [`load`] reads from `path`.
fn origin_of(path: Option<&Path>) -> String {
    match path {
        Some(p) => format!("config file {}", p.display()),
        None => "built-in defaults".to_string(),
    }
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

/// Settings from a config table (`base`) with the `--set` overrides applied on top.
fn from_table(
    base: toml::Table,
    origin: &str,
    overrides: &Overrides,
) -> Result<Settings, ConfigError> {
    let mut base = base;
    let mut removed = removed::strip(&mut base, REMOVED);
    let mut table = base.clone();
    for arg in &overrides.set {
        table::apply_set(&mut table, arg)?;
    }
    removed.extend(removed::strip(&mut table, REMOVED));
    for line in &removed {
        tracing::warn!("{origin}: {line}");
    }
    let origin_with_sets = if overrides.set.is_empty() {
        origin.to_string()
    } else {
        format!("{origin} with --set")
    };
    // A size or format list given (not the defaults) wins over the choice of a mode by cost.
    let has = |key: &str| table.get("source").and_then(|s| s.get(key)).is_some();
    let given = (has("width") || has("height"), has("formats"));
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
    let mut settings = validate::validate(file, &origin_with_sets, overrides)?;
    if let SourceSpec::Device(d) = &mut settings.source {
        (d.size_configured, d.formats_configured) = given;
    }
    settings.origin = Origin {
        file: None,
        found: false,
        overrides: overrides.clone(),
        table: base,
        removed,
    };
    Ok(settings)
}

/// Parses "WxH".
pub fn parse_size(s: &str) -> Option<(u32, u32)> {
    let (w, h) = s.split_once(['x', 'X'])?;
    Some((w.trim().parse().ok()?, h.trim().parse().ok()?))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::motion::Aggregate;

    pub(crate) fn parse(text: &str, sets: &[&str]) -> Result<Settings, ConfigError> {
        let o = Overrides {
            set: sets.iter().map(|s| s.to_string()).collect(),
            ..Overrides::default()
        };
        from_str(text, "test.toml", &o)
    }

    /// The message of the error `parse` gives.
    fn refusal(text: &str, sets: &[&str]) -> String {
        parse(text, sets).unwrap_err().to_string()
    }

    /// `e` says every one of `parts`.
    #[track_caller]
    fn assert_says(e: &str, parts: &[&str]) {
        assert!(
            parts.iter().all(|p| e.contains(p)),
            "{e:?} lacks one of {parts:?}"
        );
    }

    #[test]
    fn the_config_is_looked_for_in_the_users_then_the_systems_place() {
        let os = |s: &str| Some(std::ffi::OsString::from(s));
        let system = PathBuf::from(SYSTEM_CONFIG);
        assert_eq!(
            candidates(false, os("/x/cfg"), os("/home/u")),
            [
                PathBuf::from("/x/cfg/camscroll/camscroll.toml"),
                system.clone()
            ]
        );
        assert_eq!(
            candidates(false, None, os("/home/u")),
            [
                PathBuf::from("/home/u/.config/camscroll/camscroll.toml"),
                system.clone()
            ]
        );
        // A relative XDG_CONFIG_HOME is ignored (the XDG spec), HOME is used instead.
        assert_eq!(
            candidates(false, os("rel"), os("/home/u"))[0],
            PathBuf::from("/home/u/.config/camscroll/camscroll.toml")
        );
        // Root (the system service) reads the system's file only.
        assert_eq!(
            candidates(true, os("/x"), os("/root")),
            std::slice::from_ref(&system)
        );
        assert_eq!(candidates(false, None, None), [system]);
        // --config wins, whether or not the file exists (a missing one is an error later).
        let explicit = Path::new("/no/such.toml");
        assert_eq!(find(Some(explicit)).unwrap(), Some(explicit.to_path_buf()));
    }

    #[test]
    fn defaults_are_the_papers_and_ours() {
        let s = parse("", &[]).unwrap();
        assert_eq!(s.tracker.features, 40);
        assert_eq!(s.tracker.aggregate, Aggregate::Similarity);
        assert_eq!(s.scroll, ScrollParams::default());
        match s.source {
            SourceSpec::Device(d) => assert_eq!(d.path, PathBuf::from("/dev/video0")),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn the_shipped_example_is_valid_and_complete() {
        let text = include_str!("../../config/camscroll.toml");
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
            "fb_factor",
            "fb_ceiling",
            "inlier_factor",
            "inlier_ceiling",
            "hypotheses",
            "normalise_sigma",
            "deband",
            "scale_x",
            "scale_y",
            "threshold_x",
            "threshold_y",
            "invert_x",
            "invert_y",
            "socket",
            "max_line",
            "client_queue",
            "io_uring",
        ] {
            assert!(
                text.contains(&format!("{key} =")),
                "config/camscroll.toml lacks {key}"
            );
        }
    }

    #[test]
    fn unknown_keys_are_named() {
        let e = refusal("[tracker]\nfeaturs = 3\n", &[]);
        assert_says(&e, &["tracker.featurs", "unknown field"]);
        let e = refusal("[trackr]\n", &[]);
        assert!(e.contains("trackr"), "{e}");
        let e = refusal("", &["scroll.speed=2"]);
        assert_says(&e, &["scroll.speed", "--set"]);
    }

    #[test]
    fn bad_values_name_their_key() {
        let e = refusal("[tracker]\nfeatures = \"many\"\n", &[]);
        assert!(e.contains("tracker.features"), "{e}");
        let e = refusal("", &["tracker.window=2"]);
        assert_says(&e, &["tracker.window", "out of range"]);
        let e = refusal("", &["tracker.aggregate=average"]);
        assert_says(&e, &["tracker.aggregate", "average"]);
        let e = refusal("[tracker]\nreadout_ms = \"fast\"\n", &[]);
        assert_says(&e, &["tracker.readout_ms", "\"fast\" is not a readout"]);
        let e = refusal("", &["tracker.readout_ms=2000"]);
        assert_says(&e, &["tracker.readout_ms", "out of range"]);
        let ok = parse("", &["tracker.readout_ms=12.5"]).unwrap();
        assert_eq!(
            ok.tracker.readout_ms,
            crate::motion::ReadoutSetting::Millis(12.5)
        );
        let e = refusal("[scroll\n", &[]);
        assert!(e.contains("test.toml"), "{e}");
        let e = refusal("", &["novalue"]);
        assert_says(&e, &["novalue", "key=value"]);
        let e = refusal("", &["source.formats=[\"yuv444p\"]"]);
        assert!(e.contains("source.formats"), "{e}");
        let e = refusal("[server]\nio_uring = \"on\"\n", &[]);
        assert_says(&e, &["server.io_uring", "auto"]);
        let off = parse("", &["server.io_uring=off"]).unwrap();
        assert_eq!(off.limits.io_uring, IoUringMode::Off);
    }

    #[test]
    fn a_size_or_format_list_given_wins_over_the_choice_by_cost() {
        let flags = |text: &str, sets: &[&str]| match parse(text, sets).unwrap().source {
            SourceSpec::Device(d) => (d.size_configured, d.formats_configured, d.track_width),
            other => panic!("{other:?}"),
        };
        assert_eq!(flags("", &[]), (false, false, 320));
        assert_eq!(flags("[source]\nwidth = 320\n", &[]), (true, false, 320));
        assert_eq!(
            flags("", &["source.formats=[\"mjpeg\"]", "tracker.max_width=160"]),
            (false, true, 160)
        );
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
        assert_says(&e, &["clip.yuv", "--size"]);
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
    fn the_view_has_every_section_and_the_tracker_keys_flat() {
        let s = parse("", &["tracker.inlier_radius=0.15"]).unwrap();
        let view = s.view();
        for section in ["source", "replay", "tracker", "scroll", "server", "output"] {
            assert!(view[section].is_object(), "{section}: {view}");
        }
        // The f32 quality rules read as written, not as their f64 widening.
        assert_eq!(view["tracker"]["inlier_radius"].to_string(), "0.15");
        assert_eq!(view["tracker"]["fb_threshold"].to_string(), "0.1");
        assert_eq!(view["scroll"]["inertia"]["friction"], 4.0);
        assert_eq!(s.status_view().features, 40);
    }

    #[test]
    fn changed_keys_are_full_dotted_keys() {
        let a = parse("", &[]).unwrap();
        assert!(a.changed_keys(&a).is_empty());
        let b = parse(
            "",
            &[
                "scroll.acceleration.max_gain=2",
                "scroll.scale_x=2",
                "tracker.min_tracked=9",
                "output.uinput.name=wheel",
                "server.allow_uids=[1]",
            ],
        )
        .unwrap();
        assert_eq!(
            a.changed_keys(&b),
            [
                "output.uinput.name",
                "scroll.acceleration.max_gain",
                "scroll.scale_x",
                "server.allow_uids",
                "tracker.min_tracked",
            ]
        );
        let ServerMessage::Settings(m) = b.message(Some(a.changed_keys(&b)), Some("set")) else {
            panic!("not a settings message");
        };
        assert_eq!(m.settings["scroll"]["scale_x"], 2.0);
        assert_eq!(m.reason.as_deref(), Some("set"));
    }

    /// `[zoom]` is read from the file and `--set`, and every key can be changed live.
    #[test]
    fn the_zoom_section_is_read_and_live() {
        let s = parse("[zoom]\nthreshold = 0.01\n", &["zoom.enabled=true"]).unwrap();
        assert!(s.zoom.enabled);
        assert_eq!(s.zoom.threshold, 0.01);
        let changes = [
            ("zoom.gain".to_string(), serde_json::json!(2.0)),
            ("zoom.threshold".to_string(), serde_json::json!(0.005)),
        ];
        let live = with_changes(&s, &changes).unwrap();
        assert_eq!((live.zoom.gain, live.zoom.threshold), (2.0, 0.005));
        let bad = [("zoom.threshold".to_string(), serde_json::json!(-1.0))];
        let e = with_changes(&s, &bad).unwrap_err().to_string();
        assert!(e.contains("zoom.threshold"), "{e}");
        assert!(parse("[zoom]\nspeed = 1\n", &[]).is_err());
    }
}
