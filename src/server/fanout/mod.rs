//! The fan-out: one pipeline message to every subscribed client, without ever waiting for one.
//!
//! - `outbox` (pure): a client's subscription, its bounded queue, the exact merge of scroll
//!   (and zoom, roll) when the queue is full, the dropped-and-counted motion, the `lagged`
//!   notice; unit-tested on plain values.
//! - `client`: a client's outbox and the write side of its socket under one lock
//!   ([`ClientSlot`]); a line routed in is written at once, without waiting, when the client's
//!   writer is not writing, else left to the writer.
//! - `batched` and `uring` (cargo feature `fast-fanout`, on by default): what holds a thousand
//!   subscribers at 30 fps within the daemon's budget (docs/bench/fanout.md): a frame's lines
//!   sent with one io_uring submission, half of a large fan-out routed and sent by a second
//!   thread. Without the feature, [`Fanout::publish`] is the loop below: one plain send per
//!   client.
//!
//! Each message is serialised once, by the first client that queues it, and shared.

#[cfg(feature = "fast-fanout")]
mod batched;
pub(in crate::server) mod client;
pub(in crate::server) mod outbox;
#[cfg(feature = "fast-fanout")]
mod uring;

#[cfg(all(test, feature = "fast-fanout"))]
pub(in crate::server) use batched::SPLIT_FROM;
pub(in crate::server) use client::ClientSlot;

use crate::protocol::{ServerMessage, StreamKind};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

/// How the hub's messages reach its clients (and what that keeps between messages).
#[derive(Default)]
pub(in crate::server) struct Fanout {
    #[cfg(feature = "fast-fanout")]
    batched: batched::Batched,
}

impl Fanout {
    /// Routes `msg` (of `stream`) into the queues of `slots`, in order, and delivers it; `cap`
    /// is each queue's size, `batched` whether io_uring may batch the sends. Each client whose
    /// queue it found full is counted in `overflows`. Never waits for a client.
    pub(in crate::server) fn publish(
        &self,
        slots: &Arc<[Arc<ClientSlot>]>,
        (stream, msg): (StreamKind, &ServerMessage),
        (cap, batched): (usize, bool),
        overflows: &Arc<AtomicU64>,
    ) {
        #[cfg(feature = "fast-fanout")]
        self.batched
            .publish(slots, (stream, msg), (cap, batched), overflows);
        #[cfg(not(feature = "fast-fanout"))]
        {
            let _ = batched;
            route_all(slots, (stream, msg), cap, &mut None, overflows);
        }
    }

    /// Waits until every line published so far is in its client's queue (or sent).
    pub(in crate::server) fn settle(&self) {
        #[cfg(feature = "fast-fanout")]
        self.batched.settle();
    }
}

/// Routes `msg` (serialised once into `line`) into each slot's queue and writes it at once
/// where the client's writer is not writing, with plain non-blocking sends.
pub(super) fn route_all(
    slots: &[Arc<ClientSlot>],
    (stream, msg): (StreamKind, &ServerMessage),
    cap: usize,
    line: &mut Option<Arc<str>>,
    overflows: &AtomicU64,
) {
    for slot in slots {
        let mut c = slot.lock();
        let routed = c.out.route(stream, msg, cap, line);
        if routed.overflowed() {
            overflows.fetch_add(1, Ordering::Relaxed);
        }
        if routed.wakes_writer() {
            slot.deliver(&mut c, cap);
        }
    }
}
