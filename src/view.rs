//! `camscroll view FILE`: the paper's idea in a terminal. The terminal is a window over a
//! large text, and the daemon's scroll stream moves the window (the only user of crossterm).
//!
//! A thread reads the socket and hands scroll deltas and states to the main loop, which draws
//! and reads the keyboard: q, Esc or Ctrl-C quits; arrows, PageUp/PageDown and Home move by
//! hand; r asks the daemon to recenter.

use crate::protocol::{
    ClientCommand, ClientError, Connection, ScrollMode, Sender, ServerMessage, State, StreamKind,
};
use crate::screen::Screen;
use crossterm::event::{self, Event, KeyCode, KeyEvent, KeyModifiers};
use crossterm::style::{Attribute, Print, SetAttribute};
use crossterm::terminal::{self, ClearType};
use crossterm::{cursor, queue};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Duration;

/// Why the viewer cannot run.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path} is not a text file (it holds NUL bytes)")]
    NotText { path: PathBuf },
    /// Connecting, `hello`, the stream (the message says what to do: no daemon, the group).
    #[error(transparent)]
    Daemon(ClientError),
    #[error("the daemon refused the connection: {0}")]
    Refused(String),
    #[error("the terminal: {0}")]
    Terminal(#[source] std::io::Error),
}

/// How many page pixels a row and a column of text are.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellSize {
    pub row_px: f64,
    pub col_px: f64,
}

/// The window over the text, in page pixels, kept inside the text (pure).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Viewport {
    pub x: f64,
    pub y: f64,
    cell: CellSize,
    /// Text size in rows and columns.
    text: (usize, usize),
    /// Window size in rows and columns.
    window: (usize, usize),
    /// The page scale: the product of the zoom steps heard (1: as loaded).
    pub zoom: f64,
}

impl Viewport {
    pub fn new(cell: CellSize, text: (usize, usize), window: (usize, usize)) -> Viewport {
        Viewport {
            x: 0.0,
            y: 0.0,
            cell,
            text,
            window,
            zoom: 1.0,
        }
    }

    /// Applies a zoom step: the page scale is multiplied by `factor` (nonsense is ignored).
    pub fn zoom_by(&mut self, factor: f64) {
        let level = self.zoom * factor;
        if factor > 0.0 && level.is_finite() && level > 0.0 {
            self.zoom = level;
        }
    }

    fn max(&self) -> (f64, f64) {
        (
            self.text.1.saturating_sub(self.window.1) as f64 * self.cell.col_px,
            self.text.0.saturating_sub(self.window.0) as f64 * self.cell.row_px,
        )
    }

    /// Moves the window by a scroll delta (page pixels); it stops at the text's edges.
    pub fn scroll(&mut self, dx: f64, dy: f64) {
        let (mx, my) = self.max();
        self.x = (self.x + dx).clamp(0.0, mx);
        self.y = (self.y + dy).clamp(0.0, my);
    }

    pub fn resize(&mut self, window: (usize, usize)) {
        self.window = window;
        self.scroll(0.0, 0.0);
    }

    /// The first row and column shown.
    pub fn top_left(&self) -> (usize, usize) {
        (
            (self.y / self.cell.row_px).floor() as usize,
            (self.x / self.cell.col_px).floor() as usize,
        )
    }
}

/// The largest text `view` reads (through the bounded reader).
const MAX_TEXT_BYTES: u64 = 64 << 20;

/// Loads a text: lines with tabs expanded (to 8), or an error naming the file.
pub fn load_text(path: &Path) -> Result<Vec<String>, ViewError> {
    let bytes =
        crate::safe_read::read(path, MAX_TEXT_BYTES, "a text to view").map_err(|source| {
            ViewError::Read {
                path: path.to_path_buf(),
                source,
            }
        })?;
    if bytes.contains(&0) {
        return Err(ViewError::NotText {
            path: path.to_path_buf(),
        });
    }
    let text = String::from_utf8_lossy(&bytes);
    Ok(text
        .lines()
        .map(|l| {
            let mut out = String::with_capacity(l.len());
            for c in l.chars() {
                if c == '\t' {
                    let pad = 8 - out.chars().count() % 8;
                    out.extend(std::iter::repeat_n(' ', pad));
                } else if !c.is_control() {
                    out.push(c);
                }
            }
            out
        })
        .collect())
}

enum FromDaemon {
    Scroll(f64, f64),
    Zoom(f64),
    State(State),
    Gone(String),
}

/// Runs the viewer until the user quits.
pub fn view(file: &Path, socket: &Path, cell: CellSize) -> Result<(), ViewError> {
    let lines = load_text(file)?;
    // Connecting and hello are bounded (the protocol crate's Limits); the stream is not.
    let mut conn = Connection::connect(socket).map_err(ViewError::Daemon)?;
    if let ServerMessage::Error(e) = conn.hello().map_err(ViewError::Daemon)? {
        return Err(ViewError::Refused(format!("{}: {}", e.code, e.message)));
    }
    conn.send(&ClientCommand::Subscribe {
        streams: vec![StreamKind::Scroll, StreamKind::Status, StreamKind::Zoom],
        mode: ScrollMode::Stream,
    })
    .and_then(|()| conn.send(&ClientCommand::Status))
    .map_err(ViewError::Daemon)?;
    let sender = conn.sender().map_err(ViewError::Daemon)?;
    let (tx, rx) = mpsc::channel();
    let reader = std::thread::Builder::new()
        .name("camscroll-view".into())
        .spawn(move || read_daemon(conn, &tx))
        .map_err(ViewError::Terminal)?;

    let result = {
        let _screen = Screen::enter(false).map_err(ViewError::Terminal)?;
        Ui::new(file, &lines, cell)
            .and_then(|mut ui| ui.run(&rx, &sender))
            .map_err(ViewError::Terminal)
    };
    sender.close();
    let _ = reader.join();
    result
}

fn read_daemon(mut conn: Connection, tx: &mpsc::Sender<FromDaemon>) {
    for msg in conn.messages() {
        let Ok(msg) = msg else { break };
        let msg = match msg {
            ServerMessage::Scroll(s) => FromDaemon::Scroll(s.dx, s.dy),
            ServerMessage::Zoom(z) => FromDaemon::Zoom(z.factor),
            ServerMessage::Status(s) => FromDaemon::State(s.state),
            ServerMessage::Error(e) => FromDaemon::Gone(format!("{}: {}", e.code, e.message)),
            _ => continue,
        };
        if tx.send(msg).is_err() {
            return;
        }
    }
    let _ = tx.send(FromDaemon::Gone("the daemon closed the connection".into()));
}

fn window_size() -> std::io::Result<(usize, usize)> {
    let (cols, rows) = terminal::size()?;
    // The last row is the status line.
    Ok((usize::from(rows.max(2) - 1), usize::from(cols.max(1))))
}

/// The viewer's screen: the window over the text, the daemon's state, whether to redraw.
struct Ui<'a> {
    name: String,
    lines: &'a [String],
    cell: CellSize,
    vp: Viewport,
    state: String,
    dirty: bool,
}

impl<'a> Ui<'a> {
    fn new(file: &Path, lines: &'a [String], cell: CellSize) -> std::io::Result<Ui<'a>> {
        let width = lines.iter().map(|l| l.chars().count()).max().unwrap_or(0);
        Ok(Ui {
            name: file
                .file_name()
                .map(|n| n.to_string_lossy().to_string())
                .unwrap_or_default(),
            lines,
            cell,
            vp: Viewport::new(cell, (lines.len(), width), window_size()?),
            state: String::from("connecting"),
            dirty: true,
        })
    }

    /// Draws, follows the daemon and the keyboard until the user quits.
    fn run(&mut self, rx: &mpsc::Receiver<FromDaemon>, daemon: &Sender) -> std::io::Result<()> {
        loop {
            while let Ok(m) = rx.try_recv() {
                self.heard(m);
            }
            if self.dirty {
                draw(&self.name, self.lines, &self.vp, &self.state)?;
                self.dirty = false;
            }
            if !event::poll(Duration::from_millis(15))? {
                continue;
            }
            let quit = match event::read()? {
                Event::Key(key) => self.key(key, daemon),
                Event::Resize(..) => {
                    self.vp.resize(window_size()?);
                    Quit::No
                }
                _ => Quit::No,
            };
            if quit == Quit::Yes {
                return Ok(());
            }
            self.dirty = true;
        }
    }

    fn heard(&mut self, m: FromDaemon) {
        match m {
            FromDaemon::Scroll(dx, dy) => self.vp.scroll(dx, dy),
            FromDaemon::Zoom(factor) => self.vp.zoom_by(factor),
            FromDaemon::State(s) => self.state = s.name().to_string(),
            FromDaemon::Gone(why) => self.state = why,
        }
        self.dirty = true;
    }

    fn key(&mut self, key: KeyEvent, daemon: &Sender) -> Quit {
        let (cell, vp) = (self.cell, &mut self.vp);
        let page_y = vp.window.0 as f64 * cell.row_px;
        match key.code {
            KeyCode::Char('q') | KeyCode::Esc => return Quit::Yes,
            KeyCode::Char('c') if key.modifiers.contains(KeyModifiers::CONTROL) => {
                return Quit::Yes;
            }
            KeyCode::Char('r') => {
                let _ = daemon.send(&ClientCommand::Recenter);
            }
            KeyCode::Down => vp.scroll(0.0, cell.row_px),
            KeyCode::Up => vp.scroll(0.0, -cell.row_px),
            KeyCode::Right => vp.scroll(cell.col_px, 0.0),
            KeyCode::Left => vp.scroll(-cell.col_px, 0.0),
            KeyCode::PageDown => vp.scroll(0.0, page_y),
            KeyCode::PageUp => vp.scroll(0.0, -page_y),
            KeyCode::Home => vp.scroll(-vp.x, -vp.y),
            _ => {}
        }
        Quit::No
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Quit {
    Yes,
    No,
}

fn draw(name: &str, lines: &[String], vp: &Viewport, state: &str) -> std::io::Result<()> {
    let mut out = std::io::stdout().lock();
    let (rows, cols) = vp.window;
    let (top, left) = vp.top_left();
    for r in 0..rows {
        let text: String = lines
            .get(top + r)
            .map(|l| l.chars().skip(left).take(cols).collect())
            .unwrap_or_default();
        queue!(
            out,
            cursor::MoveTo(0, r as u16),
            Print(text),
            terminal::Clear(ClearType::UntilNewLine)
        )?;
    }
    let last = (top + rows).min(lines.len());
    let status = format!(
        " {name}  lines {}-{last} of {}  col {}  zoom {:.0}%  {state}  (q quits, r recenters)",
        (top + 1).min(last.max(1)),
        lines.len(),
        left + 1,
        vp.zoom * 100.0
    );
    let status: String = status.chars().take(cols).collect();
    queue!(
        out,
        cursor::MoveTo(0, rows as u16),
        SetAttribute(Attribute::Reverse),
        Print(format!("{status:<cols$}")),
        SetAttribute(Attribute::Reset)
    )?;
    out.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    const CELL: CellSize = CellSize {
        row_px: 16.0,
        col_px: 8.0,
    };

    #[test]
    fn the_window_follows_the_scroll_and_stops_at_the_edges() {
        // 100 lines of 50 columns in a 20 x 30 window.
        let mut vp = Viewport::new(CELL, (100, 50), (20, 30));
        vp.scroll(20.0, 40.0);
        assert_eq!(vp.top_left(), (2, 2));
        vp.scroll(-100.0, -100.0);
        assert_eq!((vp.x, vp.y), (0.0, 0.0));
        // At most the last window: 80 rows and 20 columns down.
        vp.scroll(1e6, 1e6);
        assert_eq!(vp.top_left(), (80, 20));
        // A larger window moves the limit back.
        vp.resize((40, 40));
        assert_eq!(vp.top_left(), (60, 10));
        // A text smaller than the window does not move.
        let mut small = Viewport::new(CELL, (5, 5), (20, 30));
        small.scroll(100.0, 100.0);
        assert_eq!(small.top_left(), (0, 0));
    }

    #[test]
    fn the_zoom_level_is_the_product_of_the_steps() {
        let mut vp = Viewport::new(CELL, (100, 50), (20, 30));
        assert_eq!(vp.zoom, 1.0);
        for f in [1.1, 1.2, 0.5] {
            vp.zoom_by(f);
        }
        assert!((vp.zoom - 1.1 * 1.2 * 0.5).abs() < 1e-12, "{}", vp.zoom);
        for bad in [0.0, -2.0, f64::NAN, f64::INFINITY] {
            vp.zoom_by(bad);
        }
        assert!((vp.zoom - 0.66).abs() < 1e-12, "{}", vp.zoom);
        // Zooming does not move the window.
        assert_eq!(vp.top_left(), (0, 0));
    }

    #[test]
    fn texts_load_with_tabs_expanded_and_binaries_refused() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.txt");
        std::fs::write(&p, "a\tb\n\tc\r\n").unwrap();
        assert_eq!(load_text(&p).unwrap(), ["a       b", "        c"]);
        std::fs::write(&p, b"\x7fELF\x00\x01").unwrap();
        let e = load_text(&p).unwrap_err().to_string();
        assert!(e.contains("a.txt") && e.contains("not a text file"), "{e}");
        let e = load_text(&dir.path().join("missing"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing"), "{e}");
    }
}
