//! A client's socket as the server holds it: registered with the runtime for reading only, and
//! written with plain non-blocking sends.
//!
//! Why not tokio's `UnixStream`: it registers every socket for write readiness too, so that
//! each time a client reads a line the kernel signals room (an `EPOLLOUT` edge) and the
//! runtime's I/O driver wakes to record it: with many subscribers, as much work as the writes
//! themselves. Here write readiness is asked for only while a client's socket is full
//! ([`write_all`] registers a second descriptor of the socket for it, for that wait alone).

use std::io::{self, IoSlice, Read};
use std::os::fd::AsRawFd;
use std::os::unix::net::UnixStream;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context, Poll, ready};
use tokio::io::unix::AsyncFd;
use tokio::io::{AsyncRead, Interest, ReadBuf};

/// Lines handed to one vectored send at most (well under `IOV_MAX`).
pub(super) const MAX_SLICES: usize = 64;

/// A client's connection: the socket (non-blocking) shared by its reader and its writers.
pub(super) type Socket = Arc<UnixStream>;

/// The read side of a client's socket, registered for read readiness only.
pub(super) struct Reader(AsyncFd<Socket>);

/// Takes over an accepted connection: its runtime registration dropped, read readiness
/// registered alone. The socket, for writing, and the reader.
pub(super) fn split(stream: tokio::net::UnixStream) -> io::Result<(Socket, Reader)> {
    let socket: Socket = Arc::new(stream.into_std()?);
    // SAFETY: the AsyncFd holds a reference to the socket: its descriptor stays open and the
    // same for the AsyncFd's whole life.
    let reader = unsafe { AsyncFd::register_with_interest(socket.clone(), Interest::READABLE) }?;
    Ok((socket, Reader(reader)))
}

impl AsyncRead for Reader {
    fn poll_read(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        loop {
            let mut guard = ready!(self.0.poll_read_ready(cx))?;
            let unfilled = buf.initialize_unfilled();
            match guard.try_io(|s| (&**s.get_ref()).read(unfilled)) {
                Ok(Ok(n)) => {
                    buf.advance(n);
                    return Poll::Ready(Ok(()));
                }
                Ok(Err(e)) => return Poll::Ready(Err(e)),
                Err(_would_block) => continue,
            }
        }
    }
}

/// One non-blocking send of `slices` (a plain send for one): the bytes taken, `WouldBlock`
/// when the socket is full. Never raises SIGPIPE.
pub(super) fn send(socket: &UnixStream, slices: &[IoSlice<'_>]) -> io::Result<usize> {
    let fd = socket.as_raw_fd();
    let flags = libc::MSG_NOSIGNAL | libc::MSG_DONTWAIT;
    loop {
        let n = if let [one] = slices {
            // SAFETY: the pointer and length are one live slice's.
            unsafe { libc::send(fd, one.as_ptr().cast(), one.len(), flags) }
        } else {
            // SAFETY: an IoSlice has the layout of an iovec; the message names only them.
            let mut msg: libc::msghdr = unsafe { std::mem::zeroed() };
            msg.msg_iov = slices.as_ptr() as *mut libc::iovec;
            msg.msg_iovlen = slices.len().min(MAX_SLICES) as _;
            unsafe { libc::sendmsg(fd, &msg, flags) }
        };
        if n >= 0 {
            return Ok(n as usize);
        }
        let e = io::Error::last_os_error();
        if e.kind() != io::ErrorKind::Interrupted {
            return Err(e);
        }
    }
}

/// Sends all of `buf`, waiting for room as needed: write readiness is registered (on a
/// second descriptor of the socket) only while the socket is full, and dropped on return.
pub(super) async fn write_all(socket: &UnixStream, buf: &[u8]) -> io::Result<()> {
    let mut room: Option<AsyncFd<UnixStream>> = None;
    let mut at = 0;
    while at < buf.len() {
        match send(socket, &[IoSlice::new(&buf[at..])]) {
            Ok(0) => return Err(io::ErrorKind::WriteZero.into()),
            Ok(n) => at += n,
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                let fd = match &room {
                    Some(fd) => fd,
                    // Registering polls the socket's state: room made meanwhile is not missed.
                    // SAFETY: the AsyncFd owns the second descriptor (closed when it drops).
                    None => room.insert(unsafe {
                        AsyncFd::register_with_interest(socket.try_clone()?, Interest::WRITABLE)
                    }?),
                };
                // Cleared before the next send: room made after it is a new edge.
                fd.writable().await?.clear_ready();
            }
            Err(e) => return Err(e),
        }
    }
    Ok(())
}
