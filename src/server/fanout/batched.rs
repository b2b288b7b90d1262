//! The fan-out for hundreds of subscribers (cargo feature `fast-fanout`): what keeps a thousand
//! of them at 30 fps within the daemon's budget (the figures: docs/bench/fanout.md).
//!
//! - **Batched sends.** A line that would be alone in a client's queue while its socket is
//!   free is not queued: the socket is lent ([`WriteSide`](super::client::WriteSide)) and the
//!   line goes into this thread's batch of io_uring sends (`uring`), submitted and completed
//!   with one `io_uring_enter`. At each completion, under the client's lock, what the kernel
//!   did not take goes first (the rest of the line, or all of it on `EAGAIN` or an error), then
//!   what was queued meanwhile is written the plain way. Without io_uring (an old kernel, a
//!   seccomp filter) every line goes the plain way (`client.rs`).
//! - **Two threads.** From [`SPLIT_FROM`] clients on, the second half of the list is routed
//!   and sent by a blocking-pool thread while the publisher does the first. Each client's
//!   lines keep their order: each helper waits for the helper before it (a baton); the
//!   publisher waits for the latest helper when the client list has changed (a client may
//!   have moved from one half to the other) or when it does not split; the goodbye waits for
//!   it too ([`Batched::settle`]).

use super::client::{Client, ClientSlot, reader_may_wait, write_now};
use super::outbox::{Item, Routed};
use super::uring::{self, Batch, Sent};
use crate::protocol::{ServerMessage, StreamKind};
use crate::server::socket::Socket;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::Duration;

/// Clients from which a publish routes and writes half of them on a second thread (the
/// runtime's blocking pool): a large fan-out takes both cores, and its last client waits half
/// as long.
pub(in crate::server) const SPLIT_FROM: usize = 128;

/// How long a publish waits for the helper of the one before (which never takes long: its
/// sends do not wait) before it goes on regardless.
const HELPER_LIMIT: Duration = Duration::from_secs(5);

/// A client list as the publisher goes through it.
type Slots = Arc<[Arc<ClientSlot>]>;

/// The latest publish's helper, if it split one.
#[derive(Default)]
pub(super) struct Batched {
    helper: Mutex<Option<Helper>>,
}

/// The latest publish's helper: its baton, and the client list it goes through.
struct Helper {
    done: Arc<Baton>,
    slots: Slots,
}

impl Batched {
    /// Routes `msg` to `slots` and delivers it into queues of `cap`: split over two threads
    /// from [`SPLIT_FROM`] clients on (inside a tokio runtime), each half batched if `batched`.
    pub(super) fn publish(
        &self,
        slots: &Slots,
        msg: (StreamKind, &ServerMessage),
        (cap, batched): (usize, bool),
        overflows: &Arc<AtomicU64>,
    ) {
        let mut line: Option<Arc<str>> = None;
        let pool = (slots.len() >= SPLIT_FROM)
            .then(tokio::runtime::Handle::try_current)
            .and_then(Result::ok);
        let after = self.after_helper(slots, pool.is_some());
        // Split: the second half routed and written by the helper meanwhile, the first here.
        let mine = match pool {
            None => slots.len(),
            Some(pool) => self.hand_over(
                &pool,
                slots,
                msg,
                &mut line,
                (cap, batched, overflows),
                after,
            ),
        };
        route_all(&slots[..mine], msg, (cap, batched), &mut line, overflows);
    }

    /// Gives the second half of `slots` to a helper on `pool` (routing `msg`, serialised once
    /// into `line`, into queues of `cap`, after the helper `after`): where the publisher's own
    /// half ends.
    fn hand_over(
        &self,
        pool: &tokio::runtime::Handle,
        slots: &Slots,
        (stream, msg): (StreamKind, &ServerMessage),
        line: &mut Option<Arc<str>>,
        (cap, batched, overflows): (usize, bool, &Arc<AtomicU64>),
        after: Option<Arc<Baton>>,
    ) -> usize {
        let half = slots.len() / 2;
        let done = Arc::new(Baton::default());
        *lock(&self.helper) = Some(Helper {
            done: done.clone(),
            slots: slots.clone(),
        });
        let theirs = SecondHalf {
            slots: slots.clone(),
            from: half,
            stream,
            msg: msg.clone(),
            line: Some(line.get_or_insert_with(|| msg.to_line().into()).clone()),
            cap,
            batched,
            overflows: overflows.clone(),
            after,
            done,
        };
        pool.spawn_blocking(move || drop(theirs));
        half
    }

    /// The latest helper's baton, for the next helper to wait for, once this thread may route
    /// to `slots` itself: only when it `splits` the same list again are the helper's clients
    /// none of its own; else (a client came or went, or no helper this time) the helper is
    /// waited for first.
    fn after_helper(&self, slots: &Slots, splits: bool) -> Option<Arc<Baton>> {
        let (done, same) = lock(&self.helper)
            .as_ref()
            .map(|h| (h.done.clone(), Arc::ptr_eq(&h.slots, slots)))?;
        if !(splits && same) {
            done.wait();
        }
        Some(done)
    }

    /// Waits until the latest publish's helper has delivered its half.
    pub(super) fn settle(&self) {
        let done = lock(&self.helper).as_ref().map(|h| h.done.clone());
        if let Some(done) = done {
            done.wait();
        }
    }
}

/// Routes `msg` (serialised once into `line`) into the queues of `slots` and delivers it,
/// batched with io_uring where it works on this thread (the batch sent at the end), else the
/// plain way.
fn route_all(
    slots: &[Arc<ClientSlot>],
    msg: (StreamKind, &ServerMessage),
    (cap, batched): (usize, bool),
    line: &mut Option<Arc<str>>,
    overflows: &AtomicU64,
) {
    uring::with_batch(batched, |batch| {
        let Some(batch) = batch else {
            return super::route_all(slots, msg, cap, line, overflows);
        };
        let mut delivery = Delivery { slots, cap, batch };
        for i in 0..slots.len() {
            prefetch_slot(slots, i + 1);
            if delivery.route(i, msg, line).overflowed() {
                overflows.fetch_add(1, Ordering::Relaxed);
            }
        }
        delivery.flush();
    });
}

/// Routing one message to some clients and delivering it: a line alone for a client whose
/// socket is free is gathered into this thread's batch of io_uring sends (sent when the batch
/// is full and at the end), the others written at once the plain way.
struct Delivery<'a> {
    slots: &'a [Arc<ClientSlot>],
    cap: usize,
    batch: &'a mut Batch,
}

impl Delivery<'_> {
    /// Routes `msg` (serialised once into `line`) to `slots[i]` and delivers it.
    fn route(
        &mut self,
        i: usize,
        (stream, msg): (StreamKind, &ServerMessage),
        line: &mut Option<Arc<str>>,
    ) -> Routed {
        let slot = &self.slots[i];
        let mut c = slot.lock();
        let (routed, lent) = route_or_lend(&mut c, (stream, msg), self.cap, line);
        match lent {
            Some((socket, line)) => {
                drop(c);
                self.batch.push(socket, line, i as u64);
                if self.batch.is_full() {
                    self.flush();
                }
            }
            None if routed.wakes_writer() => slot.deliver(&mut c, self.cap),
            None => {}
        }
        routed
    }

    /// Sends what the batch holds, each client's completion handled under its lock.
    fn flush(&mut self) {
        let (slots, cap) = (self.slots, self.cap);
        self.batch
            .flush(|i, sent, line| sent_back(&slots[i as usize], sent, line, cap));
    }
}

/// Routes `msg` into `c` as [`Outbox::route`](super::outbox::Outbox::route) does, except a
/// line that would be alone in the queue while the socket is free to write: that one is not
/// queued, the socket is lent for a batched send of it (see [`sent_back`]), and returned with
/// the line.
fn route_or_lend<'l>(
    c: &mut Client,
    (stream, msg): (StreamKind, &ServerMessage),
    cap: usize,
    line: &'l mut Option<Arc<str>>,
) -> (Routed, Option<(Socket, &'l Arc<str>)>) {
    let lone = c.out.queue.is_empty() && !c.out.lagging() && c.write.is_free();
    let routed = c.out.decide(stream, msg, cap);
    if routed != Routed::Queued {
        return (routed, None);
    }
    let line = line.get_or_insert_with(|| msg.to_line().into());
    if lone && let Some(socket) = c.write.lend() {
        return (routed, Some((socket, line)));
    }
    c.out.queue.push_back(Item::Shared(line.clone()));
    (routed, None)
}

/// The batched send of `line` to `slot`'s client, lent out and never queued
/// ([`route_or_lend`]), has completed: what it did not send goes first (the rest of the line,
/// or all of it), then what was queued meanwhile is written at once; a full or failed socket is
/// left to the writer (as a plain write's would be). `cap`: the queue's size.
fn sent_back(slot: &ClientSlot, sent: Sent, line: &Arc<str>, cap: usize) {
    let mut c = slot.lock();
    let c = &mut *c;
    c.write.give_back();
    // Own lines may have come meanwhile.
    let reader_may_wait = reader_may_wait(&c.out, cap);
    let left = match sent {
        Sent::Bytes(n) => {
            c.write
                .left_over(line.as_bytes().get(n..).unwrap_or_default());
            c.out.flush_lag();
            write_now(&mut c.write, &mut c.out.queue)
        }
        Sent::Unsent => {
            c.out.queue.push_front(Item::Shared(line.clone()));
            write_now(&mut c.write, &mut c.out.queue)
        }
        Sent::Failed(e) => {
            if e.kind() != std::io::ErrorKind::WouldBlock {
                tracing::debug!(error = %e, "a batched send failed: the writer ends the connection");
            }
            c.out.queue.push_front(Item::Shared(line.clone()));
            true
        }
    };
    slot.wake(c, left, reader_may_wait);
}

/// The second half of a large fan-out, routed and delivered by the helper thread when it drops
/// it (so a task the runtime drops without running it, shutting down, delivers it too), once
/// the helper of the message before is done: each client's lines keep their order.
struct SecondHalf {
    slots: Slots,
    from: usize,
    stream: StreamKind,
    msg: ServerMessage,
    /// The message serialised already.
    line: Option<Arc<str>>,
    cap: usize,
    /// Whether to batch with io_uring (`server.io_uring`).
    batched: bool,
    overflows: Arc<AtomicU64>,
    /// The helper of the message before, if any.
    after: Option<Arc<Baton>>,
    done: Arc<Baton>,
}

impl Drop for SecondHalf {
    fn drop(&mut self) {
        // Passed on however this ends.
        let _done = Passes(self.done.clone());
        if let Some(before) = &self.after {
            before.wait();
        }
        let slots = &self.slots[self.from..];
        let msg = (self.stream, &self.msg);
        route_all(
            slots,
            msg,
            (self.cap, self.batched),
            &mut self.line,
            &self.overflows,
        );
    }
}

/// Whether a helper is done with its half.
#[derive(Default)]
struct Baton {
    done: Mutex<bool>,
    changed: Condvar,
}

impl Baton {
    /// Waits until the helper is done (for [`HELPER_LIMIT`] at most, then says so).
    fn wait(&self) {
        let done = lock(&self.done);
        let (done, waited) = self
            .changed
            .wait_timeout_while(done, HELPER_LIMIT, |done| !*done)
            .unwrap_or_else(|e| e.into_inner());
        if !*done && waited.timed_out() {
            tracing::warn!(
                "a fan-out helper has not finished in {HELPER_LIMIT:?}: going on without it"
            );
        }
    }
}

/// Marks its baton done when dropped.
struct Passes(Arc<Baton>);

impl Drop for Passes {
    fn drop(&mut self) {
        *lock(&self.0.done) = true;
        self.0.changed.notify_all();
    }
}

/// Asks the CPU to load the state of `slots[i]` (if any) while the current client's socket
/// is written: going through a thousand clients, the first touch of each is a large share of the
/// publisher's own time.
fn prefetch_slot(slots: &[Arc<ClientSlot>], i: usize) {
    #[cfg(target_arch = "x86_64")]
    if let Some(slot) = slots.get(i) {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        let (at, len) = slot.state_bytes();
        for line in (0..len).step_by(64) {
            // SAFETY: SSE is part of x86_64; a prefetch never faults, whatever the address.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(at.wrapping_add(line).cast()) };
        }
    }
}

/// Locks `m`, a poisoned lock included (the values under these locks stay consistent).
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}
