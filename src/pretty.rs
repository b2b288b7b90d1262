//! `camscroll watch` for people: one readable line per message (pure code). Scroll lines carry
//! the running total, so that a sweep's distance can be read off.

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
        match serde_json::from_str::<ServerMessage>(json) {
            Ok(m) => self.message(&m),
            Err(_) => format!("(raw) {json}"),
        }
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

#[cfg(test)]
mod tests {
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
