//! The one way camscroll writes a file (a recording, the trial's results, calibrate's rewritten
//! config, a synthetic clip): safe against a hostile local user and a full disk.
//!
//! - The directory is opened once and every step works relative to that descriptor, so that
//!   what is checked is what is written into. A directory another uid could write into (owned
//!   by another uid other than root, group-writable by a group that is not its owner's own,
//!   world-writable without the sticky bit) is refused, naming the path: that user could
//!   swap the file for a link, or the file for theirs, after it is written.
//! - The bytes go to a new temporary file beside the target, created with
//!   `O_CREAT | O_EXCL | O_NOFOLLOW` under a random name (a planted link or file there is never
//!   opened), then `fsync`ed and renamed over the target in one step, and the directory is
//!   `fsync`ed. A failure at any point (`ENOSPC`, `EDQUOT`, `EFBIG`, a signal's cancellation)
//!   removes the temporary file: the target is either the old file, whole, or the new one,
//!   whole; never a part.
//! - What is at the target decides with [`Existing`]: a new file only (`O_EXCL` semantics, the
//!   rename with `RENAME_NOREPLACE`), a replacement (a link there is replaced itself, never
//!   followed), or a rewrite, which keeps the old file's owner, group and mode and refuses a
//!   link.

use std::ffi::{CStr, CString, OsStr, OsString};
use std::fs::File;
use std::io::{self, Write};
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::os::unix::ffi::{OsStrExt, OsStringExt};
use std::path::{Path, PathBuf};

/// What to do about a file that is already at the target path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Existing {
    /// Only a new file: anything there (a file, a link, even a dangling one) is
    /// [`WriteError::Exists`] or [`WriteError::Symlink`].
    Refuse,
    /// A file or a link there is replaced (the link itself, not its target); the new file has
    /// the new mode.
    Replace,
    /// A file there is rewritten: the new one keeps its owner, group and mode. A link there is
    /// [`WriteError::Symlink`] (name the file itself).
    Rewrite,
}

/// How a file is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Options {
    pub existing: Existing,
    /// The new file's permission bits (a rewritten file keeps its own).
    pub mode: u32,
    /// Whether the process's umask applies to `mode` (as for `open(2)`); without, the mode is
    /// exactly `mode` (a mode the user asked for).
    pub umask: bool,
}

impl Options {
    /// A new file of `mode` less the umask, refusing anything at the path.
    pub fn new_file(mode: u32) -> Options {
        Options {
            existing: Existing::Refuse,
            mode,
            umask: true,
        }
    }

    /// A file of `mode` less the umask, replacing a file or link at the path.
    pub fn replace(mode: u32) -> Options {
        Options {
            existing: Existing::Replace,
            ..Options::new_file(mode)
        }
    }

    /// A file rewritten in place (owner and mode kept), or new with `mode` less the umask.
    pub fn rewrite(mode: u32) -> Options {
        Options {
            existing: Existing::Rewrite,
            ..Options::new_file(mode)
        }
    }
}

/// Why a file was not written. The target path is never left half-written.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    #[error("cannot write {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    #[error(
        "refusing to write {path}: its directory {dir} {why}, so another user could replace the file or redirect it after it is written; write it into a directory that only you (or root) can write"
    )]
    UnsafeDirectory {
        path: PathBuf,
        dir: PathBuf,
        why: String,
    },
    #[error("{path} already exists (camscroll does not overwrite it)")]
    Exists { path: PathBuf },
    #[error(
        "{path} is a symbolic link; camscroll does not write through links (name the target itself)"
    )]
    Symlink { path: PathBuf },
    #[error("{path} is {what}; only a file can be written there")]
    NotAFile { path: PathBuf, what: &'static str },
    #[error("cannot write {path}: it names no file (a directory or an empty path)")]
    NoFileName { path: PathBuf },
    #[error(
        "{path} appeared while it was being written (camscroll does not overwrite it); what was written is kept in {kept}"
    )]
    AppearedMeanwhile { path: PathBuf, kept: PathBuf },
}

impl WriteError {
    /// 2 when the path given is the problem (a link, a file there, an unsafe directory), 1 for
    /// a failure of the system (a full disk, an I/O error).
    pub fn exit_code(&self) -> u8 {
        match self {
            WriteError::Io { .. } => 1,
            _ => 2,
        }
    }
}

/// Writes `bytes` to `path` as [`Options`] say: all of them, or nothing.
pub fn write(path: &Path, bytes: &[u8], options: Options) -> Result<(), WriteError> {
    let mut f = SafeFile::create(path, options)?;
    f.write_all(bytes).map_err(|source| f.io_error(source))?;
    f.commit()
}

/// A file being written: a temporary file beside the target until [`SafeFile::commit`] puts
/// it in the target's place. Dropped without a commit, it is removed.
#[derive(Debug)]
pub struct SafeFile {
    dir: OwnedFd,
    path: PathBuf,
    name: CString,
    tmp: CString,
    file: Option<File>,
    options: Options,
    /// A rewritten file's owner, group and permission bits.
    keep: Option<(u32, u32, u32)>,
}

impl SafeFile {
    /// Checks the directory and what is at `path`, and creates the temporary file.
    pub fn create(path: &Path, options: Options) -> Result<SafeFile, WriteError> {
        let io_error = |source| WriteError::Io {
            path: path.to_path_buf(),
            source,
        };
        let name = match path.file_name() {
            Some(n) if !path.as_os_str().as_bytes().ends_with(b"/") => n,
            _ => {
                return Err(WriteError::NoFileName {
                    path: path.to_path_buf(),
                });
            }
        };
        let dir_path = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let dir = open_dir(&dir_path).map_err(io_error)?;
        let st = fstat(&dir).map_err(io_error)?;
        if let Some(why) = untrusted_dir(&st) {
            return Err(WriteError::UnsafeDirectory {
                path: path.to_path_buf(),
                dir: dir_path,
                why,
            });
        }
        let name = c_name(name);
        let keep = check_existing(&dir, &name, path, options.existing)?;
        let (tmp, file) = create_temporary(&dir, name.as_bytes(), options).map_err(io_error)?;
        Ok(SafeFile {
            dir,
            path: path.to_path_buf(),
            name,
            tmp,
            file: Some(file),
            options,
            keep,
        })
    }

    /// An I/O error while writing, naming the target.
    pub fn io_error(&self, source: io::Error) -> WriteError {
        WriteError::Io {
            path: self.path.clone(),
            source,
        }
    }

    /// Puts the written file in the target's place: the owner and mode set, `fsync`, the
    /// rename, the directory's `fsync`. On an error the temporary file is removed.
    pub fn commit(mut self) -> Result<(), WriteError> {
        let file = self.file.take().expect("a SafeFile is committed once");
        let path = self.path.clone();
        let io_error = |source| WriteError::Io {
            path: path.clone(),
            source,
        };
        let done = self.finish_file(&file).and_then(|()| file.sync_all());
        drop(file);
        if let Err(e) = done {
            self.remove_temporary();
            return Err(io_error(e));
        }
        if let Err(e) = self.rename() {
            if e.kind() == io::ErrorKind::AlreadyExists {
                let kept = self.tmp_path();
                // The temporary file is kept: it holds what was written.
                self.tmp = CString::default();
                return Err(WriteError::AppearedMeanwhile { path, kept });
            }
            self.remove_temporary();
            return Err(io_error(e));
        }
        self.tmp = CString::default();
        // The rename is on disk once the directory is.
        fsync_fd(self.dir.as_raw_fd()).map_err(io_error)
    }

    /// The rewritten file's owner and mode, or the asked mode.
    fn finish_file(&self, file: &File) -> io::Result<()> {
        let fd = file.as_raw_fd();
        if let Some((uid, gid, mode)) = self.keep {
            let st = fstat(file)?;
            if (st.st_uid, st.st_gid) != (uid, gid) {
                // SAFETY: fchown on our open descriptor.
                if unsafe { libc::fchown(fd, uid, gid) } != 0 {
                    let e = io::Error::last_os_error();
                    return Err(io::Error::new(
                        e.kind(),
                        format!("cannot keep the file's owner (uid {uid}, gid {gid}): {e}"),
                    ));
                }
            }
            // After fchown, which clears the set-id bits.
            return fchmod(fd, mode);
        }
        if self.options.umask {
            Ok(())
        } else {
            fchmod(fd, self.options.mode)
        }
    }

    /// Renames the temporary file over the target (never over anything for
    /// [`Existing::Refuse`]).
    fn rename(&self) -> io::Result<()> {
        let d = self.dir.as_raw_fd();
        let (from, to) = (self.tmp.as_ptr(), self.name.as_ptr());
        if self.options.existing != Existing::Refuse {
            // SAFETY: renameat within our directory descriptor, NUL-terminated names.
            return check(unsafe { libc::renameat(d, from, d, to) });
        }
        // SAFETY: as above, with RENAME_NOREPLACE.
        match check(unsafe { libc::renameat2(d, from, d, to, libc::RENAME_NOREPLACE) }) {
            // A file system without RENAME_NOREPLACE: a hard link fails on an existing name too.
            Err(e) if e.raw_os_error() == Some(libc::EINVAL) => {
                // SAFETY: linkat and unlinkat within our directory descriptor.
                check(unsafe { libc::linkat(d, from, d, to, 0) })?;
                check(unsafe { libc::unlinkat(d, from, 0) })
            }
            r => r,
        }
    }

    fn tmp_path(&self) -> PathBuf {
        let name = OsStr::from_bytes(self.tmp.as_bytes());
        self.path.with_file_name(name)
    }

    fn remove_temporary(&mut self) {
        if !self.tmp.as_bytes().is_empty() {
            // SAFETY: unlinkat within our directory descriptor.
            unsafe { libc::unlinkat(self.dir.as_raw_fd(), self.tmp.as_ptr(), 0) };
            self.tmp = CString::default();
        }
    }
}

impl Write for SafeFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.file.as_mut().map_or(Ok(0), |f| f.write(buf))
    }

    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl Drop for SafeFile {
    fn drop(&mut self) {
        self.file = None;
        self.remove_temporary();
    }
}

fn check(rc: libc::c_int) -> io::Result<()> {
    if rc == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

fn c_name(name: &OsStr) -> CString {
    // A file name from a Path holds no NUL byte.
    CString::new(name.as_bytes()).unwrap_or_default()
}

fn open_dir(path: &Path) -> io::Result<OwnedFd> {
    let c = CString::new(path.as_os_str().as_bytes())
        .map_err(|_| io::Error::new(io::ErrorKind::InvalidInput, "a NUL byte in the path"))?;
    // SAFETY: open with a NUL-terminated path; the descriptor is owned below.
    let fd = unsafe {
        libc::open(
            c.as_ptr(),
            libc::O_RDONLY | libc::O_DIRECTORY | libc::O_CLOEXEC,
        )
    };
    if fd < 0 {
        return Err(io::Error::last_os_error());
    }
    // SAFETY: a descriptor we just opened and nobody else owns.
    Ok(unsafe { OwnedFd::from_raw_fd(fd) })
}

fn fstat(fd: &impl AsRawFd) -> io::Result<libc::stat> {
    // SAFETY: an all-zero stat is a valid value for fstat to fill in.
    let mut st: libc::stat = unsafe { std::mem::zeroed() };
    // SAFETY: fstat on our descriptor into our buffer.
    check(unsafe { libc::fstat(fd.as_raw_fd(), &mut st) })?;
    Ok(st)
}

fn fchmod(fd: libc::c_int, mode: u32) -> io::Result<()> {
    // SAFETY: fchmod on our descriptor.
    check(unsafe { libc::fchmod(fd, mode & 0o7777) })
}

fn fsync_fd(fd: libc::c_int) -> io::Result<()> {
    // SAFETY: fsync on our descriptor.
    check(unsafe { libc::fsync(fd) })
}

/// What is at `name` in `dir`, against `existing`: the owner, group and mode to keep for a
/// rewrite.
fn check_existing(
    dir: &OwnedFd,
    name: &CStr,
    path: &Path,
    existing: Existing,
) -> Result<Option<(u32, u32, u32)>, WriteError> {
    // SAFETY: an all-zero stat is a valid value for fstatat to fill in.
    let mut st: libc::stat = unsafe { std::mem::zeroed() };
    // SAFETY: fstatat within our directory descriptor, not following a link.
    let rc = unsafe {
        libc::fstatat(
            dir.as_raw_fd(),
            name.as_ptr(),
            &mut st,
            libc::AT_SYMLINK_NOFOLLOW,
        )
    };
    if rc != 0 {
        let e = io::Error::last_os_error();
        if e.kind() == io::ErrorKind::NotFound {
            return Ok(None);
        }
        return Err(WriteError::Io {
            path: path.to_path_buf(),
            source: e,
        });
    }
    let path = path.to_path_buf();
    match (st.st_mode & libc::S_IFMT, existing) {
        (libc::S_IFLNK, Existing::Replace) => Ok(None),
        (libc::S_IFLNK, _) => Err(WriteError::Symlink { path }),
        (libc::S_IFREG, Existing::Refuse) => Err(WriteError::Exists { path }),
        (libc::S_IFREG, Existing::Replace) => Ok(None),
        (libc::S_IFREG, Existing::Rewrite) => Ok(Some((st.st_uid, st.st_gid, st.st_mode & 0o7777))),
        (libc::S_IFDIR, _) => Err(WriteError::NotAFile {
            path,
            what: "a directory",
        }),
        _ => Err(WriteError::NotAFile {
            path,
            what: "not a regular file (a device, a FIFO or a socket)",
        }),
    }
}

/// Creates a new temporary file in `dir` beside `name` (`.NAME.XXXXXXXXXXXXXXXX.tmp`, the
/// name shortened to fit), never following or reusing anything there.
fn create_temporary(dir: &OwnedFd, name: &[u8], options: Options) -> io::Result<(CString, File)> {
    let stem = &name[..name.len().min(200)];
    // Owner-only until the rename's mode is set, for a rewrite (whose mode is set after).
    let mode = if options.umask && options.existing != Existing::Rewrite {
        options.mode
    } else {
        options.mode & 0o700
    };
    for _ in 0..16 {
        let mut tmp = Vec::with_capacity(stem.len() + 24);
        tmp.push(b'.');
        tmp.extend_from_slice(stem);
        tmp.extend_from_slice(format!(".{:016x}.tmp", random_u64()).as_bytes());
        let tmp = CString::new(tmp).unwrap_or_default();
        // SAFETY: openat within our directory descriptor with a NUL-terminated name.
        let fd = unsafe {
            libc::openat(
                dir.as_raw_fd(),
                tmp.as_ptr(),
                libc::O_WRONLY | libc::O_CREAT | libc::O_EXCL | libc::O_NOFOLLOW | libc::O_CLOEXEC,
                mode as libc::c_uint,
            )
        };
        if fd >= 0 {
            // SAFETY: a descriptor we just opened and nobody else owns.
            return Ok((tmp, unsafe { File::from_raw_fd(fd) }));
        }
        let e = io::Error::last_os_error();
        if e.kind() != io::ErrorKind::AlreadyExists {
            return Err(e);
        }
    }
    Err(io::Error::new(
        io::ErrorKind::AlreadyExists,
        "no free temporary name beside it (16 tries)",
    ))
}

/// 64 random bits from the kernel (the clock and the pid when it has none to give).
fn random_u64() -> u64 {
    let mut b = [0u8; 8];
    // SAFETY: getrandom into our 8-byte buffer.
    let n = unsafe { libc::getrandom(b.as_mut_ptr().cast(), b.len(), libc::GRND_NONBLOCK) };
    if n == 8 {
        return u64::from_ne_bytes(b);
    }
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    t ^ (u64::from(std::process::id()) << 32)
}

/// Why a directory (its `fstat`) lets a uid other than ours (or root's) change its entries, or
/// `None` when it does not.
pub fn untrusted_dir(st: &libc::stat) -> Option<String> {
    untrusted(st.st_uid, st.st_gid, st.st_mode)
}

/// Why a file or directory (owner, group, `st_mode` with its type bits) may be changed by a
/// uid other than ours or root's: "is owned by uid N", "is writable by every user", "is
/// writable by group G"; `None` when only we or root can. A directory's sticky bit (as /tmp's)
/// keeps others from renaming or removing what is ours in it.
pub fn untrusted(uid: u32, gid: u32, mode: u32) -> Option<String> {
    // SAFETY: geteuid has no preconditions and cannot fail.
    let me = unsafe { libc::geteuid() };
    let is_dir = mode & libc::S_IFMT == libc::S_IFDIR;
    let sticky = is_dir && mode & libc::S_ISVTX != 0;
    if uid != me && uid != 0 {
        return Some(format!("is owned by uid {uid}"));
    }
    if mode & 0o002 != 0 && !sticky {
        return Some("is writable by every user".into());
    }
    if mode & 0o020 != 0 && !sticky && !private_group(gid, uid) {
        return Some(format!("is writable by group {gid}"));
    }
    None
}

/// Whether `gid` is `uid`'s own group (a user private group: the user's primary group, of the
/// user's name, with no other member listed).
fn private_group(gid: u32, uid: u32) -> bool {
    let Some((user, primary)) = user_of(uid) else {
        return false;
    };
    if primary != gid {
        return false;
    }
    group_of(gid).is_some_and(|(name, members)| name == user && members.iter().all(|m| *m == user))
}

/// The user name and primary group of `uid`.
fn user_of(uid: u32) -> Option<(OsString, u32)> {
    let mut buf = vec![0 as libc::c_char; 16 << 10];
    // SAFETY: an all-zero passwd is a valid value to be filled in by getpwuid_r.
    let mut pw: libc::passwd = unsafe { std::mem::zeroed() };
    let mut out = std::ptr::null_mut();
    // SAFETY: getpwuid_r with our buffers; `out` is null or points at `pw`.
    let rc = unsafe { libc::getpwuid_r(uid, &mut pw, buf.as_mut_ptr(), buf.len(), &mut out) };
    if rc != 0 || out.is_null() || pw.pw_name.is_null() {
        return None;
    }
    // SAFETY: getpwuid_r succeeded: pw_name is a NUL-terminated string in `buf`.
    let name = unsafe { CStr::from_ptr(pw.pw_name) }.to_bytes().to_vec();
    Some((OsString::from_vec(name), pw.pw_gid))
}

/// The name and listed members of group `gid`.
fn group_of(gid: u32) -> Option<(OsString, Vec<OsString>)> {
    let mut buf = vec![0 as libc::c_char; 64 << 10];
    // SAFETY: an all-zero group is a valid value to be filled in by getgrgid_r.
    let mut gr: libc::group = unsafe { std::mem::zeroed() };
    let mut out = std::ptr::null_mut();
    // SAFETY: getgrgid_r with our buffers; `out` is null or points at `gr`.
    let rc = unsafe { libc::getgrgid_r(gid, &mut gr, buf.as_mut_ptr(), buf.len(), &mut out) };
    if rc != 0 || out.is_null() || gr.gr_name.is_null() {
        return None;
    }
    let text = |p: *const libc::c_char| {
        // SAFETY: getgrgid_r succeeded: its strings are NUL-terminated, in `buf`.
        OsString::from_vec(unsafe { CStr::from_ptr(p) }.to_bytes().to_vec())
    };
    let mut members = Vec::new();
    let mut m = gr.gr_mem;
    // SAFETY: gr_mem is a NULL-terminated array of strings in `buf`.
    while !m.is_null() && !unsafe { *m }.is_null() {
        members.push(text(unsafe { *m }));
        m = unsafe { m.add(1) };
    }
    Some((text(gr.gr_name), members))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::{MetadataExt, PermissionsExt};

    fn dir() -> tempfile::TempDir {
        tempfile::tempdir().unwrap()
    }

    fn entries(d: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_new_file_is_written_whole_with_its_mode_and_nothing_beside_it() {
        let d = dir();
        let p = d.path().join("out.y4m");
        write(&p, b"hello", Options::new_file(0o600)).unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"hello");
        assert_eq!(std::fs::metadata(&p).unwrap().mode() & 0o777, 0o600);
        assert_eq!(entries(d.path()), ["out.y4m"]);
        let e = write(&p, b"again", Options::new_file(0o600)).unwrap_err();
        assert!(matches!(e, WriteError::Exists { .. }), "{e}");
        assert_eq!(std::fs::read(&p).unwrap(), b"hello");
        // An asked mode is exact, the umask aside.
        let q = d.path().join("shared.y4m");
        let asked = Options {
            umask: false,
            ..Options::new_file(0o664)
        };
        write(&q, b"x", asked).unwrap();
        assert_eq!(std::fs::metadata(&q).unwrap().mode() & 0o777, 0o664);
    }

    #[test]
    fn links_are_never_followed() {
        let d = dir();
        let target = d.path().join("precious");
        std::fs::write(&target, "keep").unwrap();
        let link = d.path().join("out.json");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        for o in [Options::new_file(0o644), Options::rewrite(0o644)] {
            let e = write(&link, b"evil", o).unwrap_err();
            assert!(matches!(e, WriteError::Symlink { .. }), "{e}");
        }
        let dangling = d.path().join("dangling");
        std::os::unix::fs::symlink(d.path().join("nothing"), &dangling).unwrap();
        assert!(matches!(
            write(&dangling, b"x", Options::new_file(0o644)),
            Err(WriteError::Symlink { .. })
        ));
        assert!(!d.path().join("nothing").exists());
        // Replace: the link itself is replaced.
        write(&link, b"new", Options::replace(0o644)).unwrap();
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "keep");
        assert!(!std::fs::symlink_metadata(&link).unwrap().is_symlink());
        assert_eq!(std::fs::read(&link).unwrap(), b"new");
    }

    #[test]
    fn a_rewrite_keeps_owner_group_and_mode() {
        let d = dir();
        let p = d.path().join("camscroll.toml");
        std::fs::write(&p, "old").unwrap();
        std::fs::set_permissions(&p, PermissionsExt::from_mode(0o640)).unwrap();
        // SAFETY: geteuid has no preconditions.
        let root = unsafe { libc::geteuid() } == 0;
        if root {
            std::os::unix::fs::chown(&p, Some(4242), Some(4343)).unwrap();
        }
        write(&p, b"new", Options::rewrite(0o644)).unwrap();
        let m = std::fs::metadata(&p).unwrap();
        assert_eq!(m.mode() & 0o7777, 0o640);
        if root {
            assert_eq!((m.uid(), m.gid()), (4242, 4343));
        }
        assert_eq!(std::fs::read(&p).unwrap(), b"new");
        assert_eq!(entries(d.path()), ["camscroll.toml"]);
    }

    #[test]
    fn a_file_not_committed_leaves_nothing() {
        // (A full disk: tests/it/hostile_files.rs, on a tmpfs of a few pages.)
        let d = dir();
        let p = d.path().join("out");
        let mut f = SafeFile::create(&p, Options::new_file(0o600)).unwrap();
        f.write_all(b"part").unwrap();
        assert_eq!(entries(d.path()).len(), 1);
        let e = f.io_error(io::Error::from_raw_os_error(libc::ENOSPC));
        assert!(e.to_string().contains(p.to_str().unwrap()), "{e}");
        assert_eq!(e.exit_code(), 1);
        drop(f);
        assert!(entries(d.path()).is_empty(), "{:?}", entries(d.path()));
    }

    #[test]
    fn directories_others_can_write_are_refused() {
        let d = dir();
        let shared = d.path().join("shared");
        std::fs::create_dir(&shared).unwrap();
        std::fs::set_permissions(&shared, PermissionsExt::from_mode(0o777)).unwrap();
        let p = shared.join("out.json");
        let e = write(&p, b"x", Options::new_file(0o644)).unwrap_err();
        assert!(matches!(e, WriteError::UnsafeDirectory { .. }), "{e}");
        assert!(e.to_string().contains("every user"), "{e}");
        assert!(e.to_string().contains(p.to_str().unwrap()), "{e}");
        // Sticky (as /tmp): others can add names but not touch ours.
        std::fs::set_permissions(&shared, PermissionsExt::from_mode(0o1777)).unwrap();
        write(&p, b"x", Options::new_file(0o644)).unwrap();
        assert!(write(Path::new("/"), b"x", Options::new_file(0o644)).is_err());
    }
}
