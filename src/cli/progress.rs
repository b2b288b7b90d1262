//! A progress bar on stderr for the commands that take a while (`record --seconds`,
//! `trial --simulate`): drawn only when stderr is a terminal, silent when it is piped or a
//! file (a log, a test), and erased when done.

use std::io::{IsTerminal, Write};

/// One bar: `label [#####.....] done/total unit`, redrawn in place.
pub struct Progress {
    label: String,
    total: f64,
    unit: &'static str,
    shown: bool,
}

const WIDTH: usize = 30;

impl Progress {
    /// A bar towards `total` (in `unit`), or `None` when stderr is not a terminal.
    pub fn on_terminal(label: &str, total: f64, unit: &'static str) -> Option<Progress> {
        std::io::stderr().is_terminal().then(|| Progress {
            label: label.to_string(),
            total,
            unit,
            shown: false,
        })
    }

    /// Draws the bar at `done` (clamped to the total), with `note` after it.
    pub fn set(&mut self, done: f64, note: &str) {
        let line = bar(&self.label, done, self.total, self.unit, note);
        let mut err = std::io::stderr().lock();
        // \r and "erase to the end of the line": the bar replaces itself.
        let _ = write!(err, "\r{line}\x1b[K");
        let _ = err.flush();
        self.shown = true;
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        if self.shown {
            let _ = write!(std::io::stderr().lock(), "\r\x1b[K");
        }
    }
}

/// The bar's text (pure).
fn bar(label: &str, done: f64, total: f64, unit: &str, note: &str) -> String {
    let frac = if total > 0.0 {
        (done / total).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let filled = (frac * WIDTH as f64).round() as usize;
    let fmt = |v: f64| {
        if v.fract() == 0.0 && v.abs() < 1e9 {
            format!("{v:.0}")
        } else {
            format!("{v:.1}")
        }
    };
    let mut s = format!(
        "{label} [{}{}] {}/{} {unit}",
        "#".repeat(filled),
        ".".repeat(WIDTH - filled),
        fmt(done.min(total)),
        fmt(total),
    );
    if !note.is_empty() {
        s.push_str("  ");
        s.push_str(note);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::bar;

    #[test]
    fn the_bar_fills_with_the_share_done_and_stops_at_the_total() {
        assert_eq!(
            bar("record", 0.0, 10.0, "s", ""),
            format!("record [{}] 0/10 s", ".".repeat(30))
        );
        assert_eq!(
            bar("record", 2.5, 10.0, "s", "75 frames"),
            format!(
                "record [{}{}] 2.5/10 s  75 frames",
                "#".repeat(8),
                ".".repeat(22)
            )
        );
        assert_eq!(
            bar("trial", 3.0, 2.0, "sessions", ""),
            format!("trial [{}] 2/2 sessions", "#".repeat(30))
        );
        assert_eq!(
            bar("x", 1.0, 0.0, "s", ""),
            format!("x [{}] 0/0 s", ".".repeat(30))
        );
    }
}
