//! The clients as the server knows them: who is connected (by connection, by uid), who
//! consumes motion ([`Presence`]: the daemon opens the camera and exits when idle by it), the
//! limits and access rules in force, the commands passed on to the daemon, and the entry of the
//! fan-out ([`Hub::publish`]: every message to every subscribed client, never waiting for
//! one; `fanout/`).

use super::access::{self, Peer, Role};
use super::fairness::{self, Held, Load};
use super::fanout::outbox::{Item, stream_index};
use super::fanout::{ClientSlot, Fanout};
use crate::config::{Access, IoUringMode, Limits};
use crate::protocol::{ClientCommand, ServerMessage, StreamKind};
use std::collections::{BTreeMap, HashMap};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use tokio::sync::{mpsc, oneshot, watch};
use tokio_util::sync::CancellationToken;

/// A request the daemon answers (everything but subscriptions and `poll`).
pub struct ControlRequest {
    pub command: ClientCommand,
    pub reply: oneshot::Sender<ServerMessage>,
}

/// Locks `m`, a poisoned lock included (every value under the hub's locks stays consistent).
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// The connected clients, and the list the publisher goes through (made again after a change).
#[derive(Default)]
struct Clients {
    by_id: BTreeMap<u64, Member>,
    list: Option<Arc<[Arc<ClientSlot>]>>,
}

/// One connected client: its slot, who it is and the role it was admitted with (a reload
/// checks them again).
struct Member {
    slot: Arc<ClientSlot>,
    peer: Peer,
    role: Role,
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
    /// How many times the rules changed (a connection admitted under older ones is checked
    /// again when it attaches).
    rules: AtomicU64,
    control: mpsc::Sender<ControlRequest>,
    /// The last frame seen (seq, t), for an empty `poll`.
    last_frame: Mutex<(u64, f64)>,
    /// Lines that found a client's queue full (merged or dropped), all clients since start.
    overflows: Arc<AtomicU64>,
    /// How messages reach the clients.
    fanout: Fanout,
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
            rules: AtomicU64::new(0),
            control,
            last_frame: Mutex::new((0, 0.0)),
            overflows: Arc::default(),
            fanout: Fanout::default(),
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
        let mut guard = slot.lock();
        let c = &mut *guard;
        let consumes = attached && c.out.consumes();
        if c.counted.consumer != consumes {
            c.counted.consumer = consumes;
            if consumes {
                *consumers += 1;
            } else {
                *consumers -= 1;
            }
        }
        for s in StreamKind::ALL {
            let now = attached && c.out.subscribed(s);
            let was = &mut c.counted.streams[stream_index(s)];
            if now != *was {
                *was = now;
                let n = &self.subscribers[stream_index(s)];
                if now {
                    n.fetch_add(1, Ordering::Relaxed);
                } else {
                    n.fetch_sub(1, Ordering::Relaxed);
                }
            }
        }
        drop(guard);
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

    /// Applies new limits and access rules (a reload): connected clients get the limits from
    /// their next message on; the connections whose uid lost its place or its role, or that
    /// are beyond their uid's new share, get a `revoked` error and are closed.
    pub fn set_rules(&self, limits: Limits, access: Access) {
        *lock(&self.limits) = limits;
        *lock(&self.access) = access;
        self.rules.fetch_add(1, Ordering::SeqCst);
        self.recheck();
    }

    /// The rules' generation, for a newcomer admitted under them ([`Hub::attach`]).
    pub(super) fn rules(&self) -> u64 {
        self.rules.load(Ordering::SeqCst)
    }

    /// Checks every connection against the rules in force: each one they no longer admit is
    /// told why and closed; one line per uid says how many.
    fn recheck(&self) {
        let (slots, held): (Vec<Arc<ClientSlot>>, Vec<Held>) = {
            let access = lock(&self.access);
            let own = access::own_uid();
            lock(&self.clients)
                .by_id
                .values()
                .map(|m| {
                    let held = Held {
                        uid: m.peer.uid,
                        admitted: m.role,
                        may_connect: access::may_connect(&access, &m.peer, own),
                        role: access::role(&access, &m.peer, own),
                    };
                    (m.slot.clone(), held)
                })
                .unzip()
        };
        let verdicts = fairness::recheck(&held, &self.limits());
        let mut closed: BTreeMap<u32, (usize, String)> = BTreeMap::new();
        for (slot, why) in slots.iter().zip(verdicts) {
            let Some(why) = why else { continue };
            let (code, message) = why.reply();
            slot.close_with(&ServerMessage::error(code, message.clone()));
            self.refresh_presence(slot);
            let told = closed.entry(why.uid()).or_default();
            told.0 += 1;
            told.1 = message;
        }
        for (uid, (n, why)) in closed {
            tracing::info!(
                uid,
                connections = n,
                "reload: closed {n} connections: {why}"
            );
        }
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

    /// The slot of connection `id` of `peer` (admitted as `role` under the rules of
    /// generation `rules`), `hello` queued, now routed to. Closing already if `stop` has fired
    /// (checked after it joins, so that `close_all` cannot miss it); checked again if the rules
    /// changed since its admission (so that a reload cannot miss it either).
    pub(super) fn attach(
        &self,
        id: u64,
        (peer, role, rules): (&Peer, Role, u64),
        stop: &CancellationToken,
    ) -> Arc<ClientSlot> {
        let slot = Arc::new(ClientSlot::new(Item::Shared(self.hello.as_str().into())));
        let member = Member {
            slot: slot.clone(),
            peer: peer.clone(),
            role,
        };
        let mut clients = lock(&self.clients);
        clients.by_id.insert(id, member);
        clients.list = None;
        drop(clients);
        if stop.is_cancelled() {
            slot.lock().out.closing = true;
        }
        self.refresh_presence(&slot);
        if self.rules() != rules {
            self.recheck();
        }
        slot
    }

    /// Connection `id` of `uid` is gone.
    pub(super) fn detach(&self, id: u64, uid: u32) {
        let mut clients = lock(&self.clients);
        let slot = clients.by_id.remove(&id).map(|m| m.slot);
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
            .get_or_insert_with(|| clients.by_id.values().map(|m| m.slot.clone()).collect())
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
        let how = (limits.client_queue, limits.io_uring == IoUringMode::Auto);
        let slots = self.slots();
        self.fanout
            .publish(&slots, (stream, msg), how, &self.overflows);
    }

    /// Queues `msg` for every connected client, subscribed or not (the goodbye).
    pub fn tell_everyone(&self, msg: &ServerMessage) {
        // After every line published so far.
        self.fanout.settle();
        for slot in self.slots().iter() {
            slot.push_own(msg);
        }
    }

    /// Asks every client's writer to deliver what is queued and close.
    pub fn close_all(&self) {
        for slot in self.slots().iter() {
            slot.lock().out.closing = true;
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
        self.slots().iter().map(|s| s.lock().out.queue.len()).sum()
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
            .map(|(id, m)| (*id, m.slot.lock().out.overflows))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::{self, ScrollMode};
    use crate::server::fanout::outbox::tests::{lines, motion, scroll, status, zoom};
    #[cfg(feature = "fast-fanout")]
    use {crate::server::fanout::SPLIT_FROM, std::time::Duration};

    #[test]
    fn the_hub_counts_overflows_per_client_and_in_total() {
        let hub = hub(limits(8, 1));
        let stop = CancellationToken::new();
        let (a, b) = (hub.connect(7), hub.connect(7));
        assert_eq!(hub.load(7).of_uid, 2);
        let (sa, sb) = (attach(&hub, a, 7, &stop), attach(&hub, b, 7, &stop));
        sa.lock()
            .out
            .subscribe(&[StreamKind::Motion], ScrollMode::Stream);
        sb.lock()
            .out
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

    /// Attaches connection `id` of a reader of `uid`.
    fn attach(hub: &Hub, id: u64, uid: u32, stop: &CancellationToken) -> Arc<ClientSlot> {
        let peer = Peer::kernel(uid, uid, &[]);
        hub.attach(id, (&peer, Role::Read, hub.rules()), stop)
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
            let slot = attach(&self.hub, id, 7, &self.stop);
            slot.lock()
                .out
                .subscribe(&[StreamKind::Motion], ScrollMode::Stream);
            self.hub.refresh_presence(&slot);
            self.clients.push((id, slot));
        }

        /// The motion seqs queued for the client at `i`, and whether a goodbye is last.
        fn seqs(&self, i: usize) -> (Vec<u64>, bool) {
            let got = lines(&self.clients[i].1.lock().out);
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

    #[cfg(feature = "fast-fanout")]
    fn runtime() -> tokio::runtime::Runtime {
        tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .build()
            .unwrap()
    }

    #[cfg(feature = "fast-fanout")]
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

    #[cfg(feature = "fast-fanout")]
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
                let newest = attach(&hub, id, 7, &stop);
                newest
                    .lock()
                    .out
                    .subscribe(&[StreamKind::Motion], ScrollMode::Stream);
                hub.refresh_presence(&newest);
                hub.publish(&motion(2));
            });
            std::thread::sleep(Duration::from_millis(50));
            drop(held);
            publisher.join().unwrap();
            fleet.hub.fanout.settle();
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
        slot.lock().out.subscribe(
            &[StreamKind::Scroll, StreamKind::Status],
            ScrollMode::Stream,
        );
        hub.refresh_presence(&slot);
        let now = [StreamKind::Motion, StreamKind::Scroll, StreamKind::Status].map(count);
        assert_eq!(now, [2, 1, 1]);
        // Nobody takes zoom: a zoom step is not routed, and nothing is queued for it.
        hub.publish(&zoom(1, 1.1));
        assert!(
            fleet
                .clients
                .iter()
                .all(|(_, s)| s.lock().out.queue.len() == 1)
        );
        hub.detach(a, 7);
        let (b, slot) = fleet.clients.remove(0);
        slot.lock().out.unsubscribe();
        hub.refresh_presence(&slot);
        hub.detach(b, 7);
        let now = [StreamKind::Motion, StreamKind::Scroll, StreamKind::Status].map(count);
        assert_eq!(now, [1, 0, 0]);
        // The one left still gets motion.
        hub.publish(&motion(1));
        assert_eq!(fleet.seqs(0).0, vec![1]);
    }
}
