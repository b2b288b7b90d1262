//! The listening socket: binding a path (stale and live socket checks, a directory others
//! cannot swap files in, mode 0660 from its creation, group), unlinking it on drop, or taking
//! over a listener passed by systemd.
//!
//! Nothing follows the path after bind: the socket gets its mode before it has a name (fchmod
//! on the unbound socket, whose mode bind(2) gives the file, and a umask that lets 0660
//! through for the bind), and its group through a descriptor of the file itself (opened
//! without following links).

use super::ServerError;
use std::io;
use std::os::unix::fs::{FileTypeExt, MetadataExt};
use std::path::{Path, PathBuf};
use tokio::net::UnixListener;

/// A listening socket file that is unlinked when dropped (if it is still ours), or a listener
/// passed by systemd (whose file systemd owns).
pub struct BoundSocket {
    listener: Option<UnixListener>,
    path: PathBuf,
    /// (dev, ino) of the file we created; `None` for a passed listener.
    identity: Option<(u64, u64)>,
}

impl BoundSocket {
    /// Binds `path` with mode 0660 (and `group`, if given). A stale socket file (nobody
    /// accepting) is replaced; a live one is never taken over; anything that is not a socket
    /// is never removed. A directory that others may write to without the sticky bit is
    /// refused (another user could swap the socket file).
    pub fn bind(path: &Path, group: Option<&str>) -> Result<BoundSocket, ServerError> {
        let gid = group.map(resolve_group).transpose()?;
        check_directory(path)?;
        if let Ok(meta) = std::fs::symlink_metadata(path) {
            if !meta.file_type().is_socket() {
                return Err(ServerError::NotASocket {
                    path: path.to_path_buf(),
                });
            }
            match std::os::unix::net::UnixStream::connect(path) {
                Ok(_) => {
                    return Err(ServerError::InUse {
                        path: path.to_path_buf(),
                    });
                }
                Err(e) if e.kind() == io::ErrorKind::ConnectionRefused => {
                    tracing::info!(socket = %path.display(), "removing a stale socket file");
                    std::fs::remove_file(path).map_err(|source| ServerError::Bind {
                        path: path.to_path_buf(),
                        source,
                    })?;
                }
                Err(source) => {
                    return Err(ServerError::Bind {
                        path: path.to_path_buf(),
                        source,
                    });
                }
            }
        }
        let bind_err = |source| ServerError::Bind {
            path: path.to_path_buf(),
            source,
        };
        let listener = bind_0660(path).map_err(bind_err)?;
        let listener = UnixListener::from_std(listener).map_err(bind_err)?;
        let file = open_no_follow(path).map_err(bind_err)?;
        let meta = file.metadata().map_err(bind_err)?;
        if !meta.file_type().is_socket() {
            // Not what bind made: someone swapped it; it is not ours to remove.
            return Err(ServerError::NotASocket {
                path: path.to_path_buf(),
            });
        }
        let bound = BoundSocket {
            listener: Some(listener),
            path: path.to_path_buf(),
            identity: Some((meta.dev(), meta.ino())),
        };
        // From here on, an error drops `bound`, which removes the file again.
        if let Some(gid) = gid {
            chown_fd(&file, gid).map_err(bind_err)?;
        }
        Ok(bound)
    }

    /// Takes over a listening socket passed by systemd as file descriptor `fd` (socket
    /// activation). The file is systemd's: it is not removed on exit.
    pub fn from_fd(fd: i32) -> Result<BoundSocket, ServerError> {
        use std::os::fd::FromRawFd;
        let err = |source| ServerError::Activation { source };
        // SAFETY: systemd passes `fd` to this process for it to own (sd_listen_fds(3)); it is
        // taken exactly once, by the caller that read LISTEN_FDS.
        let std_listener = unsafe { std::os::unix::net::UnixListener::from_raw_fd(fd) };
        std_listener.set_nonblocking(true).map_err(err)?;
        let path = std_listener
            .local_addr()
            .ok()
            .and_then(|a| a.as_pathname().map(Path::to_path_buf))
            .unwrap_or_else(|| PathBuf::from(format!("(fd {fd})")));
        let listener = UnixListener::from_std(std_listener).map_err(err)?;
        Ok(BoundSocket {
            listener: Some(listener),
            path,
            identity: None,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Whether systemd passed this listener.
    pub fn is_activated(&self) -> bool {
        self.identity.is_none()
    }

    /// Takes the listener out (to serve it); the file stays owned by this value.
    pub fn take_listener(&mut self) -> Option<UnixListener> {
        self.listener.take()
    }
}

impl Drop for BoundSocket {
    fn drop(&mut self) {
        self.listener = None;
        let Some(identity) = self.identity else {
            return;
        };
        match std::fs::symlink_metadata(&self.path) {
            Ok(meta) if (meta.dev(), meta.ino()) == identity => {
                if let Err(e) = std::fs::remove_file(&self.path) {
                    tracing::warn!(socket = %self.path.display(), error = %e, "cannot remove the socket file");
                }
            }
            _ => {}
        }
    }
}

/// The socket file's mode, from its creation on.
const SOCKET_MODE: libc::mode_t = 0o660;

/// Refuses to bind in a directory where another user could replace the socket file between
/// bind and its use: writable by all, or by a group that is not the daemon's own, without the
/// sticky bit (which keeps others from removing or renaming files they do not own).
fn check_directory(path: &Path) -> Result<(), ServerError> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let meta = std::fs::metadata(dir).map_err(|source| ServerError::Bind {
        path: path.to_path_buf(),
        source,
    })?;
    // SAFETY: getegid has no preconditions and cannot fail.
    let own_gid = unsafe { libc::getegid() };
    let mode = meta.mode();
    let sticky = mode & 0o1000 != 0;
    let by_all = mode & 0o002 != 0;
    let by_group = mode & 0o020 != 0 && meta.gid() != own_gid;
    if (by_all || by_group) && !sticky {
        let who = if by_all {
            "everyone".to_string()
        } else {
            format!("group {}", meta.gid())
        };
        return Err(ServerError::UnsafeDirectory {
            dir: dir.to_path_buf(),
            reason: format!(
                "it is writable by {who} (mode {:04o}) without the sticky bit, so another user could replace the socket file",
                mode & 0o7777
            ),
        });
    }
    Ok(())
}

/// A listening socket bound at `path` whose file has mode 0660 from the start.
fn bind_0660(path: &Path) -> io::Result<std::os::unix::net::UnixListener> {
    use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
    let (addr, len) = camscroll_protocol::unix_socket_address(path)?;
    let flags = libc::SOCK_STREAM | libc::SOCK_CLOEXEC | libc::SOCK_NONBLOCK;
    // SAFETY: socket has no memory preconditions; a valid result is a new descriptor we own.
    let raw = unsafe { libc::socket(libc::AF_UNIX, flags, 0) };
    if raw < 0 {
        return Err(io::Error::last_os_error());
    }
    // SAFETY: `raw` is a fresh descriptor owned by nothing else.
    let fd = unsafe { OwnedFd::from_raw_fd(raw) };
    // SAFETY: fchmod on our descriptor; bind(2) gives the file this mode, less the umask.
    if unsafe { libc::fchmod(fd.as_raw_fd(), SOCKET_MODE) } != 0 {
        return Err(io::Error::last_os_error());
    }
    // The umask must not take bits of 0660 for the bind. It is the process's: tightened to
    // 0077 first, then loosened by the group's and owner's bits alone, for the bind only.
    // SAFETY: umask cannot fail; bind gets a valid address of `len` bytes.
    let rc = unsafe {
        let old = libc::umask(0o077);
        libc::umask(old & !SOCKET_MODE);
        let rc = libc::bind(fd.as_raw_fd(), (&raw const addr).cast(), len);
        libc::umask(old);
        rc
    };
    if rc != 0 {
        return Err(io::Error::last_os_error());
    }
    // SAFETY: listen on our bound descriptor.
    if unsafe { libc::listen(fd.as_raw_fd(), 1024) } != 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(std::os::unix::net::UnixListener::from(fd))
}

/// The file at `path` itself (a link is not followed), as a descriptor for its metadata and
/// owner.
fn open_no_follow(path: &Path) -> io::Result<std::fs::File> {
    use std::os::unix::fs::OpenOptionsExt;
    std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_PATH | libc::O_NOFOLLOW)
        .open(path)
}

/// Gives the file behind `file` (an O_PATH descriptor) the group `gid`.
fn chown_fd(file: &std::fs::File, gid: u32) -> io::Result<()> {
    use std::os::fd::AsRawFd;
    // SAFETY: fchownat on our descriptor with an empty, NUL-terminated path.
    let rc = unsafe {
        libc::fchownat(
            file.as_raw_fd(),
            c"".as_ptr(),
            u32::MAX,
            gid,
            libc::AT_EMPTY_PATH,
        )
    };
    if rc != 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(())
}

/// A group name or number to a gid.
fn resolve_group(group: &str) -> Result<u32, ServerError> {
    if let Ok(gid) = group.parse::<u32>() {
        return Ok(gid);
    }
    let name = std::ffi::CString::new(group).map_err(|_| ServerError::Group {
        reason: format!("'{group}' contains a NUL byte"),
    })?;
    let mut buf = vec![0u8; 16384];
    // SAFETY: an all-zero `group` is a valid value to be filled in by getgrnam_r.
    let mut grp: libc::group = unsafe { std::mem::zeroed() };
    let mut result: *mut libc::group = std::ptr::null_mut();
    // SAFETY: every pointer is valid for the call; buf outlives its use by grp.
    let rc = unsafe {
        libc::getgrnam_r(
            name.as_ptr(),
            &mut grp,
            buf.as_mut_ptr().cast(),
            buf.len(),
            &mut result,
        )
    };
    if rc != 0 || result.is_null() {
        return Err(ServerError::Group {
            reason: format!("no group named '{group}' on this system"),
        });
    }
    Ok(grp.gr_gid)
}
