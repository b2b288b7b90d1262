//! One client as the fan-out holds it ([`ClientSlot`]): its outbox and the write side of its
//! socket under one lock, and the wake-ups of its writer and reader.
//!
//! The publisher routes a line into the outbox and, when the client's writer is not writing,
//! writes the whole queue at once itself, under the lock and without waiting: one send (a
//! vectored one for several lines) per client per message, and no task to wake. What the
//! socket has no room for (a slow or stuck client, a partial write) is left, from its first
//! unsent byte, to the client's writer, which waits for room and writes everything queued in
//! one buffer outside the lock; meanwhile the publisher only queues ([`WriteSide`]), so that
//! lines keep their order.

use super::outbox::{Item, Outbox};
use crate::protocol::{ServerMessage, StreamKind};
use crate::server::socket::{self, MAX_SLICES, Socket};
use std::collections::VecDeque;
use std::io::IoSlice;
use std::os::unix::net::UnixStream;
use std::sync::{Mutex, MutexGuard};
use tokio::sync::Notify;

/// What one client's lock guards.
#[derive(Default)]
pub(in crate::server) struct Client {
    pub(in crate::server) out: Outbox,
    /// Who writes to the socket now (the publisher or the writer), and what is left over.
    pub(in crate::server) write: WriteSide,
    /// What the hub counts this client among (its presence figures).
    pub(in crate::server) counted: Counted,
}

/// Where the hub counts a client: among the consumers of motion, and among each stream's
/// subscribers (kept as the subscription changes, never recounted).
#[derive(Default)]
pub(in crate::server) struct Counted {
    pub(in crate::server) consumer: bool,
    pub(in crate::server) streams: [bool; StreamKind::ALL.len()],
}

/// One connected client as the hub sees it: its state and the writer's and reader's wake-ups.
#[derive(Default)]
pub(in crate::server) struct ClientSlot {
    state: Mutex<Client>,
    /// Wakes the writer.
    pub(in crate::server) ready: Notify,
    /// Wakes the reader when the writer has taken the queue.
    pub(in crate::server) space: Notify,
}

impl ClientSlot {
    /// A client with `first` queued (its `hello`).
    pub(in crate::server) fn new(first: Item) -> ClientSlot {
        let slot = ClientSlot::default();
        slot.lock().out.queue.push_back(first);
        slot
    }

    /// The client's state, a poisoned lock included (every value under it stays consistent).
    pub(in crate::server) fn lock(&self) -> MutexGuard<'_, Client> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The memory of the state, for a prefetch.
    #[cfg(feature = "fast-fanout")]
    pub(super) fn state_bytes(&self) -> (*const u8, usize) {
        (
            std::ptr::from_ref(&self.state).cast(),
            size_of::<Mutex<Client>>(),
        )
    }

    /// Queues a line of this client's own (a reply, an error) and wakes the writer.
    pub(in crate::server) fn push_own(&self, msg: &ServerMessage) {
        self.lock().out.push_own(msg);
        self.ready.notify_one();
    }

    /// Queues `msg` as this client's last line and closes the connection after it: nothing is
    /// routed to it any more, and its writer delivers what is queued, then closes.
    pub(in crate::server) fn close_with(&self, msg: &ServerMessage) {
        let mut c = self.lock();
        c.out.flush_lag();
        c.out.queue.push_back(Item::Own(msg.to_line()));
        c.out.closing = true;
        drop(c);
        self.ready.notify_one();
    }

    /// Delivers what `c` (this slot's state, locked; `cap` its queue's size) has queued:
    /// written at once without waiting when the writer is not writing, else (and whatever the
    /// socket has no room for) left to the writer, woken. A reader that may wait for room is
    /// woken when the queue empties.
    pub(super) fn deliver(&self, c: &mut Client, cap: usize) {
        if !c.write.is_free() {
            self.ready.notify_one();
            return;
        }
        let reader_may_wait = reader_may_wait(&c.out, cap);
        c.out.flush_lag();
        let left = write_now(&mut c.write, &mut c.out.queue);
        self.wake(c, left, reader_may_wait);
    }

    /// After a write: the writer woken if anything is left (or to close), else the reader if
    /// it may wait for room.
    pub(super) fn wake(&self, c: &mut Client, left: bool, reader_may_wait: bool) {
        if left || c.out.closing {
            self.ready.notify_one();
        } else {
            c.out.own = 0;
            if reader_may_wait {
                self.space.notify_one();
            }
        }
    }
}

/// The reader waits for room only with its own lines queued or a full queue.
pub(super) fn reader_may_wait(out: &Outbox, cap: usize) -> bool {
    out.own > 0 || out.queue.len() >= cap
}

/// Who may write to a client's socket now, and what is left to write first.
#[derive(Default)]
pub(in crate::server) struct WriteSide {
    /// The socket, once the writer has started; gone once it has ended.
    socket: Option<Socket>,
    /// The writer is writing outside the lock (or has ended).
    busy: bool,
    /// A publisher's batched send of a line is out (`fast-fanout`): nobody else writes.
    lent: bool,
    /// Bytes a write without waiting had no room for: they go before anything queued.
    unsent: Vec<u8>,
}

impl WriteSide {
    /// The writer has started: publishers may write to `socket`.
    pub(in crate::server) fn attach(&mut self, socket: Socket) {
        self.socket = Some(socket);
    }

    /// The writer has ended: nobody writes to the socket any more.
    pub(in crate::server) fn detach(&mut self) {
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
    pub(in crate::server) fn take(&mut self) -> Option<Vec<u8>> {
        if self.busy || self.lent {
            return None;
        }
        self.busy = true;
        Some(std::mem::take(&mut self.unsent))
    }

    /// The writer is done (waiting for the next line).
    pub(in crate::server) fn put_back(&mut self) {
        self.busy = false;
    }

    /// A publisher sends a line outside the lock (in a batch of sends; the line is not queued):
    /// the socket for it while it is free, and nobody else writes until
    /// [`WriteSide::give_back`].
    #[cfg(feature = "fast-fanout")]
    pub(super) fn lend(&mut self) -> Option<Socket> {
        self.free()?;
        let socket = self.socket.clone()?;
        self.lent = true;
        Some(socket)
    }

    /// The publisher's batched send has completed.
    #[cfg(feature = "fast-fanout")]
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
    // The rest of a line sent in part goes before anything queued.
    if off > 0
        && let Some(front) = queue.pop_front()
    {
        side.left_over(&front.as_bytes()[off..]);
    }
    !queue.is_empty() || !side.unsent.is_empty()
}
