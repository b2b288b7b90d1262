//! Protocol v1: the JSON lines exchanged on the Unix socket (and printed by `camscroll replay`).
//!
//! One JSON object per line, UTF-8, `\n`-terminated. Every server message has a `"type"`, every
//! client command a `"cmd"`. Optional fields are left out rather than sent as `null`. A client
//! learns the protocol version from `hello` and must ignore fields it does not know.
//! docs/protocol.md is the reference; each type below shows one line of it.

use crate::frame::SourceInfo;
use serde::{Deserialize, Serialize};

/// The protocol version sent in `hello`. It changes only when a change would break a client
/// written for the previous version; added fields and message types do not change it.
pub const PROTOCOL_VERSION: u32 = 1;

/// Longest request line a client may send (bytes, newline excluded); a longer line closes
/// the connection.
pub const DEFAULT_MAX_LINE: usize = 4096;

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
}

impl State {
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
}

impl StreamKind {
    pub const ALL: [StreamKind; 3] = [StreamKind::Scroll, StreamKind::Motion, StreamKind::Status];

    pub fn name(self) -> &'static str {
        match self {
            StreamKind::Scroll => "scroll",
            StreamKind::Motion => "motion",
            StreamKind::Status => "status",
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
/// `{"type":"motion","seq":12,"t":0.4,"vx":2.5,"vy":0.0,"tracked":38,"quality":0.95,"spread":0.02,"state":"tracking"}`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Motion {
    /// Frame sequence number (continues counting across `--loop` restarts).
    pub seq: u64,
    /// Source timestamp, seconds.
    pub t: f64,
    /// Device motion, source pixels per frame: x right, y down (camera moved right: vx > 0).
    pub vx: f64,
    pub vy: f64,
    /// Good features behind the estimate.
    pub tracked: u32,
    /// tracked / requested features, 0 to 1.
    pub quality: f64,
    /// Median distance of the features' vectors from the estimate, pixels.
    pub spread: f64,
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
/// Snapshot: `{"type":"status","state":"tracking","seq":88,"t":2.9,"source":{"kind":"y4m","path":"fixtures/rectangle.y4m","width":160,"height":120,"fps":30.0,"pixel_format":"gray"},"fps":29.9,"frames":89,"dropped":0,"driver_dropped":0,"clients":2,"lost_frames":0,"scrolls":61,"uptime":3.1,"settings":{"scale_x":1.0,"scale_y":1.0,"threshold_x":0.25,"threshold_y":0.25,"invert_x":false,"invert_y":false,"aggregate":"consensus","features":40}}`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Status {
    pub state: State,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seq: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t: Option<f64>,
    /// Why the state changed (for `lost` and `ended`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none", flatten)]
    pub snapshot: Option<Snapshot>,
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
    pub settings: SettingsView,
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
    pub cmd: String,
    /// `subscribe`, `unsubscribe`: the streams the client now receives.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub streams: Option<Vec<StreamKind>>,
    /// `subscribe`: the scroll delivery mode.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mode: Option<ScrollMode>,
}

impl Ack {
    pub fn of(cmd: &str) -> ServerMessage {
        ServerMessage::Ack(Ack {
            cmd: cmd.into(),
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
    /// Stable, machine-readable: `invalid_json`, `invalid_request`, `unknown_command`,
    /// `invalid_setting`, `rate_limited`, `line_too_long`, `too_many_clients`, `forbidden`,
    /// `source_error`, `config_error`, `internal`.
    pub code: String,
    /// For humans.
    pub message: String,
}

/// Every message the server sends.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum ServerMessage {
    Hello(Hello),
    Motion(Motion),
    Scroll(Scroll),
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
            ServerMessage::Status(_) | ServerMessage::Settings(_) => Some(StreamKind::Status),
            _ => None,
        }
    }

    pub fn error(code: &str, message: impl Into<String>) -> ServerMessage {
        ServerMessage::Error(ErrorMessage {
            code: code.into(),
            message: message.into(),
        })
    }
}

/// Every command a client can send.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "cmd", rename_all = "lowercase")]
pub enum ClientCommand {
    /// `{"cmd":"subscribe","streams":["scroll","status"],"mode":"accumulate"}`; streams default
    /// to all three, mode to `stream`. Replaces the previous subscription.
    Subscribe {
        #[serde(default = "all_streams")]
        streams: Vec<StreamKind>,
        #[serde(default)]
        mode: ScrollMode,
    },
    /// `{"cmd":"unsubscribe"}`
    Unsubscribe,
    /// `{"cmd":"poll"}`: the scroll summed since the last poll (accumulate mode).
    Poll,
    /// `{"cmd":"status"}`: a snapshot.
    Status,
    /// `{"cmd":"pause"}`: stop scrolling (and tracking) until `resume`.
    Pause,
    /// `{"cmd":"resume"}`: scroll again, from a fresh reference (the clutch: motion while paused
    /// never scrolls).
    Resume,
    /// `{"cmd":"recenter"}`: drop the current reference and features and start a new track.
    Recenter,
    /// `{"cmd":"get"}`: the live settings.
    Get,
    /// `{"cmd":"set","settings":{"scroll.scale_x":2.0,"tracker.aggregate":"median"}}`: change
    /// live settings (config keys, dotted); all or none are applied.
    Set {
        settings: serde_json::Map<String, serde_json::Value>,
    },
}

fn all_streams() -> Vec<StreamKind> {
    StreamKind::ALL.to_vec()
}

/// Why a request line was refused: an error code and a message for the `error` reply.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RequestError {
    pub code: &'static str,
    pub message: String,
}

impl RequestError {
    pub fn to_message(&self) -> ServerMessage {
        ServerMessage::error(self.code, self.message.clone())
    }
}

const COMMANDS: [&str; 9] = [
    "subscribe",
    "unsubscribe",
    "poll",
    "status",
    "pause",
    "resume",
    "recenter",
    "get",
    "set",
];

/// Parses one request line (without its newline).
pub fn parse_command(line: &[u8]) -> Result<ClientCommand, RequestError> {
    let bad = |code, message: String| RequestError { code, message };
    let text = std::str::from_utf8(line)
        .map_err(|e| bad("invalid_json", format!("the line is not UTF-8: {e}")))?;
    let value: serde_json::Value =
        serde_json::from_str(text).map_err(|e| bad("invalid_json", e.to_string()))?;
    let object = value.as_object().ok_or_else(|| {
        bad(
            "invalid_request",
            "a request must be a JSON object with a \"cmd\" field".into(),
        )
    })?;
    let cmd = match object.get("cmd") {
        Some(serde_json::Value::String(s)) => s.clone(),
        Some(_) => return Err(bad("invalid_request", "\"cmd\" must be a string".into())),
        None => {
            return Err(bad(
                "invalid_request",
                "the request has no \"cmd\" field".into(),
            ));
        }
    };
    let cmd = cmd.as_str();
    if !COMMANDS.contains(&cmd) {
        return Err(bad(
            "unknown_command",
            format!("unknown command '{cmd}' (known: {})", COMMANDS.join(", ")),
        ));
    }
    let allowed: &[&str] = match cmd {
        "subscribe" => &["cmd", "streams", "mode"],
        "set" => &["cmd", "settings"],
        _ => &["cmd"],
    };
    if let Some(extra) = object.keys().find(|k| !allowed.contains(&k.as_str())) {
        return Err(bad(
            "invalid_request",
            format!("'{cmd}' takes no field '{extra}'"),
        ));
    }
    let parsed: ClientCommand = serde_json::from_value(value)
        .map_err(|e| bad("invalid_request", format!("'{cmd}': {e}")))?;
    if let ClientCommand::Set { settings } = &parsed
        && settings.is_empty()
    {
        return Err(bad(
            "invalid_request",
            "'set': \"settings\" names no key".into(),
        ));
    }
    Ok(parsed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::PixelFormat;

    /// Every example line in this module's docs parses back into its type.
    #[test]
    fn documented_examples_parse() {
        let examples = [
            r#"{"type":"hello","protocol":1,"version":"0.1.0","source":{"kind":"y4m","path":"fixtures/rectangle.y4m","width":160,"height":120,"fps":30.0,"pixel_format":"gray"}}"#,
            r#"{"type":"motion","seq":12,"t":0.4,"vx":2.5,"vy":0.0,"tracked":38,"quality":0.95,"spread":0.02,"state":"tracking"}"#,
            r#"{"type":"scroll","seq":12,"t":0.4,"dx":2.5,"dy":0.0}"#,
            r#"{"type":"scroll","seq":20,"t":0.667,"dx":21.5,"dy":-3.0,"first_seq":12,"merged":9}"#,
            r#"{"type":"lagged","motion_dropped":120,"status_dropped":0,"scroll_merged":57}"#,
            r#"{"type":"settings","settings":{"scroll":{"scale_x":2.0,"scale_y":1.0}},"changed":["scroll.scale_x"]}"#,
            r#"{"type":"ack","cmd":"pause"}"#,
            r#"{"type":"status","state":"paused","seq":90,"t":3.0,"reason":"paused by a client"}"#,
            r#"{"type":"status","state":"lost","seq":40,"t":1.333,"reason":"too few trackable features"}"#,
            r#"{"type":"status","state":"tracking","seq":88,"t":2.9,"source":{"kind":"y4m","path":"fixtures/rectangle.y4m","width":160,"height":120,"fps":30.0,"pixel_format":"gray"},"fps":29.9,"frames":89,"dropped":0,"driver_dropped":0,"clients":2,"lost_frames":0,"scrolls":61,"uptime":3.1,"settings":{"scale_x":1.0,"scale_y":1.0,"threshold_x":0.25,"threshold_y":0.25,"invert_x":false,"invert_y":false,"aggregate":"consensus","features":40}}"#,
            r#"{"type":"ack","cmd":"subscribe","streams":["scroll","status"],"mode":"stream"}"#,
            r#"{"type":"error","code":"invalid_json","message":"line 1: expected value at line 1 column 1"}"#,
        ];
        for line in examples {
            let msg: ServerMessage =
                serde_json::from_str(line).unwrap_or_else(|e| panic!("{line}: {e}"));
            // And serializes back to the same JSON value.
            let back: serde_json::Value = serde_json::from_str(msg.to_line().trim_end()).unwrap();
            let orig: serde_json::Value = serde_json::from_str(line).unwrap();
            assert_eq!(back, orig, "{line}");
        }
    }

    #[test]
    fn hello_carries_the_version_and_source() {
        let hello = ServerMessage::Hello(Hello {
            protocol: PROTOCOL_VERSION,
            version: "9.9.9".into(),
            source: SourceInfo {
                kind: "y4m".into(),
                path: "a.y4m".into(),
                width: 320,
                height: 240,
                fps: 30.0,
                pixel_format: PixelFormat::Yuv420p,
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
    fn commands_parse() {
        assert_eq!(
            parse_command(br#"{"cmd":"subscribe","streams":["scroll","motion"]}"#),
            Ok(ClientCommand::Subscribe {
                streams: vec![StreamKind::Scroll, StreamKind::Motion],
                mode: ScrollMode::Stream,
            })
        );
        assert_eq!(
            parse_command(br#"{"cmd":"subscribe"}"#),
            Ok(ClientCommand::Subscribe {
                streams: StreamKind::ALL.to_vec(),
                mode: ScrollMode::Stream,
            })
        );
        assert_eq!(
            parse_command(br#" {"cmd":"unsubscribe"} "#),
            Ok(ClientCommand::Unsubscribe)
        );
        assert_eq!(
            parse_command(br#"{"cmd":"status"}"#),
            Ok(ClientCommand::Status)
        );
        assert_eq!(
            parse_command(br#"{"cmd":"subscribe","streams":["scroll"],"mode":"accumulate"}"#),
            Ok(ClientCommand::Subscribe {
                streams: vec![StreamKind::Scroll],
                mode: ScrollMode::Accumulate,
            })
        );
        for (line, cmd) in [
            (&br#"{"cmd":"poll"}"#[..], ClientCommand::Poll),
            (br#"{"cmd":"pause"}"#, ClientCommand::Pause),
            (br#"{"cmd":"resume"}"#, ClientCommand::Resume),
            (br#"{"cmd":"recenter"}"#, ClientCommand::Recenter),
            (br#"{"cmd":"get"}"#, ClientCommand::Get),
        ] {
            assert_eq!(parse_command(line), Ok(cmd));
        }
        let Ok(ClientCommand::Set { settings }) =
            parse_command(br#"{"cmd":"set","settings":{"scroll.scale_x":2.0}}"#)
        else {
            panic!("set does not parse");
        };
        assert_eq!(settings["scroll.scale_x"], 2.0);
    }

    #[test]
    fn bad_requests_get_precise_errors() {
        let code = |l: &[u8]| parse_command(l).unwrap_err().code;
        let msg = |l: &[u8]| parse_command(l).unwrap_err().message;
        assert_eq!(code(b"{not json"), "invalid_json");
        assert_eq!(code(b"\xff\xfe"), "invalid_json");
        assert_eq!(code(b"[1,2]"), "invalid_request");
        assert_eq!(code(br#"{"streams":[]}"#), "invalid_request");
        assert_eq!(code(br#"{"cmd":7}"#), "invalid_request");
        assert_eq!(code(br#"{"cmd":"fly"}"#), "unknown_command");
        assert!(msg(br#"{"cmd":"fly"}"#).contains("'fly'"));
        assert_eq!(
            code(br#"{"cmd":"subscribe","streams":["video"]}"#),
            "invalid_request"
        );
        assert!(msg(br#"{"cmd":"subscribe","streams":["video"]}"#).contains("video"));
        assert_eq!(
            code(br#"{"cmd":"subscribe","streams":"scroll"}"#),
            "invalid_request"
        );
        assert!(msg(br#"{"cmd":"status","verbose":true}"#).contains("'verbose'"));
        assert_eq!(
            code(br#"{"cmd":"subscribe","mode":"sometimes"}"#),
            "invalid_request"
        );
        assert_eq!(code(br#"{"cmd":"set"}"#), "invalid_request");
        assert_eq!(code(br#"{"cmd":"set","settings":{}}"#), "invalid_request");
        assert_eq!(code(br#"{"cmd":"set","settings":[1]}"#), "invalid_request");
    }
}
