//! The one way camscroll reads a whole file (a config file, a photograph, a text to view):
//! bounded in size and in time, whatever the path turns out to be.
//!
//! The file is opened with `O_NONBLOCK` (opening a FIFO cannot wait for a writer) and checked
//! with `fstat` on the open descriptor: anything but a regular file (a FIFO, `/dev/zero`, a
//! directory) is refused, naming what it is. At most one byte more than the limit is ever
//! read, and the read runs on a thread of its own that is given up after [`READ_TIMEOUT`] (a
//! stalled network file system). Recordings, read frame by frame, have their own reader
//! (`source/input.rs`) with the same rules for streams.

use std::io::{self, Read};
use std::path::Path;
use std::time::Duration;

/// How long reading a file may take.
pub const READ_TIMEOUT: Duration = Duration::from_secs(5);

/// Reads the regular file at `path`, at most `limit` bytes, within [`READ_TIMEOUT`]. `what`
/// names the kind of file in the errors ("a config file", "a photograph").
pub fn read(path: &Path, limit: u64, what: &'static str) -> io::Result<Vec<u8>> {
    let (tx, rx) = std::sync::mpsc::sync_channel(1);
    let owned = path.to_path_buf();
    std::thread::Builder::new()
        .name("camscroll-read".into())
        .spawn(move || {
            let _ = tx.send(read_regular(&owned, limit, what));
        })?;
    match rx.recv_timeout(READ_TIMEOUT) {
        Ok(read) => read,
        Err(_) => Err(io::Error::new(
            io::ErrorKind::TimedOut,
            format!(
                "no answer within {} s (a stalled file system?)",
                READ_TIMEOUT.as_secs()
            ),
        )),
    }
}

/// [`read`] as UTF-8 text.
pub fn read_text(path: &Path, limit: u64, what: &'static str) -> io::Result<String> {
    String::from_utf8(read(path, limit, what)?)
        .map_err(|e| io::Error::new(io::ErrorKind::InvalidData, format!("not UTF-8 text ({e})")))
}

/// A size in words: "1 MiB", "64 KiB", "100 bytes".
fn size(bytes: u64) -> String {
    if bytes >= 1 << 20 && bytes.is_multiple_of(1 << 20) {
        format!("{} MiB", bytes >> 20)
    } else if bytes >= 1 << 10 && bytes.is_multiple_of(1 << 10) {
        format!("{} KiB", bytes >> 10)
    } else {
        format!("{bytes} bytes")
    }
}

/// The reading itself: open without blocking, `fstat`, read at most the limit plus one byte.
fn read_regular(path: &Path, limit: u64, what: &str) -> io::Result<Vec<u8>> {
    use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK | libc::O_NOCTTY | libc::O_CLOEXEC)
        .open(path)?;
    let meta = file.metadata()?;
    let t = meta.file_type();
    let kind = if t.is_file() {
        None
    } else if t.is_dir() {
        Some("a directory")
    } else if t.is_fifo() {
        Some("a FIFO (named pipe)")
    } else if t.is_char_device() {
        Some("a character device")
    } else if t.is_block_device() {
        Some("a block device")
    } else if t.is_socket() {
        Some("a socket")
    } else {
        Some("not a regular file")
    };
    let refused = |m: String| io::Error::new(io::ErrorKind::InvalidInput, m);
    if let Some(kind) = kind {
        return Err(refused(format!(
            "it is {kind}; {what} must be a regular file"
        )));
    }
    let too_big = || refused(format!("it is larger than the limit of {}", size(limit)));
    if meta.len() > limit {
        return Err(too_big());
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(limit + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(too_big());
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_regular_file_within_the_limit_is_read() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("f");
        std::fs::write(&p, [7u8; 100]).unwrap();
        assert_eq!(read(&p, 100, "a file").unwrap().len(), 100);
        let e = read(&p, 99, "a file").unwrap_err();
        assert!(e.to_string().contains("limit of 99 bytes"), "{e}");
        let e = read(Path::new("/dev/zero"), 1 << 20, "a photograph").unwrap_err();
        assert_eq!(
            e.to_string(),
            "it is a character device; a photograph must be a regular file"
        );
        let e = read(d.path(), 1 << 20, "a photograph").unwrap_err();
        assert!(e.to_string().contains("a directory"), "{e}");
        assert_eq!(size(1 << 20), "1 MiB");
        assert_eq!(size(64 << 10), "64 KiB");
    }
}
