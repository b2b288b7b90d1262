//! YUV4MPEG2 (`.y4m`) reading and writing, 8-bit colour spaces only.
//!
//! The reader is strict where it matters for replay: a truncated last frame is an error naming
//! the frame (not a silent end), and an unsupported colour space is named in the error.

use super::input::{Input, InputKind, Interrupt, check_frame_fits, read_full};
use super::{Fetched, FrameSource, SourceError, check_size, file_timestamp};
use crate::frame::{Frame, PixelFormat, SourceInfo};
use crate::pretty::clip;
use std::io::{self, BufRead, BufReader, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// Longest stream or frame header accepted.
const MAX_HEADER: usize = 1024;
const MAGIC: &[u8] = b"YUV4MPEG2";
/// Frame rates accepted in a header, frames per second.
const MIN_FPS: f64 = 0.01;
const MAX_FPS: f64 = 100_000.0;
/// Most bytes read at once when chroma is read and thrown away (from a stream).
const DISCARD_CHUNK: usize = 1 << 16;

/// A parsed stream header.
#[derive(Debug, Clone, PartialEq)]
pub struct Y4mHeader {
    pub width: u32,
    pub height: u32,
    /// Frames per second (`F` tag; 25 when absent, as ffmpeg assumes).
    pub fps: f64,
    pub pixel_format: PixelFormat,
    /// The colour space tag as written, without the `C`.
    pub colorspace: String,
}

impl Y4mHeader {
    /// Parses a stream header line (without its trailing newline).
    pub fn parse(path: &Path, line: &[u8]) -> Result<Y4mHeader, SourceError> {
        // ASCII only: tags are split after their first byte.
        let text = std::str::from_utf8(line)
            .ok()
            .filter(|t| t.is_ascii())
            .ok_or_else(|| SourceError::Header {
                path: path.to_path_buf(),
                reason: "the header is not ASCII text".into(),
            })?;
        let bad = |reason: String| SourceError::Header {
            path: path.to_path_buf(),
            reason,
        };
        let mut tokens = text.split(' ').filter(|t| !t.is_empty());
        if tokens.next() != Some("YUV4MPEG2") {
            return Err(SourceError::NotY4m {
                path: path.to_path_buf(),
                reason: "the file does not start with 'YUV4MPEG2 '".into(),
            });
        }
        let mut width = None;
        let mut height = None;
        let mut fps = None;
        let mut colorspace = "420jpeg".to_string();
        for token in tokens {
            let (tag, value) = token.split_at(1);
            match tag {
                "W" => {
                    width = Some(
                        parse_dim(value)
                            .ok_or_else(|| bad(format!("bad width 'W{}'", clip(value))))?,
                    )
                }
                "H" => {
                    height = Some(
                        parse_dim(value)
                            .ok_or_else(|| bad(format!("bad height 'H{}'", clip(value))))?,
                    )
                }
                "F" => {
                    let rate = parse_ratio(value)
                        .filter(|(n, d)| *n > 0 && *d > 0)
                        .ok_or_else(|| {
                            bad(format!(
                                "bad frame rate 'F{}' (expected F<num>:<den>, both > 0)",
                                clip(value)
                            ))
                        })?;
                    let rate = rate.0 as f64 / rate.1 as f64;
                    if !(MIN_FPS..=MAX_FPS).contains(&rate) {
                        return Err(bad(format!(
                            "frame rate 'F{}' is {} frames/s (expected {MIN_FPS} to {MAX_FPS})",
                            clip(value),
                            crate::pretty::number(rate)
                        )));
                    }
                    fps = Some(rate);
                }
                "I" => {
                    if !matches!(value, "p" | "t" | "b" | "m" | "?") {
                        return Err(bad(format!("bad interlacing 'I{}'", clip(value))));
                    }
                }
                "A" => {
                    parse_ratio(value)
                        .ok_or_else(|| bad(format!("bad aspect ratio 'A{}'", clip(value))))?;
                }
                "C" => colorspace = value.to_string(),
                "X" => {}
                _ => return Err(bad(format!("unknown tag '{}'", clip(token)))),
            }
        }
        let width = width.ok_or_else(|| bad("no width (W) tag".into()))?;
        let height = height.ok_or_else(|| bad("no height (H) tag".into()))?;
        let pixel_format = match colorspace.as_str() {
            "420jpeg" | "420mpeg2" | "420paldv" | "420" => PixelFormat::Yuv420p,
            "422" => PixelFormat::Yuv422p,
            "444" => PixelFormat::Yuv444p,
            "mono" => PixelFormat::Gray,
            _ => {
                return Err(SourceError::UnknownColorspace {
                    path: path.to_path_buf(),
                    colorspace: clip(&colorspace),
                });
            }
        };
        check_size(path, width, height)?;
        Ok(Y4mHeader {
            width,
            height,
            fps: fps.unwrap_or(25.0),
            pixel_format,
            colorspace,
        })
    }

    /// Bytes of one frame's planes.
    pub fn frame_size(&self) -> usize {
        // check_size bounds the dimensions, so this cannot overflow.
        self.pixel_format
            .frame_size(self.width, self.height)
            .expect("dimensions are bounded")
    }
}

fn parse_dim(s: &str) -> Option<u32> {
    if s.is_empty() || !s.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    s.parse().ok()
}

fn parse_ratio(s: &str) -> Option<(u64, u64)> {
    let (n, d) = s.split_once(':')?;
    let all_digits = |x: &str| !x.is_empty() && x.bytes().all(|b| b.is_ascii_digit());
    if !all_digits(n) || !all_digits(d) {
        return None;
    }
    Some((n.parse().ok()?, d.parse().ok()?))
}

/// Reads one header line of at most [`MAX_HEADER`] bytes into `buf` (newline removed).
/// Returns the number of bytes consumed, 0 at a clean end of file.
fn read_header_line<R: BufRead>(r: &mut R, buf: &mut Vec<u8>) -> io::Result<(usize, bool)> {
    buf.clear();
    let mut consumed = 0;
    loop {
        let available = match r.fill_buf() {
            Ok(b) => b,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        if available.is_empty() {
            return Ok((consumed, false));
        }
        let room = MAX_HEADER + 1 - buf.len();
        let take = available.len().min(room);
        if let Some(pos) = available[..take].iter().position(|&b| b == b'\n') {
            buf.extend_from_slice(&available[..pos]);
            r.consume(pos + 1);
            return Ok((consumed + pos + 1, true));
        }
        buf.extend_from_slice(&available[..take]);
        r.consume(take);
        consumed += take;
        if buf.len() > MAX_HEADER {
            return Ok((consumed, false));
        }
    }
}

/// What a [`Y4mSource`] reads from: a file, or bytes in memory.
pub trait ReadSeek: io::Read + Seek + Send {}
impl<T: io::Read + Seek + Send> ReadSeek for T {}

/// Replays a `.y4m` file.
pub struct Y4mSource {
    path: PathBuf,
    reader: BufReader<Box<dyn ReadSeek>>,
    header: Y4mHeader,
    info: SourceInfo,
    data_start: u64,
    frame_index: u64,
    /// Frames the camera dropped before the frames read so far, from camscroll's own frame
    /// parameter (see [`SKIPPED`]): a recording keeps the capture's sequence gaps, so that its
    /// replay is tracked as the live frames were.
    skipped: u64,
    line: Vec<u8>,
    /// Bytes of the planes after luma, which are skipped: sought over in a file, read and
    /// thrown away (through `discard`) from a stream or beyond a file's length at open.
    chroma_len: usize,
    /// At most [`DISCARD_CHUNK`] bytes, reused.
    discard: Vec<u8>,
    /// Where the reader is in the input, bytes from its start.
    pos: u64,
    /// A file (rewound by seeking) or a stream (never rewound).
    kind: InputKind,
    /// What a stream's reads look at, when opened from a path.
    interrupt: Option<Interrupt>,
}

/// A file (its length) when `inner` seeks, else a stream; `inner` is left at its start.
fn input_kind(inner: &mut Box<dyn ReadSeek>) -> InputKind {
    match inner.seek(SeekFrom::End(0)) {
        Ok(len) if inner.seek(SeekFrom::Start(0)).is_ok() => InputKind::File { len },
        _ => InputKind::Stream {
            what: "a stream that cannot seek",
        },
    }
}

impl Y4mSource {
    pub fn open(path: &Path) -> Result<Y4mSource, SourceError> {
        Y4mSource::open_input(path, Interrupt::default())
    }

    /// Opens `path` as [`Input`] does (a FIFO without blocking, its reads cancellable by
    /// `interrupt`; a directory refused).
    pub(crate) fn open_input(path: &Path, interrupt: Interrupt) -> Result<Y4mSource, SourceError> {
        let input = Input::open(path, interrupt.clone())?;
        let kind = input.kind();
        let mut source = Y4mSource::from_parts(path, Box::new(input), kind)?;
        source.interrupt = Some(interrupt);
        Ok(source)
    }

    /// Reads a stream from `inner` (`path` names it in errors): for in-memory data and fuzzing.
    /// What the header claims must fit: a seekable input's length holds at least one frame,
    /// and a frame from one that is not is at most 64 MiB.
    pub fn from_reader(
        path: &Path,
        mut inner: Box<dyn ReadSeek>,
    ) -> Result<Y4mSource, SourceError> {
        let kind = input_kind(&mut inner);
        Y4mSource::from_parts(path, inner, kind)
    }

    fn from_parts(
        path: &Path,
        inner: Box<dyn ReadSeek>,
        kind: InputKind,
    ) -> Result<Y4mSource, SourceError> {
        let mut reader = BufReader::with_capacity(1 << 16, inner);
        let mut line = Vec::with_capacity(MAX_HEADER + 1);
        let (consumed, complete) =
            read_header_line(&mut reader, &mut line).map_err(|source| SourceError::Read {
                path: path.to_path_buf(),
                frame: 0,
                source,
            })?;
        if consumed == 0 || !line.starts_with(MAGIC) {
            return Err(SourceError::NotY4m {
                path: path.to_path_buf(),
                reason: if consumed == 0 {
                    "the file is empty".into()
                } else {
                    "the file does not start with 'YUV4MPEG2 '".into()
                },
            });
        }
        if !complete {
            return Err(SourceError::Header {
                path: path.to_path_buf(),
                reason: format!(
                    "the header line is not ended by a newline within {MAX_HEADER} bytes"
                ),
            });
        }
        let header = Y4mHeader::parse(path, &line)?;
        let claimed = format!("{}x{} {}", header.width, header.height, header.pixel_format);
        if kind
            == (InputKind::File {
                len: consumed as u64,
            })
        {
            return Err(SourceError::Empty {
                path: path.to_path_buf(),
            });
        }
        let first = consumed as u64 + b"FRAME\n".len() as u64;
        check_frame_fits(path, kind, first, header.frame_size(), &claimed)?;
        let info = SourceInfo {
            kind: "y4m".into(),
            path: path.display().to_string(),
            width: header.width,
            height: header.height,
            fps: header.fps,
            pixel_format: header.pixel_format,
        };
        let chroma_len = header.frame_size() - header.width as usize * header.height as usize;
        let mut source = Y4mSource {
            path: path.to_path_buf(),
            reader,
            header,
            info,
            data_start: consumed as u64,
            frame_index: 0,
            skipped: 0,
            line,
            chroma_len,
            discard: vec![0; chroma_len.min(DISCARD_CHUNK)],
            pos: consumed as u64,
            kind,
            interrupt: None,
        };
        // Probe that there is at least one frame header, so an empty recording fails at open.
        let probe = source.reader.fill_buf().map(|b| !b.is_empty());
        let has_frame = probe.map_err(|e| source.read_error(e))?;
        if !has_frame {
            return Err(SourceError::Empty {
                path: path.to_path_buf(),
            });
        }
        Ok(source)
    }

    /// Skips the planes after luma: seeks over them in a file when its length at open holds
    /// them (a growing file's new end, a FIFO, a pipe cannot seek: there they are read and
    /// thrown away, in chunks). Returns how many bytes were skipped: fewer on a truncated frame.
    fn skip_chroma(&mut self) -> io::Result<usize> {
        let n = self.chroma_len;
        if let InputKind::File { len } = self.kind
            && self.pos + n as u64 <= len
        {
            self.reader.seek_relative(n as i64)?;
            return Ok(n);
        }
        let mut skipped = 0;
        while skipped < n {
            let take = (n - skipped).min(self.discard.len());
            let got = read_full(&mut self.reader, &mut self.discard[..take])?;
            skipped += got;
            if got < take {
                break;
            }
        }
        Ok(skipped)
    }

    fn read_error(&self, source: io::Error) -> SourceError {
        SourceError::Read {
            path: self.path.clone(),
            frame: self.frame_index,
            source,
        }
    }
}

impl FrameSource for Y4mSource {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn read_frame(&mut self, frame: &mut Frame) -> Result<Fetched, SourceError> {
        let (consumed, complete) =
            read_header_line(&mut self.reader, &mut self.line).map_err(|e| self.read_error(e))?;
        if consumed == 0 {
            return Ok(Fetched::End);
        }
        self.pos += consumed as u64;
        let frame_error = |reason: String| SourceError::FrameHeader {
            path: self.path.clone(),
            frame: self.frame_index,
            reason,
        };
        if !complete {
            if self.line.len() > MAX_HEADER {
                return Err(frame_error(format!("longer than {MAX_HEADER} bytes")));
            }
            return Err(SourceError::Truncated {
                path: self.path.clone(),
                frame: self.frame_index,
                expected: self.header.frame_size(),
                found: 0,
            });
        }
        if !(self.line == b"FRAME" || self.line.starts_with(b"FRAME ")) {
            let shown = String::from_utf8_lossy(&self.line[..self.line.len().min(16)]);
            return Err(frame_error(format!(
                "expected 'FRAME', found '{}'",
                clip(&shown)
            )));
        }
        let skipped = skipped_before(&self.line).map_err(frame_error)?;
        let (w, h) = (self.header.width, self.header.height);
        frame.reshape(w, h);
        let luma_len = frame.luma.len();
        let got = read_full(&mut self.reader, &mut frame.luma).map_err(|e| self.read_error(e))?;
        self.pos += got as u64;
        let got_chroma = if got == luma_len {
            self.skip_chroma().map_err(|e| self.read_error(e))?
        } else {
            0
        };
        self.pos += got_chroma as u64;
        if got + got_chroma != self.header.frame_size() {
            return Err(SourceError::Truncated {
                path: self.path.clone(),
                frame: self.frame_index,
                expected: self.header.frame_size(),
                found: got + got_chroma,
            });
        }
        self.skipped += skipped;
        frame.seq = self.frame_index + self.skipped;
        frame.timestamp = file_timestamp(frame.seq, self.header.fps);
        self.frame_index += 1;
        Ok(Fetched::Frame)
    }

    fn rewind(&mut self) -> Result<(), SourceError> {
        self.reader
            .seek(SeekFrom::Start(self.data_start))
            .map_err(|e| self.read_error(e))?;
        self.pos = self.data_start;
        self.frame_index = 0;
        self.skipped = 0;
        Ok(())
    }

    fn is_live(&self) -> bool {
        false
    }

    fn cannot_rewind(&self) -> Option<&'static str> {
        match self.kind {
            InputKind::File { .. } => None,
            InputKind::Stream { what } => Some(what),
        }
    }

    fn set_cancel(&mut self, cancel: tokio_util::sync::CancellationToken) {
        if let Some(i) = &self.interrupt {
            i.set(cancel);
        }
    }
}

/// Writes a `.y4m` stream: 8-bit mono (luma only) or 4:2:0 with flat chroma planes.
pub struct Y4mWriter<W: Write> {
    out: W,
    width: u32,
    height: u32,
    pixel_format: PixelFormat,
    neutral_chroma: Vec<u8>,
}

impl<W: Write> Y4mWriter<W> {
    /// Writes the stream header. `pixel_format` is one of gray, yuv420p, yuv422p, yuv444p.
    /// `fps` is written as a ratio with denominator 1000.
    pub fn new(
        mut out: W,
        width: u32,
        height: u32,
        fps: f64,
        pixel_format: PixelFormat,
    ) -> io::Result<Self> {
        let colorspace = match pixel_format {
            PixelFormat::Gray => "mono",
            PixelFormat::Yuv420p => "420jpeg",
            PixelFormat::Yuv422p => "422",
            PixelFormat::Yuv444p => "444",
            other => {
                return Err(io::Error::new(
                    io::ErrorKind::InvalidInput,
                    format!("y4m cannot hold {other} frames"),
                ));
            }
        };
        let num = (fps * 1000.0).round() as u64;
        writeln!(
            out,
            "YUV4MPEG2 W{width} H{height} F{num}:1000 Ip A1:1 C{colorspace}"
        )?;
        let total = pixel_format
            .frame_size(width, height)
            .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "frame too large"))?;
        let neutral_chroma = vec![128; total - width as usize * height as usize];
        Ok(Y4mWriter {
            out,
            width,
            height,
            pixel_format,
            neutral_chroma,
        })
    }

    /// Appends one frame given its luma plane; chroma planes (if any) are neutral grey.
    pub fn write_luma(&mut self, luma: &[u8]) -> io::Result<()> {
        self.write_luma_after(luma, 0)
    }

    /// Appends one frame that came `skipped` frames after the one before (the camera dropped
    /// them), said in the frame's header so that a replay sees the same gap.
    pub fn write_luma_after(&mut self, luma: &[u8], skipped: u64) -> io::Result<()> {
        if luma.len() != self.width as usize * self.height as usize {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "luma plane size does not match the stream",
            ));
        }
        if skipped == 0 {
            self.out.write_all(b"FRAME\n")?;
        } else {
            writeln!(self.out, "FRAME {SKIPPED}{skipped}")?;
        }
        self.out.write_all(luma)?;
        if self.pixel_format != PixelFormat::Gray {
            self.out.write_all(&self.neutral_chroma)?;
        }
        Ok(())
    }

    pub fn finish(mut self) -> io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

/// camscroll's frame parameter (YUV4MPEG2's `X` extension): the frames the camera dropped
/// before this one, in a recording.
pub const SKIPPED: &str = "Xcamscroll-skipped=";

/// Most frames a recording may say were dropped before one frame (an hour at 60 fps).
const MAX_SKIPPED: u64 = 216_000;

/// The frames dropped before a frame, from its `FRAME` line's parameters (0 without ours;
/// other parameters are ignored, as YUV4MPEG2 allows).
fn skipped_before(line: &[u8]) -> Result<u64, String> {
    let text = String::from_utf8_lossy(line);
    let Some(value) = text
        .split(' ')
        .skip(1)
        .find_map(|p| p.strip_prefix(SKIPPED))
    else {
        return Ok(0);
    };
    match value.parse::<u64>() {
        Ok(n) if n <= MAX_SKIPPED => Ok(n),
        _ => Err(format!(
            "bad {SKIPPED}{}: a count of frames from 0 to {MAX_SKIPPED}",
            clip(value)
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(line: &str) -> Result<Y4mHeader, SourceError> {
        Y4mHeader::parse(Path::new("t.y4m"), line.as_bytes())
    }

    #[test]
    fn parses_ffmpeg_headers() {
        let h = parse(
            "YUV4MPEG2 W320 H240 F30000:1001 Ip A1:1 C420jpeg XYSCSS=420JPEG XCOLORRANGE=LIMITED",
        )
        .unwrap();
        assert_eq!((h.width, h.height), (320, 240));
        assert!((h.fps - 29.97).abs() < 0.001);
        assert_eq!(h.pixel_format, PixelFormat::Yuv420p);
        assert_eq!(h.frame_size(), 320 * 240 * 3 / 2);
        let h = parse("YUV4MPEG2 W161 H121 F25:1 Cmono").unwrap();
        assert_eq!(h.frame_size(), 161 * 121);
        let h = parse("YUV4MPEG2 W33 H17 C422").unwrap();
        assert_eq!(h.fps, 25.0);
        assert_eq!(h.frame_size(), 33 * 17 + 2 * 17 * 17);
        assert_eq!(
            parse("YUV4MPEG2 W32 H32 C444").unwrap().frame_size(),
            3 * 32 * 32
        );
        for cs in ["420mpeg2", "420paldv", "420"] {
            assert_eq!(
                parse(&format!("YUV4MPEG2 W32 H32 C{cs}"))
                    .unwrap()
                    .pixel_format,
                PixelFormat::Yuv420p
            );
        }
    }

    #[test]
    fn names_what_is_wrong() {
        let msg = |l: &str| parse(l).unwrap_err().to_string();
        assert!(msg("YUV4MPEG2 W320 H240 C411").contains("'C411'"));
        assert!(msg("YUV4MPEG2 W320 H240 Cmono16").contains("'Cmono16'"));
        assert!(msg("YUV4MPEG2 H240").contains("no width"));
        assert!(msg("YUV4MPEG2 W320").contains("no height"));
        assert!(msg("YUV4MPEG2 W3x0 H240").contains("bad width 'W3x0'"));
        assert!(msg("YUV4MPEG2 W320 H240 F30:0").contains("bad frame rate"));
        assert!(msg("YUV4MPEG2 W0 H240").contains("impossible frame size 0x240"));
        assert!(msg("YUV4MPEG2 W99999 H240").contains("at most"));
        assert!(msg("YUV4MPEG2 W320 H240 Q1").contains("unknown tag 'Q1'"));
        assert!(msg("RIFF W320 H240").contains("not a YUV4MPEG2 file"));
    }

    /// A 4:2:0 stream of `n` frames, frame i's luma all i, chroma planes 200 + i (and a frame
    /// header with a parameter on frame 1).
    fn clip_420(w: u32, h: u32, n: u8) -> Vec<u8> {
        let mut out = format!("YUV4MPEG2 W{w} H{h} F30:1 C420jpeg\n").into_bytes();
        let (luma, chroma) = (
            (w * h) as usize,
            2 * (w.div_ceil(2) * h.div_ceil(2)) as usize,
        );
        for i in 0..n {
            out.extend_from_slice(if i == 1 { b"FRAME Ixyz\n" } else { b"FRAME\n" });
            out.extend(std::iter::repeat_n(i, luma));
            out.extend(std::iter::repeat_n(200 + i, chroma));
        }
        out
    }

    /// Every frame's luma (its first byte, checked uniform) until the end, or the error.
    fn lumas(source: &mut Y4mSource) -> Result<Vec<u8>, SourceError> {
        let mut frame = Frame::default();
        let mut got = Vec::new();
        while let Fetched::Frame = source.read_frame(&mut frame)? {
            assert!(frame.luma.iter().all(|&b| b == frame.luma[0]));
            got.push(frame.luma[0]);
        }
        Ok(got)
    }

    #[test]
    fn chroma_is_skipped_in_a_file_and_a_frame_cut_in_its_chroma_is_truncated() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.y4m");
        let bytes = clip_420(331, 241, 4);
        std::fs::write(&path, &bytes).unwrap();
        let mut source = Y4mSource::open(&path).unwrap();
        assert_eq!(lumas(&mut source).unwrap(), [0, 1, 2, 3]);
        source.rewind().unwrap();
        assert_eq!(lumas(&mut source).unwrap(), [0, 1, 2, 3]);
        // Cut 10 bytes before the end: the last frame's chroma is short.
        std::fs::write(&path, &bytes[..bytes.len() - 10]).unwrap();
        let mut source = Y4mSource::open(&path).unwrap();
        let e = lumas(&mut source).unwrap_err();
        let frame_size = 331 * 241 + 2 * 166 * 121;
        match e {
            SourceError::Truncated {
                frame,
                expected,
                found,
                ..
            } => assert_eq!((frame, expected, found), (3, frame_size, frame_size - 10)),
            other => panic!("{other}"),
        }
    }

    #[test]
    fn a_recordings_dropped_frames_come_back_as_gaps_in_the_sequence() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("gaps.y4m");
        let mut w = Y4mWriter::new(Vec::new(), 16, 16, 30.0, PixelFormat::Gray).expect("a writer");
        for (luma, skipped) in [(0u8, 0), (1, 0), (2, 3), (3, 0), (4, 1)] {
            w.write_luma_after(&[luma; 256], skipped).unwrap();
        }
        std::fs::write(&path, w.finish().unwrap()).unwrap();
        let mut source = Y4mSource::open(&path).unwrap();
        let mut seqs = Vec::new();
        let mut f = Frame::default();
        while let Fetched::Frame = source.read_frame(&mut f).unwrap() {
            seqs.push((f.luma[0], f.seq));
        }
        assert_eq!(seqs, [(0, 0), (1, 1), (2, 5), (3, 6), (4, 8)]);
        // A rewind starts the count again; a bad count is the frame's error, named.
        source.rewind().unwrap();
        assert!(matches!(source.read_frame(&mut f).unwrap(), Fetched::Frame));
        assert_eq!(f.seq, 0);
        let mut text = b"YUV4MPEG2 W16 H16 F30:1 Cmono\nFRAME Xcamscroll-skipped=-1\n".to_vec();
        text.extend([0; 256]);
        std::fs::write(&path, text).unwrap();
        let e = Y4mSource::open(&path)
            .unwrap()
            .read_frame(&mut f)
            .unwrap_err();
        assert!(e.to_string().contains("Xcamscroll-skipped=-1"), "{e}");
    }

    /// A FIFO named `name` in `dir`.
    fn fifo(dir: &Path, name: &str) -> PathBuf {
        let path = dir.join(name);
        let c = std::ffi::CString::new(path.as_os_str().as_encoded_bytes()).unwrap();
        // SAFETY: a valid C string.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        path
    }

    #[test]
    fn chroma_is_read_and_thrown_away_from_a_fifo() {
        let dir = tempfile::tempdir().unwrap();
        let path = fifo(dir.path(), "c.fifo");
        // 640x480: 150 kB of chroma per frame, more than one discard chunk.
        let mut bytes = clip_420(640, 480, 5);
        let writer = |path: std::path::PathBuf, bytes: Vec<u8>| {
            std::thread::spawn(move || {
                let mut w = std::fs::OpenOptions::new().write(true).open(path).unwrap();
                w.write_all(&bytes).unwrap();
            })
        };
        let t = writer(path.clone(), bytes.clone());
        let mut source = Y4mSource::open(&path).unwrap();
        assert!(source.cannot_rewind().is_some());
        assert!(source.discard.len() <= DISCARD_CHUNK);
        assert_eq!(lumas(&mut source).unwrap(), [0, 1, 2, 3, 4]);
        t.join().unwrap();
        // A writer that stops within a frame's chroma: that frame is truncated.
        bytes.truncate(bytes.len() - 100_000);
        let t = writer(path.clone(), bytes);
        let mut source = Y4mSource::open(&path).unwrap();
        let e = lumas(&mut source).unwrap_err();
        assert!(matches!(e, SourceError::Truncated { frame: 4, .. }), "{e}");
        t.join().unwrap();
    }

    #[test]
    fn a_read_from_a_fifo_stalled_within_a_frame_ends_when_cancelled() {
        let dir = tempfile::tempdir().unwrap();
        let path = fifo(dir.path(), "stall.fifo");
        let mut bytes = clip_420(64, 48, 2);
        bytes.truncate(bytes.len() - 1000); // the second frame's chroma never comes
        let (done_tx, done_rx) = std::sync::mpsc::channel::<()>();
        let p = path.clone();
        let writer = std::thread::spawn(move || {
            let mut w = std::fs::OpenOptions::new().write(true).open(p).unwrap();
            w.write_all(&bytes).unwrap();
            // The writer stays, silent, until the test is over.
            let _ = done_rx.recv_timeout(std::time::Duration::from_secs(20));
        });
        let cancel = tokio_util::sync::CancellationToken::new();
        let mut source = Y4mSource::open_input(&path, Interrupt::new(&cancel)).unwrap();
        let mut frame = Frame::default();
        assert!(matches!(source.read_frame(&mut frame), Ok(Fetched::Frame)));
        let (tx, rx) = std::sync::mpsc::channel();
        let reader = std::thread::spawn(move || {
            let r = source.read_frame(&mut frame).map(|_| ());
            let _ = tx.send(r.map_err(|e| e.to_string()));
        });
        std::thread::sleep(std::time::Duration::from_millis(200));
        cancel.cancel();
        // A hang guard, not a timing: a retried cancellation would never return.
        let got = rx.recv_timeout(std::time::Duration::from_secs(10));
        let _ = done_tx.send(());
        assert!(got.expect("the cancelled read did not return").is_err());
        reader.join().unwrap();
        writer.join().unwrap();
    }
}
