//! Writing a client's lines: the write side of its socket, shared by the publisher and the
//! client's writer.
//!
//! The publisher routes a line into a client's queue and, when the client's writer is not
//! writing, writes the whole queue at once itself, under the client's lock and without
//! waiting: one send (a vectored one for several lines) per client per message, and no task
//! to wake. What the socket has no room for (a slow or stuck client, a partial write) is left,
//! from its first unsent byte, to the client's writer, which waits for room and writes
//! everything queued in one buffer outside the lock; meanwhile the publisher only queues
//! ([`WriteSide`]), so that lines keep their order.

use super::socket::{self, MAX_SLICES, Socket};
use std::collections::VecDeque;
use std::io::IoSlice;
use std::os::unix::net::UnixStream;
use std::sync::Arc;

/// A line waiting for a client's writer.
pub(super) enum Item {
    /// The same line for every client (serialised once).
    Shared(Arc<str>),
    /// A line for this client only (a reply, a `lagged` notice, a merged scroll).
    Own(String),
}

impl Item {
    pub(super) fn as_bytes(&self) -> &[u8] {
        match self {
            Item::Shared(l) => l.as_bytes(),
            Item::Own(l) => l.as_bytes(),
        }
    }
}

/// Who may write to a client's socket now, and what is left to write first.
#[derive(Default)]
pub(super) struct WriteSide {
    /// The socket, once the writer has started; gone once it has ended.
    socket: Option<Socket>,
    /// The writer is writing outside the lock (or has ended).
    busy: bool,
    /// A publisher's batched send of the queue's front line is out (see [`WriteSide::lend`]).
    lent: bool,
    /// Bytes a write without waiting had no room for: they go before anything queued.
    unsent: Vec<u8>,
}

impl WriteSide {
    /// The writer has started: publishers may write to `socket`.
    pub(super) fn attach(&mut self, socket: Socket) {
        self.socket = Some(socket);
    }

    /// The writer has ended: nobody writes to the socket any more.
    pub(super) fn detach(&mut self) {
        self.socket = None;
        self.busy = true;
    }

    /// The socket, for the publisher to write to now (holding the client's lock): only when
    /// the writer is not writing and nothing is left over from an earlier write.
    fn free(&self) -> Option<&UnixStream> {
        if self.busy || self.lent || !self.unsent.is_empty() {
            return None;
        }
        self.socket.as_deref()
    }

    /// Whether the publisher may write now (see [`write_now`]).
    pub(super) fn is_free(&self) -> bool {
        self.free().is_some()
    }

    /// The writer takes the socket: what is left over, or `None` while it is not free.
    pub(super) fn take(&mut self) -> Option<Vec<u8>> {
        if self.busy || self.lent {
            return None;
        }
        self.busy = true;
        Some(std::mem::take(&mut self.unsent))
    }

    /// The writer is done (waiting for the next line).
    pub(super) fn put_back(&mut self) {
        self.busy = false;
    }

    /// A publisher sends a line outside the lock (in a batch of sends; the line is not queued):
    /// the socket for it while it is free, and nobody else writes until
    /// [`WriteSide::give_back`].
    pub(super) fn lend(&mut self) -> Option<Socket> {
        self.free()?;
        let socket = self.socket.clone()?;
        self.lent = true;
        Some(socket)
    }

    /// The publisher's batched send has completed.
    pub(super) fn give_back(&mut self) {
        self.lent = false;
    }

    /// `rest` of a line was not sent: it goes before anything queued.
    pub(super) fn left_over(&mut self, rest: &[u8]) {
        self.unsent.extend_from_slice(rest);
    }
}

/// `n` more bytes of `queue` were sent, `off` of its front line before them: the lines sent
/// in full leave it; how much of the (new) front line was sent.
fn past(queue: &mut VecDeque<Item>, mut off: usize, mut n: usize) -> usize {
    while n > 0
        && let Some(front) = queue.front()
    {
        let len = front.as_bytes().len() - off;
        if n < len {
            return off + n;
        }
        n -= len;
        off = 0;
        queue.pop_front();
    }
    off
}

/// The rest of `queue`'s front line, `off` bytes of it sent, is left over in `side` (it goes
/// before anything queued).
fn leave_over(side: &mut WriteSide, queue: &mut VecDeque<Item>, off: usize) {
    if off > 0
        && let Some(front) = queue.pop_front()
    {
        side.left_over(&front.as_bytes()[off..]);
    }
}

/// Writes `queue` from its front to the socket of `side` now, without waiting, if the writer
/// is not writing: the lines sent leave the queue, the rest of a line sent in part is left
/// over (it goes first). Whether anything is left for the writer (the socket was not free,
/// was full, or failed: the writer meets the error again and ends the connection).
pub(super) fn write_now(side: &mut WriteSide, queue: &mut VecDeque<Item>) -> bool {
    let Some(socket) = side.free() else {
        return true;
    };
    let mut off = 0;
    while let Some(front) = queue.front() {
        let first = IoSlice::new(&front.as_bytes()[off..]);
        let sent = if queue.len() == 1 {
            socket::send(socket, &[first])
        } else {
            let mut slices = [IoSlice::new(&[]); MAX_SLICES];
            for (slice, item) in slices.iter_mut().zip(queue.iter()) {
                *slice = IoSlice::new(item.as_bytes());
            }
            slices[0] = first;
            socket::send(socket, &slices[..queue.len().min(MAX_SLICES)])
        };
        let Ok(n) = sent else {
            break;
        };
        if n == 0 {
            break;
        }
        off = past(queue, off, n);
    }
    leave_over(side, queue, off);
    !queue.is_empty() || !side.unsent.is_empty()
}
