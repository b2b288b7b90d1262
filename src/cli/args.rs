//! The command line's arguments (clap): one struct per subcommand, and the groups of flags
//! several share ([`SourceArgs`], [`SettingsArgs`], [`FileArgs`]), each written once.

use super::values::Named;
use crate::config::Overrides;
use crate::frame::PixelFormat;
use crate::protocol::StreamKind;
use clap::{Args, Subcommand, ValueHint};
use std::path::PathBuf;

#[derive(Debug, Args)]
#[command(mut_arg("replay", |a| a.help("Calibrate on a recording instead (a still part, then a sweep)")))]
pub struct CalibrateArgs {
    #[command(flatten)]
    pub source: SourceArgs,
    /// Seconds to hold the camera still.
    #[arg(long, value_name = "S", default_value_t = 3.0, value_parser = positive)]
    pub still: f64,
    /// Page pixels the sweep should scroll.
    #[arg(long, value_name = "PX", default_value_t = 1000.0, value_parser = positive)]
    pub distance: f64,
    /// Seconds to wait for the sweep.
    #[arg(long, value_name = "S", default_value_t = 20.0, value_parser = positive)]
    pub timeout: f64,
    /// Write the proposed values into the --config file (its comments are kept).
    #[arg(long, requires = "config")]
    pub write: bool,
    #[command(flatten)]
    pub settings: SettingsArgs,
    #[command(flatten)]
    pub file: FileArgs,
}

#[derive(Debug, Args)]
pub struct ViewArgs {
    /// The text to show.
    pub file: PathBuf,
    /// Socket path (default: $XDG_RUNTIME_DIR/camscroll.sock, the user's daemon's, else
    /// /run/camscroll.sock, the system's).
    #[arg(long, value_name = "PATH", value_hint = ValueHint::FilePath)]
    pub socket: Option<PathBuf>,
    /// Page pixels per row of text.
    #[arg(long, value_name = "PX", default_value_t = 16.0, value_parser = positive)]
    pub row_px: f64,
    /// Page pixels per column of text.
    #[arg(long, value_name = "PX", default_value_t = 8.0, value_parser = positive)]
    pub col_px: f64,
}

fn positive(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("'{s}' is not a positive number")),
    }
}

/// Where the frames come from, for the commands that read a source (`run`, `record`,
/// `calibrate`): a camera, or a recording. A command may word --replay's help its own way
/// (`mut_arg`).
#[derive(Debug, Args)]
pub struct SourceArgs {
    /// Camera device (default /dev/video0, or source.device from the config).
    #[arg(long, value_name = "PATH", conflicts_with = "replay", value_hint = ValueHint::FilePath)]
    pub device: Option<PathBuf>,
    /// Replay a recording (.y4m, or raw .yuv with --size) instead of a camera.
    #[arg(long, value_name = "FILE")]
    pub replay: Option<PathBuf>,
}

/// Options shared by every command that loads settings.
#[derive(Debug, Args)]
pub struct SettingsArgs {
    /// TOML config file (default: ~/.config/camscroll/camscroll.toml if it exists, not for
    /// root, else /etc/camscroll/camscroll.toml if it exists; see camscroll.toml(5)).
    #[arg(long, short = 'c', value_name = "FILE", value_hint = ValueHint::FilePath)]
    pub config: Option<PathBuf>,
    /// Override one setting, e.g. --set tracker.features=60 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

/// How a recording is read.
#[derive(Debug, Args)]
pub struct FileArgs {
    /// Pace frames at the file's frame rate instead of as fast as possible.
    #[arg(long)]
    pub realtime: bool,
    /// Start over at the end of the file.
    #[arg(long = "loop")]
    pub looped: bool,
    /// Raw .yuv only: frame size.
    #[arg(long, value_name = "WxH")]
    pub size: Option<String>,
    /// Raw .yuv only: pixel format (gray, yuyv, uyvy, nv12, nv21, yuv420p, yvu420p, yuv422p,
    /// yuv444p, rgb24, bgr24, rgbx, bgrx, xrgb, xbgr).
    #[arg(long, value_name = "FORMAT", value_parser = Named::new(
        PixelFormat::ALL.map(PixelFormat::name), |s| s.parse::<PixelFormat>()))]
    pub pixel_format: Option<PixelFormat>,
    /// Raw .yuv only: frames per second (default 30).
    #[arg(long, value_name = "N")]
    pub fps: Option<f64>,
}

#[derive(Debug, Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub source: SourceArgs,
    /// Socket path (default $XDG_RUNTIME_DIR/camscroll.sock, /run/camscroll.sock for root).
    #[arg(long, value_name = "PATH")]
    pub socket: Option<PathBuf>,
    /// Also scroll every app: a virtual high-resolution mouse wheel through /dev/uinput
    /// (output.uinput in the config).
    #[arg(long)]
    pub uinput: bool,
    #[command(flatten)]
    pub settings: SettingsArgs,
    #[command(flatten)]
    pub file: FileArgs,
}

#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The recording: .y4m, or raw .yuv with --size and --pixel-format.
    pub file: PathBuf,
    #[command(flatten)]
    pub settings: SettingsArgs,
    #[command(flatten)]
    pub file_args: FileArgs,
}

#[derive(Debug, Args)]
#[command(mut_arg("replay", |a| a.help("Record from a recording instead (to trim or convert it)")))]
pub struct RecordArgs {
    #[command(flatten)]
    pub source: SourceArgs,
    /// The .y4m file to write (mono: the luma camscroll tracks). A new file: an existing one
    /// is refused (see --force), a symbolic link always.
    #[arg(long, short = 'o', value_name = "FILE.y4m")]
    pub output: PathBuf,
    /// Replace an existing --output file (a link there is replaced, not followed).
    #[arg(long)]
    pub force: bool,
    /// The recording's permission bits, in octal (default 0600 less the umask: a recording
    /// shows what the camera saw); an asked mode is set exactly.
    #[arg(long, value_name = "OCTAL", value_parser = parse_mode)]
    pub mode: Option<u32>,
    /// Stop after this many frames.
    #[arg(long, value_name = "N", conflicts_with = "seconds")]
    pub frames: Option<u64>,
    /// Stop after this many seconds.
    #[arg(long, value_name = "S")]
    pub seconds: Option<f64>,
    #[command(flatten)]
    pub settings: SettingsArgs,
    #[command(flatten)]
    pub file: FileArgs,
}

#[derive(Debug, Args)]
pub struct WatchArgs {
    /// Socket path (default: $XDG_RUNTIME_DIR/camscroll.sock, the user's daemon's, else
    /// /run/camscroll.sock, the system's).
    #[arg(long, value_name = "PATH", value_hint = ValueHint::FilePath)]
    pub socket: Option<PathBuf>,
    /// Streams to subscribe to.
    #[arg(long, value_delimiter = ',', default_value = "scroll,status",
          value_parser = Named::new(StreamKind::ALL.map(StreamKind::name), parse_stream))]
    pub streams: Vec<StreamKind>,
    /// Print the JSON lines as received instead of as words.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct CtlArgs {
    /// Socket path (default: the user's daemon's, else the system's; before or after the
    /// action).
    #[arg(long, value_name = "PATH", global = true, value_hint = ValueHint::FilePath)]
    pub socket: Option<PathBuf>,
    #[command(subcommand)]
    pub action: CtlAction,
}

#[derive(Debug, Subcommand)]
pub enum CtlAction {
    /// Stop scrolling (the clutch out); tracking stops too.
    Pause,
    /// Scroll again, from a new reference: motion while paused never scrolls.
    Resume,
    /// Pause if running, resume if paused: bind it to one desktop shortcut as the clutch.
    Toggle,
    /// Start a new track now (new features, new reference).
    Recenter,
    /// Print a status snapshot (JSON).
    Status,
    /// Print the live settings (JSON), or one key's value.
    Get {
        /// A dotted key, e.g. scroll.scale_x.
        key: Option<String>,
    },
    /// Change live settings, e.g. `set scroll.scale_x=2 scroll.invert_y=true`; all or none
    /// are applied.
    Set {
        #[arg(value_name = "KEY=VALUE", required = true)]
        pairs: Vec<String>,
    },
}

fn parse_stream(s: &str) -> Result<StreamKind, String> {
    StreamKind::parse(s).ok_or_else(|| {
        format!("unknown stream '{s}' (expected scroll, motion, status, zoom, rotate)")
    })
}

impl SettingsArgs {
    /// The overrides of a command that reads a recording the way `file` says.
    pub fn overrides(&self, file: &FileArgs) -> Overrides {
        Overrides {
            set: self.set.clone(),
            realtime: file.realtime,
            looped: file.looped,
            size: file.size.clone(),
            pixel_format: file.pixel_format,
            fps: file.fps,
            ..Overrides::default()
        }
    }

    /// The overrides of a command that reads a camera or a recording (`source`).
    pub fn source_overrides(&self, source: &SourceArgs, file: &FileArgs) -> Overrides {
        Overrides {
            device: source.device.clone(),
            replay: source.replay.clone(),
            ..self.overrides(file)
        }
    }
}

#[derive(Debug, Args)]
#[command(after_long_help = TRIAL_HELP)]
pub struct TrialArgs {
    /// No person, no camera: a simulated hand moves a virtual camera over a photograph and its
    /// frames go through the real pipeline (tracker, gesture stages, scroll).
    #[arg(long)]
    pub simulate: bool,
    /// Targets per session (per subject, simulated).
    #[arg(long, value_name = "N", default_value_t = 20, value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub targets: u32,
    /// Simulated: the panel's size, subjects drawn from published motor-control
    /// distributions (the paper had 20); every session is run by every subject.
    #[arg(long, value_name = "N", default_value_t = 20, value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub subjects: u32,
    /// Simulated: subjects simulated at once, one thread each (default: the cores, at most
    /// 4); the figures do not depend on it.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=64))]
    pub jobs: Option<u32>,
    /// The target sequence (the same for every session of a run). Default: 1 simulated,
    /// the clock interactive (recorded with the results).
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// Print the results as JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Also write the results to PATH.json and PATH.csv (one row per target).
    #[arg(long, short = 'o', value_name = "PATH")]
    pub output: Option<PathBuf>,
    /// The sessions, in order. Simulated: settings (default, paper, linear, inertia);
    /// interactive: inputs (camera, keyboard, mouse; the paper's order by default).
    #[arg(long, value_delimiter = ',', value_name = "LIST", value_parser = Named::new(
        crate::trial::sessions::BUILT_IN.map(|(n, _)| n).into_iter()
            .chain(["camera", "keyboard", "mouse"]), |s| Ok(s.to_string())))]
    pub sessions: Vec<String>,
    /// Simulated: one more session, NAME=KEY=VALUE[,KEY=VALUE...] over the defaults
    /// (repeatable).
    #[arg(long = "session", value_name = "NAME=K=V,...")]
    pub define: Vec<String>,
    /// The session the variations are against (default: keyboard, or the first session).
    #[arg(long, value_name = "NAME")]
    pub baseline: Option<String>,
    /// Seconds a target may take before it counts as a miss and the next one appears.
    #[arg(long, value_name = "S", value_parser = positive)]
    pub time_limit: Option<f64>,
    /// Simulated: the photograph the virtual camera looks at (binary 8-bit PGM; default: a
    /// built-in photograph of a coffee cup, fixtures/photos/coffee.pgm).
    #[arg(long, value_name = "FILE.pgm")]
    pub photo: Option<PathBuf>,
    /// Interactive: socket path (default: the user's daemon's, else the system's, as for
    /// `watch`).
    #[arg(long, value_name = "PATH", value_hint = ValueHint::FilePath)]
    pub socket: Option<PathBuf>,
    /// Interactive: page pixels per row of text.
    #[arg(long, value_name = "PX", default_value_t = 16.0, value_parser = positive)]
    pub row_px: f64,
    /// Interactive: page pixels per column of text.
    #[arg(long, value_name = "PX", default_value_t = 8.0, value_parser = positive)]
    pub col_px: f64,
    /// Simulated: a config file (its stem names a session of its settings) and --set pairs
    /// (a session `custom`, over that file or the defaults).
    #[command(flatten)]
    pub settings: SettingsArgs,
}

/// What `camscroll trial --help` adds after the options: what the figures mean.
pub const TRIAL_HELP: &str = "\
The paper's usability test (Davanzo, Medvet, Bartoli, IV 2008, section 4.2). Targets appear one at
a time at random positions on a page larger than the window; move the window until the target lies
inside the centre zone (a hit), and the next one appears. A larger proximity zone surrounds each
target.

Figures, per session (simulated: per subject, then the panel's median [first-third quartile]):
  hits, misses targets hit, and not hit within --time-limit (the next one appears); a miss's time
               is not in t_hit
  t_hit        seconds to hit every target: the sum over the hit targets of the time from its
               appearance to its hit (lower is faster)
  prox %       t_prox/t_hit, the share of t_hit spent between first entering a target's
               proximity zone and hitting it: the inaccuracy index (lower is more accurate)
  var t, var prox
               the variation against the baseline session, (x - baseline) / baseline, as in the
               paper's Tables 1 and 2 (the paper: keyboard 54 s / 18 %, mouse 14 s / 30 %,
               touchpad 19 s / 34 %, camera 43 then 41 s / 33-35 %); simulated: of the panel's
               median, and min..max, the least and the most over the subjects (each against
               its own baseline session: the paper's Min and Max columns)
  rest         simulated: page pixels per minute the window moved while the hand rested between
               targets, holding still with its tremor and drift (lower is steadier; 0 is still)
  clutch       simulated: clutches per target (pause, bring the camera back, resume) where a
               movement would go beyond the hand's reach
  TP           interactive: Fitts' law throughput, bits/s: the mean of ID / t_hit over the hit
               targets, with ID = log2(D / W + 1), D the distance to the target, W twice the
               centre zone's radius less the target's

Interactive (camscroll run must be going for a camera session): each session starts on Space;
arrows move the window in a keyboard session, the pointer in a mouse session (terminal mouse
reporting), the daemon's scroll stream in a camera session; q ends the run.

Simulated (--simulate): a panel of --subjects simulated users (20, as the paper's) whose motor
constants are drawn from published distributions: Meyer et al. 1988's stochastic optimized
submovements with minimum-jerk profiles, reaction times, 8-12 Hz tremor and postural drift, a gain
learnt from each movement, a reach beyond which the hand clutches, and a rest between targets.
Each moves a virtual camera over a photograph; the frames go through the real tracker and gesture
stages. Every session is run by the same subjects on the same targets; the same seed gives the
same figures. Sessions: default (the defaults), paper (the paper's rule: no smoothing, axis lock,
acceleration or inertia), linear (the defaults with a constant gain), inertia, and any
--session NAME=KEY=VALUE,...
--json prints every figure, per session and per subject; --output adds a CSV row per target.

Examples:
  camscroll trial --simulate
  camscroll trial --simulate --subjects 5 --sessions paper --session fast=scroll.scale_x=2,scroll.scale_y=2
  camscroll trial --seed 7 --output results      (camera, keyboard, mouse, camera)";

/// A file mode in octal (`600`, `0644`, `0o640`): permission bits only, at most 0777.
fn parse_mode(s: &str) -> Result<u32, String> {
    let digits = s.trim_start_matches("0o");
    match u32::from_str_radix(digits, 8) {
        Ok(m) if m <= 0o777 && !digits.is_empty() => Ok(m),
        _ => Err(format!(
            "{s}: expected permission bits in octal, at most 0777 (such as 0600 or 0644)"
        )),
    }
}
