//! One client's outbox (pure): its subscription, its bounded queue of lines, and what happens
//! when the queue is full. Routing never waits for a client: a full queue merges the client's
//! scroll deltas into one exact sum (seq range kept), multiplies its zoom steps, sums its rolls,
//! drops its motion lines and counts them; the client then gets a `lagged` notice before the
//! merged lines. Status lines have a reserve beyond the queue; when even that is full they are
//! dropped and counted too. Accumulate mode sums scroll until the client polls.
//!
//! Nothing here touches a socket: delivery is `client.rs` (and `batched.rs`).

use crate::protocol::{self, ScrollMode, ServerMessage, StreamKind};
use std::collections::VecDeque;
use std::sync::Arc;

/// Status lines a lagging client may still queue beyond its queue (state changes are rare
/// and worth more than motion).
const STATUS_RESERVE: usize = 64;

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

/// A line waiting for a client's writer.
pub(in crate::server) enum Item {
    /// The same line for every client (serialised once).
    Shared(Arc<str>),
    /// A line for this client only (a reply, a `lagged` notice, a merged scroll).
    Own(String),
}

impl Item {
    pub(in crate::server) fn as_bytes(&self) -> &[u8] {
        match self {
            Item::Shared(l) => l.as_bytes(),
            Item::Own(l) => l.as_bytes(),
        }
    }
}

/// What routing one line did for one client.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(in crate::server) enum Routed {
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
    pub(in crate::server) fn wakes_writer(self) -> bool {
        matches!(self, Routed::Queued | Routed::Merged)
    }

    /// Whether the line found the client's queue full.
    pub(in crate::server) fn overflowed(self) -> bool {
        matches!(self, Routed::Merged | Routed::Dropped)
    }
}

/// One client's subscription and pending output.
#[derive(Default)]
pub(in crate::server) struct Outbox {
    streams: [bool; StreamKind::ALL.len()],
    mode: ScrollMode,
    pub(in crate::server) queue: VecDeque<Item>,
    /// Deltas merged while the queue was full; delivered (after a `lagged`) when it drains.
    merged: Option<ScrollSum>,
    /// Zoom steps merged (factors multiplied) and rolls merged (angles summed) while the
    /// queue was full; delivered after the merged scroll.
    zoom_merged: Option<protocol::Zoom>,
    rotate_merged: Option<protocol::Rotate>,
    motion_dropped: u64,
    status_dropped: u64,
    /// Lines that found the queue full (merged or dropped), since the client connected.
    pub(in crate::server) overflows: u64,
    /// Accumulate mode: deltas summed until `poll`.
    accumulated: Option<ScrollSum>,
    /// Write what is queued, then close.
    pub(in crate::server) closing: bool,
    /// Replies (and other lines of this client's own) queued since the writer last took the
    /// queue: the reader reads no more requests while they are many.
    pub(in crate::server) own: usize,
}

/// The place of stream `s` in per-stream arrays.
pub(in crate::server) fn stream_index(s: StreamKind) -> usize {
    match s {
        StreamKind::Scroll => 0,
        StreamKind::Motion => 1,
        StreamKind::Status => 2,
        StreamKind::Zoom => 3,
        StreamKind::Rotate => 4,
    }
}

impl Outbox {
    pub(in crate::server) fn subscribed(&self, s: StreamKind) -> bool {
        self.streams[stream_index(s)]
    }

    /// Whether this client consumes motion: subscribed to scroll, motion, zoom or rotate (in
    /// either mode). Such a client keeps the camera open.
    pub(in crate::server) fn consumes(&self) -> bool {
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
    pub(in crate::server) fn subscribe(&mut self, streams: &[StreamKind], mode: ScrollMode) {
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

    /// Queues a line of this client's own (a reply, an error).
    pub(in crate::server) fn push_own(&mut self, msg: &ServerMessage) {
        self.queue.push_back(Item::Own(msg.to_line()));
        self.own += 1;
    }

    pub(in crate::server) fn unsubscribe(&mut self) {
        self.streams = [false; StreamKind::ALL.len()];
    }

    /// The streams subscribed to, in the protocol's order.
    pub(in crate::server) fn subscriptions(&self) -> Vec<StreamKind> {
        StreamKind::ALL
            .into_iter()
            .filter(|s| self.subscribed(*s))
            .collect()
    }

    /// Whether the client may `poll`: subscribed to scroll in accumulate mode.
    pub(in crate::server) fn polling(&self) -> bool {
        self.mode == ScrollMode::Accumulate && self.subscribed(StreamKind::Scroll)
    }

    /// Accumulate mode: the sum since the last `poll`, if any delta came.
    pub(in crate::server) fn take_accumulated(&mut self) -> Option<ServerMessage> {
        self.accumulated.take().map(|acc| acc.message())
    }

    /// What the writer is to write now, and whether it is to close after. The lag since the
    /// queue filled is newer than everything queued: it goes last.
    pub(in crate::server) fn take_batch(&mut self) -> (VecDeque<Item>, bool) {
        self.own = 0;
        self.flush_lag();
        (std::mem::take(&mut self.queue), self.closing)
    }

    pub(in crate::server) fn lagging(&self) -> bool {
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
    pub(in crate::server) fn flush_lag(&mut self) {
        if self.lagging() {
            let items = self.take_lag();
            self.queue.extend(items);
        }
    }

    /// Routes `msg` (of `stream`) into this client's queue of `cap` lines; `line` is the
    /// message serialised, made by the first client that queues it and shared by the others.
    /// Never waits: a full queue merges scroll and drops the rest (status lines have a
    /// reserve of their own first).
    pub(in crate::server) fn route(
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

    /// What routing `msg` does for this client, merged or counted already, but not queued.
    pub(in crate::server) fn decide(
        &mut self,
        stream: StreamKind,
        msg: &ServerMessage,
        cap: usize,
    ) -> Routed {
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

#[cfg(test)]
pub(in crate::server) mod tests {
    use super::*;

    pub(in crate::server) fn scroll(seq: u64, dx: f64, dy: f64) -> ServerMessage {
        ServerMessage::Scroll(protocol::Scroll {
            seq,
            t: seq as f64 / 30.0,
            dx,
            dy,
            first_seq: None,
            merged: None,
        })
    }

    pub(in crate::server) fn motion(seq: u64) -> ServerMessage {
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

    pub(in crate::server) fn status(state: protocol::State) -> ServerMessage {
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
    pub(in crate::server) fn lines(out: &Outbox) -> Vec<ServerMessage> {
        out.queue
            .iter()
            .map(|i| serde_json::from_slice(i.as_bytes()).unwrap())
            .collect()
    }

    pub(in crate::server) fn zoom(seq: u64, factor: f64) -> ServerMessage {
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
}
