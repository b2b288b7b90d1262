//! Batched sends: one line to each of many clients' sockets with io_uring, one
//! `IORING_OP_SEND` per client, a batch of them submitted and completed with one
//! `io_uring_enter` instead of a system call per client (what that saves: docs/bench/fanout.md).
//!
//! Each thread that publishes has a ring of its own ([`with_batch`]), set up on its first use.
//! A send carries `MSG_DONTWAIT` (a full socket completes with `EAGAIN` at once: io_uring never
//! waits for room) and `MSG_NOSIGNAL`, so that every send of a batch has completed when
//! [`Batch::flush`] returns; the batch holds each send's socket and line until then, so that no
//! entry can name a closed descriptor (or one reused) or freed bytes. Batches larger than the
//! ring ([`RING_ENTRIES`]) go in several.
//!
//! When io_uring is not there or fails (`ENOSYS` on an old kernel, `EPERM` from a seccomp
//! filter or `kernel.io_uring_disabled`, a ring the kernel refuses, a kernel without
//! `IORING_OP_SEND`, anything unexpected at run time), it is turned off for the process with one
//! warning naming the reason, and the lines of a failed batch are reported [`Sent::Unsent`]:
//! the caller sends them the plain way. Nothing panics, no line is lost.
//!
//! The only module that uses the `io-uring` crate.

use crate::server::socket::Socket;
use io_uring::{IoUring, opcode, types};
use std::cell::RefCell;
use std::io;
use std::os::fd::AsRawFd;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Sends in one `io_uring_enter` at most: the ring's size (a thread's ring takes about 48 KiB).
/// Each half of a fan-out to up to 1024 clients goes in one: every return to user space in the
/// middle of a fan-out is a chance for a client it has woken to take the processor first.
pub(super) const RING_ENTRIES: u32 = 512;

/// How long a batch may take to complete before io_uring is taken for broken (its sends
/// complete within the submission; this only bounds a kernel that would behave otherwise).
const COMPLETION_LIMIT: Duration = Duration::from_secs(1);

/// Non-blocking (a full socket fails with `EAGAIN` instead of io_uring waiting for room), and
/// never SIGPIPE.
const SEND_FLAGS: i32 = libc::MSG_NOSIGNAL | libc::MSG_DONTWAIT;

/// Set once io_uring failed in this process: nobody uses it again.
static BROKEN: AtomicBool = AtomicBool::new(false);

/// What became of one send of a batch.
#[derive(Debug)]
pub(super) enum Sent {
    /// The socket took this many bytes of the line (maybe fewer than all).
    Bytes(usize),
    /// The send failed: `WouldBlock` when the socket is full, else the connection's error.
    Failed(io::Error),
    /// Not sent: io_uring failed (it is off from now on): send the line the plain way.
    Unsent,
}

/// One send waiting in a batch: its socket, held until it completes, and its line (one of
/// the batch's `lines`).
struct Pending {
    socket: Socket,
    line: usize,
    token: u64,
}

/// A thread's ring and the sends gathered for its next submission.
pub(super) struct Batch {
    ring: IoUring,
    pending: Vec<Pending>,
    /// The lines the pending sends name, held until they complete: one reference for all the
    /// clients of a message (a reference per client made its count bounce between the cores).
    lines: Vec<Arc<str>>,
    /// Each pending send's result once its completion came (by its place in `pending`).
    results: Vec<Option<i32>>,
}

/// This thread's batch: `None` until first used, `Err` when io_uring is not to be had here.
type ThreadBatch = Option<Result<Batch, ()>>;

thread_local! {
    static BATCH: RefCell<ThreadBatch> = const { RefCell::new(None) };
}

/// Turns io_uring off for the process, with one warning naming `reason`.
fn give_up(reason: &str) {
    if !BROKEN.swap(true, Ordering::Relaxed) {
        tracing::warn!(
            "io_uring is not used, client lines are sent one send at a time: {reason} (server.io_uring = \"off\" skips it)"
        );
    }
}

/// Whether io_uring has failed in this process (a warning said why).
fn broken() -> bool {
    BROKEN.load(Ordering::Relaxed)
}

/// Runs `f` with this thread's batch (its ring set up on first use), or with `None` when
/// `wanted` is false, io_uring has failed, or the batch is in use already on this thread.
pub(super) fn with_batch<R>(wanted: bool, f: impl FnOnce(Option<&mut Batch>) -> R) -> R {
    if !wanted || broken() {
        return f(None);
    }
    BATCH.with(|cell| {
        let Ok(mut slot) = cell.try_borrow_mut() else {
            return f(None);
        };
        let batch = slot.get_or_insert_with(|| {
            Batch::new(RING_ENTRIES).map_err(|e| give_up(&format!("cannot set up a ring: {e}")))
        });
        match batch {
            Ok(b) if !broken() => f(Some(b)),
            _ => f(None),
        }
    })
}

impl Batch {
    /// A ring of `entries` sends, checked to offer `IORING_OP_SEND`.
    pub(super) fn new(entries: u32) -> io::Result<Batch> {
        // Flags of Linux 5.18-6.0 (submit all even past a bad entry, no interrupt for task
        // work, one thread submits); a kernel that does not know them gets a plain ring.
        let ring = IoUring::builder()
            .setup_submit_all()
            .setup_coop_taskrun()
            .setup_single_issuer()
            .build(entries)
            .or_else(|e| match e.raw_os_error() {
                Some(libc::EINVAL) => IoUring::new(entries),
                _ => Err(e),
            })?;
        let mut probe = io_uring::Probe::new();
        ring.submitter().register_probe(&mut probe)?;
        if !probe.is_supported(opcode::Send::CODE) {
            return Err(io::Error::new(
                io::ErrorKind::Unsupported,
                "the kernel has no IORING_OP_SEND (Linux 5.6)",
            ));
        }
        Ok(Batch {
            ring,
            pending: Vec::with_capacity(entries as usize),
            lines: Vec::new(),
            results: Vec::with_capacity(entries as usize),
        })
    }

    /// Adds a send of `line` to `socket`, reported with `token` by the next [`Batch::flush`].
    pub(super) fn push(&mut self, socket: Socket, line: &Arc<str>, token: u64) {
        if !self.lines.last().is_some_and(|l| Arc::ptr_eq(l, line)) {
            self.lines.push(line.clone());
        }
        self.pending.push(Pending {
            socket,
            line: self.lines.len() - 1,
            token,
        });
    }

    /// Whether the batch has as many sends as the ring takes (time to flush).
    pub(super) fn is_full(&self) -> bool {
        self.pending.len() >= self.ring.params().sq_entries() as usize
    }

    /// Sends everything pushed, waits for every send to complete and reports each with its
    /// token and line, in the order pushed. A send io_uring failed (and any not sent yet when
    /// it failed) is reported [`Sent::Unsent`].
    pub(super) fn flush(&mut self, mut done: impl FnMut(u64, Sent, &Arc<str>)) {
        while !self.pending.is_empty() {
            let take = self
                .pending
                .len()
                .min(self.ring.params().sq_entries() as usize);
            let mut failed = self.submit(take).err();
            let lines = &self.lines;
            for (p, r) in self.pending.drain(..take).zip(self.results.drain(..)) {
                let line = &lines[p.line];
                match r.map(|r| (r, ring_fault(r))) {
                    Some((_, Some(e))) => {
                        failed.get_or_insert(e);
                        done(p.token, Sent::Unsent, line);
                    }
                    Some((r, None)) => done(p.token, outcome(r), line),
                    None => {
                        done(p.token, Sent::Unsent, line);
                        // The kernel may hold the send still: what it names stays valid.
                        std::mem::forget(p);
                    }
                }
            }
            if let Some(e) = failed {
                give_up(&format!("a batch of sends failed: {e}"));
                for p in self.pending.drain(..) {
                    done(p.token, Sent::Unsent, &self.lines[p.line]);
                }
                // The kernel may hold a send still: what it names stays valid.
                std::mem::forget(std::mem::take(&mut self.lines));
                return;
            }
        }
        self.lines.clear();
    }

    /// Submits the first `n` pending sends and waits for their completions, into `results`.
    fn submit(&mut self, n: usize) -> io::Result<()> {
        self.results.clear();
        self.results.resize(n, None);
        {
            let mut sq = self.ring.submission();
            for (i, p) in self.pending[..n].iter().enumerate() {
                let fd = types::Fd(p.socket.as_raw_fd());
                let line = &self.lines[p.line];
                let entry = opcode::Send::new(fd, line.as_ptr(), line.len() as u32)
                    .flags(SEND_FLAGS)
                    .build()
                    .user_data(i as u64);
                // SAFETY: `pending` holds the socket (so its descriptor stays open and the
                // same) and `lines` the line until the send has completed, or for ever if
                // io_uring failed first.
                unsafe { sq.push(&entry) }.map_err(|_| io::Error::other("the ring is full"))?;
            }
        }
        let deadline = Instant::now() + COMPLETION_LIMIT;
        let mut got = 0;
        while got < n {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(io::Error::new(
                    io::ErrorKind::TimedOut,
                    "sends did not complete within a second",
                ));
            }
            let ts = types::Timespec::from(left);
            let args = types::SubmitArgs::new().timespec(&ts);
            match self.ring.submitter().submit_with_args(n - got, &args) {
                Ok(_) => {}
                Err(e) if matches!(e.raw_os_error(), Some(libc::EINTR | libc::ETIME)) => {}
                Err(e) => return Err(e),
            }
            for cqe in self.ring.completion() {
                let at = self.results.get_mut(cqe.user_data() as usize);
                if let Some(r @ None) = at {
                    *r = Some(cqe.result());
                    got += 1;
                }
            }
        }
        Ok(())
    }
}

/// A completion's result as the send's outcome.
fn outcome(res: i32) -> Sent {
    match res {
        n if n >= 0 => Sent::Bytes(n as usize),
        e => Sent::Failed(io::Error::from_raw_os_error(-e)),
    }
}

/// A completion's error that says io_uring, not the client's socket, failed (a bad entry, an
/// operation the kernel does not know, a cancelled send).
fn ring_fault(res: i32) -> Option<io::Error> {
    matches!(
        -res,
        libc::EINVAL | libc::EOPNOTSUPP | libc::EBADF | libc::EFAULT | libc::ECANCELED
    )
    .then(|| io::Error::from_raw_os_error(-res))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Read;
    use std::os::unix::net::UnixStream;

    #[test]
    fn a_batch_larger_than_the_ring_reaches_every_socket_and_a_full_one_fails_with_eagain() {
        let mut batch = Batch::new(4).expect("io_uring on the test machine");
        let pairs: Vec<(Socket, UnixStream)> = (0..10)
            .map(|_| {
                let (a, b) = UnixStream::pair().unwrap();
                a.set_nonblocking(true).unwrap();
                (Arc::new(a), b)
            })
            .collect();
        // The last socket full: its peer never reads.
        let full = &pairs[9].0;
        let big = vec![0u8; 1 << 16];
        while socket_send(full, &big) > 0 {}
        let line: Arc<str> = "{\"type\":\"motion\"}\n".into();
        for (i, (ours, _)) in pairs.iter().enumerate() {
            batch.push(ours.clone(), &line, i as u64);
        }
        let mut got = Vec::new();
        batch.flush(|token, sent, _| got.push((token, sent)));
        assert_eq!(got.len(), 10);
        for (i, (token, sent)) in got.iter().enumerate() {
            assert_eq!(*token, i as u64);
            match (i, sent) {
                (9, Sent::Failed(e)) => assert_eq!(e.kind(), io::ErrorKind::WouldBlock),
                (i, Sent::Bytes(n)) if i < 9 => assert_eq!(*n, line.len()),
                other => panic!("{other:?}"),
            }
        }
        for (_, theirs) in &pairs[..9] {
            let mut buf = vec![0u8; line.len()];
            (&*theirs).read_exact(&mut buf).unwrap();
            assert_eq!(buf, line.as_bytes());
        }
    }

    #[test]
    fn a_ring_the_kernel_refuses_is_an_error_not_a_panic() {
        // Beyond IORING_MAX_ENTRIES (32768).
        let e = Batch::new(1 << 20).err().expect("refused");
        assert_eq!(e.raw_os_error(), Some(libc::EINVAL), "{e}");
    }

    #[test]
    fn a_send_to_a_closed_peer_fails_with_its_socket_error() {
        let mut batch = Batch::new(4).unwrap();
        let (a, b) = UnixStream::pair().unwrap();
        drop(b);
        batch.push(Arc::new(a), &"x\n".into(), 7);
        let mut got = None;
        batch.flush(|token, sent, _| got = Some((token, sent)));
        match got {
            Some((7, Sent::Failed(e))) => assert_eq!(e.raw_os_error(), Some(libc::EPIPE)),
            other => panic!("{other:?}"),
        }
        assert!(!broken(), "a client's error is not io_uring's");
    }

    fn socket_send(s: &UnixStream, buf: &[u8]) -> isize {
        unsafe { libc::send(s.as_raw_fd(), buf.as_ptr().cast(), buf.len(), SEND_FLAGS) }
    }
}
