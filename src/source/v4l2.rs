//! V4L2 capture through the `v4l` crate: the only module that imports `v4l`.
//!
//! Opening enumerates what the device offers (formats, frame sizes, frame intervals), lets
//! [`super::modes::choose`] pick the mode by cost (or take the configured size and format
//! order), logs the pick and its reason, asks for it, and then uses whatever the driver granted
//! in `VIDIOC_S_FMT`, format included. Formats whose luma plane is read as it is, and MJPEG,
//! decoded to luma only by [`super::mjpeg`]. Streaming is mmap with a poll timeout so that the
//! capture thread notices shutdown; the v4l crate's panicking `Drop` is guarded.

use super::modes::{self, FormatReport, FrameSizes, Pick, Rates, SizeReport};
use super::{DeviceSpec, Fetched, FrameSource, SourceError};
use crate::frame::{Frame, PixelFormat, SourceInfo};
use std::io;
use std::mem::ManuallyDrop;
use std::path::{Path, PathBuf};
use std::time::Duration;
use v4l::buffer::{Flags as BufFlags, Type};
use v4l::capability::Flags as CapFlags;
use v4l::frameinterval::FrameIntervalEnum;
use v4l::framesize::FrameSizeEnum;
use v4l::io::mmap::Stream as MmapStream;
use v4l::io::traits::{CaptureStream, Stream as _};
use v4l::video::Capture;
use v4l::video::capture::Parameters;
use v4l::{Device, FourCC};

/// How long the very first frame may take (drivers warm up, UVC cameras adjust exposure).
const FIRST_FRAME_TIMEOUT: Duration = Duration::from_secs(3);

/// The V4L2 four-character code camscroll asks for a pixel format by (the first of
/// [`fourccs_of`]); `None` for the formats only files hold.
pub fn fourcc_of(format: PixelFormat) -> Option<[u8; 4]> {
    fourccs_of(format).first().map(|c| **c)
}

/// Every V4L2 four-character code camscroll reads as `format`: the 32-bit RGB layouts have an
/// alpha twin and a deprecated name each, with the same bytes in memory.
fn fourccs_of(format: PixelFormat) -> &'static [&'static [u8; 4]] {
    match format {
        PixelFormat::Gray => &[b"GREY"],
        PixelFormat::Yuyv => &[b"YUYV"],
        PixelFormat::Uyvy => &[b"UYVY"],
        PixelFormat::Nv12 => &[b"NV12"],
        PixelFormat::Nv21 => &[b"NV21"],
        PixelFormat::Yuv420p => &[b"YU12"],
        PixelFormat::Yvu420p => &[b"YV12"],
        PixelFormat::Rgb24 => &[b"RGB3"],
        PixelFormat::Bgr24 => &[b"BGR3"],
        PixelFormat::Rgbx => &[b"XB24", b"AB24"],
        PixelFormat::Bgrx => &[b"XR24", b"AR24", b"BGR4"],
        PixelFormat::Xrgb => &[b"BX24", b"BA24", b"RGB4"],
        PixelFormat::Xbgr => &[b"RX24", b"RA24"],
        PixelFormat::Mjpeg => &[b"MJPG"],
        PixelFormat::Yuv422p | PixelFormat::Yuv444p => &[],
    }
}

fn format_of(fourcc: FourCC) -> Option<PixelFormat> {
    PixelFormat::ALL
        .into_iter()
        .find(|f| fourccs_of(*f).iter().any(|c| FourCC::new(c) == fourcc))
}

fn device_error<'a>(
    path: &'a Path,
    what: &'static str,
) -> impl FnOnce(io::Error) -> SourceError + 'a {
    move |source| SourceError::Device {
        path: path.to_path_buf(),
        what,
        source,
    }
}

/// Opens `path`; `None` when it is not a video capture device (a UVC metadata node, say).
fn open_capture(
    path: &Path,
) -> Result<Option<(Device, v4l::capability::Capabilities)>, SourceError> {
    let device = Device::with_path(path).map_err(|source| SourceError::Open {
        path: path.to_path_buf(),
        source,
    })?;
    let caps = device
        .query_caps()
        .map_err(device_error(path, "VIDIOC_QUERYCAP"))?;
    Ok(caps
        .capabilities
        .contains(CapFlags::VIDEO_CAPTURE)
        .then_some((device, caps)))
}

/// The mode to ask for: [`modes::choose`] over what the device enumerates.
fn choose_mode(device: &Device, path: &Path, spec: &DeviceSpec) -> Result<Pick, SourceError> {
    // Sizes and rates of the formats camscroll may use only: each is an ioctl per size and rate.
    let offered = enumerate(device, path, |f| {
        f.is_some_and(|f| spec.formats.contains(&f))
    })?;
    if modes::bayer_only(&offered) {
        return Err(SourceError::BayerOnly {
            path: path.to_path_buf(),
            offered: modes::fourccs(&offered),
        });
    }
    modes::choose(&offered, &spec.want()).ok_or_else(|| SourceError::NoUsableFormat {
        path: path.to_path_buf(),
        offered: modes::fourccs(&offered),
        wanted: spec
            .formats
            .iter()
            .filter_map(|f| fourcc_of(*f))
            .map(|c| String::from_utf8_lossy(&c).into_owned())
            .collect::<Vec<_>>()
            .join(", "),
    })
}

/// Asks for `fps`; returns the rate the driver granted (`fps` if it reports none).
fn negotiate_fps(device: &Device, path: &Path, fps: u32) -> f64 {
    match device.set_params(&Parameters::with_fps(fps.max(1))) {
        Ok(p) if p.interval.numerator > 0 && p.interval.denominator > 0 => {
            p.interval.denominator as f64 / p.interval.numerator as f64
        }
        Ok(_) => fps as f64,
        Err(e) => {
            tracing::warn!(device = %path.display(), error = %e, "the driver refused the frame rate; using its own");
            fps as f64
        }
    }
}

/// Asks for the picked mode (VIDIOC_S_FMT). The driver answers with what it grants (vivid, say,
/// rounds to its own sizes): that, not the request, is what is used, format included.
fn set_format(
    device: &Device,
    path: &Path,
    pick: &Pick,
) -> Result<(v4l::Format, PixelFormat), SourceError> {
    let mut format = device
        .format()
        .map_err(device_error(path, "VIDIOC_G_FMT"))?;
    format.width = pick.width;
    format.height = pick.height;
    // The code the device listed (a 32-bit RGB layout has several names).
    format.fourcc = match pick.fourcc.as_bytes() {
        &[a, b, c, d] => FourCC::new(&[a, b, c, d]),
        _ => FourCC::new(&fourcc_of(pick.format).expect("picked among fourcc_of")),
    };
    let granted = device
        .set_format(&format)
        .map_err(device_error(path, "VIDIOC_S_FMT"))
        .map_err(|e| busy(path, e))?;
    let pixel_format = format_of(granted.fourcc).ok_or_else(|| SourceError::NoUsableFormat {
        path: path.to_path_buf(),
        offered: fourcc_text(granted.fourcc),
        wanted: pick.fourcc.clone(),
    })?;
    if pixel_format != pick.format || (granted.width, granted.height) != (pick.width, pick.height) {
        tracing::info!(
            device = %path.display(),
            "asked for {} {}x{}, the driver granted {} {}x{}",
            pick.fourcc, pick.width, pick.height,
            fourcc_text(granted.fourcc), granted.width, granted.height
        );
    }
    Ok((granted, pixel_format))
}

/// A camera, negotiated and streaming.
pub struct V4l2Source {
    path: PathBuf,
    spec: DeviceSpec,
    device: Device,
    /// `None` between a failed or timed-out stream and its rebuild.
    stream: Option<ManuallyDrop<MmapStream<'static>>>,
    started: bool,
    info: SourceInfo,
    stride: usize,
    frame_bytes: usize,
    /// The driver's last sequence number, and the frames missing between the ones seen.
    last_sequence: Option<u32>,
    gaps: u64,
    mjpeg: super::mjpeg::MjpegDecoder,
}

impl V4l2Source {
    pub fn open(spec: &DeviceSpec) -> Result<V4l2Source, SourceError> {
        let resolved = resolve_device(&spec.path);
        let path = resolved.as_path();
        let (device, _) = open_capture(path)?.ok_or_else(|| SourceError::NotCapture {
            path: path.to_path_buf(),
        })?;
        let pick = choose_mode(&device, path, spec)?;
        tracing::info!(device = %path.display(), "picked {}: {}", pick.summary(), pick.reason);
        for s in &pick.skipped {
            tracing::debug!(device = %path.display(), "{s}");
        }
        let (granted, pixel_format) = set_format(&device, path, &pick)?;
        super::check_size(path, granted.width, granted.height)?;
        let min_stride = pixel_format.packed_stride(granted.width);
        let stride = (granted.stride as usize).max(min_stride);
        let fps = negotiate_fps(&device, path, spec.fps);
        tracing::info!(
            device = %path.display(),
            "the driver granted {}",
            modes::mode_text(&fourcc_text(granted.fourcc), granted.width, granted.height, Some(fps))
        );
        // A compressed frame has no fixed size: any buffer with a JPEG header may hold one.
        let frame_bytes = if pixel_format.is_raw() {
            stride * (granted.height as usize - 1) + min_stride
        } else {
            4
        };
        let info = SourceInfo {
            kind: "v4l2".into(),
            path: path.display().to_string(),
            width: granted.width,
            height: granted.height,
            fps,
            pixel_format,
        };
        let mut source = V4l2Source {
            path: path.to_path_buf(),
            spec: spec.clone(),
            device,
            stream: None,
            started: false,
            info,
            stride,
            frame_bytes,
            last_sequence: None,
            gaps: 0,
            mjpeg: Default::default(),
        };
        source.build_stream().map_err(|e| busy(path, e))?;
        Ok(source)
    }

    fn build_stream(&mut self) -> Result<(), SourceError> {
        self.drop_stream();
        let mut stream =
            MmapStream::with_buffers(&self.device, Type::VideoCapture, self.spec.buffers.max(2))
                .map_err(device_error(&self.path, "VIDIOC_REQBUFS"))?;
        stream.set_timeout(FIRST_FRAME_TIMEOUT);
        self.stream = Some(ManuallyDrop::new(stream));
        self.started = false;
        Ok(())
    }

    /// Stops and frees the stream. The v4l crate's `Drop` panics when STREAMOFF fails with
    /// anything but ENODEV; in that case the stream is leaked rather than dropped.
    fn drop_stream(&mut self) {
        if let Some(mut stream) = self.stream.take() {
            let stopped = match stream.stop() {
                Ok(()) => true,
                Err(e) if e.raw_os_error() == Some(libc::ENODEV) => true,
                Err(e) => {
                    tracing::warn!(device = %self.path.display(), error = %e, "stopping the stream failed; leaking its buffers");
                    false
                }
            };
            if stopped {
                // SAFETY: `stream` was taken out of `self.stream`, so this is its only drop and
                // nothing uses it afterwards; it is stopped (or its device gone), so its `Drop`
                // does not panic.
                unsafe { ManuallyDrop::drop(&mut stream) }
            }
        }
    }
}

impl Drop for V4l2Source {
    fn drop(&mut self) {
        self.drop_stream();
    }
}

impl FrameSource for V4l2Source {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn read_frame(&mut self, frame: &mut Frame) -> Result<Fetched, SourceError> {
        if self.stream.is_none() {
            self.build_stream()?;
        }
        let stream = self.stream.as_mut().expect("built above");
        if self.started {
            // Poll first: v4l 0.14 cannot call next() again after a timeout inside it.
            let timeout_ms = self.spec.timeout.as_millis().clamp(1, i32::MAX as u128) as i32;
            let ready = stream
                .handle()
                .poll(libc::POLLIN, timeout_ms)
                .map_err(device_error(&self.path, "poll"))?;
            if ready == 0 {
                return Ok(Fetched::Idle);
            }
        }
        let result = stream.next().map(|(buf, meta)| {
            (
                buf.len(),
                meta.bytesused as usize,
                meta.flags,
                meta.sequence,
                meta.timestamp,
                buf.as_ptr(),
            )
        });
        match result {
            Ok((len, used, flags, sequence, ts, ptr)) => {
                self.started = true;
                if flags.contains(BufFlags::ERROR) || used.min(len) < self.frame_bytes {
                    tracing::debug!(device = %self.path.display(), sequence, used, "skipping a corrupt or short buffer");
                    return Ok(Fetched::Idle);
                }
                // SAFETY: the mapped buffer stays valid and unqueued until the next call to
                // next(); `len` is its mapped length.
                let data = unsafe { std::slice::from_raw_parts(ptr, len) };
                let (w, h) = (self.info.width, self.info.height);
                frame.reshape(w, h);
                let data = &data[..used.min(len)];
                if self.info.pixel_format == PixelFormat::Mjpeg {
                    if let Err(e) = self.mjpeg.decode_luma(data, w, h, &mut frame.luma) {
                        tracing::debug!(device = %self.path.display(), sequence, error = %e, "skipping an MJPEG frame that does not decode");
                        return Ok(Fetched::Idle);
                    }
                } else {
                    self.info
                        .pixel_format
                        .extract_luma(data, self.stride, w, h, &mut frame.luma);
                }
                if let Some(last) = self.last_sequence {
                    self.gaps += u64::from(sequence.wrapping_sub(last).saturating_sub(1));
                }
                self.last_sequence = Some(sequence);
                frame.seq = u64::from(sequence);
                frame.timestamp = Duration::new(
                    ts.sec.max(0) as u64,
                    (ts.usec.clamp(0, 999_999) as u32) * 1000,
                );
                Ok(Fetched::Frame)
            }
            // A descriptor that polled readable without a buffer to dequeue (pw-v4l2 does
            // this): no frame this time; the stream goes on (vendor/v4l/PATCHES.md, 3).
            // A short pause, so that a descriptor that keeps polling readable is not spun on.
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(5));
                Ok(Fetched::Idle)
            }
            Err(e) if e.kind() == io::ErrorKind::TimedOut => {
                // The stream cannot be resumed after a timeout inside next(): rebuild it.
                self.build_stream()?;
                Ok(Fetched::Idle)
            }
            Err(e) => {
                self.drop_stream();
                Err(busy(
                    &self.path,
                    SourceError::Device {
                        path: self.path.clone(),
                        what: "VIDIOC_DQBUF",
                        source: e,
                    },
                ))
            }
        }
    }

    fn rewind(&mut self) -> Result<(), SourceError> {
        Ok(())
    }

    fn is_live(&self) -> bool {
        true
    }

    fn sequence_gaps(&self) -> u64 {
        self.gaps
    }
}

/// An EBUSY from `path` as [`SourceError::Busy`], naming the processes that hold the device
/// open (when /proc tells); other errors unchanged.
fn busy(path: &Path, e: SourceError) -> SourceError {
    match &e {
        SourceError::Device { source, .. } if source.raw_os_error() == Some(libc::EBUSY) => {
            let holders = holders(path);
            SourceError::Busy {
                path: path.to_path_buf(),
                holders: if holders.is_empty() {
                    "another program is streaming from it (no process that holds it is visible)"
                        .into()
                } else {
                    format!(
                        "another program is streaming from it: {}",
                        holders.join(", ")
                    )
                },
            }
        }
        _ => e,
    }
}

/// Processes other than this one with `path` open, as "pid 123 (name)".
fn holders(path: &Path) -> Vec<String> {
    let Ok(target) = std::fs::canonicalize(path) else {
        return Vec::new();
    };
    let me = std::process::id().to_string();
    let mut out = Vec::new();
    let Ok(procs) = std::fs::read_dir("/proc") else {
        return out;
    };
    for p in procs.flatten() {
        let pid = p.file_name().to_string_lossy().into_owned();
        if !pid.bytes().all(|b| b.is_ascii_digit()) || pid == me {
            continue;
        }
        let Ok(fds) = std::fs::read_dir(p.path().join("fd")) else {
            continue;
        };
        if fds
            .flatten()
            .any(|fd| std::fs::read_link(fd.path()).is_ok_and(|l| l == target))
        {
            let name = std::fs::read_to_string(p.path().join("comm")).unwrap_or_default();
            out.push(format!("pid {pid} ({})", name.trim()));
        }
    }
    out
}

/// A capture device as `camscroll devices` shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct DeviceReport {
    pub path: PathBuf,
    pub card: String,
    pub driver: String,
    pub bus: String,
    pub formats: Vec<FormatReport>,
}

/// A device named without a directory (`usb-Logitech_HD_Webcam_C270-video-index0`) is looked
/// up in /dev/v4l/by-id, then /dev/v4l/by-path; anything else is used as given. The stable
/// names survive re-plugging, when the /dev/videoN number may change.
pub fn resolve_device(path: &Path) -> PathBuf {
    if path.components().count() == 1 && !path.as_os_str().is_empty() {
        for dir in ["/dev/v4l/by-id", "/dev/v4l/by-path"] {
            let candidate = Path::new(dir).join(path);
            if candidate.exists() {
                return candidate;
            }
        }
    }
    path.to_path_buf()
}

/// A FourCC as text: its four characters, or hex when they are not printable (big-endian
/// variants set the high bit).
fn fourcc_text(code: FourCC) -> String {
    let bytes = code.repr;
    if bytes.iter().all(|b| (0x20..0x7f).contains(b)) {
        String::from_utf8_lossy(&bytes).into_owned()
    } else {
        format!("0x{:08x}", u32::from_le_bytes(bytes))
    }
}

/// The `/dev/video*` nodes, sorted by number.
fn video_nodes() -> Vec<PathBuf> {
    let mut nodes: Vec<(u32, PathBuf)> = std::fs::read_dir("/dev")
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name();
            let n = name.to_str()?.strip_prefix("video")?.parse().ok()?;
            Some((n, e.path()))
        })
        .collect();
    nodes.sort();
    nodes.into_iter().map(|(_, p)| p).collect()
}

/// Describes one device node, or `None` when it is not a video capture device (for example a
/// UVC metadata node).
pub fn describe(path: &Path) -> Result<Option<DeviceReport>, SourceError> {
    let Some((device, caps)) = open_capture(path)? else {
        return Ok(None);
    };
    Ok(Some(DeviceReport {
        path: path.to_path_buf(),
        card: caps.card,
        driver: caps.driver,
        bus: caps.bus,
        formats: enumerate(&device, path, |_| true)?,
    }))
}

/// The formats a device offers, with the sizes and rates of those `detail` accepts. A driver
/// that does not enumerate sizes or rates leaves them empty (or [`Rates::Unknown`]).
fn enumerate(
    device: &Device,
    path: &Path,
    detail: impl Fn(Option<PixelFormat>) -> bool,
) -> Result<Vec<FormatReport>, SourceError> {
    let mut formats = Vec::new();
    for desc in device
        .enum_formats()
        .map_err(device_error(path, "VIDIOC_ENUM_FMT"))?
    {
        let format = format_of(desc.fourcc);
        if !detail(format) {
            formats.push(FormatReport {
                fourcc: fourcc_text(desc.fourcc),
                description: desc.description.clone(),
                format,
                sizes: Vec::new(),
            });
            continue;
        }
        let sizes = device
            .enum_framesizes(desc.fourcc)
            .unwrap_or_default()
            .into_iter()
            .map(|size| {
                let size = match size.size {
                    FrameSizeEnum::Discrete(d) => FrameSizes::Discrete {
                        width: d.width,
                        height: d.height,
                    },
                    FrameSizeEnum::Stepwise(s) => FrameSizes::Range {
                        min: (s.min_width, s.min_height),
                        max: (s.max_width, s.max_height),
                        step: (s.step_width, s.step_height),
                    },
                };
                // A range's rates are those at its largest size: the slowest, if they differ.
                let (w, h) = match size {
                    FrameSizes::Discrete { width, height } => (width, height),
                    FrameSizes::Range { max, .. } => max,
                };
                SizeReport {
                    size,
                    rates: rates(device, desc.fourcc, w, h),
                }
            })
            .collect();
        formats.push(FormatReport {
            fourcc: fourcc_text(desc.fourcc),
            description: desc.description.clone(),
            format,
            sizes,
        });
    }
    Ok(formats)
}

/// The frame rates offered at one size (VIDIOC_ENUM_FRAMEINTERVALS).
fn rates(device: &Device, fourcc: FourCC, width: u32, height: u32) -> Rates {
    let fps = |f: v4l::Fraction| {
        (f.numerator > 0 && f.denominator > 0)
            .then(|| f64::from(f.denominator) / f64::from(f.numerator))
    };
    let mut listed = Vec::new();
    for i in device
        .enum_frameintervals(fourcc, width, height)
        .unwrap_or_default()
    {
        match i.interval {
            FrameIntervalEnum::Discrete(f) => listed.extend(fps(f)),
            // The shortest interval is the fastest rate.
            FrameIntervalEnum::Stepwise(s) => {
                if let (Some(max), Some(min)) = (fps(s.min), fps(s.max)) {
                    return Rates::Range { min, max };
                }
            }
        }
    }
    if listed.is_empty() {
        Rates::Unknown
    } else {
        Rates::Listed(listed)
    }
}

/// All video capture devices. Nodes that cannot be opened are reported with their error.
pub fn list_devices() -> Vec<Result<DeviceReport, SourceError>> {
    video_nodes()
        .into_iter()
        .filter_map(|p| describe(&p).transpose())
        .collect()
}
