//! Writing a client's lines: the write side of its socket, shared by the publisher and the
//! client's writer.
//!
//! The publisher routes a line into a client's queue and, when nobody is writing to that
//! client, writes the whole queue at once itself, without waiting: one write (a vectored one
//! for several lines) per client per message, and no task to wake. What the socket has no room
//! for (a slow or stuck client, a partial write) is left, from its first unwritten byte, to
//! the client's writer, which waits for room and writes everything queued in one buffer. One
//! of the two holds the socket at a time ([`WriteSide`]), so that lines keep their order.

use super::hub::Item;
use std::collections::VecDeque;
use std::io::IoSlice;
use std::sync::Arc;
use tokio::net::unix::OwnedWriteHalf;

/// Lines handed to one vectored write at most (well under `IOV_MAX`).
const MAX_SLICES: usize = 64;

/// Who may write to a client's socket now, and what is left to write first.
#[derive(Default)]
pub(super) struct WriteSide {
    /// The socket's write half, once the writer has started; gone once it has ended.
    socket: Option<Arc<OwnedWriteHalf>>,
    /// The publisher or the writer is writing (or the writer has ended).
    busy: bool,
    /// Bytes a write without waiting had no room for: they go before anything queued.
    unsent: Vec<u8>,
}

impl WriteSide {
    /// The writer has started: publishers may write to `socket`.
    pub(super) fn attach(&mut self, socket: Arc<OwnedWriteHalf>) {
        self.socket = Some(socket);
    }

    /// The writer has ended: nobody writes to the socket any more.
    pub(super) fn detach(&mut self) {
        self.socket = None;
        self.busy = true;
    }

    /// The socket, for the publisher to write to now: only when nobody else writes and
    /// nothing is left over from an earlier write.
    pub(super) fn claim(&mut self) -> Option<Arc<OwnedWriteHalf>> {
        if self.busy || !self.unsent.is_empty() {
            return None;
        }
        let socket = self.socket.clone()?;
        self.busy = true;
        Some(socket)
    }

    /// The publisher is done; `left` is what the socket had no room for. Whether the writer
    /// has something to do.
    pub(super) fn release(&mut self, left: Vec<u8>) -> bool {
        self.busy = false;
        self.unsent = left;
        !self.unsent.is_empty()
    }

    /// The writer takes the socket: what is left over, or `None` while a publisher writes.
    pub(super) fn take(&mut self) -> Option<Vec<u8>> {
        if self.busy {
            return None;
        }
        self.busy = true;
        Some(std::mem::take(&mut self.unsent))
    }

    /// The writer is done (waiting for the next line).
    pub(super) fn put_back(&mut self) {
        self.busy = false;
    }
}

/// Writes `items` to `socket` without waiting; what it had no room for, from the first byte
/// not written (empty when everything went). An error leaves the rest too: the writer meets
/// the error again and ends the connection.
pub(super) fn write_now(socket: &OwnedWriteHalf, items: &VecDeque<Item>) -> Vec<u8> {
    let (mut i, mut off) = (0, 0);
    while i < items.len() {
        let first = &items[i].as_bytes()[off..];
        let written = if i + 1 == items.len() {
            socket.try_write(first)
        } else {
            let slices: Vec<IoSlice<'_>> = std::iter::once(first)
                .chain(items.iter().skip(i + 1).map(Item::as_bytes))
                .take(MAX_SLICES)
                .map(IoSlice::new)
                .collect();
            socket.try_write_vectored(&slices)
        };
        let Ok(mut n) = written else {
            break;
        };
        if n == 0 {
            break;
        }
        // Advance past `n` bytes.
        while n > 0 && i < items.len() {
            let len = items[i].as_bytes().len() - off;
            if n >= len {
                n -= len;
                (i, off) = (i + 1, 0);
            } else {
                off += n;
                n = 0;
            }
        }
    }
    let mut left = Vec::new();
    if i < items.len() {
        left.extend_from_slice(&items[i].as_bytes()[off..]);
        for item in items.iter().skip(i + 1) {
            left.extend_from_slice(item.as_bytes());
        }
    }
    left
}
