//! Frame sources: a V4L2 camera, a YUV4MPEG2 recording or a raw `.yuv` file.
//!
//! Every source delivers the luma plane of each frame into a caller-owned [`Frame`] so that
//! buffers are reused. Only `v4l2` touches the `v4l` crate; the file readers are plain Rust.

pub(crate) mod input;
pub mod mjpeg;
pub mod modes;
pub(crate) mod raw;
pub(crate) mod v4l2;
pub mod y4m;

use crate::frame::{Frame, PixelFormat, SourceInfo};
use std::io;
use std::path::PathBuf;
use std::time::Duration;

/// What one call to [`FrameSource::read_frame`] produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fetched {
    /// The frame buffer holds a new frame.
    Frame,
    /// No frame arrived within the source's timeout (cameras only): ask again.
    Idle,
    /// A file ended cleanly.
    End,
}

/// A source of frames. Implementations are driven by the capture thread only.
pub trait FrameSource: Send {
    /// What the source is (kind, path, negotiated size, rate and pixel format).
    fn info(&self) -> &SourceInfo;
    /// Reads the next frame's luma into `frame`, reusing its buffer.
    fn read_frame(&mut self, frame: &mut Frame) -> Result<Fetched, SourceError>;
    /// Starts a file over from its first frame (for `--loop`).
    fn rewind(&mut self) -> Result<(), SourceError>;
    /// True for cameras: their frames must never wait for the worker.
    fn is_live(&self) -> bool;
    /// Frames the driver dropped before camscroll saw them (gaps in its sequence numbers).
    fn sequence_gaps(&self) -> u64 {
        0
    }
    /// Why [`FrameSource::rewind`] cannot work (`Some("a FIFO")`), for `--loop` to refuse at
    /// start; `None` when it can.
    fn cannot_rewind(&self) -> Option<&'static str> {
        None
    }
    /// The cancellation a blocked read looks at from now on (the capture thread's own): a
    /// stream (a FIFO) polls for data in short steps and gives up when it fires.
    fn set_cancel(&mut self, _cancel: tokio_util::sync::CancellationToken) {}
}

/// Parameters of a raw `.yuv` file, which has no header.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawParams {
    pub width: u32,
    pub height: u32,
    pub pixel_format: PixelFormat,
    pub fps: f64,
}

/// Everything needed to open a camera.
#[derive(Debug, Clone, PartialEq)]
pub struct DeviceSpec {
    pub path: PathBuf,
    /// The size to ask for when `size_configured`; otherwise only a fallback, as the capture
    /// mode is chosen by cost ([`modes::choose`]).
    pub width: u32,
    pub height: u32,
    /// `source.width` or `source.height` was set (in the file or with `--set`): that size wins.
    pub size_configured: bool,
    pub fps: u32,
    /// Pixel formats camscroll may use; when `formats_configured`, in order of preference (the
    /// first one the device offers is used), otherwise raw ones before MJPEG at equal size.
    pub formats: Vec<PixelFormat>,
    pub formats_configured: bool,
    /// `tracker.max_width`: modes at least this wide lose nothing (0: full size).
    pub track_width: u32,
    pub buffers: u32,
    /// How long one wait for a frame may take before the capture thread looks at shutdown.
    pub timeout: Duration,
}

impl DeviceSpec {
    /// What the choice of a capture mode aims at.
    pub fn want(&self) -> modes::Want {
        modes::Want {
            track_width: self.track_width,
            fps: self.fps,
            size: self.size_configured.then_some((self.width, self.height)),
            formats: self.formats.clone(),
            formats_configured: self.formats_configured,
        }
    }
}

/// Which source to open.
#[derive(Debug, Clone, PartialEq)]
pub enum SourceSpec {
    Device(DeviceSpec),
    /// A recording: `.y4m` unless `raw` parameters are given.
    File {
        path: PathBuf,
        raw: Option<RawParams>,
    },
}

/// Largest width or height accepted from any source.
pub const MAX_DIMENSION: u32 = 16384;
/// Smallest width or height the tracker can work with.
pub const MIN_DIMENSION: u32 = 16;

/// Errors of the frame sources. Each names the file or device it is about.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    #[error("cannot open {shown_path}: {source}", shown_path = crate::pretty::path(.path))]
    Open {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    #[error("{shown_path}: not a YUV4MPEG2 file: {reason}", shown_path = crate::pretty::path(.path))]
    NotY4m { path: PathBuf, reason: String },
    #[error("{shown_path}: malformed YUV4MPEG2 header: {reason}", shown_path = crate::pretty::path(.path))]
    Header { path: PathBuf, reason: String },
    #[error("{shown_path}: unsupported YUV4MPEG2 colour space 'C{colorspace}' (supported: 420jpeg, 420mpeg2, 420paldv, 420, 422, 444, mono)", shown_path = crate::pretty::path(.path))]
    UnknownColorspace { path: PathBuf, colorspace: String },
    #[error("{shown_path}: impossible frame size {width}x{height}: {reason}", shown_path = crate::pretty::path(.path))]
    InvalidSize {
        path: PathBuf,
        width: u32,
        height: u32,
        reason: String,
    },
    #[error("{shown_path}: frame {frame} is truncated: expected {expected} bytes, found {found}", shown_path = crate::pretty::path(.path))]
    Truncated {
        path: PathBuf,
        frame: u64,
        expected: usize,
        found: usize,
    },
    #[error("{shown_path}: frame {frame}: malformed frame header: {reason}", shown_path = crate::pretty::path(.path))]
    FrameHeader {
        path: PathBuf,
        frame: u64,
        reason: String,
    },
    #[error("{shown_path}: the file holds no frame", shown_path = crate::pretty::path(.path))]
    Empty { path: PathBuf },
    #[error("{shown_path} is {what}, not a recording (--replay takes a .y4m or .yuv file, or a FIFO)", shown_path = crate::pretty::path(.path))]
    NotAFile { path: PathBuf, what: &'static str },
    #[error("{shown_path}: the header claims {claimed} frames ({frame_size} bytes each), but {reason}", shown_path = crate::pretty::path(.path))]
    TooLarge {
        path: PathBuf,
        claimed: String,
        frame_size: usize,
        reason: String,
    },
    #[error("{shown_path} is {what}, which cannot be rewound: --loop (replay.loop) needs a regular file", shown_path = crate::pretty::path(.path))]
    CannotLoop { path: PathBuf, what: &'static str },
    #[error("{shown_path}: read error at frame {frame}: {source}", shown_path = crate::pretty::path(.path))]
    Read {
        path: PathBuf,
        frame: u64,
        #[source]
        source: io::Error,
    },
    #[error("{shown_path}: {what}: {source}", shown_path = crate::pretty::path(.path))]
    Device {
        path: PathBuf,
        what: &'static str,
        #[source]
        source: io::Error,
    },
    #[error("{shown_path} is not a video capture device", shown_path = crate::pretty::path(.path))]
    NotCapture { path: PathBuf },
    #[error("{shown_path}: opening was cancelled (shutdown)", shown_path = crate::pretty::path(.path))]
    Cancelled { path: PathBuf },
    #[error("{shown_path} is busy: {holders}", shown_path = crate::pretty::path(.path))]
    Busy { path: PathBuf, holders: String },
    #[error("{shown_path}: none of the pixel formats camscroll can read is offered (device offers: {offered}; camscroll takes: {wanted})", shown_path = crate::pretty::path(.path))]
    NoUsableFormat {
        path: PathBuf,
        offered: String,
        wanted: String,
    },
    #[error("{shown_path} offers only raw Bayer sensor formats ({offered}): its camera sits behind an image signal processor that libcamera drives. Use it through libcamera (`libcamerify camscroll run`) or PipeWire (`pw-v4l2 camscroll run` with the camera's PipeWire node)", shown_path = crate::pretty::path(.path))]
    BayerOnly { path: PathBuf, offered: String },
}

impl SourceError {
    /// True for errors found while opening: the input the user named is unusable (exit code 2).
    /// Errors while streaming are runtime failures (exit code 1).
    pub fn is_usage(&self) -> bool {
        match self {
            SourceError::Open { source, .. } => matches!(
                source.kind(),
                io::ErrorKind::NotFound | io::ErrorKind::PermissionDenied
            ),
            SourceError::NotY4m { .. }
            | SourceError::Header { .. }
            | SourceError::UnknownColorspace { .. }
            | SourceError::InvalidSize { .. }
            | SourceError::Empty { .. }
            | SourceError::NotAFile { .. }
            | SourceError::TooLarge { .. }
            | SourceError::CannotLoop { .. }
            | SourceError::NotCapture { .. }
            | SourceError::NoUsableFormat { .. }
            | SourceError::BayerOnly { .. } => true,
            SourceError::Busy { .. } | SourceError::Cancelled { .. } => false,
            SourceError::Truncated { .. }
            | SourceError::FrameHeader { .. }
            | SourceError::Read { .. }
            | SourceError::Device { .. } => false,
        }
    }
}

impl SourceError {
    /// True when a camera went away (unplugged, its driver unbound, its node removed): worth
    /// waiting for it to come back rather than giving up.
    pub fn is_gone(&self) -> bool {
        let gone = |e: &io::Error| {
            matches!(e.raw_os_error(), Some(libc::ENODEV) | Some(libc::ENXIO))
                || e.kind() == io::ErrorKind::NotFound
        };
        match self {
            SourceError::Device { source, .. } | SourceError::Open { source, .. } => gone(source),
            _ => false,
        }
    }
}

/// Checks a frame size against the limits every source shares.
pub(crate) fn check_size(
    path: &std::path::Path,
    width: u32,
    height: u32,
) -> Result<(), SourceError> {
    let bad = |reason: String| SourceError::InvalidSize {
        path: path.to_path_buf(),
        width,
        height,
        reason,
    };
    if width < MIN_DIMENSION || height < MIN_DIMENSION {
        return Err(bad(format!(
            "width and height must be at least {MIN_DIMENSION} pixels"
        )));
    }
    if width > MAX_DIMENSION || height > MAX_DIMENSION {
        return Err(bad(format!(
            "width and height must be at most {MAX_DIMENSION} pixels"
        )));
    }
    Ok(())
}

/// Opens the source a spec names. A FIFO with no writer makes this wait for one: prefer
/// [`open_cancellable`] where shutdown must be honoured.
pub fn open(spec: &SourceSpec) -> Result<Box<dyn FrameSource>, SourceError> {
    open_cancellable(spec, &tokio_util::sync::CancellationToken::new())
}

/// Opens the source a spec names; waiting for a FIFO's writer (or a stream's first bytes)
/// ends when `cancel` fires, with [`SourceError::Cancelled`]. Reads look at `cancel` too,
/// until the capture thread gives the source its own ([`FrameSource::set_cancel`]).
pub fn open_cancellable(
    spec: &SourceSpec,
    cancel: &tokio_util::sync::CancellationToken,
) -> Result<Box<dyn FrameSource>, SourceError> {
    let interrupt = input::Interrupt::new(cancel);
    let opened: Result<Box<dyn FrameSource>, SourceError> = match spec {
        SourceSpec::Device(dev) => Ok(Box::new(v4l2::V4l2Source::open(dev)?)),
        SourceSpec::File {
            path,
            raw: Some(params),
        } => raw::RawSource::open_input(path, *params, interrupt).map(|s| Box::new(s) as _),
        SourceSpec::File { path, raw: None } => {
            y4m::Y4mSource::open_input(path, interrupt).map(|s| Box::new(s) as _)
        }
    };
    match opened {
        Err(_) if cancel.is_cancelled() => Err(SourceError::Cancelled {
            path: spec.path().to_path_buf(),
        }),
        other => other,
    }
}

/// Refuses `--loop` on a source that cannot be rewound (a FIFO, a character device), so that
/// it fails at start rather than after one pass.
pub fn check_loop(source: &dyn FrameSource, looped: bool) -> Result<(), SourceError> {
    match source.cannot_rewind() {
        Some(what) if looped => Err(SourceError::CannotLoop {
            path: PathBuf::from(&source.info().path),
            what,
        }),
        _ => Ok(()),
    }
}

impl SourceSpec {
    /// The device or file the spec names.
    pub fn path(&self) -> &std::path::Path {
        match self {
            SourceSpec::Device(d) => &d.path,
            SourceSpec::File { path, .. } => path,
        }
    }
}

/// Timestamp of frame `index` in a file at `fps` frames per second.
pub(crate) fn file_timestamp(index: u64, fps: f64) -> Duration {
    // Headers are validated; this only guards against what validation let through.
    Duration::try_from_secs_f64(index as f64 / fps).unwrap_or(Duration::MAX)
}
