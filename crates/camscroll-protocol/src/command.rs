//! The commands a client sends: [`ClientCommand`], tagged by `"cmd"`, and the daemon's
//! parser for request lines ([`parse_command`]), which names what is wrong with a bad one.

use crate::message::{ErrorCode, ScrollMode, ServerMessage, StreamKind};
use serde::{Deserialize, Serialize};

/// Every command a client can send, tagged by its `"cmd"`: one JSON object per line.
///
/// `{"cmd":"status"}`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "cmd", rename_all = "lowercase")]
pub enum ClientCommand {
    /// `{"cmd":"subscribe","streams":["scroll","status"],"mode":"accumulate"}`; streams default
    /// to scroll, motion and status (`zoom` and `rotate` are asked for by name:
    /// `{"cmd":"subscribe","streams":["scroll","zoom","rotate"],"mode":"stream"}`), mode to `stream`. Replaces
    /// the previous subscription.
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
    /// `{"cmd":"toggle"}`: `pause` if running, `resume` if paused (one desktop shortcut as
    /// the clutch); the reply is the ack of the command it became.
    Toggle,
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

/// A command's name: the `cmd` of a request, and of the `ack` that answers it.
///
/// `"pause"`
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CommandName {
    Subscribe,
    Unsubscribe,
    Poll,
    Status,
    Pause,
    Resume,
    Toggle,
    Recenter,
    Get,
    Set,
    /// A name this version does not know: a newer daemon's. Never sent by this version.
    #[serde(untagged)]
    Other(String),
}

impl CommandName {
    /// The name on the wire.
    pub fn as_str(&self) -> &str {
        match self {
            CommandName::Subscribe => "subscribe",
            CommandName::Unsubscribe => "unsubscribe",
            CommandName::Poll => "poll",
            CommandName::Status => "status",
            CommandName::Pause => "pause",
            CommandName::Resume => "resume",
            CommandName::Toggle => "toggle",
            CommandName::Recenter => "recenter",
            CommandName::Get => "get",
            CommandName::Set => "set",
            CommandName::Other(name) => name,
        }
    }
}

impl std::fmt::Display for CommandName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl ClientCommand {
    /// This command's name.
    pub fn name(&self) -> CommandName {
        match self {
            ClientCommand::Subscribe { .. } => CommandName::Subscribe,
            ClientCommand::Unsubscribe => CommandName::Unsubscribe,
            ClientCommand::Poll => CommandName::Poll,
            ClientCommand::Status => CommandName::Status,
            ClientCommand::Pause => CommandName::Pause,
            ClientCommand::Resume => CommandName::Resume,
            ClientCommand::Toggle => CommandName::Toggle,
            ClientCommand::Recenter => CommandName::Recenter,
            ClientCommand::Get => CommandName::Get,
            ClientCommand::Set { .. } => CommandName::Set,
        }
    }
}

fn all_streams() -> Vec<StreamKind> {
    StreamKind::DEFAULT.to_vec()
}

/// Why a request line was refused: an error code and a message for the `error` reply.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RequestError {
    pub code: ErrorCode,
    pub message: String,
}

impl RequestError {
    pub fn to_message(&self) -> ServerMessage {
        ServerMessage::error(self.code.clone(), self.message.clone())
    }
}

const COMMANDS: [&str; 10] = [
    "subscribe",
    "unsubscribe",
    "poll",
    "status",
    "pause",
    "resume",
    "toggle",
    "recenter",
    "get",
    "set",
];

/// Parses one request line (without its newline).
pub fn parse_command(line: &[u8]) -> Result<ClientCommand, RequestError> {
    use ErrorCode::{InvalidJson, InvalidRequest, UnknownCommand};
    let bad = |code, message: String| RequestError { code, message };
    let text = std::str::from_utf8(line)
        .map_err(|e| bad(InvalidJson, format!("the line is not UTF-8: {e}")))?;
    let value: serde_json::Value =
        serde_json::from_str(text).map_err(|e| bad(InvalidJson, e.to_string()))?;
    let object = value.as_object().ok_or_else(|| {
        bad(
            InvalidRequest,
            "a request must be a JSON object with a \"cmd\" field".into(),
        )
    })?;
    let cmd = match object.get("cmd") {
        Some(serde_json::Value::String(s)) => s.clone(),
        Some(_) => return Err(bad(InvalidRequest, "\"cmd\" must be a string".into())),
        None => {
            return Err(bad(
                InvalidRequest,
                "the request has no \"cmd\" field".into(),
            ));
        }
    };
    let cmd = cmd.as_str();
    if !COMMANDS.contains(&cmd) {
        return Err(bad(
            UnknownCommand,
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
            InvalidRequest,
            format!("'{cmd}' takes no field '{extra}'"),
        ));
    }
    let parsed: ClientCommand =
        serde_json::from_value(value).map_err(|e| bad(InvalidRequest, format!("'{cmd}': {e}")))?;
    if let ClientCommand::Set { settings } = &parsed
        && settings.is_empty()
    {
        return Err(bad(
            InvalidRequest,
            "'set': \"settings\" names no key".into(),
        ));
    }
    Ok(parsed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_commands_name_is_its_cmd_and_an_unknown_one_is_kept() {
        for line in [
            r#"{"cmd":"subscribe"}"#,
            r#"{"cmd":"unsubscribe"}"#,
            r#"{"cmd":"poll"}"#,
            r#"{"cmd":"status"}"#,
            r#"{"cmd":"pause"}"#,
            r#"{"cmd":"resume"}"#,
            r#"{"cmd":"toggle"}"#,
            r#"{"cmd":"recenter"}"#,
            r#"{"cmd":"get"}"#,
            r#"{"cmd":"set","settings":{}}"#,
        ] {
            let c: ClientCommand = serde_json::from_str(line).unwrap();
            let tag: serde_json::Value = serde_json::from_str(line).unwrap();
            assert_eq!(c.name().as_str(), tag["cmd"], "{line}");
            let name = serde_json::to_value(c.name()).unwrap();
            assert_eq!(name, tag["cmd"]);
            assert_eq!(
                serde_json::from_value::<CommandName>(name).unwrap(),
                c.name()
            );
        }
        let newer: CommandName = serde_json::from_str(r#""calibrate""#).unwrap();
        assert_eq!(newer, CommandName::Other("calibrate".into()));
        assert_eq!(serde_json::to_string(&newer).unwrap(), r#""calibrate""#);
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
                streams: StreamKind::DEFAULT.to_vec(),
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
            (br#"{"cmd":"toggle"}"#, ClientCommand::Toggle),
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
        let code = |l: &[u8]| parse_command(l).unwrap_err().code.to_string();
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
