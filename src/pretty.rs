//! `camscroll watch` for people: one readable line per message (pure code). Scroll lines carry
//! the running total, so that a sweep's distance can be read off.
//!
//! Also the one way text from outside (a file's header, a config value, a path, a daemon's
//! line) is shown on a terminal or in the log: [`escape`] (control characters as `\u{1b}`),
//! [`clip`] (escaped, and cut after [`CLIP`] bytes with the full length told), [`number`]
//! (1e308, not 309 digits).

use std::borrow::Cow;

use crate::protocol::{Ack, Hello, Motion, Scroll, ServerMessage, SettingsMessage, Status};

/// The running state of a pretty-printed stream.
#[derive(Debug, Clone, Default)]
pub struct Pretty {
    total: (f64, f64),
}

fn signed(v: f64, width: usize, decimals: usize) -> String {
    format!("{v:+width$.decimals$}")
}

impl Pretty {
    /// The line for one received JSON line: its message in words, or the line itself when it
    /// is not a message this version knows (a newer daemon).
    pub fn line(&mut self, json: &str) -> String {
        let line = match serde_json::from_str::<ServerMessage>(json) {
            Ok(m) => self.message(&m),
            Err(_) => format!("(raw) {json}"),
        };
        escape(&line).into_owned()
    }

    /// One message in words.
    pub fn message(&mut self, m: &ServerMessage) -> String {
        match m {
            ServerMessage::Hello(h) => hello(h),
            ServerMessage::Scroll(s) => self.scroll(s),
            ServerMessage::Motion(m) => motion(m),
            ServerMessage::Status(s) => status(s),
            ServerMessage::Ack(a) => ack(a),
            ServerMessage::Settings(s) => settings(s),
            ServerMessage::Lagged(l) => format!(
                "lagged   {} motion and {} status lines dropped, {} scroll deltas merged",
                l.motion_dropped, l.status_dropped, l.scroll_merged
            ),
            ServerMessage::Error(e) => format!("error    {}: {}", e.code, e.message),
            ServerMessage::Zoom(z) => format!(
                "{:>7} {:>9.3}s zoom    x{:.4} ({})",
                z.seq,
                z.t,
                z.factor,
                if z.factor >= 1.0 { "in" } else { "out" }
            ),
            ServerMessage::Rotate(r) => format!(
                "{:>7} {:>9.3}s rotate  {} deg",
                r.seq,
                r.t,
                signed(r.rotation.to_degrees(), 7, 3)
            ),
        }
    }

    /// A scroll delta with the running total.
    fn scroll(&mut self, s: &Scroll) -> String {
        self.total.0 += s.dx;
        self.total.1 += s.dy;
        let merged = match (s.merged, s.first_seq) {
            (Some(n), Some(first)) => format!("  ({n} deltas from frame {first})"),
            (Some(n), None) => format!("  ({n} deltas)"),
            _ => String::new(),
        };
        format!(
            "{:>7} {:>9.3}s scroll  dx {} dy {}   total {} {}{merged}",
            s.seq,
            s.t,
            signed(s.dx, 8, 2),
            signed(s.dy, 8, 2),
            signed(self.total.0, 9, 1),
            signed(self.total.1, 9, 1),
        )
    }
}

fn hello(h: &Hello) -> String {
    format!(
        "hello    camscroll {} (protocol {}): {} {} {}x{} {} at {} fps",
        h.version,
        h.protocol,
        h.source.kind,
        h.source.path,
        h.source.width,
        h.source.height,
        h.source.pixel_format,
        h.source.fps
    )
}

fn motion(m: &Motion) -> String {
    format!(
        "{:>7} {:>9.3}s motion  vx {} vy {}   {:>3} features, quality {:.2}, spread {:.3}  {}",
        m.seq,
        m.t,
        signed(m.vx, 8, 3),
        signed(m.vy, 8, 3),
        m.tracked,
        m.quality,
        m.spread,
        m.state.name()
    )
}

fn status(s: &Status) -> String {
    let at = match (s.seq, s.t) {
        (Some(seq), Some(t)) => format!("{seq:>7} {t:>9.3}s"),
        _ => format!("{:>7} {:>10}", "", ""),
    };
    let reason = s
        .reason
        .as_ref()
        .map(|r| format!(": {r}"))
        .unwrap_or_default();
    let snap = s
        .snapshot
        .as_ref()
        .map(|n| {
            format!(
                " ({} frames at {:.1} fps, {} dropped, {} lost, {} scrolls, {} clients, up {:.0} s)",
                n.frames, n.fps, n.dropped, n.lost_frames, n.scrolls, n.clients, n.uptime
            )
        })
        .unwrap_or_default();
    format!("{at} status  {}{reason}{snap}", s.state.name())
}

fn ack(a: &Ack) -> String {
    let streams = a
        .streams
        .as_ref()
        .map(|s| {
            format!(
                " {}",
                s.iter().map(|k| k.name()).collect::<Vec<_>>().join(",")
            )
        })
        .unwrap_or_default();
    format!("ack      {}{streams}", a.cmd)
}

fn settings(s: &SettingsMessage) -> String {
    format!(
        "settings {}{}",
        s.changed
            .as_ref()
            .map(|c| format!("changed: {}", c.join(", ")))
            .unwrap_or_else(|| "(all)".into()),
        s.reason
            .as_ref()
            .map(|r| format!(" by {r}"))
            .unwrap_or_default()
    )
}

/// Bytes of a value shown before [`clip`] cuts it.
pub const CLIP: usize = 200;

/// `text` with its control characters (escape, newline, DEL, C1...) written as Rust writes
/// them in a string (`\u{1b}`, `\n`), so that a file cannot move the cursor or forge log
/// lines; unchanged (borrowed) when it has none.
pub fn escape(text: &str) -> Cow<'_, str> {
    if !text.chars().any(char::is_control) {
        return Cow::Borrowed(text);
    }
    let mut out = String::with_capacity(text.len() + 8);
    for c in text.chars() {
        if c.is_control() {
            out.extend(c.escape_debug());
        } else {
            out.push(c);
        }
    }
    Cow::Owned(out)
}

/// `text` escaped ([`escape`]) and, when longer than [`CLIP`] bytes, cut there:
/// `first 200 bytes… (5000000 bytes)`.
pub fn clip(text: &str) -> String {
    if text.len() <= CLIP {
        return escape(text).into_owned();
    }
    let mut end = CLIP;
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    format!("{}… ({} bytes)", escape(&text[..end]), text.len())
}

/// A message of several lines (a parser's, quoting the line at fault) with each line shown as
/// [`clip`] shows text: a 5 MB line is cut, the message's own line breaks are kept.
pub fn clip_lines(text: &str) -> String {
    text.split('\n').map(clip).collect::<Vec<_>>().join("\n")
}

/// A path as [`clip`] shows text.
pub fn path(p: &std::path::Path) -> String {
    clip(&p.to_string_lossy())
}

/// A number as a person reads it: its shortest decimal form (`0.25`, `1000`,
/// `0.000000001`), in exponent notation once that runs past 12 characters (`1e308`, not 309
/// digits; `1e-12`).
pub fn number(v: f64) -> String {
    let plain = format!("{v}");
    let exp = format!("{v:e}");
    if plain.len() > 12 && exp.len() < plain.len() {
        exp
    } else {
        plain
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn outside_text_is_escaped_cut_and_numbers_are_short() {
        assert_eq!(escape("plain"), "plain");
        assert_eq!(escape("a\x1b[2Jb\nc\u{7f}"), "a\\u{1b}[2Jb\\nc\\u{7f}");
        let long = "x".repeat(5_000_000);
        let cut = clip(&long);
        assert!(cut.starts_with(&"x".repeat(CLIP)), "{}", &cut[..210]);
        assert!(cut.ends_with("… (5000000 bytes)"), "{}", &cut[190..]);
        assert_eq!(cut.chars().count(), CLIP + " (5000000 bytes)".len() + 1);
        // Cut on a character boundary.
        assert!(clip(&"é".repeat(300)).starts_with(&"é".repeat(100)));
        assert_eq!(number(1e308), "1e308");
        assert_eq!(number(1e-9), "0.000000001");
        assert_eq!(number(1e-12), "1e-12");
        assert_eq!(number(1000.0), "1000");
        assert_eq!(number(0.25), "0.25");
        assert_eq!(number(30.0), "30");
        assert_eq!(number(-2.5e300), "-2.5e300");
        assert_eq!(
            path(std::path::Path::new("/tmp/\x1bx.y4m")),
            "/tmp/\\u{1b}x.y4m"
        );
    }

    use super::*;

    #[test]
    fn scroll_lines_carry_the_running_total() {
        let mut p = Pretty::default();
        let a = p.line(r#"{"type":"scroll","seq":5,"t":0.166,"dx":2.5,"dy":-1.25}"#);
        let b = p.line(r#"{"type":"scroll","seq":6,"t":0.2,"dx":0.5,"dy":-3.0}"#);
        assert!(a.contains("dx    +2.50 dy    -1.25"), "{a}");
        assert!(b.contains("total      +3.0      -4.2"), "{b}");
        assert!(b.trim_start().starts_with("6 "), "{b}");
    }

    #[test]
    fn every_kind_reads_as_words() {
        let mut p = Pretty::default();
        let cases = [
            (
                r#"{"type":"status","state":"lost","seq":40,"t":1.333,"reason":"too few trackable features"}"#,
                "status  lost: too few trackable features",
            ),
            (
                r#"{"type":"motion","seq":12,"t":0.4,"vx":2.5,"vy":0.0,"tracked":38,"quality":0.95,"spread":0.02,"state":"tracking"}"#,
                "38 features, quality 0.95",
            ),
            (
                r#"{"type":"lagged","motion_dropped":120,"status_dropped":0,"scroll_merged":57}"#,
                "57 scroll deltas merged",
            ),
            (
                r#"{"type":"error","code":"rate_limited","message":"slow down"}"#,
                "error    rate_limited: slow down",
            ),
            (
                r#"{"type":"ack","cmd":"subscribe","streams":["scroll","status"],"mode":"stream"}"#,
                "ack      subscribe scroll,status",
            ),
            (r#"{"type":"future","x":1}"#, "(raw) {\"type\":\"future\""),
        ];
        for (json, expect) in cases {
            let line = p.line(json);
            assert!(line.contains(expect), "{line}");
        }
    }

    #[test]
    fn zoom_and_rotate_read_as_words() {
        let mut p = Pretty::default();
        let z = p.line(r#"{"type":"zoom","seq":12,"t":0.4,"factor":1.012}"#);
        assert!(z.contains("zoom    x1.0120 (in)"), "{z}");
        let z = p.line(r#"{"type":"zoom","seq":13,"t":0.433,"factor":0.98}"#);
        assert!(z.contains("(out)"), "{z}");
        let r = p.line(r#"{"type":"rotate","seq":12,"t":0.4,"rotation":-0.01}"#);
        assert!(r.contains("rotate   -0.573 deg"), "{r}");
    }
}
