//! Routing: every client's bounded queue, and what happens when it is full.
//!
//! Each message from the pipeline is serialised once and routed into every subscribed client's
//! own queue ([`Outbox`]). Routing never waits for a client: when a client's queue is full,
//! its scroll deltas are merged into one exact sum (seq range kept), its motion lines are
//! dropped and counted, and it gets a `lagged` notice before the merged `scroll`. Status lines
//! have a reserve beyond the queue; when even that is full they are dropped and counted too.
//! Routing also delivers: the queue is written at once when the socket has room (`deliver`).

use super::access::{self, Peer, Role};
use super::deliver::{self, Item, WriteSide};
use super::fairness::Load;
use super::socket::Socket;
use super::uring::{self, Batch, Sent};
use crate::config::{Access, IoUringMode, Limits};
use crate::protocol::{self, ClientCommand, ScrollMode, ServerMessage, StreamKind};
use std::collections::{BTreeMap, HashMap, VecDeque};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::Duration;
use tokio::sync::{Notify, mpsc, oneshot, watch};
use tokio_util::sync::CancellationToken;

/// Status lines a lagging client may still queue beyond its queue (state changes are rare
/// and worth more than motion).
const STATUS_RESERVE: usize = 64;

/// A request the daemon answers (everything but subscriptions and `poll`).
pub struct ControlRequest {
    pub command: ClientCommand,
    pub reply: oneshot::Sender<ServerMessage>,
}

/// A running sum of scroll deltas.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ScrollSum {
    first_seq: u64,
    seq: u64,
    t: f64,
    dx: f64,
    dy: f64,
    count: u64,
}

impl ScrollSum {
    fn add(sum: &mut Option<ScrollSum>, s: &protocol::Scroll) {
        let n = s.merged.unwrap_or(1);
        match sum {
            Some(acc) => {
                acc.seq = s.seq;
                acc.t = s.t;
                acc.dx += s.dx;
                acc.dy += s.dy;
                acc.count += n;
            }
            None => {
                *sum = Some(ScrollSum {
                    first_seq: s.first_seq.unwrap_or(s.seq),
                    seq: s.seq,
                    t: s.t,
                    dx: s.dx,
                    dy: s.dy,
                    count: n,
                })
            }
        }
    }

    fn message(&self) -> ServerMessage {
        ServerMessage::Scroll(protocol::Scroll {
            seq: self.seq,
            t: self.t,
            dx: self.dx,
            dy: self.dy,
            first_seq: Some(self.first_seq),
            merged: Some(self.count),
        })
    }
}

/// What routing one line did for one client.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Routed {
    /// Not for this client: not subscribed to the stream, or closing.
    Skipped,
    /// Accumulate mode: summed until the client polls.
    Accumulated,
    /// Queued.
    Queued,
    /// The queue was full: the scroll delta was added to the merged sum.
    Merged,
    /// The queue was full: the line was dropped (and counted for the `lagged` notice).
    Dropped,
}

impl Routed {
    /// Whether the client's writer has something new to look at.
    fn wakes_writer(self) -> bool {
        matches!(self, Routed::Queued | Routed::Merged)
    }

    /// Whether the line found the client's queue full.
    fn overflowed(self) -> bool {
        matches!(self, Routed::Merged | Routed::Dropped)
    }
}

/// One client's subscription and pending output.
#[derive(Default)]
pub(super) struct Outbox {
    streams: [bool; StreamKind::ALL.len()],
    mode: ScrollMode,
    pub(super) queue: VecDeque<Item>,
    /// Deltas merged while the queue was full; delivered (after a `lagged`) when it drains.
    merged: Option<ScrollSum>,
    /// Zoom steps merged (factors multiplied) and rolls merged (angles summed) while the
    /// queue was full; delivered after the merged scroll.
    zoom_merged: Option<protocol::Zoom>,
    rotate_merged: Option<protocol::Rotate>,
    motion_dropped: u64,
    status_dropped: u64,
    /// Lines that found the queue full (merged or dropped), since the client connected.
    overflows: u64,
    /// Accumulate mode: deltas summed until `poll`.
    accumulated: Option<ScrollSum>,
    /// Write what is queued, then close.
    pub(super) closing: bool,
    /// Replies (and other lines of this client's own) queued since the writer last took the
    /// queue: the reader reads no more requests while they are many.
    pub(super) own: usize,
    /// Who writes to the socket now (the publisher or the writer), and what is left over.
    pub(super) write: WriteSide,
    /// Counted among the hub's consumers (see [`Hub::refresh_presence`]).
    counted: bool,
    /// The streams it is counted among the subscribers of.
    counted_streams: [bool; StreamKind::ALL.len()],
}

fn stream_index(s: StreamKind) -> usize {
    match s {
        StreamKind::Scroll => 0,
        StreamKind::Motion => 1,
        StreamKind::Status => 2,
        StreamKind::Zoom => 3,
        StreamKind::Rotate => 4,
    }
}

impl Outbox {
    fn subscribed(&self, s: StreamKind) -> bool {
        self.streams[stream_index(s)]
    }

    /// Whether this client consumes motion: subscribed to scroll, motion, zoom or rotate (in
    /// either mode). Such a client keeps the camera open.
    pub(super) fn consumes(&self) -> bool {
        !self.closing
            && [
                StreamKind::Scroll,
                StreamKind::Motion,
                StreamKind::Zoom,
                StreamKind::Rotate,
            ]
            .iter()
            .any(|s| self.subscribed(*s))
    }

    /// Sets the client's subscription. Leaving accumulate mode delivers what was summed, not
    /// lost.
    pub(super) fn subscribe(&mut self, streams: &[StreamKind], mode: ScrollMode) {
        self.streams = [false; StreamKind::ALL.len()];
        for s in streams {
            self.streams[stream_index(*s)] = true;
        }
        if mode != ScrollMode::Accumulate
            && let Some(acc) = self.accumulated.take()
        {
            self.queue.push_back(Item::Own(acc.message().to_line()));
        }
        self.mode = mode;
    }

    pub(super) fn unsubscribe(&mut self) {
        self.streams = [false; StreamKind::ALL.len()];
    }

    /// The streams subscribed to, in the protocol's order.
    pub(super) fn subscriptions(&self) -> Vec<StreamKind> {
        StreamKind::ALL
            .into_iter()
            .filter(|s| self.subscribed(*s))
            .collect()
    }

    /// Whether the client may `poll`: subscribed to scroll in accumulate mode.
    pub(super) fn polling(&self) -> bool {
        self.mode == ScrollMode::Accumulate && self.subscribed(StreamKind::Scroll)
    }

    /// Accumulate mode: the sum since the last `poll`, if any delta came.
    pub(super) fn take_accumulated(&mut self) -> Option<ServerMessage> {
        self.accumulated.take().map(|acc| acc.message())
    }

    /// What the writer is to write now, and whether it is to close after. The lag since the
    /// queue filled is newer than everything queued: it goes last.
    pub(super) fn take_batch(&mut self) -> (VecDeque<Item>, bool) {
        self.own = 0;
        self.flush_lag();
        (std::mem::take(&mut self.queue), self.closing)
    }

    fn lagging(&self) -> bool {
        self.merged.is_some()
            || self.zoom_merged.is_some()
            || self.rotate_merged.is_some()
            || self.motion_dropped > 0
            || self.status_dropped > 0
    }

    /// The `lagged` notice and the merged scroll, if any, taking the counters.
    fn take_lag(&mut self) -> Vec<Item> {
        if !self.lagging() {
            return Vec::new();
        }
        let merged = self.merged.take();
        let notice = ServerMessage::Lagged(protocol::Lagged {
            motion_dropped: std::mem::take(&mut self.motion_dropped),
            status_dropped: std::mem::take(&mut self.status_dropped),
            scroll_merged: merged.map_or(0, |m| m.count),
        });
        let zoom = self.zoom_merged.take().map(ServerMessage::Zoom);
        let rotate = self.rotate_merged.take().map(ServerMessage::Rotate);
        std::iter::once(notice)
            .chain(merged.map(|m| m.message()))
            .chain(zoom)
            .chain(rotate)
            .map(|m| Item::Own(m.to_line()))
            .collect()
    }

    /// Queues the `lagged` notice and the merged scroll now.
    fn flush_lag(&mut self) {
        if self.lagging() {
            let items = self.take_lag();
            self.queue.extend(items);
        }
    }

    /// Routes `msg` (of `stream`) into this client's queue of `cap` lines; `line` is the
    /// message serialised, made by the first client that queues it and shared by the others.
    /// Never waits: a full queue merges scroll and drops the rest (status lines have a
    /// reserve of their own first).
    pub(super) fn route(
        &mut self,
        stream: StreamKind,
        msg: &ServerMessage,
        cap: usize,
        line: &mut Option<Arc<str>>,
    ) -> Routed {
        let routed = self.decide(stream, msg, cap);
        if routed == Routed::Queued {
            let line = line.get_or_insert_with(|| msg.to_line().into()).clone();
            self.queue.push_back(Item::Shared(line));
        }
        routed
    }

    /// Routes `msg` as [`Outbox::route`] does, except a line that would be alone in the queue
    /// while the socket is free to write: that one is not queued, the socket is lent for a
    /// batched send of it (see [`ClientSlot::sent`]), and returned with the line.
    fn route_or_lend<'l>(
        &mut self,
        stream: StreamKind,
        msg: &ServerMessage,
        cap: usize,
        line: &'l mut Option<Arc<str>>,
    ) -> (Routed, Option<(Socket, &'l Arc<str>)>) {
        let lone = self.queue.is_empty() && !self.lagging() && self.write.is_free();
        let routed = self.decide(stream, msg, cap);
        if routed != Routed::Queued {
            return (routed, None);
        }
        let line = line.get_or_insert_with(|| msg.to_line().into());
        if lone && let Some(socket) = self.write.lend() {
            return (routed, Some((socket, line)));
        }
        self.queue.push_back(Item::Shared(line.clone()));
        (routed, None)
    }

    /// What routing `msg` does for this client, merged or counted already, but not queued.
    fn decide(&mut self, stream: StreamKind, msg: &ServerMessage, cap: usize) -> Routed {
        if !self.subscribed(stream) || self.closing {
            return Routed::Skipped;
        }
        let full = self.queue.len() >= cap;
        let routed = match (stream, msg) {
            (StreamKind::Scroll, ServerMessage::Scroll(s)) => self.route_scroll(s, full),
            (StreamKind::Zoom, ServerMessage::Zoom(z)) if full || self.zoom_merged.is_some() => {
                merge_zoom(&mut self.zoom_merged, z);
                Routed::Merged
            }
            (StreamKind::Rotate, ServerMessage::Rotate(r))
                if full || self.rotate_merged.is_some() =>
            {
                merge_rotate(&mut self.rotate_merged, r);
                Routed::Merged
            }
            (StreamKind::Status, _) if self.queue.len() >= cap + STATUS_RESERVE => {
                self.status_dropped += 1;
                Routed::Dropped
            }
            (StreamKind::Status, _) => {
                // Scroll merged so far happened before this status: it goes first, so that a
                // client sees every scroll before, say, `ended`.
                self.flush_lag();
                Routed::Queued
            }
            _ if full => {
                self.motion_dropped += 1;
                Routed::Dropped
            }
            _ => Routed::Queued,
        };
        if routed.overflowed() {
            self.overflows += 1;
        }
        routed
    }

    /// A scroll delta: summed in accumulate mode, merged while the queue is (or was) full,
    /// else queued.
    fn route_scroll(&mut self, s: &protocol::Scroll, full: bool) -> Routed {
        if self.mode == ScrollMode::Accumulate {
            ScrollSum::add(&mut self.accumulated, s);
            Routed::Accumulated
        } else if full || self.merged.is_some() {
            ScrollSum::add(&mut self.merged, s);
            Routed::Merged
        } else {
            Routed::Queued
        }
    }
}

/// Adds zoom step `z` to `sum`: the factors multiply (the latest seq and t are kept).
fn merge_zoom(sum: &mut Option<protocol::Zoom>, z: &protocol::Zoom) {
    let factor = sum.as_ref().map_or(1.0, |s| s.factor) * z.factor;
    *sum = Some(protocol::Zoom {
        factor,
        ..z.clone()
    });
}

/// Adds roll `r` to `sum`: the angles add up (the latest seq and t are kept).
fn merge_rotate(sum: &mut Option<protocol::Rotate>, r: &protocol::Rotate) {
    let rotation = sum.as_ref().map_or(0.0, |s| s.rotation) + r.rotation;
    *sum = Some(protocol::Rotate {
        rotation,
        ..r.clone()
    });
}

/// One connected client as the hub sees it: its outbox and the writer's and reader's wake-ups.
pub(super) struct ClientSlot {
    out: Mutex<Outbox>,
    /// Wakes the writer.
    pub(super) ready: Notify,
    /// Wakes the reader when the writer has taken the queue.
    pub(super) space: Notify,
}

impl ClientSlot {
    pub(super) fn lock(&self) -> MutexGuard<'_, Outbox> {
        self.out.lock().unwrap_or_else(|e| e.into_inner())
    }

    pub(super) fn push_own(&self, msg: &ServerMessage) {
        let mut out = self.lock();
        out.queue.push_back(Item::Own(msg.to_line()));
        out.own += 1;
        drop(out);
        self.ready.notify_one();
    }

    /// Delivers what `out` (this slot's outbox, locked; `cap` its queue's size) has queued:
    /// written at once without waiting when the writer is not writing, else (and whatever the
    /// socket has no room for) left to the writer, woken. A reader that may wait for room is
    /// woken when the queue empties.
    fn deliver(&self, out: &mut Outbox, cap: usize) {
        if !out.write.is_free() {
            self.ready.notify_one();
            return;
        }
        let reader_may_wait = reader_may_wait(out, cap);
        out.flush_lag();
        let left = deliver::write_now(&mut out.write, &mut out.queue);
        self.wake(out, left, reader_may_wait);
    }

    /// After a write: the writer woken if anything is left (or to close), else the reader if
    /// it may wait for room.
    fn wake(&self, out: &mut Outbox, left: bool, reader_may_wait: bool) {
        if left || out.closing {
            self.ready.notify_one();
        } else {
            out.own = 0;
            if reader_may_wait {
                self.space.notify_one();
            }
        }
    }

    /// The batched send of `line`, lent out and never queued ([`Outbox::route_or_lend`]), has
    /// completed: what it did not send goes first (the rest of the line, or all of it), then
    /// what was queued meanwhile is written at once; a full or failed socket is left to the
    /// writer (as [`ClientSlot::deliver`]'s plain write does). `cap`: the queue's size.
    fn sent(&self, sent: Sent, line: &Arc<str>, cap: usize) {
        let mut out = self.lock();
        let out = &mut *out;
        out.write.give_back();
        // Own lines may have come meanwhile.
        let reader_may_wait = reader_may_wait(out, cap);
        let left = match sent {
            Sent::Bytes(n) => {
                out.write
                    .left_over(line.as_bytes().get(n..).unwrap_or_default());
                out.flush_lag();
                deliver::write_now(&mut out.write, &mut out.queue)
            }
            Sent::Unsent => {
                out.queue.push_front(Item::Shared(line.clone()));
                deliver::write_now(&mut out.write, &mut out.queue)
            }
            Sent::Failed(e) => {
                if e.kind() != std::io::ErrorKind::WouldBlock {
                    tracing::debug!(error = %e, "a batched send failed: the writer ends the connection");
                }
                out.queue.push_front(Item::Shared(line.clone()));
                true
            }
        };
        self.wake(out, left, reader_may_wait);
    }
}

/// The reader waits for room only with its own lines queued or a full queue.
fn reader_may_wait(out: &Outbox, cap: usize) -> bool {
    out.own > 0 || out.queue.len() >= cap
}

/// Routing one message to some clients and delivering it: each at once with plain sends, or
/// (a line alone for a client whose socket is free) gathered into this thread's batch of
/// io_uring sends, sent when the batch is full and at the end.
struct Delivery<'a> {
    slots: &'a [Arc<ClientSlot>],
    cap: usize,
    batch: Option<&'a mut Batch>,
}

impl Delivery<'_> {
    /// Routes `msg` (of `stream`, serialised once into `line`) to `slots[i]` and delivers it:
    /// whether it found the client's queue full.
    fn route(
        &mut self,
        i: usize,
        stream: StreamKind,
        msg: &ServerMessage,
        line: &mut Option<Arc<str>>,
    ) -> bool {
        let slot = &self.slots[i];
        let mut out = slot.lock();
        let Some(batch) = self.batch.as_deref_mut() else {
            let routed = out.route(stream, msg, self.cap, line);
            if routed.wakes_writer() {
                slot.deliver(&mut out, self.cap);
            }
            return routed.overflowed();
        };
        let (routed, lent) = out.route_or_lend(stream, msg, self.cap, line);
        match lent {
            Some((socket, line)) => {
                drop(out);
                batch.push(socket, line, i as u64);
                if batch.is_full() {
                    self.flush();
                }
            }
            None if routed.wakes_writer() => slot.deliver(&mut out, self.cap),
            None => {}
        }
        routed.overflowed()
    }

    /// Sends what the batch holds, each client's completion handled under its lock.
    fn flush(&mut self) {
        let (slots, cap) = (self.slots, self.cap);
        if let Some(batch) = self.batch.as_deref_mut() {
            batch.flush(|i, sent, line| slots[i as usize].sent(sent, line, cap));
        }
    }
}

/// Routes `msg` (of `stream`, serialised once into `line`) into the queues of `slots` and
/// delivers it, batched with io_uring if `batched` and it works on this thread (the batch sent
/// at the end); the clients whose queue it found full are counted in `overflows`.
fn route_all(
    slots: &[Arc<ClientSlot>],
    (stream, msg): (StreamKind, &ServerMessage),
    cap: usize,
    line: &mut Option<Arc<str>>,
    batched: bool,
    overflows: &AtomicU64,
) {
    uring::with_batch(batched, |batch| {
        let mut delivery = Delivery { slots, cap, batch };
        for i in 0..slots.len() {
            prefetch_slot(slots, i + 1);
            if delivery.route(i, stream, msg, line) {
                overflows.fetch_add(1, Ordering::Relaxed);
            }
        }
        delivery.flush();
    });
}

/// Clients from which a publish routes and writes half of them on a second thread (the
/// runtime's blocking pool): a large fan-out takes both cores, and its last client waits half
/// as long.
const SPLIT_FROM: usize = 128;

/// How long a publish waits for the helper of the one before (which never takes long: its
/// sends do not wait) before it goes on regardless.
const HELPER_LIMIT: Duration = Duration::from_secs(5);

/// The second half of a large fan-out, routed and delivered by the helper thread when it drops
/// it (so a task the runtime drops without running it, shutting down, delivers it too), once
/// the helper of the message before is done: each client's lines keep their order.
struct SecondHalf {
    slots: Arc<[Arc<ClientSlot>]>,
    from: usize,
    stream: StreamKind,
    msg: ServerMessage,
    /// The message serialised already.
    line: Option<Arc<str>>,
    cap: usize,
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
        let line = &mut self.line;
        route_all(slots, msg, self.cap, line, self.batched, &self.overflows);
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

/// The latest publish's helper: its baton, and the client list it goes through.
struct Helper {
    done: Arc<Baton>,
    slots: Arc<[Arc<ClientSlot>]>,
}

/// Asks the CPU to load the outbox of `slots[i]` (if any) while the current client's socket
/// is written: going through a thousand clients, the first touch of each outbox was a
/// third of the publisher's own time.
fn prefetch_slot(slots: &[Arc<ClientSlot>], i: usize) {
    #[cfg(target_arch = "x86_64")]
    if let Some(slot) = slots.get(i) {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        let at = std::ptr::from_ref(&slot.out).cast::<i8>();
        for line in (0..size_of::<Mutex<Outbox>>()).step_by(64) {
            // SAFETY: SSE is part of x86_64; a prefetch never faults, whatever the address.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(at.wrapping_add(line)) };
        }
    }
}

/// Locks `m`, a poisoned lock included (every value under the hub's locks stays consistent).
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// The connected clients, and the list the publisher goes through (made again after a change).
#[derive(Default)]
struct Clients {
    by_id: BTreeMap<u64, Arc<ClientSlot>>,
    list: Option<Arc<[Arc<ClientSlot>]>>,
}

/// What client tasks share: the clients' queues, the hello line, limits and counters.
pub struct Hub {
    clients: Mutex<Clients>,
    /// Clients that consume motion (kept as they change, not counted again).
    consumers: Mutex<u64>,
    /// Clients subscribed to each stream (by `stream_index`; kept with `consumers`): a
    /// message nobody subscribes to is not routed.
    subscribers: [AtomicU64; StreamKind::ALL.len()],
    next_id: AtomicU64,
    connected: AtomicU64,
    /// Connections held by each uid.
    per_uid: Mutex<HashMap<u32, usize>>,
    hello: String,
    limits: Mutex<Limits>,
    access: Mutex<Access>,
    control: mpsc::Sender<ControlRequest>,
    /// The last frame seen (seq, t), for an empty `poll`.
    last_frame: Mutex<(u64, f64)>,
    /// Lines that found a client's queue full (merged or dropped), all clients since start.
    overflows: Arc<AtomicU64>,
    /// The latest publish's helper, if it split one.
    helper: Mutex<Option<Helper>>,
    /// Who is there: the daemon opens and closes the camera, and exits when idle, by it.
    presence: watch::Sender<Presence>,
}

/// Who is connected, and who consumes motion.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Presence {
    /// Clients connected.
    pub clients: u64,
    /// Clients subscribed to scroll or motion (the camera's consumers among them).
    pub consumers: u64,
}

impl Hub {
    /// `control` receives the commands the daemon answers.
    pub fn new(
        hello: &ServerMessage,
        limits: Limits,
        access: Access,
        control: mpsc::Sender<ControlRequest>,
    ) -> Arc<Hub> {
        Arc::new(Hub {
            clients: Mutex::new(Clients::default()),
            consumers: Mutex::new(0),
            subscribers: Default::default(),
            next_id: AtomicU64::new(1),
            connected: AtomicU64::new(0),
            per_uid: Mutex::new(HashMap::new()),
            hello: hello.to_line(),
            limits: Mutex::new(limits),
            access: Mutex::new(access),
            control,
            last_frame: Mutex::new((0, 0.0)),
            overflows: Arc::default(),
            helper: Mutex::new(None),
            presence: watch::Sender::new(Presence::default()),
        })
    }

    /// Who is there now, and changes to it.
    pub fn presence(&self) -> watch::Receiver<Presence> {
        self.presence.subscribe()
    }

    /// Counts `slot` in or out of the consumers after its connection, a change of its
    /// subscription or its closing, and tells who is there now.
    pub(super) fn refresh_presence(&self, slot: &ClientSlot) {
        self.count(slot, true);
    }

    /// Counts the client of `slot` among the consumers and each stream's subscribers as it
    /// is now if `attached`, else (it is gone) among none.
    fn count(&self, slot: &ClientSlot, attached: bool) {
        let mut consumers = lock(&self.consumers);
        let mut out = slot.lock();
        let consumes = attached && out.consumes();
        if out.counted != consumes {
            out.counted = consumes;
            if consumes {
                *consumers += 1;
            } else {
                *consumers -= 1;
            }
        }
        let streams = if attached {
            out.streams
        } else {
            Default::default()
        };
        for (k, (&now, was)) in streams.iter().zip(&mut out.counted_streams).enumerate() {
            if now != *was {
                *was = now;
                let n = &self.subscribers[k];
                if now {
                    n.fetch_add(1, Ordering::Relaxed);
                } else {
                    n.fetch_sub(1, Ordering::Relaxed);
                }
            }
        }
        drop(out);
        let now = Presence {
            clients: self.clients(),
            consumers: *consumers,
        };
        self.presence
            .send_if_modified(|p| std::mem::replace(p, now) != now);
    }

    pub(super) fn limits(&self) -> Limits {
        *lock(&self.limits)
    }

    /// Applies new limits; connected clients get them from their next message on.
    pub fn set_limits(&self, limits: Limits) {
        *lock(&self.limits) = limits;
    }

    /// Applies a new allow-list; it is checked on each new connection.
    pub fn set_access(&self, access: Access) {
        *lock(&self.access) = access;
    }

    /// Whether the allow-lists let `peer` connect now.
    pub(super) fn may_connect(&self, peer: &Peer) -> bool {
        access::may_connect(&lock(&self.access), peer, access::own_uid())
    }

    /// What `peer` may do now (the control lists may change on SIGHUP).
    pub(super) fn role(&self, peer: &Peer) -> Role {
        access::role(&lock(&self.access), peer, access::own_uid())
    }

    /// The connections held now, all and `uid`'s.
    pub(super) fn load(&self, uid: u32) -> Load {
        Load {
            total: self.clients() as usize,
            of_uid: lock(&self.per_uid).get(&uid).copied().unwrap_or(0),
        }
    }

    /// Where the commands the daemon answers go.
    pub(super) fn control(&self) -> &mpsc::Sender<ControlRequest> {
        &self.control
    }

    /// The last frame routed (seq, t); (0, 0.0) before the first.
    pub(super) fn last_frame(&self) -> (u64, f64) {
        *lock(&self.last_frame)
    }

    /// Counts a new connection of `uid` in (at once, so that the next admission sees it) and
    /// gives it its id.
    pub(super) fn connect(&self, uid: u32) -> u64 {
        self.connected.fetch_add(1, Ordering::Relaxed);
        *lock(&self.per_uid).entry(uid).or_default() += 1;
        self.next_id.fetch_add(1, Ordering::Relaxed)
    }

    /// The outbox of connection `id`, `hello` queued, now routed to. Closing already if
    /// `stop` has fired (checked after it joins, so that `close_all` cannot miss it).
    pub(super) fn attach(&self, id: u64, stop: &CancellationToken) -> Arc<ClientSlot> {
        let slot = Arc::new(ClientSlot {
            out: Mutex::new(Outbox::default()),
            ready: Notify::new(),
            space: Notify::new(),
        });
        slot.lock()
            .queue
            .push_back(Item::Shared(self.hello.as_str().into()));
        let mut clients = lock(&self.clients);
        clients.by_id.insert(id, slot.clone());
        clients.list = None;
        drop(clients);
        if stop.is_cancelled() {
            slot.lock().closing = true;
        }
        self.refresh_presence(&slot);
        slot
    }

    /// Connection `id` of `uid` is gone.
    pub(super) fn detach(&self, id: u64, uid: u32) {
        let mut clients = lock(&self.clients);
        let slot = clients.by_id.remove(&id);
        clients.list = None;
        drop(clients);
        self.connected.fetch_sub(1, Ordering::Relaxed);
        let mut per_uid = lock(&self.per_uid);
        if let Some(n) = per_uid.get_mut(&uid) {
            *n -= 1;
            if *n == 0 {
                per_uid.remove(&uid);
            }
        }
        drop(per_uid);
        if let Some(slot) = slot {
            self.count(&slot, false);
        }
    }

    /// The connected clients' slots (one list shared until a client comes or goes).
    fn slots(&self) -> Arc<[Arc<ClientSlot>]> {
        let mut clients = lock(&self.clients);
        let clients = &mut *clients;
        clients
            .list
            .get_or_insert_with(|| clients.by_id.values().cloned().collect())
            .clone()
    }

    /// Routes a pipeline message to every subscribed client. Never waits for a client.
    pub fn publish(&self, msg: &ServerMessage) {
        let Some(stream) = msg.stream() else {
            return;
        };
        self.publish_as(stream, msg);
    }

    /// Routes `msg` to the clients subscribed to `stream`, whatever its own kind.
    pub fn publish_as(&self, stream: StreamKind, msg: &ServerMessage) {
        match msg {
            ServerMessage::Motion(m) => *lock(&self.last_frame) = (m.seq, m.t),
            ServerMessage::Scroll(s) => *lock(&self.last_frame) = (s.seq, s.t),
            _ => {}
        }
        if self.subscribers(stream) == 0 {
            return;
        }
        let limits = self.limits();
        let cap = limits.client_queue;
        let batched = limits.io_uring == IoUringMode::Auto;
        let mut line: Option<Arc<str>> = None;
        let slots = self.slots();
        let helper = (slots.len() >= SPLIT_FROM)
            .then(tokio::runtime::Handle::try_current)
            .and_then(Result::ok);
        let after = self.after_helper(&slots, helper.is_some());
        // Split: the second half routed and written by the helper meanwhile, the first here.
        let mine = match helper {
            None => slots.len(),
            Some(pool) => self.hand_over(
                &pool,
                &slots,
                (stream, msg),
                &mut line,
                (cap, batched),
                after,
            ),
        };
        route_all(
            &slots[..mine],
            (stream, msg),
            cap,
            &mut line,
            batched,
            &self.overflows,
        );
    }

    /// Gives the second half of `slots` to a helper on `pool` (routing `msg`, serialised once
    /// into `line`, with the queue size and batching of `how`, after the helper `after`):
    /// where the publisher's own half ends.
    fn hand_over(
        &self,
        pool: &tokio::runtime::Handle,
        slots: &Arc<[Arc<ClientSlot>]>,
        (stream, msg): (StreamKind, &ServerMessage),
        line: &mut Option<Arc<str>>,
        (cap, batched): (usize, bool),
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
            overflows: self.overflows.clone(),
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
    fn after_helper(&self, slots: &Arc<[Arc<ClientSlot>]>, splits: bool) -> Option<Arc<Baton>> {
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

    /// Queues `msg` for every connected client, subscribed or not (the goodbye).
    pub fn tell_everyone(&self, msg: &ServerMessage) {
        // After every line published so far.
        self.settle();
        for slot in self.slots().iter() {
            slot.push_own(msg);
        }
    }

    /// Asks every client's writer to deliver what is queued and close.
    pub fn close_all(&self) {
        for slot in self.slots().iter() {
            slot.lock().closing = true;
            slot.ready.notify_one();
        }
    }

    /// Clients counted as subscribed to `stream`.
    fn subscribers(&self, stream: StreamKind) -> u64 {
        self.subscribers[stream_index(stream)].load(Ordering::Relaxed)
    }

    /// Clients connected now.
    pub fn clients(&self) -> u64 {
        self.connected.load(Ordering::Relaxed)
    }

    /// Lines queued for all clients now (for memory accounting).
    pub fn queued(&self) -> usize {
        self.slots().iter().map(|s| s.lock().queue.len()).sum()
    }

    /// How many times routing a line found a client's queue full (the scroll delta merged,
    /// or the motion or status line dropped), all clients since start, gone ones included.
    pub fn overflows(&self) -> u64 {
        self.overflows.load(Ordering::Relaxed)
    }

    /// The same count per connected client, by connection number (1 for the first client
    /// accepted, counting refused connections out).
    pub fn client_overflows(&self) -> BTreeMap<u64, u64> {
        lock(&self.clients)
            .by_id
            .iter()
            .map(|(id, slot)| (*id, slot.lock().overflows))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scroll(seq: u64, dx: f64, dy: f64) -> ServerMessage {
        ServerMessage::Scroll(protocol::Scroll {
            seq,
            t: seq as f64 / 30.0,
            dx,
            dy,
            first_seq: None,
            merged: None,
        })
    }

    fn motion(seq: u64) -> ServerMessage {
        ServerMessage::Motion(protocol::Motion {
            seq,
            t: seq as f64 / 30.0,
            vx: 1.0,
            vy: 0.0,
            rotation: 0.0,
            zoom: 0.0,
            tracked: 40,
            quality: 1.0,
            spread: 0.0,
            se: None,
            state: protocol::State::Tracking,
        })
    }

    fn status(state: protocol::State) -> ServerMessage {
        ServerMessage::Status(protocol::Status {
            state,
            seq: None,
            t: None,
            reason: None,
            snapshot: None,
        })
    }

    fn subscribed(streams: &[StreamKind]) -> Outbox {
        let mut out = Outbox::default();
        out.subscribe(streams, ScrollMode::Stream);
        out
    }

    fn route(out: &mut Outbox, msg: &ServerMessage, cap: usize) -> Routed {
        out.route(msg.stream().unwrap(), msg, cap, &mut None)
    }

    /// The queue as parsed messages.
    fn lines(out: &Outbox) -> Vec<ServerMessage> {
        out.queue
            .iter()
            .map(|i| serde_json::from_slice(i.as_bytes()).unwrap())
            .collect()
    }

    fn zoom(seq: u64, factor: f64) -> ServerMessage {
        ServerMessage::Zoom(protocol::Zoom {
            seq,
            t: seq as f64 / 30.0,
            factor,
        })
    }

    #[test]
    fn a_full_queue_merges_zoom_by_multiplying_and_rolls_by_summing() {
        let mut out = subscribed(&[StreamKind::Zoom, StreamKind::Rotate]);
        assert!(out.consumes(), "a zoom client keeps the camera open");
        assert_eq!(route(&mut out, &zoom(1, 1.1), 1), Routed::Queued);
        assert_eq!(route(&mut out, &zoom(2, 1.2), 1), Routed::Merged);
        let roll = |seq, rotation| {
            ServerMessage::Rotate(protocol::Rotate {
                seq,
                t: 0.1,
                rotation,
            })
        };
        assert_eq!(route(&mut out, &roll(2, 0.01), 1), Routed::Merged);
        // Room again, but the merged factor is older: it keeps merging, in order.
        assert_eq!(route(&mut out, &zoom(3, 0.5), 8), Routed::Merged);
        assert_eq!(route(&mut out, &roll(3, -0.03), 8), Routed::Merged);
        out.flush_lag();
        let got = lines(&out);
        assert_eq!(got.len(), 4, "{got:?}");
        assert_eq!(got[0], zoom(1, 1.1));
        assert!(matches!(got[1], ServerMessage::Lagged(_)), "{got:?}");
        let ServerMessage::Zoom(z) = &got[2] else {
            panic!("{:?}", got[2]);
        };
        assert!((z.factor - 1.2 * 0.5).abs() < 1e-12 && z.seq == 3, "{z:?}");
        let ServerMessage::Rotate(r) = &got[3] else {
            panic!("{:?}", got[3]);
        };
        assert!((r.rotation + 0.02).abs() < 1e-12 && r.seq == 3, "{r:?}");
        assert!(!subscribed(&[StreamKind::Status]).consumes());
    }

    #[test]
    fn a_full_queue_merges_scroll_into_its_exact_sum() {
        let mut out = subscribed(&[StreamKind::Scroll]);
        assert_eq!(route(&mut out, &scroll(1, 1.0, 2.0), 1), Routed::Queued);
        assert_eq!(route(&mut out, &scroll(2, 0.25, -3.0), 1), Routed::Merged);
        assert_eq!(route(&mut out, &scroll(3, 0.5, 1.5), 1), Routed::Merged);
        assert_eq!(out.queue.len(), 1);
        assert_eq!(out.overflows, 2);
        out.flush_lag();
        let got = lines(&out);
        assert_eq!(got[0], scroll(1, 1.0, 2.0));
        assert_eq!(
            got[1],
            ServerMessage::Lagged(protocol::Lagged {
                motion_dropped: 0,
                status_dropped: 0,
                scroll_merged: 2,
            })
        );
        let ServerMessage::Scroll(merged) = &got[2] else {
            panic!("{:?}", got[2]);
        };
        assert_eq!((merged.dx, merged.dy), (0.25 + 0.5, -3.0 + 1.5));
        assert_eq!(
            (merged.first_seq, merged.seq, merged.merged),
            (Some(2), 3, Some(2))
        );
        assert_eq!(got.len(), 3);
    }

    #[test]
    fn a_merged_sum_keeps_merging_until_the_writer_takes_it() {
        let mut out = subscribed(&[StreamKind::Scroll]);
        route(&mut out, &scroll(1, 1.0, 0.0), 1);
        route(&mut out, &scroll(2, 1.0, 0.0), 1);
        // The queue has room again (the limit grew), but the sum is older than the new delta.
        assert_eq!(route(&mut out, &scroll(3, 1.0, 0.0), 8), Routed::Merged);
        assert_eq!(out.overflows, 2);
        out.flush_lag();
        assert_eq!(route(&mut out, &scroll(4, 1.0, 0.0), 8), Routed::Queued);
    }

    #[test]
    fn a_full_queue_drops_motion_and_counts_it() {
        let mut out = subscribed(&[StreamKind::Motion, StreamKind::Scroll]);
        assert_eq!(route(&mut out, &motion(1), 2), Routed::Queued);
        assert_eq!(route(&mut out, &motion(2), 2), Routed::Queued);
        for seq in 3..8 {
            assert_eq!(route(&mut out, &motion(seq), 2), Routed::Dropped);
        }
        assert_eq!(route(&mut out, &scroll(8, 4.0, 0.0), 2), Routed::Merged);
        assert_eq!(out.overflows, 6);
        out.flush_lag();
        let got = lines(&out);
        assert_eq!(got.len(), 4);
        assert_eq!(
            got[2],
            ServerMessage::Lagged(protocol::Lagged {
                motion_dropped: 5,
                status_dropped: 0,
                scroll_merged: 1,
            })
        );
        // The counters start again after a notice.
        out.flush_lag();
        assert_eq!(out.queue.len(), 4);
    }

    #[test]
    fn status_goes_after_the_merged_scroll_and_has_a_reserve() {
        let mut out = subscribed(&[StreamKind::Scroll, StreamKind::Status]);
        route(&mut out, &scroll(1, 1.0, 0.0), 1);
        route(&mut out, &scroll(2, 2.0, 0.0), 1);
        assert_eq!(
            route(&mut out, &status(protocol::State::Ended), 1),
            Routed::Queued
        );
        let got = lines(&out);
        assert!(matches!(got[1], ServerMessage::Lagged(_)), "{got:?}");
        assert!(matches!(got[2], ServerMessage::Scroll(_)), "{got:?}");
        assert_eq!(got[3], status(protocol::State::Ended));
        // The reserve fills, then status lines are dropped and counted too.
        let cap = 1;
        while out.queue.len() < cap + STATUS_RESERVE {
            assert_eq!(
                route(&mut out, &status(protocol::State::Lost), cap),
                Routed::Queued
            );
        }
        assert_eq!(
            route(&mut out, &status(protocol::State::Tracking), cap),
            Routed::Dropped
        );
        assert_eq!(out.overflows, 2);
        assert_eq!(out.take_lag().len(), 1);
    }

    #[test]
    fn accumulate_mode_sums_without_queueing() {
        let mut out = subscribed(&[StreamKind::Scroll]);
        out.mode = ScrollMode::Accumulate;
        for seq in 1..=4 {
            assert_eq!(
                route(&mut out, &scroll(seq, 0.5, -1.0), 1),
                Routed::Accumulated
            );
        }
        assert!(out.queue.is_empty());
        assert_eq!(out.overflows, 0);
        let ServerMessage::Scroll(sum) = out.accumulated.unwrap().message() else {
            unreachable!()
        };
        assert_eq!((sum.dx, sum.dy, sum.merged), (2.0, -4.0, Some(4)));
    }

    #[test]
    fn unsubscribed_and_closing_clients_get_nothing() {
        let mut out = subscribed(&[StreamKind::Status]);
        assert_eq!(route(&mut out, &motion(1), 0), Routed::Skipped);
        out.closing = true;
        assert_eq!(
            route(&mut out, &status(protocol::State::Lost), 0),
            Routed::Skipped
        );
        assert!(out.queue.is_empty());
    }

    #[test]
    fn the_hub_counts_overflows_per_client_and_in_total() {
        let hub = hub(limits(8, 1));
        let stop = CancellationToken::new();
        let (a, b) = (hub.connect(7), hub.connect(7));
        assert_eq!(hub.load(7).of_uid, 2);
        let (sa, sb) = (hub.attach(a, &stop), hub.attach(b, &stop));
        sa.lock()
            .subscribe(&[StreamKind::Motion], ScrollMode::Stream);
        sb.lock()
            .subscribe(&[StreamKind::Scroll], ScrollMode::Stream);
        hub.refresh_presence(&sa);
        hub.refresh_presence(&sb);
        // Each queue holds `hello` already: it is full.
        for seq in 1..=3 {
            hub.publish(&motion(seq));
            hub.publish(&scroll(seq, 1.0, 1.0));
        }
        assert_eq!(hub.overflows(), 6);
        assert_eq!(hub.client_overflows(), BTreeMap::from([(a, 3), (b, 3)]));
        assert_eq!(hub.queued(), 2);
        hub.detach(a, 7);
        assert_eq!(hub.client_overflows(), BTreeMap::from([(b, 3)]));
        assert_eq!((hub.overflows(), hub.clients()), (6, 1));
        assert_eq!(
            hub.load(7),
            Load {
                total: 1,
                of_uid: 1
            }
        );
        hub.detach(b, 7);
        assert_eq!(
            hub.load(7),
            Load {
                total: 0,
                of_uid: 0
            }
        );
    }

    /// A hub with `limits` (its control channel's receiver dropped: no command is passed on).
    fn hub(limits: Limits) -> Arc<Hub> {
        let (tx, _rx) = mpsc::channel(1);
        Hub::new(
            &status(protocol::State::Starting),
            limits,
            Access::default(),
            tx,
        )
    }

    /// Hub limits for `clients` clients with queues of `queue` lines.
    fn limits(clients: usize, queue: usize) -> Limits {
        Limits {
            max_line: 4096,
            client_queue: queue,
            max_clients: clients,
            max_requests_per_second: 100,
            max_clients_per_uid: clients,
            reserved_slots: 0,
            idle_timeout: std::time::Duration::from_secs(10),
            io_uring: Default::default(),
        }
    }

    /// A hub with `n` clients subscribed to motion, in the order the publisher goes through
    /// them (the order they attached in).
    struct Fleet {
        hub: Arc<Hub>,
        stop: CancellationToken,
        clients: Vec<(u64, Arc<ClientSlot>)>,
    }

    impl Fleet {
        fn new(n: usize) -> Fleet {
            let hub = hub(limits(400, 100));
            let mut fleet = Fleet {
                hub,
                stop: CancellationToken::new(),
                clients: Vec::new(),
            };
            for _ in 0..n {
                fleet.attach();
            }
            fleet
        }

        fn attach(&mut self) {
            let id = self.hub.connect(7);
            let slot = self.hub.attach(id, &self.stop);
            slot.lock()
                .subscribe(&[StreamKind::Motion], ScrollMode::Stream);
            self.hub.refresh_presence(&slot);
            self.clients.push((id, slot));
        }

        /// The motion seqs queued for the client at `i`, and whether a goodbye is last.
        fn seqs(&self, i: usize) -> (Vec<u64>, bool) {
            let got = lines(&self.clients[i].1.lock());
            let seqs = got
                .iter()
                .filter_map(|m| match m {
                    ServerMessage::Motion(m) => Some(m.seq),
                    _ => None,
                })
                .collect();
            let ended = matches!(got.last(), Some(ServerMessage::Status(s)) if s.state == protocol::State::Ended);
            (seqs, ended)
        }
    }

    fn runtime() -> tokio::runtime::Runtime {
        tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .build()
            .unwrap()
    }

    #[test]
    fn the_goodbye_goes_after_the_lines_a_fan_out_helper_still_holds() {
        let rt = runtime();
        let fleet = Fleet::new(SPLIT_FROM + 20);
        let half = fleet.clients.len() / 2;
        // The helper's first client is held: its whole half waits.
        let held = fleet.clients[half].1.lock();
        let hub = fleet.hub.clone();
        let handle = rt.handle().clone();
        let publisher = std::thread::spawn(move || {
            let _rt = handle.enter();
            hub.publish(&motion(1));
            hub.tell_everyone(&status(protocol::State::Ended));
        });
        std::thread::sleep(Duration::from_millis(100));
        drop(held);
        publisher.join().unwrap();
        for i in 0..fleet.clients.len() {
            assert_eq!(fleet.seqs(i), (vec![1], true), "client {i}");
        }
    }

    #[test]
    fn a_client_that_moves_between_the_halves_keeps_its_lines_in_order() {
        let rt = runtime();
        for round in 0..5 {
            // An odd count: one client more moves the split by one, so that the helper's
            // first client is the publisher's last the next time.
            let fleet = Fleet::new(SPLIT_FROM + 21);
            let moved = fleet.clients.len() / 2;
            let held = fleet.clients[moved].1.lock();
            let (hub, stop) = (fleet.hub.clone(), fleet.stop.clone());
            let handle = rt.handle().clone();
            let publisher = std::thread::spawn(move || {
                let _rt = handle.enter();
                hub.publish(&motion(1));
                // A client more: the list changes, and splits one further on.
                let id = hub.connect(7);
                let newest = hub.attach(id, &stop);
                newest
                    .lock()
                    .subscribe(&[StreamKind::Motion], ScrollMode::Stream);
                hub.refresh_presence(&newest);
                hub.publish(&motion(2));
            });
            std::thread::sleep(Duration::from_millis(50));
            drop(held);
            publisher.join().unwrap();
            fleet.hub.settle();
            let (seqs, _) = fleet.seqs(moved);
            assert_eq!(seqs, vec![1, 2], "round {round}: the client that moved");
        }
    }

    #[test]
    fn each_streams_subscribers_are_counted_as_they_subscribe_change_and_leave() {
        let mut fleet = Fleet::new(3);
        let hub = fleet.hub.clone();
        let count = |s| hub.subscribers(s);
        assert_eq!(
            (count(StreamKind::Motion), count(StreamKind::Scroll)),
            (3, 0)
        );
        let (a, slot) = fleet.clients.remove(0);
        slot.lock().subscribe(
            &[StreamKind::Scroll, StreamKind::Status],
            ScrollMode::Stream,
        );
        hub.refresh_presence(&slot);
        let now = [StreamKind::Motion, StreamKind::Scroll, StreamKind::Status].map(count);
        assert_eq!(now, [2, 1, 1]);
        // Nobody takes zoom: a zoom step is not routed, and nothing is queued for it.
        hub.publish(&zoom(1, 1.1));
        assert!(fleet.clients.iter().all(|(_, s)| s.lock().queue.len() == 1));
        hub.detach(a, 7);
        let (b, slot) = fleet.clients.remove(0);
        slot.lock().unsubscribe();
        hub.refresh_presence(&slot);
        hub.detach(b, 7);
        let now = [StreamKind::Motion, StreamKind::Scroll, StreamKind::Status].map(count);
        assert_eq!(now, [1, 0, 0]);
        // The one left still gets motion.
        hub.publish(&motion(1));
        assert_eq!(fleet.seqs(0).0, vec![1]);
    }
}
