//! Protocol v1: the JSON lines exchanged on the Unix socket (and printed by `camscroll replay`).
//!
//! The types, the request parser and a client connection live in the `camscroll-protocol`
//! crate (crates/camscroll-protocol), which clients can use without the daemon; this module
//! re-exports it, so that `crate::protocol::X` names them here. docs/protocol.md is the
//! reference.

pub use camscroll_protocol::*;
