//! Recording what the flow worker tracks into a `.y4m` file (`camscroll record`), so that a
//! user can file a reproducible report: replaying the file gives the same motion, frame for
//! frame, because it holds exactly the frames the worker processed, in order.
//!
//! The worker hands each frame's luma to a writer thread over a bounded channel; it waits when
//! the disk is slower than the camera (a recording must not skip frames it tracked).

use crate::frame::{Frame, PixelFormat};
use crate::source::y4m::Y4mWriter;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

/// Frames buffered between the worker and the writer.
const QUEUE: usize = 32;

/// Errors of a recording.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("cannot create the recording {path}: {source}")]
    Create {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot write the recording {path}: {source}")]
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

/// The worker's end of a recording.
pub struct Recorder {
    tx: Option<SyncSender<Vec<u8>>>,
    free: Receiver<Vec<u8>>,
    width: u32,
    height: u32,
    /// Frames still to record (`None`: no limit).
    left: Option<u64>,
    thread: Option<JoinHandle<Result<u64, RecordError>>>,
    path: PathBuf,
}

impl Recorder {
    /// Creates `path` for frames of `width` x `height` at `fps`; at most `limit` frames.
    pub fn create(
        path: &Path,
        width: u32,
        height: u32,
        fps: f64,
        limit: Option<u64>,
    ) -> Result<Recorder, RecordError> {
        let file = std::fs::File::create(path).map_err(|source| RecordError::Create {
            path: path.to_path_buf(),
            source,
        })?;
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
        let (tx, rx) = sync_channel::<Vec<u8>>(QUEUE);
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
                for luma in rx {
                    writer.write_luma(&luma).map_err(err)?;
                    frames += 1;
                    let _ = free_tx.try_send(luma);
                }
                writer.finish().map_err(err)?.flush().map_err(err)?;
                Ok(frames)
            })
            .map_err(|source| RecordError::Create {
                path: path.to_path_buf(),
                source,
            })?;
        Ok(Recorder {
            tx: Some(tx),
            free,
            width,
            height,
            left: limit,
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
        if tx.send(buf).is_err() {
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
