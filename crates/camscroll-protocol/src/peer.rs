//! What a client checks of the socket before it believes a daemon: a connect that gives up
//! ([`connect_within`]), the listening process's uid ([`check_peer`]), and the limits a
//! connection lives by ([`Limits`]). The only user of libc in the crate.

use std::io;
use std::os::fd::{AsRawFd, BorrowedFd, FromRawFd, OwnedFd};
use std::os::unix::ffi::OsStrExt;
use std::os::unix::net::UnixStream;
use std::path::Path;
use std::time::{Duration, Instant};

/// Longest line a client accepts from a daemon by default (bytes, newline excluded): 1 MiB.
/// The daemon's longest line (a `settings` reply) is a few KB.
pub const DEFAULT_MAX_REPLY_LINE: usize = 1 << 20;
/// How long a client waits by default for the socket to accept it.
pub const DEFAULT_CONNECT_TIMEOUT: Duration = Duration::from_secs(5);
/// How long a client waits by default for `hello` and for the reply to a command.
pub const DEFAULT_REPLY_TIMEOUT: Duration = Duration::from_secs(5);

/// What a connection puts up with: how long it waits to connect and for a reply, the longest
/// line it reads, and whose daemon it believes.
///
/// A reply timeout bounds `hello` and each `request`; a stream of events read with
/// `read_line` or `messages` has no idle timeout (a quiet daemon is not a broken one).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Limits {
    /// `None`: wait as long as the socket takes.
    pub connect_timeout: Option<Duration>,
    /// `None`: wait for a reply forever.
    pub reply_timeout: Option<Duration>,
    /// A longer line is [`ClientError::LineTooLong`](crate::ClientError::LineTooLong).
    pub max_line: usize,
    /// Uids trusted as the daemon's besides the client's own (effective) uid and root.
    pub trusted_uids: Vec<u32>,
    /// Check the listener's uid at all (false: believe anyone, as before 0.1's checks).
    pub check_peer: bool,
}

impl Default for Limits {
    fn default() -> Limits {
        Limits {
            connect_timeout: Some(DEFAULT_CONNECT_TIMEOUT),
            reply_timeout: Some(DEFAULT_REPLY_TIMEOUT),
            max_line: DEFAULT_MAX_REPLY_LINE,
            trusted_uids: Vec::new(),
            check_peer: true,
        }
    }
}

/// Who listens on the other end of a connected socket: (pid, uid, gid), from SO_PEERCRED.
pub fn peer_credentials(fd: BorrowedFd<'_>) -> io::Result<(i32, u32, u32)> {
    let mut cred = libc::ucred {
        pid: 0,
        uid: 0,
        gid: 0,
    };
    let mut len = std::mem::size_of::<libc::ucred>() as libc::socklen_t;
    // SAFETY: `cred` and `len` are valid for writes and `len` is the size of `cred`.
    let r = unsafe {
        libc::getsockopt(
            fd.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_PEERCRED,
            (&mut cred as *mut libc::ucred).cast(),
            &mut len,
        )
    };
    if r != 0 {
        return Err(io::Error::last_os_error());
    }
    Ok((cred.pid, cred.uid, cred.gid))
}

/// The effective uid of this process.
pub(crate) fn own_uid() -> u32 {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() }
}

/// What to do about a failed connect, for its message: the same hint from every client.
/// No daemon (no socket, or nobody listening): start one. Permission denied: the group the
/// socket is for, when this process is not in it (the system socket's `camscroll`).
pub(crate) fn connect_hint(path: &Path, err: &io::Error) -> Option<String> {
    use std::os::unix::fs::MetadataExt;
    match err.kind() {
        io::ErrorKind::NotFound | io::ErrorKind::ConnectionRefused => Some(
            "is camscroll run going? Start it with camscroll run (or systemctl --user start \
             camscroll.socket), or pass --socket PATH"
                .into(),
        ),
        io::ErrorKind::PermissionDenied => {
            let gid = std::fs::metadata(path).ok().map(|m| m.gid());
            match gid.filter(|&g| g != 0 && !in_group(g)) {
                Some(gid) => {
                    let name = group_name(gid).unwrap_or_else(|| gid.to_string());
                    Some(format!(
                        "the socket is for group {name}, which you are not in: join it with \
                         sudo usermod -aG {name} $USER, then log in again"
                    ))
                }
                None => Some(
                    "the socket or its directory does not let you in (see ls -l), or pass \
                     --socket PATH"
                        .into(),
                ),
            }
        }
        _ => None,
    }
}

/// Whether this process has `gid` as its effective or a supplementary group.
fn in_group(gid: u32) -> bool {
    // SAFETY: getegid has no preconditions; getgroups writes at most `n` entries into a buffer
    // of `n`, and with 0 only counts them.
    unsafe {
        if libc::getegid() == gid {
            return true;
        }
        let n = libc::getgroups(0, std::ptr::null_mut());
        if n <= 0 {
            return false;
        }
        let mut groups = vec![0 as libc::gid_t; n as usize];
        let n = libc::getgroups(n, groups.as_mut_ptr());
        n > 0 && groups[..n as usize].contains(&gid)
    }
}

/// The name of group `gid` (NSS, as `ls -l` shows it), if it has one.
fn group_name(gid: u32) -> Option<String> {
    let mut buf = vec![0 as libc::c_char; 16 * 1024];
    // SAFETY: all-zero is a valid libc::group (null pointers, zero ids).
    let mut group: libc::group = unsafe { std::mem::zeroed() };
    let mut found: *mut libc::group = std::ptr::null_mut();
    // SAFETY: the buffers are valid for the lengths given; on success `found` points at
    // `group`, whose strings point into `buf`, read before either is dropped.
    let r = unsafe { libc::getgrgid_r(gid, &mut group, buf.as_mut_ptr(), buf.len(), &mut found) };
    if r != 0 || found.is_null() || group.gr_name.is_null() {
        return None;
    }
    // SAFETY: gr_name is a NUL-terminated string inside `buf`.
    let name = unsafe { std::ffi::CStr::from_ptr(group.gr_name) };
    Some(name.to_string_lossy().into_owned())
}

/// Why a listener is not believed: `Some((its uid, this process's uid))` when its uid is
/// neither this process's, root nor one `limits` trusts.
pub(crate) fn untrusted_peer(
    fd: BorrowedFd<'_>,
    limits: &Limits,
) -> io::Result<Option<(u32, u32)>> {
    if !limits.check_peer {
        return Ok(None);
    }
    let (_, uid, _) = peer_credentials(fd)?;
    let own = own_uid();
    let trusted = uid == own || uid == 0 || limits.trusted_uids.contains(&uid);
    Ok((!trusted).then_some((uid, own)))
}

/// Connects to the Unix socket `path`, giving up after `timeout` (`None`: as long as it
/// takes). A listener that never accepts fills its backlog, after which a blocking connect
/// would wait for ever: this one tries again until the deadline.
pub(crate) fn connect_within(path: &Path, timeout: Option<Duration>) -> io::Result<UnixStream> {
    let Some(timeout) = timeout else {
        return UnixStream::connect(path);
    };
    let deadline = Instant::now() + timeout;
    let (addr, len) = unix_socket_address(path)?;
    // SAFETY: plain socket(2); the result is checked before use.
    let fd = unsafe {
        libc::socket(
            libc::AF_UNIX,
            libc::SOCK_STREAM | libc::SOCK_CLOEXEC | libc::SOCK_NONBLOCK,
            0,
        )
    };
    if fd < 0 {
        return Err(io::Error::last_os_error());
    }
    // SAFETY: `fd` is a fresh descriptor that nothing else owns.
    let fd = unsafe { OwnedFd::from_raw_fd(fd) };
    loop {
        // SAFETY: `addr` is an initialised sockaddr_un of `len` bytes.
        let r = unsafe {
            libc::connect(
                fd.as_raw_fd(),
                (&addr as *const libc::sockaddr_un).cast(),
                len,
            )
        };
        if r == 0 {
            break;
        }
        let e = io::Error::last_os_error();
        match e.raw_os_error() {
            Some(libc::EINTR) => continue,
            // The backlog is full (Unix sockets say EAGAIN, not EINPROGRESS): try again.
            Some(libc::EAGAIN) if Instant::now() < deadline => {
                std::thread::sleep(Duration::from_millis(10))
            }
            Some(libc::EAGAIN) => return Err(timed_out(timeout)),
            _ => return Err(e),
        }
    }
    let stream = UnixStream::from(fd);
    stream.set_nonblocking(false)?;
    Ok(stream)
}

fn timed_out(after: Duration) -> io::Error {
    io::Error::new(
        io::ErrorKind::TimedOut,
        format!("the socket accepted no connection within {after:?}"),
    )
}

/// The `sockaddr_un` of a socket path and its length, for connect(2) or bind(2); a path too
/// long for `sun_path`, or with a NUL, is `InvalidInput`. The daemon binds with it too.
pub fn unix_socket_address(path: &Path) -> io::Result<(libc::sockaddr_un, libc::socklen_t)> {
    // SAFETY: sockaddr_un is plain data; all zeroes is a valid value.
    let mut addr: libc::sockaddr_un = unsafe { std::mem::zeroed() };
    addr.sun_family = libc::AF_UNIX as libc::sa_family_t;
    let bytes = path.as_os_str().as_bytes();
    if bytes.len() >= addr.sun_path.len() || bytes.contains(&0) {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!(
                "a socket path must be shorter than {} bytes, without NUL",
                addr.sun_path.len()
            ),
        ));
    }
    for (dst, src) in addr.sun_path.iter_mut().zip(bytes) {
        *dst = *src as libc::c_char;
    }
    let len = std::mem::size_of::<libc::sa_family_t>() + bytes.len() + 1;
    Ok((addr, len as libc::socklen_t))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::fd::AsFd;
    use std::os::unix::net::UnixListener;

    fn socket_path(name: &str) -> std::path::PathBuf {
        let path =
            std::env::temp_dir().join(format!("camscroll-peer-{}-{name}.sock", std::process::id()));
        let _ = std::fs::remove_file(&path);
        path
    }

    #[test]
    fn the_listener_is_this_process() {
        let path = socket_path("self");
        let listener = UnixListener::bind(&path).unwrap();
        let stream = connect_within(&path, Some(Duration::from_secs(10))).unwrap();
        let (pid, uid, _) = peer_credentials(stream.as_fd()).unwrap();
        assert_eq!(pid as u32, std::process::id());
        assert_eq!(uid, own_uid());
        assert_eq!(
            untrusted_peer(stream.as_fd(), &Limits::default()).unwrap(),
            None
        );
        drop(listener);
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn a_listener_that_never_accepts_times_the_connect_out() {
        let path = socket_path("full");
        let listener = UnixListener::bind(&path).unwrap();
        // Fill the backlog: nobody accepts.
        let mut held = Vec::new();
        let err = loop {
            match connect_within(&path, Some(Duration::from_millis(200))) {
                Ok(s) => held.push(s),
                Err(e) => break e,
            }
            assert!(held.len() < 100_000, "the backlog never filled");
        };
        assert_eq!(err.kind(), io::ErrorKind::TimedOut, "{err}");
        assert!(err.to_string().contains("200ms"), "{err}");
        drop(listener);
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn nothing_there_is_an_error_at_once() {
        let path = socket_path("none");
        let e = connect_within(&path, Some(Duration::from_secs(10))).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::NotFound, "{e}");
        let long = std::path::PathBuf::from("/".repeat(200));
        let e = connect_within(&long, Some(Duration::from_secs(1))).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::InvalidInput, "{e}");
    }
}
