//! The listening socket: binding a path (stale and live socket checks, mode 0660, group),
//! unlinking it on drop, or taking over a listener passed by systemd.

use super::ServerError;
use std::io;
use std::os::unix::fs::{FileTypeExt, MetadataExt, PermissionsExt};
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
    /// is never removed.
    pub fn bind(path: &Path, group: Option<&str>) -> Result<BoundSocket, ServerError> {
        let gid = group.map(resolve_group).transpose()?;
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
        let listener = UnixListener::bind(path).map_err(bind_err)?;
        let meta = std::fs::symlink_metadata(path).map_err(bind_err)?;
        let bound = BoundSocket {
            listener: Some(listener),
            path: path.to_path_buf(),
            identity: Some((meta.dev(), meta.ino())),
        };
        // From here on, an error drops `bound`, which removes the file again.
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o660)).map_err(bind_err)?;
        if let Some(gid) = gid {
            std::os::unix::fs::lchown(path, None, Some(gid)).map_err(bind_err)?;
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
