//! The command line: clap definitions and the dispatch behind `main`.

use crate::config::{self, ConfigError, Overrides};
use crate::daemon::{self, DaemonError};
use crate::frame::PixelFormat;
use crate::protocol::StreamKind;
use crate::server::ServerError;
use crate::source::v4l2;
use clap::{Args, Parser, Subcommand};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use tokio_util::sync::CancellationToken;

/// Scroll by moving the camera: camscroll estimates the camera's own motion from its video and
/// streams scroll deltas to client apps over a Unix socket.
#[derive(Debug, Parser)]
#[command(name = "camscroll", version, about, max_term_width = 100)]
pub struct Cli {
    /// Log filter (error, warn, info, debug, trace, or a tracing filter); RUST_LOG also works.
    #[arg(long, global = true, value_name = "FILTER")]
    pub log: Option<String>,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run the daemon: read the camera (or a recording) and serve scroll events on the socket.
    Run(RunArgs),
    /// Run the pipeline on a recording and print every message as a JSON line on stdout.
    Replay(ReplayArgs),
    /// Record what the camera (or a recording) shows into a .y4m file, printing the messages
    /// as `replay` does; replaying the file gives the same motion, frame for frame.
    Record(RecordArgs),
    /// Connect to a running daemon and print its messages.
    Watch(WatchArgs),
    /// Control a running daemon: pause, resume, recenter, status, get, set.
    Ctl(CtlArgs),
    /// List the V4L2 capture devices with their formats, sizes and frame rates, and what
    /// camscroll would pick (with the given config).
    Devices(SettingsArgs),
    /// Measure the noise floor (camera held still) and one deliberate sweep; propose
    /// scroll.threshold_* and scroll.scale_* (and write them to the config with --write).
    Calibrate(CalibrateArgs),
    /// Show a large text in the terminal and move over it with the daemon's scroll stream
    /// (q quits, r recenters, arrows move by hand).
    View(ViewArgs),
}

#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// Camera device (default /dev/video0, or source.device from the config).
    #[arg(long, value_name = "PATH", conflicts_with = "replay")]
    pub device: Option<PathBuf>,
    /// Calibrate on a recording instead (a still part, then a sweep).
    #[arg(long, value_name = "FILE")]
    pub replay: Option<PathBuf>,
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
    /// Camera device (default /dev/video0, or source.device from the config).
    #[arg(long, value_name = "PATH", conflicts_with = "replay")]
    pub device: Option<PathBuf>,
    /// Replay a recording (.y4m, or raw .yuv with --size) instead of a camera.
    #[arg(long, value_name = "FILE")]
    pub replay: Option<PathBuf>,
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
pub struct RecordArgs {
    /// Camera device (default /dev/video0, or source.device from the config).
    #[arg(long, value_name = "PATH", conflicts_with = "replay")]
    pub device: Option<PathBuf>,
    /// Record from a recording instead (to trim or convert it).
    #[arg(long, value_name = "FILE")]
    pub replay: Option<PathBuf>,
    /// The .y4m file to write (mono: the luma camscroll tracks).
    #[arg(long, short = 'o', value_name = "FILE.y4m")]
    pub output: PathBuf,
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

/// Errors of the command line layer.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    #[error(transparent)]
    Daemon(#[from] DaemonError),
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Server(#[from] ServerError),
    #[error("no capture devices found (no /dev/video* node is a video capture device)")]
    NoDevices,
    #[error("cannot start: {0}")]
    Runtime(#[source] std::io::Error),
    #[error("{0}")]
    Usage(String),
    #[error("the daemon refused: {code}: {message}")]
    Refused {
        code: crate::protocol::ErrorCode,
        message: String,
    },
    #[error("cannot write the output: {0}")]
    Output(#[source] std::io::Error),
    #[error(transparent)]
    View(#[from] crate::view::ViewError),
    #[error(transparent)]
    Calibrate(#[from] crate::calibrate::CalibrateError),
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

impl CliError {
    pub fn exit_code(&self) -> u8 {
        use crate::view::ViewError;
        match self {
            CliError::Daemon(e) => e.exit_code(),
            CliError::Calibrate(crate::calibrate::CalibrateError::Daemon(e)) => e.exit_code(),
            CliError::View(ViewError::Read { .. } | ViewError::NotText { .. }) => 2,
            CliError::Config(_) | CliError::Usage(_) => 2,
            CliError::Refused {
                code: crate::protocol::ErrorCode::InvalidSetting,
                ..
            } => 2,
            _ => 1,
        }
    }
}

fn overrides(settings: &SettingsArgs, file: &FileArgs) -> Overrides {
    Overrides {
        set: settings.set.clone(),
        realtime: file.realtime,
        looped: file.looped,
        size: file.size.clone(),
        pixel_format: file.pixel_format,
        fps: file.fps,
        ..Overrides::default()
    }
}

/// The daemon's socket for a client command (`watch`, `ctl`, `view`): `--socket`, else the
/// default `run` uses.
fn client_socket(socket: Option<PathBuf>) -> Result<PathBuf, CliError> {
    let o = Overrides {
        socket,
        ..Overrides::default()
    };
    Ok(config::from_str("", "defaults", &o)?
        .socket_path()?
        .to_path_buf())
}

fn runtime() -> Result<tokio::runtime::Runtime, CliError> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(CliError::Runtime)
}

/// Runs one parsed command line; returns the process exit code on success.
pub fn execute(cli: Cli) -> Result<ExitCode, CliError> {
    match cli.command {
        Command::Run(args) => {
            let o = Overrides {
                device: args.device.clone(),
                replay: args.replay.clone(),
                socket: args.socket.clone(),
                uinput: args.uinput,
                ..overrides(&args.settings, &args.file)
            };
            let mut settings = config::load(args.settings.config.as_deref(), &o)?;
            settings.listen_fd = activation_fd()?;
            let rt = runtime()?;
            rt.block_on(async {
                let shutdown = CancellationToken::new();
                daemon::cancel_on_signals(shutdown.clone()).map_err(CliError::Runtime)?;
                daemon::run(settings, shutdown).await?;
                Ok(ExitCode::SUCCESS)
            })
        }
        Command::Replay(args) => {
            let o = Overrides {
                replay: Some(args.file.clone()),
                ..overrides(&args.settings, &args.file_args)
            };
            let settings = config::load(args.settings.config.as_deref(), &o)?;
            let rt = runtime()?;
            let cancel = CancellationToken::new();
            let summary = rt.block_on(async {
                daemon::cancel_on_signals(cancel.clone()).map_err(CliError::Runtime)?;
                let file = args.file.clone();
                tokio::task::spawn_blocking(move || {
                    let stdout = std::io::stdout();
                    let mut out = std::io::BufWriter::with_capacity(1 << 16, stdout.lock());
                    daemon::replay(&settings, &mut out, cancel).map(|s| (s, file))
                })
                .await
                .map_err(|e| CliError::Runtime(std::io::Error::other(e)))?
                .map_err(CliError::from)
            })?;
            let (s, file) = summary;
            let secs = s.elapsed.as_secs_f64();
            let _ = writeln!(
                std::io::stderr(),
                "camscroll replay: {} frames of {} in {:.3} s ({:.0} frames/s): {} scroll events, {} frames lost, {} dropped",
                s.frames,
                file.display(),
                secs,
                if secs > 0.0 {
                    s.frames as f64 / secs
                } else {
                    0.0
                },
                s.scrolls,
                s.lost_frames,
                s.dropped
            );
            Ok(ExitCode::SUCCESS)
        }
        Command::Watch(args) => {
            let path = client_socket(args.socket.clone())?;
            let rt = runtime()?;
            rt.block_on(async {
                let cancel = CancellationToken::new();
                daemon::cancel_on_signals(cancel.clone()).map_err(CliError::Runtime)?;
                crate::server::watch(&path, &args.streams, args.json, tokio::io::stdout(), cancel)
                    .await?;
                Ok(ExitCode::SUCCESS)
            })
        }
        Command::Ctl(args) => ctl(args),
        Command::Record(args) => record(args),
        Command::Calibrate(args) => calibrate(args),
        Command::View(args) => {
            let path = client_socket(args.socket.clone())?;
            crate::view::view(
                &args.file,
                &path,
                crate::view::CellSize {
                    row_px: args.row_px,
                    col_px: args.col_px,
                },
            )?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Devices(settings_args) => {
            // What `run` would ask for with this config (source.formats, size, rate).
            let o = Overrides {
                set: settings_args.set.clone(),
                ..Overrides::default()
            };
            let settings = config::load(settings_args.config.as_deref(), &o)?;
            let want = match settings.source {
                crate::source::SourceSpec::Device(d) => d,
                crate::source::SourceSpec::File { .. } => {
                    return Err(CliError::Usage(
                        "devices: the config names a recording (replay.file), not a camera".into(),
                    ));
                }
            };
            let reports = v4l2::list_devices();
            if reports.is_empty() {
                return Err(CliError::NoDevices);
            }
            let mut out = std::io::stdout().lock();
            let mut errors = Vec::new();
            for report in reports {
                match report {
                    Ok(r) => print_device(&mut out, &r, &want).map_err(CliError::Runtime)?,
                    Err(e) => errors.push(e),
                }
            }
            for e in &errors {
                let _ = writeln!(std::io::stderr(), "camscroll: {e}");
            }
            Ok(if errors.is_empty() {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            })
        }
    }
}

/// The listening socket systemd passed (socket activation), if any. Reads and clears
/// LISTEN_PID/LISTEN_FDS, so it must run before any thread starts.
fn activation_fd() -> Result<Option<i32>, CliError> {
    // SAFETY: called from `execute` on the main thread before the runtime (or any other
    // thread) starts, as listen_fds_and_unset_env requires.
    let fds = unsafe { sd_notify::listen_fds_and_unset_env() }.map_err(|e| {
        CliError::Usage(format!(
            "LISTEN_FDS/LISTEN_PID from the service manager are invalid: {e}"
        ))
    })?;
    let fds: Vec<i32> = fds.collect();
    if fds.len() > 1 {
        tracing::warn!(
            count = fds.len(),
            "systemd passed several sockets; serving the first only"
        );
    }
    Ok(fds.first().copied())
}

fn calibrate(args: CalibrateArgs) -> Result<ExitCode, CliError> {
    use crate::calibrate::{self, Options};
    let o = Overrides {
        device: args.device.clone(),
        replay: args.replay.clone(),
        ..overrides(&args.settings, &args.file)
    };
    let config_path = args.settings.config.clone();
    let settings = config::load(config_path.as_deref(), &o)?;
    let opts = Options {
        still: args.still,
        distance: args.distance,
        timeout: args.timeout,
    };
    let rt = runtime()?;
    let cancel = CancellationToken::new();
    let c = rt.block_on(async {
        daemon::cancel_on_signals(cancel.clone()).map_err(CliError::Runtime)?;
        tokio::task::spawn_blocking(move || {
            calibrate::measure(&settings, &opts, cancel, &mut |s| {
                eprintln!("calibrate: {s}")
            })
        })
        .await
        .map_err(|e| CliError::Runtime(std::io::Error::other(e)))?
        .map_err(CliError::from)
    })?;
    let (nx, ny) = c.noise;
    let axis = if c.sweep.vertical { "y" } else { "x" };
    let mut out = std::io::stdout().lock();
    let w = |e| CliError::Output(e);
    writeln!(
        out,
        "# noise at rest over {} frames, px/frame: x mean {:.4} p99 {:.4} max {:.4}; y mean {:.4} p99 {:.4} max {:.4}",
        c.still_frames, nx.mean, nx.p99, nx.max, ny.mean, ny.p99, ny.max
    )
    .map_err(w)?;
    writeln!(
        out,
        "# sweep: {} frames ({:.2} s), camera moved ({:.1}, {:.1}) px, mostly along {axis}: {:.1} px at scale 1 -> scale {} for {} px",
        c.sweep.frames,
        c.sweep.seconds,
        c.sweep.camera.x,
        c.sweep.camera.y,
        c.sweep.scrolled,
        c.scale,
        args.distance
    )
    .map_err(w)?;
    writeln!(
        out,
        "[scroll]\nthreshold_x = {}\nthreshold_y = {}\nscale_x = {}\nscale_y = {}",
        c.threshold.0, c.threshold.1, c.scale, c.scale
    )
    .map_err(w)?;
    if args.write
        && let Some(path) = config_path
    {
        let values = [
            ("scroll.threshold_x", c.threshold.0),
            ("scroll.threshold_y", c.threshold.1),
            ("scroll.scale_x", c.scale),
            ("scroll.scale_y", c.scale),
        ];
        let text = std::fs::read_to_string(&path).map_err(|source| CliError::Write {
            path: path.clone(),
            source,
        })?;
        let origin = format!("config file {}", path.display());
        let new = config::edit_text(&text, &origin, &values)?;
        // Written beside and renamed over, so that a failure leaves the old file whole.
        let tmp = path.with_extension("toml.calibrate-tmp");
        std::fs::write(&tmp, new)
            .and_then(|()| std::fs::rename(&tmp, &path))
            .map_err(|source| {
                let _ = std::fs::remove_file(&tmp);
                CliError::Write {
                    path: path.clone(),
                    source,
                }
            })?;
        eprintln!(
            "calibrate: wrote scroll.threshold_x, threshold_y, scale_x and scale_y to {} (a running daemon takes them on SIGHUP)",
            path.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn record(args: RecordArgs) -> Result<ExitCode, CliError> {
    if args.frames.is_none() && args.seconds.is_none() {
        return Err(CliError::Usage(
            "record: say how much, with --frames N or --seconds S".into(),
        ));
    }
    if let Some(s) = args.seconds
        && !(s.is_finite() && s > 0.0)
    {
        return Err(CliError::Usage(format!(
            "record: --seconds {s}: expected a positive number"
        )));
    }
    if args.frames == Some(0) {
        return Err(CliError::Usage("record: --frames 0 records nothing".into()));
    }
    let o = Overrides {
        device: args.device.clone(),
        replay: args.replay.clone(),
        ..overrides(&args.settings, &args.file)
    };
    let settings = config::load(args.settings.config.as_deref(), &o)?;
    let limit = match args.frames {
        Some(n) => daemon::RecordLimit::Frames(n),
        None => daemon::RecordLimit::Unlimited,
    };
    let rt = runtime()?;
    let cancel = CancellationToken::new();
    let output = args.output.clone();
    let (summary, frames) = rt.block_on(async {
        daemon::cancel_on_signals(cancel.clone()).map_err(CliError::Runtime)?;
        if let Some(s) = args.seconds {
            let c = cancel.clone();
            tokio::spawn(async move {
                tokio::time::sleep(std::time::Duration::from_secs_f64(s)).await;
                c.cancel();
            });
        }
        let output = output.clone();
        tokio::task::spawn_blocking(move || {
            let stdout = std::io::stdout();
            let mut out = std::io::BufWriter::with_capacity(1 << 16, stdout.lock());
            daemon::record(&settings, &output, limit, &mut out, cancel)
        })
        .await
        .map_err(|e| CliError::Runtime(std::io::Error::other(e)))?
        .map_err(CliError::from)
    })?;
    let _ = writeln!(
        std::io::stderr(),
        "camscroll record: {frames} frames to {} in {:.1} s ({} dropped by camscroll, {} lost)",
        args.output.display(),
        summary.elapsed.as_secs_f64(),
        summary.dropped,
        summary.lost_frames
    );
    Ok(ExitCode::SUCCESS)
}

/// A `--set`-style value: JSON when it parses (2, true, "x", [1,2]), else a bare string.
fn ctl_value(raw: &str) -> serde_json::Value {
    serde_json::from_str(raw).unwrap_or_else(|_| serde_json::Value::String(raw.to_string()))
}

fn ctl(args: CtlArgs) -> Result<ExitCode, CliError> {
    use crate::protocol::{ClientCommand, ServerMessage};
    let path = client_socket(args.socket.clone())?;
    let mut key = None;
    let command = match args.action {
        CtlAction::Pause => ClientCommand::Pause,
        CtlAction::Resume => ClientCommand::Resume,
        CtlAction::Recenter => ClientCommand::Recenter,
        CtlAction::Status => ClientCommand::Status,
        CtlAction::Get { key: k } => {
            key = k;
            ClientCommand::Get
        }
        CtlAction::Set { pairs } => {
            let mut settings = serde_json::Map::new();
            for pair in pairs {
                let (k, v) = pair
                    .split_once('=')
                    .filter(|(k, _)| !k.trim().is_empty())
                    .ok_or_else(|| CliError::Usage(format!("'{pair}': expected KEY=VALUE")))?;
                settings.insert(k.trim().to_string(), ctl_value(v.trim()));
            }
            ClientCommand::Set { settings }
        }
    };
    let rt = runtime()?;
    let reply = rt.block_on(crate::server::request(&path, &command))?;
    if let ServerMessage::Error(e) = reply {
        return Err(CliError::Refused {
            code: e.code,
            message: e.message,
        });
    }
    let mut out = std::io::stdout().lock();
    let text = match (&reply, key) {
        (ServerMessage::Settings(s), Some(k)) => {
            let value = k
                .split('.')
                .try_fold(&s.settings, |v, part| v.get(part))
                .ok_or_else(|| CliError::Usage(format!("no setting named '{k}'")))?;
            value.to_string()
        }
        (ServerMessage::Ack(a), None) => format!("ok: {}", a.cmd),
        _ => reply.to_line().trim_end().to_string(),
    };
    writeln!(out, "{text}").map_err(CliError::Output)?;
    Ok(ExitCode::SUCCESS)
}

fn print_device(
    out: &mut impl Write,
    r: &v4l2::DeviceReport,
    want: &crate::source::DeviceSpec,
) -> std::io::Result<()> {
    writeln!(
        out,
        "{}: {} (driver {}, bus {})",
        r.path.display(),
        r.card,
        r.driver,
        r.bus
    )?;
    for f in &r.formats {
        let tag = if f.usable {
            ""
        } else {
            " (not usable without decoding)"
        };
        writeln!(out, "  {} {}{}", f.fourcc, f.description, tag)?;
        for s in &f.sizes {
            let rates: Vec<String> = s
                .fps
                .iter()
                .map(|r| {
                    format!("{r:.4}")
                        .trim_end_matches('0')
                        .trim_end_matches('.')
                        .to_string()
                })
                .collect();
            match &s.range {
                Some(range) => writeln!(out, "    {range}")?,
                None if rates.is_empty() => writeln!(out, "    {}x{}", s.width, s.height)?,
                None => writeln!(
                    out,
                    "    {}x{} @ {} fps",
                    s.width,
                    s.height,
                    rates.join(", ")
                )?,
            }
        }
    }
    // The first of source.formats the device offers, and its offered size nearest the request.
    let pick = want.formats.iter().find_map(|pf| {
        let code = v4l2::fourcc_of(*pf)?;
        let code = String::from_utf8_lossy(&code).into_owned();
        r.formats.iter().find(|f| f.fourcc == code)
    });
    match pick {
        Some(f) => {
            let area = |w: u32, h: u32| i64::from(w) * i64::from(h);
            let nearest = f
                .sizes
                .iter()
                .filter(|s| s.range.is_none())
                .min_by_key(|s| (area(s.width, s.height) - area(want.width, want.height)).abs());
            let size = nearest.map_or_else(
                || format!("{}x{}", want.width, want.height),
                |s| format!("{}x{}", s.width, s.height),
            );
            writeln!(
                out,
                "  camscroll picks {} (the first of source.formats offered) and asks for {}x{} at {} fps: the driver grants the nearest, {}",
                f.fourcc, want.width, want.height, want.fps, size
            )?;
        }
        None => writeln!(
            out,
            "  camscroll cannot use this device: it offers none of source.formats"
        )?,
    }
    Ok(())
}
