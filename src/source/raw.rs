//! Raw `.yuv` replay: headerless frames of a size, pixel format and rate given by the user.

use super::input::{Input, InputKind, Interrupt, read_full};
use super::{Fetched, FrameSource, RawParams, SourceError, check_size, file_timestamp};
use crate::frame::{Frame, PixelFormat, SourceInfo};
use std::io::{self, BufReader, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// Replays a raw file of packed frames.
pub struct RawSource {
    path: PathBuf,
    reader: BufReader<Input>,
    interrupt: Interrupt,
    params: RawParams,
    info: SourceInfo,
    frame_size: usize,
    frame_index: u64,
    /// One whole packed frame, reused.
    packed: Vec<u8>,
}

impl RawSource {
    /// Opens `path` as [`Input`] does (a FIFO without blocking, its reads cancellable by
    /// `interrupt`); a file must hold at least one frame, a stream's frame is capped.
    pub(crate) fn open_input(
        path: &Path,
        params: RawParams,
        interrupt: Interrupt,
    ) -> Result<RawSource, SourceError> {
        check_size(path, params.width, params.height)?;
        if matches!(params.pixel_format, PixelFormat::Yuyv | PixelFormat::Uyvy)
            && !params.width.is_multiple_of(2)
        {
            return Err(SourceError::InvalidSize {
                path: path.to_path_buf(),
                width: params.width,
                height: params.height,
                reason: format!("{} needs an even width", params.pixel_format),
            });
        }
        let frame_size = params
            .pixel_format
            .frame_size(params.width, params.height)
            .expect("dimensions are bounded");
        let input = Input::open(path, interrupt.clone())?;
        if input.kind() == (InputKind::File { len: 0 }) {
            return Err(SourceError::Empty {
                path: path.to_path_buf(),
            });
        }
        let claimed = format!("{}x{} {}", params.width, params.height, params.pixel_format);
        input.check_frame_fits(0, frame_size, &claimed)?;
        let info = SourceInfo {
            kind: "yuv".into(),
            path: path.display().to_string(),
            width: params.width,
            height: params.height,
            fps: params.fps,
            pixel_format: params.pixel_format,
        };
        Ok(RawSource {
            path: path.to_path_buf(),
            reader: BufReader::with_capacity(1 << 16, input),
            interrupt,
            params,
            info,
            frame_size,
            frame_index: 0,
            packed: vec![0; frame_size],
        })
    }

    fn read_error(&self, source: io::Error) -> SourceError {
        SourceError::Read {
            path: self.path.clone(),
            frame: self.frame_index,
            source,
        }
    }
}

impl FrameSource for RawSource {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn read_frame(&mut self, frame: &mut Frame) -> Result<Fetched, SourceError> {
        let filled = read_full(&mut self.reader, &mut self.packed[..self.frame_size])
            .map_err(|e| self.read_error(e))?;
        if filled == 0 && self.frame_index == 0 && self.cannot_rewind().is_some() {
            // A FIFO whose writer left without a frame (a file is checked at open).
            return Err(SourceError::Empty {
                path: self.path.clone(),
            });
        }
        if filled == 0 {
            return Ok(Fetched::End);
        }
        if filled < self.frame_size {
            return Err(SourceError::Truncated {
                path: self.path.clone(),
                frame: self.frame_index,
                expected: self.frame_size,
                found: filled,
            });
        }
        let (w, h, pf) = (
            self.params.width,
            self.params.height,
            self.params.pixel_format,
        );
        frame.reshape(w, h);
        pf.extract_luma(&self.packed, pf.packed_stride(w), w, h, &mut frame.luma);
        frame.seq = self.frame_index;
        frame.timestamp = file_timestamp(self.frame_index, self.params.fps);
        self.frame_index += 1;
        Ok(Fetched::Frame)
    }

    fn rewind(&mut self) -> Result<(), SourceError> {
        self.reader
            .seek(SeekFrom::Start(0))
            .map_err(|e| self.read_error(e))?;
        self.frame_index = 0;
        Ok(())
    }

    fn is_live(&self) -> bool {
        false
    }

    fn cannot_rewind(&self) -> Option<&'static str> {
        self.reader.get_ref().cannot_rewind()
    }

    fn set_cancel(&mut self, cancel: tokio_util::sync::CancellationToken) {
        self.interrupt.set(cancel);
    }
}
