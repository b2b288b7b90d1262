//! Recording what the flow worker tracks into a `.y4m` file (`camscroll record`), so that a
//! user can file a reproducible report: replaying the file gives the same motion, frame for
//! frame, because it holds exactly the frames the worker processed, in order.
//!
//! The worker hands each frame's luma to a writer thread over a bounded channel; it waits when
//! the disk is slower than the camera (a recording must not skip frames it tracked).

use crate::frame::{Frame, PixelFormat};
use crate::safe_write::{Existing, Options, SafeFile, WriteError};
use crate::source::y4m::Y4mWriter;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

/// Frames buffered between the worker and the writer.
const QUEUE: usize = 32;

/// A recording's permission bits unless asked otherwise: the owner's only (it shows what the
/// camera saw).
pub const DEFAULT_MODE: u32 = 0o600;

/// Errors of a recording.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error(
        "{path} already exists; camscroll record does not overwrite a file (pass --force to replace it)"
    )]
    Exists { path: PathBuf },
    #[error(
        "{path} is a symbolic link; camscroll record does not write through links (name the target itself, or pass --force to replace the link)"
    )]
    Symlink { path: PathBuf },
    #[error("the recording: {0}")]
    File(#[source] WriteError),
    #[error(
        "cannot write the recording {path}: {source}; nothing was kept (the recording is whole or not there)"
    )]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(
        "{path}: the source changed its frame size from {from} to {to} (a camera that came back differently); the recording stops at the last frame of the old size"
    )]
    SizeChanged {
        path: PathBuf,
        from: String,
        to: String,
    },
    #[error("the recording thread panicked")]
    Panicked,
}

impl From<WriteError> for RecordError {
    fn from(e: WriteError) -> RecordError {
        match e {
            WriteError::Exists { path } => RecordError::Exists { path },
            WriteError::Symlink { path } => RecordError::Symlink { path },
            WriteError::Io { path, source } => RecordError::Write { path, source },
            e => RecordError::File(e),
        }
    }
}

impl RecordError {
    /// 2 when the path given is the problem (a file or link there, an unsafe directory), 1 for
    /// a failure of the system (a full disk) or of the source.
    pub fn exit_code(&self) -> u8 {
        match self {
            RecordError::Exists { .. } | RecordError::Symlink { .. } => 2,
            RecordError::File(e) => e.exit_code(),
            _ => 1,
        }
    }
}

/// How a recording is written: a new file, or with `replace` (`--force`) over a file or a link
/// there (the link itself replaced, never followed); [`DEFAULT_MODE`] unless `mode` is asked.
pub fn options(replace: bool, mode: Option<u32>) -> Options {
    Options {
        existing: if replace {
            Existing::Replace
        } else {
            Existing::Refuse
        },
        mode: mode.unwrap_or(DEFAULT_MODE),
        umask: mode.is_none(),
    }
}

/// The worker's end of a recording.
pub struct Recorder {
    tx: Option<SyncSender<(Vec<u8>, u64)>>,
    free: Receiver<Vec<u8>>,
    width: u32,
    height: u32,
    /// Frames still to record (`None`: no limit).
    left: Option<u64>,
    /// The sequence number of the last frame recorded.
    last_seq: Option<u64>,
    thread: Option<JoinHandle<Result<u64, RecordError>>>,
    path: PathBuf,
}

impl Recorder {
    /// Creates `path` for frames of `width` x `height` at `fps`; at most `limit` frames. The
    /// file is written through the safe writer: it takes its place, whole, when the recording
    /// ends, and an error (a full disk) leaves nothing there.
    pub fn create(
        path: &Path,
        (width, height, fps): (u32, u32, f64),
        limit: Option<u64>,
        options: Options,
    ) -> Result<Recorder, RecordError> {
        let file = SafeFile::create(path, options)?;
        let write_err = |source| RecordError::Write {
            path: path.to_path_buf(),
            source,
        };
        let mut writer = Y4mWriter::new(
            BufWriter::with_capacity(1 << 20, file),
            width,
            height,
            fps,
            PixelFormat::Gray,
        )
        .map_err(write_err)?;
        let (tx, rx) = sync_channel::<(Vec<u8>, u64)>(QUEUE);
        // Buffers go back to the worker, so that steady recording allocates nothing.
        let (free_tx, free) = sync_channel::<Vec<u8>>(QUEUE + 2);
        let out = path.to_path_buf();
        let thread = std::thread::Builder::new()
            .name("camscroll-record".into())
            .spawn(move || {
                let err = |source| RecordError::Write {
                    path: out.clone(),
                    source,
                };
                let mut frames = 0;
                for (luma, skipped) in rx {
                    writer.write_luma_after(&luma, skipped).map_err(err)?;
                    frames += 1;
                    let _ = free_tx.try_send(luma);
                }
                let file = writer.finish().map_err(err)?;
                file.into_inner()
                    .map_err(|e| err(e.into_error()))?
                    .commit()?;
                Ok(frames)
            })
            .map_err(|source| RecordError::Write {
                path: path.to_path_buf(),
                source,
            })?;
        Ok(Recorder {
            tx: Some(tx),
            free,
            width,
            height,
            left: limit,
            last_seq: None,
            thread: Some(thread),
            path: path.to_path_buf(),
        })
    }

    /// Records `frame` (the caller checks [`Recorder::is_full`] first). Waits when the writer
    /// is behind. An error ends the recording; [`Recorder::finish`] closes what was written.
    pub fn record(&mut self, frame: &Frame) -> Result<(), RecordError> {
        if (frame.width, frame.height) != (self.width, self.height) {
            return Err(RecordError::SizeChanged {
                path: self.path.clone(),
                from: format!("{}x{}", self.width, self.height),
                to: format!("{}x{}", frame.width, frame.height),
            });
        }
        let Some(tx) = &self.tx else {
            return Err(RecordError::Panicked);
        };
        let mut buf = self.free.try_recv().unwrap_or_default();
        buf.clear();
        buf.extend_from_slice(&frame.luma);
        // The frames the camera dropped since the last one recorded, kept in the file.
        let skipped = self
            .last_seq
            .map_or(0, |s| frame.seq.saturating_sub(s).saturating_sub(1));
        self.last_seq = Some(frame.seq);
        if tx.send((buf, skipped)).is_err() {
            // The writer stopped on an error: finish() returns it.
            return self.finish_inner().map(|_| ());
        }
        if let Some(left) = &mut self.left {
            *left = left.saturating_sub(1);
        }
        Ok(())
    }

    /// Whether the limit is reached.
    pub fn is_full(&self) -> bool {
        self.left == Some(0)
    }

    /// Closes the file; returns the frames written.
    pub fn finish(mut self) -> Result<u64, RecordError> {
        self.finish_inner()
    }

    fn finish_inner(&mut self) -> Result<u64, RecordError> {
        self.tx = None;
        match self.thread.take() {
            Some(t) => t.join().map_err(|_| RecordError::Panicked)?,
            None => Ok(0),
        }
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        if let Err(e) = self.finish_inner() {
            tracing::error!("{e}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::MetadataExt;

    fn record(path: &Path, options: Options) -> Result<u64, RecordError> {
        let mut r = Recorder::create(path, (4, 2, 30.0), Some(2), options)?;
        let mut f = Frame::default();
        f.reshape(4, 2);
        r.record(&f)?;
        r.finish()
    }

    #[test]
    fn a_recording_is_a_new_file_of_mode_0600_unless_asked() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("precious");
        std::fs::write(&target, "keep").unwrap();
        let link = dir.path().join("link.y4m");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        let e = record(&link, options(false, None)).unwrap_err();
        assert!(matches!(e, RecordError::Symlink { .. }), "{e}");
        let e = record(&target, options(false, None)).unwrap_err();
        assert!(matches!(e, RecordError::Exists { .. }), "{e}");
        assert!(e.to_string().contains("--force"), "{e}");
        // --force replaces the link, not its target.
        assert_eq!(record(&link, options(true, None)).unwrap(), 1);
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "keep");
        let m = std::fs::symlink_metadata(&link).unwrap();
        assert!(m.is_file());
        assert_eq!(m.mode() & 0o777, 0o600);
        let asked = dir.path().join("shared.y4m");
        record(&asked, options(false, Some(0o644))).unwrap();
        assert_eq!(std::fs::metadata(&asked).unwrap().mode() & 0o777, 0o644);
        assert!(matches!(
            record(dir.path(), options(true, None)),
            Err(RecordError::File(WriteError::NotAFile { .. }))
        ));
    }
}
