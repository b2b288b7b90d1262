//! The command line's arguments (clap): one struct per subcommand, and the groups of flags
//! several share ([`SourceArgs`], [`SettingsArgs`], [`FileArgs`]), each written once.

use crate::config::Overrides;
use crate::frame::PixelFormat;
use crate::protocol::StreamKind;
use clap::{Args, Subcommand};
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
    /// Socket path (default as for `run`).
    #[arg(long, value_name = "PATH")]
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
    #[arg(long, value_name = "PATH", conflicts_with = "replay")]
    pub device: Option<PathBuf>,
    /// Replay a recording (.y4m, or raw .yuv with --size) instead of a camera.
    #[arg(long, value_name = "FILE")]
    pub replay: Option<PathBuf>,
}

/// Options shared by every command that loads settings.
#[derive(Debug, Args)]
pub struct SettingsArgs {
    /// TOML config file (see config/camscroll.toml).
    #[arg(long, short = 'c', value_name = "FILE")]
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
    /// Raw .yuv only: pixel format (gray, yuyv, uyvy, nv12, yuv420p, yvu420p, yuv422p, yuv444p).
    #[arg(long, value_name = "FORMAT")]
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
    /// Replace an existing --output file (a link there is removed, not followed).
    #[arg(long)]
    pub force: bool,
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
    /// Socket path (default as for `run`).
    #[arg(long, value_name = "PATH")]
    pub socket: Option<PathBuf>,
    /// Streams to subscribe to.
    #[arg(long, value_delimiter = ',', default_value = "scroll,status", value_parser = parse_stream)]
    pub streams: Vec<StreamKind>,
    /// Print the JSON lines as received instead of as words.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct CtlArgs {
    /// Socket path (default as for `run`).
    #[arg(long, value_name = "PATH")]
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
    StreamKind::parse(s)
        .ok_or_else(|| format!("unknown stream '{s}' (expected scroll, motion, status)"))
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
