//! The messages the daemon sends: [`ServerMessage`], tagged by `"type"`.

use crate::command::CommandName;
use crate::source::SourceInfo;
use serde::{Deserialize, Serialize};
use std::fmt;

/// Tracking state of the daemon.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum State {
    /// No motion measured yet: before the first frame, and on the first frame of a track
    /// (start, or a replayed file starting over).
    Starting,
    /// Motion is being measured.
    Tracking,
    /// Too few good features (blank wall, darkness, lens covered): motion is reported as zero.
    Lost,
    /// A replayed file ended (without `--loop`).
    Ended,
    /// Scrolling is paused (`pause`, or `scroll.start_paused`); frames are not tracked.
    Paused,
    /// Tracking was lost for `scroll.auto_pause.after_s` (lens covered, blank or dark):
    /// scrolling is held off, and motion reported as zero, until tracking has been stable for
    /// `scroll.auto_pause.resume_after_s`. Frames are still tracked.
    AutoPaused,
    /// The camera went away (unplugged, its driver unbound); the daemon waits for it to come
    /// back, keeping its clients.
    SourceLost,
    /// The daemon is shutting down.
    Stopping,
    /// The source is closed (a camera's LED off) because nothing consumes motion: no client
    /// is subscribed to `scroll` or `motion` and the virtual wheel is off. A subscription
    /// opens it again (`starting`, then `tracking`).
    Idle,
    /// A state this version of the protocol types does not know (a newer daemon's): treat it
    /// as not tracking. Never sent by the daemon.
    #[serde(other)]
    Unknown,
}

impl State {
    /// The name on the wire (`"auto_paused"`).
    pub fn name(self) -> &'static str {
        match self {
            State::Starting => "starting",
            State::Tracking => "tracking",
            State::Lost => "lost",
            State::Ended => "ended",
            State::Paused => "paused",
            State::AutoPaused => "auto_paused",
            State::SourceLost => "source_lost",
            State::Stopping => "stopping",
            State::Idle => "idle",
            State::Unknown => "unknown",
        }
    }
}

/// The streams a client can subscribe to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum StreamKind {
    Scroll,
    Motion,
    Status,
    /// Zoom steps (`zoom` messages), when `[zoom]` is enabled.
    Zoom,
    /// Rotation (`rotate` messages).
    Rotate,
}

impl StreamKind {
    /// Every stream, in the protocol's order.
    pub const ALL: [StreamKind; 5] = [
        StreamKind::Scroll,
        StreamKind::Motion,
        StreamKind::Status,
        StreamKind::Zoom,
        StreamKind::Rotate,
    ];

    /// The streams a `subscribe` without `streams` gets: those older clients know.
    pub const DEFAULT: [StreamKind; 3] =
        [StreamKind::Scroll, StreamKind::Motion, StreamKind::Status];

    /// The name on the wire and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            StreamKind::Scroll => "scroll",
            StreamKind::Motion => "motion",
            StreamKind::Status => "status",
            StreamKind::Zoom => "zoom",
            StreamKind::Rotate => "rotate",
        }
    }

    /// Parses a stream name as given on the command line.
    pub fn parse(name: &str) -> Option<StreamKind> {
        StreamKind::ALL.into_iter().find(|s| s.name() == name)
    }
}

/// How a client receives the scroll stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ScrollMode {
    /// Every delta as it comes (merged only while the client lags).
    #[default]
    Stream,
    /// Deltas are summed until the client sends `{"cmd":"poll"}`; the reply is the sum.
    Accumulate,
}

/// Sent once, first, on every connection.
///
/// `{"type":"hello","protocol":1,"version":"0.1.0","source":{"kind":"y4m","path":"fixtures/rectangle.y4m","width":160,"height":120,"fps":30.0,"pixel_format":"gray"}}`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hello {
    pub protocol: u32,
    /// camscroll's version.
    pub version: String,
    pub source: SourceInfo,
}

/// Device motion measured on one processed frame.
///
/// `{"type":"motion","seq":12,"t":0.4,"vx":2.5,"vy":0.0,"rotation":0.0012,"zoom":-0.003,"tracked":38,"quality":0.95,"spread":0.02,"se":0.1,"state":"tracking"}`
///
/// `rotation` and `zoom` are additive fields (protocol 1 daemons before them left them out):
/// a line without them reads them as 0; `se` is one too (a line without it has none).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Motion {
    /// Frame sequence number (continues counting across `--loop` restarts).
    pub seq: u64,
    /// Source timestamp, seconds.
    pub t: f64,
    /// Device motion, source pixels per frame: x right, y down (camera moved right: vx > 0).
    /// The motion of the scene point at the frame centre, so a roll or a zoom about the centre
    /// gives none.
    pub vx: f64,
    pub vy: f64,
    /// Rotation of the image content, radians per frame: positive when the content turns
    /// counter-clockwise on screen (the camera rolled clockwise). 0 unless `tracking`.
    #[serde(default)]
    pub rotation: f64,
    /// Relative scale change of the image content per frame: 0.01 = the content grew 1 %
    /// (the camera moved toward the surface). 0 unless `tracking`.
    #[serde(default)]
    pub zoom: f64,
    /// Good features behind the estimate (found again, consistent forward-backward).
    pub tracked: u32,
    /// The confidence in the motion, 0 to 1: the probability that `vx`, `vy` are within 0.25
    /// source pixels (the scroll's dead zone) of the device's true motion, were the error
    /// Gaussian with the standard error `se`. 0 unless `tracking` (and on a frame set aside).
    pub quality: f64,
    /// The residual scale: the median distance of the tracked features' vectors from the
    /// estimate (the motion model), source pixels. Low means they agree; sensor noise, blur
    /// and flicker raise it.
    pub spread: f64,
    /// The standard error of `vx` and of `vy` (per axis, source pixels), from the features'
    /// residuals to the motion model, how many agree and where they lie. Only while
    /// `tracking` (absent otherwise, and on a frame set aside). A motion under 4 standard
    /// errors is reported as 0: it cannot be told from rest.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub se: Option<f64>,
    pub state: State,
}

/// A non-zero scroll delta, or the sum of several.
///
/// One frame's delta: `{"type":"scroll","seq":12,"t":0.4,"dx":2.5,"dy":0.0}`
///
/// A sum (a lagging client's merged deltas, or the reply to `poll`):
/// `{"type":"scroll","seq":20,"t":0.667,"dx":21.5,"dy":-3.0,"first_seq":12,"merged":9}`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scroll {
    /// The (last) frame of the delta; for a `poll` with nothing to report, the last frame
    /// processed (0 before the first).
    pub seq: u64,
    pub t: f64,
    /// Scroll delta in page pixels; positive dy scrolls down, as a DOM WheelEvent's deltaY.
    pub dx: f64,
    pub dy: f64,
    /// For a sum: the first frame in it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first_seq: Option<u64>,
    /// For a sum: how many deltas it adds up (0 for a `poll` with nothing to report).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub merged: Option<u64>,
}

/// A zoom step of the zoom gesture (stream `zoom`): `factor` > 1 zooms in (the content is to
/// grow; the camera moved toward the surface), < 1 zooms out; the product of the factors is
/// the total zoom.
///
/// `{"type":"zoom","seq":12,"t":0.4,"factor":1.012}`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Zoom {
    /// The frame of the step.
    pub seq: u64,
    /// Source timestamp, seconds.
    pub t: f64,
    /// Relative scale to apply to the page (1.0 = none).
    pub factor: f64,
}

/// The camera's roll on one frame (stream `rotate`), in radians, positive clockwise as the
/// camera sees the surface (x right, y down); the sum of the angles is the total roll.
///
/// `{"type":"rotate","seq":12,"t":0.4,"rotation":0.0061}`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rotate {
    /// The frame of the rotation.
    pub seq: u64,
    /// Source timestamp, seconds.
    pub t: f64,
    /// Rotation on this frame, radians.
    pub rotation: f64,
}

/// What a lagging client missed since its last notice; sent before its merged scroll.
///
/// `{"type":"lagged","motion_dropped":120,"status_dropped":0,"scroll_merged":57}`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Lagged {
    /// `motion` lines dropped.
    pub motion_dropped: u64,
    /// `status` lines dropped (only when even the status reserve was full).
    pub status_dropped: u64,
    /// Scroll deltas delivered merged into one `scroll` (their sum is exact).
    pub scroll_merged: u64,
}

/// The live settings: the reply to `get` and `set`, and broadcast to `status` subscribers
/// when they change. `settings` has config/camscroll.toml's sections and keys, defaults
/// filled in; `changed` lists the dotted keys that changed (absent in a `get` reply).
///
/// `{"type":"settings","settings":{"scroll":{"scale_x":2.0,"scale_y":1.0}},"changed":["scroll.scale_x"]}`
/// (sections shortened here).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SettingsMessage {
    pub settings: serde_json::Value,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub changed: Option<Vec<String>>,
    /// Why they changed: `set`, `reload`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

/// A state change, or (with the snapshot fields) the reply to `{"cmd":"status"}`.
///
/// State change: `{"type":"status","state":"lost","seq":40,"t":1.333,"reason":"too few trackable features"}`
///
/// Paused by a client: `{"type":"status","state":"paused","seq":90,"t":3.0,"reason":"paused by a client"}`
///
/// No consumer left: `{"type":"status","state":"idle","seq":140,"t":4.6,"reason":"no client consumes motion: the source is closed"}`
///
/// Snapshot: `{"type":"status","state":"tracking","seq":88,"t":2.9,"source":{"kind":"y4m","path":"fixtures/rectangle.y4m","width":160,"height":120,"fps":30.0,"pixel_format":"gray"},"fps":29.9,"frames":89,"dropped":0,"driver_dropped":0,"clients":2,"lost_frames":0,"scrolls":61,"uptime":3.1,"source_open":true,"source_since":3.1,"consumers":1,"config":"/etc/camscroll/camscroll.toml","settings":{"scale_x":1.0,"scale_y":1.0,"threshold_x":0.25,"threshold_y":0.25,"invert_x":false,"invert_y":false,"aggregate":"consensus","features":40},"readout":{"mode":"auto","fraction":0.9,"ms":30.0,"events":4,"in_use":true}}`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Status {
    pub state: State,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seq: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t: Option<f64>,
    /// Why the state changed, for humans: set for `lost`, `auto_paused`, `paused`,
    /// `source_lost`, `ended`, `stopping`, a `starting` (a new track) and the `tracking` that
    /// ends an auto-pause; absent when tracking resumes on its own and in a `status` reply.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none", flatten)]
    pub snapshot: Option<Box<Snapshot>>,
}

/// The fields a `status` reply adds to a state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    pub source: SourceInfo,
    /// Frames processed per second over the last second.
    pub fps: f64,
    /// Frames processed since start.
    pub frames: u64,
    /// Frames the capture thread dropped because the worker was busy (newest frame wins).
    pub dropped: u64,
    /// Frames the camera's driver dropped before camscroll saw them (sequence gaps).
    #[serde(default)]
    pub driver_dropped: u64,
    /// Connected clients.
    pub clients: u64,
    /// Frames processed while `lost`.
    pub lost_frames: u64,
    /// Scroll deltas emitted.
    pub scrolls: u64,
    /// Seconds since the daemon started.
    pub uptime: f64,
    /// The source is open: for a camera, streaming with its LED on. It is open while
    /// something consumes motion and the daemon is not paused (docs/protocol.md, "The camera
    /// on demand").
    #[serde(default)]
    pub source_open: bool,
    /// Seconds since the source was last opened or closed.
    #[serde(default)]
    pub source_since: f64,
    /// What holds the source open: clients subscribed to `scroll` or `motion`, plus the
    /// virtual wheel unless paused.
    #[serde(default)]
    pub consumers: u64,
    /// The config file in use (absent: the built-in defaults and command-line options only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub config: Option<String>,
    pub settings: SettingsView,
    /// The rolling readout the tracker corrects for (`tracker.readout_ms`); absent before the
    /// worker's first frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub readout: Option<ReadoutInfo>,
}

/// How the rolling readout is known.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ReadoutMode {
    /// Estimated from the frames (`tracker.readout_ms = "auto"`).
    Auto,
    /// Given in milliseconds (`tracker.readout_ms`).
    Set,
}

/// The rolling readout (a rolling shutter's time from the first row to the last) the tracker
/// corrects each frame's motion for, as `status` reports it.
///
/// `{"mode":"auto","fraction":0.9,"ms":30.0,"events":4,"in_use":true}`
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReadoutInfo {
    /// `auto` (estimated from the frames) or `set` (`tracker.readout_ms` milliseconds).
    pub mode: ReadoutMode,
    /// The readout over the frame period in use, -1 to 1 (0: a global shutter, or an estimate
    /// that has not yet the evidence; negative: rows read bottom to top).
    pub fraction: f64,
    /// The same in milliseconds (`fraction` times the frame period), once the period is known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ms: Option<f64>,
    /// `auto`: the changes of velocity (starts, stops, turns) the estimate is made of.
    pub events: u32,
    /// Whether the correction is applied (`auto`: once the events are evidence enough).
    pub in_use: bool,
}

/// The live settings as reported in `status`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SettingsView {
    pub scale_x: f64,
    pub scale_y: f64,
    pub threshold_x: f64,
    pub threshold_y: f64,
    pub invert_x: bool,
    pub invert_y: bool,
    pub aggregate: String,
    pub features: u32,
}

/// The reply to a successful command that has no other reply.
///
/// `{"type":"ack","cmd":"subscribe","streams":["scroll","status"],"mode":"stream"}`,
/// `{"type":"ack","cmd":"pause"}`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ack {
    pub cmd: CommandName,
    /// `subscribe`, `unsubscribe`: the streams the client now receives.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub streams: Option<Vec<StreamKind>>,
    /// `subscribe`: the scroll delivery mode.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mode: Option<ScrollMode>,
}

impl Ack {
    pub fn of(cmd: CommandName) -> ServerMessage {
        ServerMessage::Ack(Ack {
            cmd,
            streams: None,
            mode: None,
        })
    }
}

/// Something went wrong; the connection stays open unless stated otherwise.
///
/// `{"type":"error","code":"invalid_json","message":"line 1: expected value at line 1 column 1"}`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ErrorMessage {
    /// Stable, machine-readable.
    pub code: ErrorCode,
    /// For humans.
    pub message: String,
}

/// The `code` of an `error`: stable, machine-readable. On the wire, the snake_case name
/// (`"invalid_json"`); a code this version does not know (a newer daemon's) is kept as
/// [`ErrorCode::Other`].
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ErrorCode {
    /// The line is not JSON (or not UTF-8, or nested too deep). The connection stays open.
    InvalidJson,
    /// Not an object, no `cmd`, a wrong field type, an unknown field, `poll` without
    /// accumulate mode. The connection stays open.
    InvalidRequest,
    /// `cmd` names no command. The connection stays open.
    UnknownCommand,
    /// `set` named an unknown key, a bad value, or a key that needs a restart; the message
    /// names the key and nothing was changed. The connection stays open.
    InvalidSetting,
    /// More than 100 requests a second; the request was not executed. Also sent instead of
    /// `hello` to a uid that connects too fast (then closed).
    RateLimited,
    /// A request line over `server.max_line` bytes; the connection is closed after the error.
    LineTooLong,
    /// No slot for the client (`server.max_clients`, `server.reserved_slots` kept for control
    /// users, `server.max_clients_per_uid`); sent instead of `hello`, then closed.
    TooManyClients,
    /// The client's uid and groups are not in `server.allow_uids` / `server.allow_gids` (sent
    /// instead of `hello`, then closed); or a client that may only read sent a command that
    /// steers the daemon (pause, resume, toggle, recenter, set), named in the message (the
    /// connection stays open):
    /// `{"type":"error","code":"forbidden","message":"'pause' steers the daemon: uid 1001 may only read"}`
    Forbidden,
    /// A reload (SIGHUP) took away what let this client in or steer: its uid or groups left
    /// `server.allow_uids` / `server.allow_gids` or the control lists, or its uid now holds more
    /// than `server.max_clients_per_uid` connections (its newest are closed). The message names
    /// the setting; the connection is closed after the error:
    /// `{"type":"error","code":"revoked","message":"uid 1001 is no longer allowed to use this socket (server.allow_uids, server.allow_gids); closing"}`
    Revoked,
    /// The source failed (sent on the status stream).
    SourceError,
    /// A SIGHUP reload was rejected; the running settings stay (sent on the status stream).
    ConfigError,
    /// The daemon could not answer (it is shutting down, or a bug).
    Internal,
    /// A code this version does not know: a newer daemon's. Never sent by this version.
    #[serde(untagged)]
    Other(String),
}

impl ErrorCode {
    /// Every code this version sends.
    pub const KNOWN: [ErrorCode; 12] = [
        ErrorCode::InvalidJson,
        ErrorCode::InvalidRequest,
        ErrorCode::UnknownCommand,
        ErrorCode::InvalidSetting,
        ErrorCode::RateLimited,
        ErrorCode::LineTooLong,
        ErrorCode::TooManyClients,
        ErrorCode::Forbidden,
        ErrorCode::Revoked,
        ErrorCode::SourceError,
        ErrorCode::ConfigError,
        ErrorCode::Internal,
    ];

    /// The name on the wire.
    pub fn as_str(&self) -> &str {
        match self {
            ErrorCode::InvalidJson => "invalid_json",
            ErrorCode::InvalidRequest => "invalid_request",
            ErrorCode::UnknownCommand => "unknown_command",
            ErrorCode::InvalidSetting => "invalid_setting",
            ErrorCode::RateLimited => "rate_limited",
            ErrorCode::LineTooLong => "line_too_long",
            ErrorCode::TooManyClients => "too_many_clients",
            ErrorCode::Forbidden => "forbidden",
            ErrorCode::Revoked => "revoked",
            ErrorCode::SourceError => "source_error",
            ErrorCode::ConfigError => "config_error",
            ErrorCode::Internal => "internal",
            ErrorCode::Other(name) => name,
        }
    }
}

impl fmt::Display for ErrorCode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Every message the server sends, tagged by its `"type"`: one JSON object per line.
///
/// `{"type":"ack","cmd":"pause"}`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum ServerMessage {
    Hello(Hello),
    Motion(Motion),
    Scroll(Scroll),
    Zoom(Zoom),
    Rotate(Rotate),
    Status(Status),
    Ack(Ack),
    Settings(SettingsMessage),
    Lagged(Lagged),
    Error(ErrorMessage),
}

impl ServerMessage {
    /// One line of JSON, with its newline.
    pub fn to_line(&self) -> String {
        let mut line = serde_json::to_string(self).expect("protocol types always serialize");
        line.push('\n');
        line
    }

    /// The stream a broadcast message belongs to (`None` for replies, always delivered).
    pub fn stream(&self) -> Option<StreamKind> {
        match self {
            ServerMessage::Motion(_) => Some(StreamKind::Motion),
            ServerMessage::Scroll(_) => Some(StreamKind::Scroll),
            ServerMessage::Zoom(_) => Some(StreamKind::Zoom),
            ServerMessage::Rotate(_) => Some(StreamKind::Rotate),
            ServerMessage::Status(_) | ServerMessage::Settings(_) => Some(StreamKind::Status),
            _ => None,
        }
    }

    /// An `error` reply.
    pub fn error(code: ErrorCode, message: impl Into<String>) -> ServerMessage {
        ServerMessage::Error(ErrorMessage {
            code,
            message: message.into(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hello_carries_the_version_and_source() {
        let hello = ServerMessage::Hello(Hello {
            protocol: crate::PROTOCOL_VERSION,
            version: "9.9.9".into(),
            source: crate::source::SourceInfo {
                kind: "y4m".into(),
                path: "a.y4m".into(),
                width: 320,
                height: 240,
                fps: 30.0,
                pixel_format: crate::source::PixelFormat::Yuv420p,
            },
        });
        let line = hello.to_line();
        assert!(line.ends_with('\n') && !line[..line.len() - 1].contains('\n'));
        assert!(
            line.starts_with(r#"{"type":"hello","protocol":1,"version":"9.9.9""#),
            "{line}"
        );
        assert!(line.contains(r#""pixel_format":"yuv420p""#));
    }

    #[test]
    fn error_codes_keep_their_wire_names() {
        for code in ErrorCode::KNOWN {
            let json = serde_json::to_string(&code).unwrap();
            assert_eq!(json, format!("\"{code}\""));
            assert_eq!(serde_json::from_str::<ErrorCode>(&json).unwrap(), code);
        }
        assert_eq!(
            serde_json::to_string(&ErrorCode::TooManyClients).unwrap(),
            "\"too_many_clients\""
        );
        // A newer daemon's code is kept, and sent back as it came.
        let line = r#"{"type":"error","code":"overheated","message":"let it cool"}"#;
        let Ok(ServerMessage::Error(e)) = serde_json::from_str::<ServerMessage>(line) else {
            panic!("an unknown code does not parse");
        };
        assert_eq!(e.code, ErrorCode::Other("overheated".into()));
        assert_eq!(ServerMessage::Error(e).to_line().trim_end(), line);
    }

    #[test]
    fn a_motion_line_without_rotation_and_zoom_reads_them_as_zero() {
        let old = r#"{"type":"motion","seq":12,"t":0.4,"vx":2.5,"vy":0.0,"tracked":38,"quality":0.95,"spread":0.02,"state":"tracking"}"#;
        let ServerMessage::Motion(m) = serde_json::from_str(old).unwrap() else {
            panic!("not a motion line");
        };
        assert_eq!((m.vx, m.rotation, m.zoom), (2.5, 0.0, 0.0));
        let line = ServerMessage::Motion(m).to_line();
        assert!(line.contains(r#""rotation":0.0,"zoom":0.0"#), "{line}");
    }

    #[test]
    fn a_state_this_version_does_not_know_parses_as_unknown() {
        let m: ServerMessage =
            serde_json::from_str(r#"{"type":"status","state":"warming_up","seq":3}"#).unwrap();
        let ServerMessage::Status(s) = m else {
            panic!("{m:?}");
        };
        assert_eq!(s.state, State::Unknown);
        let idle: ServerMessage =
            serde_json::from_str(r#"{"type":"status","state":"idle"}"#).unwrap();
        assert!(matches!(
            idle,
            ServerMessage::Status(Status {
                state: State::Idle,
                ..
            })
        ));
    }
}
