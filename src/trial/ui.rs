//! The interactive trial in a terminal (crossterm, as `view`): the terminal is the window
//! over a page; a target (`@`) appears at a random position with its proximity zone drawn
//! around it (`:`), the centre zone is marked at the window's centre (`+`). The window is
//! moved by the daemon's scroll stream (a camera session), the arrow keys (keyboard) or the
//! pointer through the terminal's mouse reporting (mouse: the pointer's place in the
//! terminal is the window's place on the page). Each session starts on Space; q quits.

use super::TrialError;
use super::report::{SessionResult, TrialResult};
use super::score::{Scorer, Summary};
use super::task::{Geometry, Point, sequence};
use crate::protocol::{ClientCommand, Connection, ScrollMode, Sender, ServerMessage, StreamKind};
use crate::screen::Screen;
use crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers, MouseEventKind};
use crossterm::style::{Attribute, Color, Print, SetAttribute, SetForegroundColor};
use crossterm::terminal::{self, ClearType};
use crossterm::{cursor, queue};
use std::io::Write;
use std::path::PathBuf;
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// What moves the window in a session.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Input {
    Camera,
    Keyboard,
    Mouse,
}

impl Input {
    pub fn parse(s: &str) -> Result<Input, String> {
        match s {
            "camera" => Ok(Input::Camera),
            "keyboard" => Ok(Input::Keyboard),
            "mouse" | "touchpad" => Ok(Input::Mouse),
            _ => Err(format!(
                "unknown session '{s}' (expected camera, keyboard, mouse or touchpad)"
            )),
        }
    }

    fn name(self) -> &'static str {
        match self {
            Input::Camera => "camera",
            Input::Keyboard => "keyboard",
            Input::Mouse => "mouse",
        }
    }
}

/// How an interactive run goes.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    pub seed: u64,
    pub targets: usize,
    pub inputs: Vec<Input>,
    /// The daemon's socket, for camera sessions.
    pub socket: Option<PathBuf>,
    pub time_limit: f64,
    /// Page pixels per column and per row.
    pub cell: (f64, f64),
}

enum FromDaemon {
    Scroll(f64, f64),
    State(String),
    Gone(String),
}

/// The daemon's settings (recorded) and its scroll stream on a thread.
struct Daemon {
    settings: serde_json::Value,
    rx: mpsc::Receiver<FromDaemon>,
    sender: Sender,
    reader: std::thread::JoinHandle<()>,
}

impl Daemon {
    fn connect(socket: &std::path::Path) -> Result<Daemon, TrialError> {
        let mut conn = Connection::connect(socket).map_err(TrialError::Daemon)?;
        conn.set_timeout(Some(Duration::from_secs(10)));
        let settings = match conn
            .request(&ClientCommand::Get)
            .map_err(TrialError::Daemon)?
        {
            ServerMessage::Settings(s) => serde_json::json!({
                "tracker": s.settings.get("tracker"),
                "scroll": s.settings.get("scroll"),
            }),
            _ => serde_json::Value::Null,
        };
        conn.set_timeout(None);
        conn.send(&ClientCommand::Subscribe {
            streams: vec![StreamKind::Scroll, StreamKind::Status],
            mode: ScrollMode::Stream,
        })
        .and_then(|()| conn.send(&ClientCommand::Status))
        .map_err(TrialError::Daemon)?;
        let sender = conn.sender().map_err(TrialError::Daemon)?;
        let (tx, rx) = mpsc::channel();
        let reader = std::thread::Builder::new()
            .name("camscroll-trial".into())
            .spawn(move || read_daemon(conn, &tx))
            .map_err(TrialError::Terminal)?;
        Ok(Daemon {
            settings,
            rx,
            sender,
            reader,
        })
    }

    fn close(self) {
        self.sender.close();
        let _ = self.reader.join();
    }
}

fn read_daemon(mut conn: Connection, tx: &mpsc::Sender<FromDaemon>) {
    for msg in conn.messages() {
        let Ok(msg) = msg else { break };
        let msg = match msg {
            ServerMessage::Scroll(s) => FromDaemon::Scroll(s.dx, s.dy),
            ServerMessage::Status(s) => FromDaemon::State(s.state.name().to_string()),
            ServerMessage::Error(e) => FromDaemon::Gone(format!("{}: {}", e.code, e.message)),
            _ => continue,
        };
        if tx.send(msg).is_err() {
            return;
        }
    }
    let _ = tx.send(FromDaemon::Gone("the daemon closed the connection".into()));
}

/// Runs the sessions; returns the results of those finished (all, unless q ended the run).
pub fn run(opts: &Options) -> Result<TrialResult, TrialError> {
    let g = Geometry::TERMINAL;
    let daemon = match &opts.socket {
        Some(s) => Some(Daemon::connect(s)?),
        None => None,
    };
    let sessions = {
        let _screen = Screen::enter(true).map_err(TrialError::Terminal)?;
        let mut ui = Ui::new(opts, g, daemon.as_ref()).map_err(TrialError::Terminal)?;
        ui.run().map_err(TrialError::Terminal)?;
        ui.results
    };
    if let Some(d) = daemon {
        d.close();
    }
    Ok(TrialResult {
        seed: opts.seed,
        geometry: g,
        baseline: None,
        hand: None,
        sessions,
    })
}

/// The session under way.
struct Running {
    scorer: Scorer,
    cursor: Point,
    t0: Instant,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Step {
    Go,
    Quit,
}

/// The trial's screen and its sessions.
struct Ui<'a> {
    opts: &'a Options,
    g: Geometry,
    daemon: Option<&'a Daemon>,
    targets: Vec<Point>,
    /// The terminal's size: columns, rows (the last row is the status line).
    size: (u16, u16),
    session: usize,
    running: Option<Running>,
    daemon_state: String,
    results: Vec<SessionResult>,
}

impl<'a> Ui<'a> {
    fn new(opts: &'a Options, g: Geometry, daemon: Option<&'a Daemon>) -> std::io::Result<Ui<'a>> {
        Ok(Ui {
            opts,
            g,
            daemon,
            targets: sequence(opts.seed, opts.targets, &g),
            size: terminal::size()?,
            session: 0,
            running: None,
            daemon_state: if daemon.is_some() { "connected" } else { "-" }.into(),
            results: Vec::new(),
        })
    }

    /// The session's name: its input, numbered when the run has it more than once.
    fn name(&self, k: usize) -> String {
        let input = self.opts.inputs[k];
        let same: Vec<usize> = (0..self.opts.inputs.len())
            .filter(|&j| self.opts.inputs[j] == input)
            .collect();
        if same.len() == 1 {
            input.name().to_string()
        } else {
            let n = same.iter().position(|&j| j == k).unwrap_or(0) + 1;
            format!("{}-{n}", input.name())
        }
    }

    fn run(&mut self) -> std::io::Result<()> {
        let mut drawn = Instant::now() - Duration::from_secs(1);
        while self.session < self.opts.inputs.len() {
            self.heard();
            if let Some(r) = &mut self.running {
                let t = r.t0.elapsed().as_secs_f64();
                r.scorer.sample(t, r.cursor);
                if r.scorer.finished() {
                    self.end_session();
                    continue;
                }
            }
            if drawn.elapsed() >= Duration::from_millis(30) {
                self.draw()?;
                drawn = Instant::now();
            }
            if event::poll(Duration::from_millis(10))? && self.event(event::read()?) == Step::Quit {
                return Ok(());
            }
        }
        Ok(())
    }

    /// Takes the daemon's messages: the scroll moves the window in a camera session.
    fn heard(&mut self) {
        let Some(d) = self.daemon else { return };
        let camera = self.opts.inputs.get(self.session) == Some(&Input::Camera);
        while let Ok(m) = d.rx.try_recv() {
            match m {
                FromDaemon::Scroll(dx, dy) => {
                    // Every position the scroll passes through is scored.
                    if let (true, Some(r)) = (camera, &mut self.running) {
                        r.cursor = self.g.clamp(Point::new(r.cursor.x + dx, r.cursor.y + dy));
                        r.scorer.sample(r.t0.elapsed().as_secs_f64(), r.cursor);
                    }
                }
                FromDaemon::State(s) => self.daemon_state = s,
                FromDaemon::Gone(why) => self.daemon_state = why,
            }
        }
    }

    fn end_session(&mut self) {
        let Some(r) = self.running.take() else { return };
        let input = self.opts.inputs[self.session];
        let config = match (input, self.daemon) {
            (Input::Camera, Some(d)) => d.settings.clone(),
            _ => serde_json::Value::Null,
        };
        self.results.push(SessionResult {
            settings: self.name(self.session),
            input: input.name().into(),
            summary: Summary::of(r.scorer.records(), &self.g),
            variation: None,
            set: Vec::new(),
            config,
            per_target: r.scorer.records().to_vec(),
            path: Vec::new(),
        });
        self.session += 1;
    }

    fn event(&mut self, e: Event) -> Step {
        let (cw, ch) = self.opts.cell;
        let input = self.opts.inputs[self.session];
        let size = self.size;
        let g = self.g;
        match e {
            Event::Key(k) if k.kind != KeyEventKind::Release => {
                let ctrl_c =
                    k.code == KeyCode::Char('c') && k.modifiers.contains(KeyModifiers::CONTROL);
                if matches!(k.code, KeyCode::Char('q') | KeyCode::Esc) || ctrl_c {
                    return Step::Quit;
                }
                let Some(r) = &mut self.running else {
                    if k.code == KeyCode::Char(' ') {
                        self.start();
                    }
                    return Step::Go;
                };
                let step = match k.code {
                    KeyCode::Left => (-cw, 0.0),
                    KeyCode::Right => (cw, 0.0),
                    KeyCode::Up => (0.0, -ch),
                    KeyCode::Down => (0.0, ch),
                    _ => (0.0, 0.0),
                };
                if input == Input::Keyboard {
                    r.cursor = g.clamp(Point::new(r.cursor.x + step.0, r.cursor.y + step.1));
                }
            }
            Event::Mouse(m)
                if matches!(m.kind, MouseEventKind::Moved | MouseEventKind::Drag(_)) =>
            {
                if let (Input::Mouse, Some(r)) = (input, &mut self.running) {
                    let fx = f64::from(m.column) / f64::from(size.0.max(2) - 1);
                    let fy = f64::from(m.row) / f64::from(size.1.max(3) - 2);
                    r.cursor = g.clamp(Point::new(fx * g.page_width, fy * g.page_height));
                }
            }
            Event::Resize(c, r) => self.size = (c, r),
            _ => {}
        }
        Step::Go
    }

    fn start(&mut self) {
        let mut scorer = Scorer::new(self.g, self.targets.clone(), self.opts.time_limit);
        let cursor = self.g.start();
        scorer.begin(0.0, cursor);
        self.running = Some(Running {
            scorer,
            cursor,
            t0: Instant::now(),
        });
    }

    fn draw(&self) -> std::io::Result<()> {
        let mut out = std::io::stdout().lock();
        let (cols, rows) = (self.size.0.max(1), self.size.1.max(2) - 1);
        let Some(r) = &self.running else {
            queue!(out, terminal::Clear(ClearType::All))?;
            let line = format!(
                "Session {}/{}: {} ({}). {} targets: bring each inside the + marks. Space starts, q quits.",
                self.session + 1,
                self.opts.inputs.len(),
                self.name(self.session),
                how(self.opts.inputs[self.session]),
                self.targets.len()
            );
            queue!(out, cursor::MoveTo(0, rows / 2), Print(line))?;
            self.status(&mut out, cols, rows, None)?;
            return out.flush();
        };
        let target = r.scorer.current().unwrap_or(r.cursor);
        let page = Page::new(&self.g, self.opts.cell, r.cursor, (cols, rows));
        for row in 0..rows {
            queue!(
                out,
                cursor::MoveTo(0, row),
                Print(page.row(row, target)),
                terminal::Clear(ClearType::UntilNewLine)
            )?;
        }
        let (tc, tr, glyph) = page.target_cell(target);
        queue!(
            out,
            cursor::MoveTo(tc, tr),
            SetForegroundColor(Color::Red),
            SetAttribute(Attribute::Bold),
            Print(glyph),
            SetAttribute(Attribute::Reset)
        )?;
        self.status(&mut out, cols, rows, Some((r, target)))?;
        out.flush()
    }

    fn status(
        &self,
        out: &mut impl Write,
        cols: u16,
        rows: u16,
        running: Option<(&Running, Point)>,
    ) -> std::io::Result<()> {
        let mut s = format!(
            " trial {}/{} {}",
            self.session + 1,
            self.opts.inputs.len(),
            self.name(self.session)
        );
        if let Some((r, t)) = running {
            s += &format!(
                "  target {}/{}  {:.1} s  view {:.0},{:.0}  target {:.0},{:.0}",
                r.scorer.done() + 1,
                self.targets.len(),
                r.t0.elapsed().as_secs_f64(),
                r.cursor.x,
                r.cursor.y,
                t.x,
                t.y
            );
        }
        if self.daemon.is_some() {
            s += &format!("  daemon {}", self.daemon_state);
        }
        s += "  (q quits)";
        let cols = usize::from(cols);
        let s: String = s.chars().take(cols).collect();
        queue!(
            out,
            cursor::MoveTo(0, rows),
            SetAttribute(Attribute::Reverse),
            Print(format!("{s:<cols$}")),
            SetAttribute(Attribute::Reset)
        )
    }
}

fn how(input: Input) -> &'static str {
    match input {
        Input::Camera => "move the camera",
        Input::Keyboard => "the arrow keys",
        Input::Mouse => "move the pointer over the terminal",
    }
}

/// The window over the page: which page point each cell shows (pure).
struct Page<'a> {
    g: &'a Geometry,
    cell: (f64, f64),
    /// The page point of the top-left cell's top-left corner.
    left: f64,
    top: f64,
    size: (u16, u16),
    centre: Point,
}

impl<'a> Page<'a> {
    fn new(g: &'a Geometry, cell: (f64, f64), cursor: Point, size: (u16, u16)) -> Page<'a> {
        Page {
            g,
            cell,
            left: cursor.x - f64::from(size.0) * cell.0 / 2.0,
            top: cursor.y - f64::from(size.1) * cell.1 / 2.0,
            size,
            centre: cursor,
        }
    }

    fn at(&self, col: u16, row: u16) -> Point {
        Point::new(
            self.left + (f64::from(col) + 0.5) * self.cell.0,
            self.top + (f64::from(row) + 0.5) * self.cell.1,
        )
    }

    /// On a circle of `radius` around `c`, to within half a cell along the radius.
    fn on_ring(&self, p: Point, c: Point, radius: f64) -> bool {
        let d = p.distance(c).max(1e-9);
        let half = 0.5 * ((p.x - c.x).abs() * self.cell.0 + (p.y - c.y).abs() * self.cell.1) / d;
        (d - radius).abs() <= half
    }

    fn glyph(&self, p: Point, target: Point) -> char {
        let g = self.g;
        if p.x < 0.0 || p.y < 0.0 || p.x > g.page_width || p.y > g.page_height {
            return ' ';
        }
        if self.on_ring(p, self.centre, g.zone_radius) {
            return '+';
        }
        if self.on_ring(p, target, g.prox_radius) {
            return ':';
        }
        let (cx, cy) = ((p.x / self.cell.0) as u64, (p.y / self.cell.1) as u64);
        if cx % 10 == 0 && cy % 5 == 0 {
            '.'
        } else {
            ' '
        }
    }

    fn row(&self, row: u16, target: Point) -> String {
        (0..self.size.0)
            .map(|c| self.glyph(self.at(c, row), target))
            .collect()
    }

    /// Where to draw the target: its cell, or (off screen) an arrow at the edge toward it.
    fn target_cell(&self, t: Point) -> (u16, u16, char) {
        let col = ((t.x - self.left) / self.cell.0).floor();
        let row = ((t.y - self.top) / self.cell.1).floor();
        let (w, h) = (f64::from(self.size.0), f64::from(self.size.1));
        if (0.0..w).contains(&col) && (0.0..h).contains(&row) {
            return (col as u16, row as u16, '@');
        }
        let glyph = match (col < 0.0, col >= w, row < 0.0, row >= h) {
            (true, _, true, _) | (_, true, _, true) => '\\',
            (true, _, _, true) | (_, true, true, _) => '/',
            (true, ..) => '<',
            (_, true, ..) => '>',
            (_, _, true, _) => '^',
            _ => 'v',
        };
        (
            col.clamp(0.0, w - 1.0) as u16,
            row.clamp(0.0, h - 1.0) as u16,
            glyph,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_page_shows_the_zones_and_points_to_a_target_off_screen() {
        let g = Geometry::TERMINAL;
        let page = Page::new(&g, (8.0, 16.0), Point::new(1200.0, 800.0), (80, 24));
        // The window's centre is cell (40, 12); the centre zone (32 px) is 4 columns right.
        assert_eq!(page.at(40, 12), Point::new(1204.0, 808.0));
        let far = Point::new(2000.0, 800.0);
        assert_eq!(page.glyph(page.at(44, 12), far), '+');
        assert_eq!(page.target_cell(far), (79, 12, '>'));
        let near = Point::new(1100.0, 700.0);
        assert_eq!(page.target_cell(near), (27, 5, '@'));
        assert_eq!(Input::parse("touchpad"), Ok(Input::Mouse));
        assert!(Input::parse("joystick").unwrap_err().contains("keyboard"));
    }
}
