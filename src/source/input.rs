//! Opening a recording the way a daemon should: never blocking for ever, whatever the path is.
//!
//! A regular file (or block device) is read as usual and can be rewound, and its length bounds
//! what a header may claim. A FIFO, a character device or a socket is a stream: it is opened
//! without blocking (opening a FIFO with no writer would wait for one), and every read first
//! polls for data in short steps, looking at cancellation between them, so that shutdown is
//! never stuck behind a silent writer. A directory is an input error.

use super::SourceError;
use std::fs::File;
use std::io::{self, Read as _, Seek, SeekFrom};
use std::os::fd::AsRawFd;
use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio_util::sync::CancellationToken;

/// Fills `buf` from `r` as far as the input goes (a short count: its end); returns how many
/// bytes were read. A read interrupted by a signal is retried (a cancelled [`Input`] read is
/// an error, not an interruption, so this never spins on a shutdown).
pub fn read_full<R: io::Read>(r: &mut R, buf: &mut [u8]) -> io::Result<usize> {
    let mut filled = 0;
    while filled < buf.len() {
        match r.read(&mut buf[filled..]) {
            Ok(0) => break,
            Ok(n) => filled += n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(filled)
}

/// Largest frame accepted from a stream (a FIFO, a device), whose length cannot vouch for
/// what its header claims: 64 MiB (an 8K 4:2:0 frame is 50 MB).
pub const MAX_STREAM_FRAME: usize = 64 << 20;

/// How long a read at the end of a growing file waits for more before it calls it the end.
const FOLLOW_WAIT: Duration = Duration::from_secs(2);

/// A file modified less than this long ago is taken to be written still (see
/// [`Input::being_written`]); a file just generated and then replayed costs at most this at
/// its end.
const WRITER_QUIET: Duration = Duration::from_millis(500);

/// How long one poll of a stream waits before it looks at cancellation.
const POLL_STEP: Duration = Duration::from_millis(50);

/// What kind of input a path turned out to be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputKind {
    /// A regular file (or block device) of this many bytes when opened: seekable.
    File { len: u64 },
    /// A FIFO, character device or socket: read once, in order, never rewound.
    Stream { what: &'static str },
}

/// The cancellation a stream's reads look at; the capture thread swaps in its own
/// ([`Interrupt::set`]) after the open.
#[derive(Debug, Clone, Default)]
pub struct Interrupt(Arc<Mutex<CancellationToken>>);

impl Interrupt {
    pub fn new(cancel: &CancellationToken) -> Interrupt {
        Interrupt(Arc::new(Mutex::new(cancel.clone())))
    }

    pub fn set(&self, cancel: CancellationToken) {
        *self.0.lock().unwrap_or_else(|e| e.into_inner()) = cancel;
    }

    pub fn is_cancelled(&self) -> bool {
        self.0
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .is_cancelled()
    }
}

/// An opened recording: a file, or a stream read with polls that notice cancellation.
#[derive(Debug)]
pub struct Input {
    file: File,
    path: PathBuf,
    kind: InputKind,
    interrupt: Interrupt,
}

/// The error a cancelled read returns (the capture thread reports cancellation, not it). Not
/// of kind `Interrupted`: readers retry that kind (as `read_exact` does), and a cancelled
/// read retried would never end.
pub fn cancelled_error() -> io::Error {
    io::Error::other("cancelled")
}

impl Input {
    /// Opens `path` for reading without blocking; a directory (or anything but a file, a
    /// FIFO, a device or a socket) is [`SourceError::NotAFile`].
    pub fn open(path: &Path, interrupt: Interrupt) -> Result<Input, SourceError> {
        let open_error = |source| SourceError::Open {
            path: path.to_path_buf(),
            source,
        };
        let file = std::fs::OpenOptions::new()
            .read(true)
            .custom_flags(libc::O_NONBLOCK | libc::O_NOCTTY)
            .open(path)
            .map_err(open_error)?;
        let meta = file.metadata().map_err(open_error)?;
        let ft = meta.file_type();
        let kind = if ft.is_file() {
            InputKind::File { len: meta.len() }
        } else if ft.is_block_device() {
            let len = (&file).seek(SeekFrom::End(0)).map_err(open_error)?;
            (&file).seek(SeekFrom::Start(0)).map_err(open_error)?;
            InputKind::File { len }
        } else if ft.is_fifo() {
            InputKind::Stream { what: "a FIFO" }
        } else if ft.is_char_device() {
            InputKind::Stream {
                what: "a character device",
            }
        } else if ft.is_socket() {
            InputKind::Stream { what: "a socket" }
        } else {
            return Err(SourceError::NotAFile {
                path: path.to_path_buf(),
                what: if ft.is_dir() {
                    "a directory"
                } else {
                    "not a file"
                },
            });
        };
        if let InputKind::File { .. } = kind {
            set_nonblocking(&file, false).map_err(open_error)?;
        }
        Ok(Input {
            file,
            path: path.to_path_buf(),
            kind,
            interrupt,
        })
    }

    pub fn kind(&self) -> InputKind {
        self.kind
    }

    /// Checks that a frame of `frame_size` bytes, the first of which would start at byte
    /// `first`, fits the input: within a file's length, within [`MAX_STREAM_FRAME`] for a
    /// stream. `claimed` names the size in the error (`16384x16384 yuv420p`).
    pub fn check_frame_fits(
        &self,
        first: u64,
        frame_size: usize,
        claimed: &str,
    ) -> Result<(), SourceError> {
        check_frame_fits(&self.path, self.kind, first, frame_size, claimed)
    }

    /// Why the input cannot be rewound (`Some("a FIFO")`), or `None`.
    pub fn cannot_rewind(&self) -> Option<&'static str> {
        match self.kind {
            InputKind::File { .. } => None,
            InputKind::Stream { what } => Some(what),
        }
    }

    /// Waits until a stream has data (or its writer left), looking at cancellation.
    fn wait_readable(&self) -> io::Result<()> {
        loop {
            if self.interrupt.is_cancelled() {
                return Err(cancelled_error());
            }
            let mut fds = libc::pollfd {
                fd: self.file.as_raw_fd(),
                events: libc::POLLIN,
                revents: 0,
            };
            // SAFETY: one valid pollfd.
            let r = unsafe { libc::poll(&mut fds, 1, POLL_STEP.as_millis() as libc::c_int) };
            if r > 0 {
                return Ok(());
            }
            if r < 0 {
                let e = io::Error::last_os_error();
                if e.kind() != io::ErrorKind::Interrupted {
                    return Err(e);
                }
            }
        }
    }
}

/// [`Input::check_frame_fits`] for an input of `kind` at `path`.
pub fn check_frame_fits(
    path: &Path,
    kind: InputKind,
    first: u64,
    frame_size: usize,
    claimed: &str,
) -> Result<(), SourceError> {
    let too_big = |reason: String| SourceError::TooLarge {
        path: path.to_path_buf(),
        claimed: claimed.to_string(),
        frame_size,
        reason,
    };
    match kind {
        InputKind::File { len } if first.saturating_add(frame_size as u64) > len => {
            Err(too_big(format!("the file holds only {len} bytes")))
        }
        InputKind::Stream { what } if frame_size > MAX_STREAM_FRAME => Err(too_big(format!(
            "that is more than {MAX_STREAM_FRAME} bytes, the most camscroll reads from {what}"
        ))),
        _ => Ok(()),
    }
}

fn set_nonblocking(file: &File, on: bool) -> io::Result<()> {
    let fd = file.as_raw_fd();
    // SAFETY: fcntl on a descriptor `file` owns.
    let flags = unsafe { libc::fcntl(fd, libc::F_GETFL) };
    if flags < 0 {
        return Err(io::Error::last_os_error());
    }
    let flags = if on {
        flags | libc::O_NONBLOCK
    } else {
        flags & !libc::O_NONBLOCK
    };
    // SAFETY: as above.
    if unsafe { libc::fcntl(fd, libc::F_SETFL, flags) } < 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(())
}

impl Input {
    /// Whether someone seems to be writing the file: it grew since it was opened, or it was
    /// modified within the last [`WRITER_QUIET`] (a writer between two writes).
    fn being_written(&self, len_at_open: u64) -> bool {
        let Ok(meta) = self.file.metadata() else {
            return false;
        };
        let recent = meta
            .modified()
            .ok()
            .and_then(|m| m.elapsed().ok())
            .is_some_and(|age| age < WRITER_QUIET);
        recent || meta.len() > len_at_open
    }

    /// A read at the end of a file that someone is writing ([`Input::being_written`]): waits
    /// up to [`FOLLOW_WAIT`] for more, so that a frame being written is read whole.
    fn follow(&mut self, buf: &mut [u8], len_at_open: u64) -> io::Result<usize> {
        if buf.is_empty() || !self.being_written(len_at_open) {
            return Ok(0);
        }
        let until = std::time::Instant::now() + FOLLOW_WAIT;
        while std::time::Instant::now() < until {
            if self.interrupt.is_cancelled() {
                return Err(cancelled_error());
            }
            std::thread::sleep(Duration::from_millis(10));
            let n = self.file.read(buf)?;
            if n > 0 {
                return Ok(n);
            }
            if !self.being_written(len_at_open) {
                break;
            }
        }
        Ok(0)
    }
}

impl io::Read for Input {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        if let InputKind::File { len } = self.kind {
            return match self.file.read(buf)? {
                0 => self.follow(buf, len),
                n => Ok(n),
            };
        }
        loop {
            self.wait_readable()?;
            match self.file.read(buf) {
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => continue,
                other => return other,
            }
        }
    }
}

impl Seek for Input {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        match self.kind {
            InputKind::File { .. } => self.file.seek(pos),
            InputKind::Stream { what } => Err(io::Error::new(
                io::ErrorKind::Unsupported,
                format!("{what} cannot be rewound"),
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::{Read, Write};

    fn fifo(name: &str) -> PathBuf {
        let path = std::env::temp_dir().join(format!(
            "camscroll-input-{}-{name}.fifo",
            std::process::id()
        ));
        let _ = std::fs::remove_file(&path);
        let c = std::ffi::CString::new(path.as_os_str().as_encoded_bytes()).unwrap();
        // SAFETY: a valid C string.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        path
    }

    #[test]
    fn a_fifo_without_a_writer_opens_at_once_and_its_read_is_cancellable() {
        let path = fifo("nowriter");
        let cancel = CancellationToken::new();
        let mut input = Input::open(&path, Interrupt::new(&cancel)).unwrap();
        assert_eq!(input.kind(), InputKind::Stream { what: "a FIFO" });
        let c = cancel.clone();
        let t = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(100));
            c.cancel();
        });
        let e = input.read(&mut [0; 16]).unwrap_err();
        assert_eq!(e.to_string(), "cancelled");
        assert_ne!(e.kind(), io::ErrorKind::Interrupted);
        t.join().unwrap();
        assert!(input.seek(SeekFrom::Start(0)).is_err());
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn a_fifo_delivers_what_its_writer_writes_then_ends() {
        let path = fifo("writer");
        let mut input = Input::open(&path, Interrupt::default()).unwrap();
        let p = path.clone();
        let t = std::thread::spawn(move || {
            let mut w = std::fs::OpenOptions::new().write(true).open(p).unwrap();
            w.write_all(b"hello").unwrap();
        });
        let mut got = Vec::new();
        input.read_to_end(&mut got).unwrap();
        assert_eq!(got, b"hello");
        t.join().unwrap();
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn a_directory_is_not_a_file_and_sizes_are_checked() {
        let e = Input::open(&std::env::temp_dir(), Interrupt::default()).unwrap_err();
        assert!(matches!(e, SourceError::NotAFile { .. }), "{e}");
        assert!(e.is_usage());
        let path = std::env::temp_dir().join(format!("camscroll-input-{}.bin", std::process::id()));
        std::fs::write(&path, [0; 1000]).unwrap();
        let input = Input::open(&path, Interrupt::default()).unwrap();
        assert_eq!(input.kind(), InputKind::File { len: 1000 });
        assert!(input.check_frame_fits(10, 990, "x").is_ok());
        let e = input.check_frame_fits(10, 991, "33x30 gray").unwrap_err();
        assert!(e.to_string().contains("33x30 gray"), "{e}");
        assert!(e.to_string().contains("only 1000 bytes"), "{e}");
        assert!(e.is_usage());
        let _ = std::fs::remove_file(&path);
    }
}
