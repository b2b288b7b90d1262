//! The Unix-socket server: one tokio task per client, JSON lines both ways.
//!
//! Each message from the pipeline is serialised once and routed into every subscribed client's
//! own bounded queue, and written at once (without waiting) when the client's socket has room;
//! a writer per client drains what it had no room for. Nothing here ever waits for a client:
//! when a client falls behind, its scroll deltas are merged into one exact sum (seq range
//! kept), its motion lines are dropped and counted, and it gets a `lagged` notice before the
//! merged `scroll`. Commands that concern the daemon (status, pause, settings...) are passed to
//! it over a channel; subscriptions and `poll` are answered here.
//!
//! - `listener`: binding the socket file (or taking systemd's listener), unlinking it.
//! - `hub`: who is connected and consumes motion, the limits and rules in force, the entry of
//!   the fan-out ([`Hub`]).
//! - `fanout`: every message to every subscribed client: each client's outbox (pure: queue,
//!   exact merge, lag) and its delivery (written at once when the socket has room, else by the
//!   client's writer; batched and split over two threads with the `fast-fanout` feature).
//! - `accept`: accepting clients ([`serve`]): credentials, allow-lists, a fair share of the
//!   slots; failed accepts back off; refusals are logged rate-limited.
//! - `arrivals`: each uid's connect rate, and its connections counted for one log line per
//!   interval.
//! - `access`: a peer's credentials and its role (every client reads, control users steer).
//! - `fairness`: who gets a slot (per-uid cap, slots kept for control users).
//! - `session`: each client's reader (idle timeout, role check) and writer.
//! - `socket`: a client's socket: registered for reading only, written with plain
//!   non-blocking sends, write readiness asked for only while it is full.
//! - `tally`: rate-limited log lines (a count per interval).
//!
//! The other end (`watch`, `ctl`, `view`, client apps) is the protocol crate's `Connection`.

mod accept;
mod access;
mod arrivals;
mod error;
mod fairness;
mod fanout;
mod hub;
mod listener;
mod session;
mod socket;
mod tally;

pub use accept::serve;
pub use error::ServerError;
pub use hub::{ControlRequest, Hub, Presence};
pub use listener::BoundSocket;
pub use session::ClientTokens;
