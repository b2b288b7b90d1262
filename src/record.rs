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
    #[error(
        "{path} already exists; camscroll record does not overwrite a file (pass --force to replace it)"
    )]
    Exists { path: PathBuf },
    #[error(
        "{path} is a symbolic link; camscroll record does not write through links (name the target itself)"
    )]
    Symlink { path: PathBuf },
    #[error("{path} is {what}; --force replaces only a file or a link")]
    NotReplaceable { path: PathBuf, what: &'static str },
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

/// Creates `path` for writing, as a new file only: never through a symbolic link
/// (`O_NOFOLLOW`), never over a file that exists (`O_EXCL`, which also refuses a dangling
/// link), mode 0644 less the umask.
pub fn create_new(path: &Path) -> Result<std::fs::File, RecordError> {
    use std::os::unix::fs::OpenOptionsExt;
    let opened = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o644)
        .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
        .open(path);
    opened.map_err(|source| {
        let path = path.to_path_buf();
        let link = std::fs::symlink_metadata(&path).is_ok_and(|m| m.file_type().is_symlink());
        match source.kind() {
            _ if link => RecordError::Symlink { path },
            std::io::ErrorKind::AlreadyExists => RecordError::Exists { path },
            _ => RecordError::Create { path, source },
        }
    })
}

/// `--force`: removes what is at `path` so that [`create_new`] can make it anew. A link is
/// removed itself (its target is left alone); a directory or a device is refused. Nothing
/// there is fine.
pub fn make_room(path: &Path) -> Result<(), RecordError> {
    let meta = match std::fs::symlink_metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(source) => {
            return Err(RecordError::Create {
                path: path.to_path_buf(),
                source,
            });
        }
    };
    let ft = meta.file_type();
    if !(ft.is_file() || ft.is_symlink()) {
        return Err(RecordError::NotReplaceable {
            path: path.to_path_buf(),
            what: if ft.is_dir() {
                "a directory"
            } else {
                "not a file"
            },
        });
    }
    std::fs::remove_file(path).map_err(|source| RecordError::Create {
        path: path.to_path_buf(),
        source,
    })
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
        let file = create_new(path)?;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_recording_is_only_ever_a_new_file() {
        let dir = std::env::temp_dir().join(format!("camscroll-record-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir(&dir).unwrap();
        let target = dir.join("precious");
        std::fs::write(&target, "keep").unwrap();
        let link = dir.join("link.y4m");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        let e = create_new(&link).unwrap_err();
        assert!(matches!(e, RecordError::Symlink { .. }), "{e}");
        let e = create_new(&target).unwrap_err();
        assert!(matches!(e, RecordError::Exists { .. }), "{e}");
        assert!(e.to_string().contains("--force"), "{e}");
        // A dangling link is refused too.
        let dangling = dir.join("dangling.y4m");
        std::os::unix::fs::symlink(dir.join("nothing"), &dangling).unwrap();
        assert!(matches!(
            create_new(&dangling),
            Err(RecordError::Symlink { .. })
        ));
        assert!(!dir.join("nothing").exists());
        // --force removes the link, not its target.
        make_room(&link).unwrap();
        create_new(&link).unwrap();
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "keep");
        assert!(matches!(
            make_room(&dir),
            Err(RecordError::NotReplaceable { .. })
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
