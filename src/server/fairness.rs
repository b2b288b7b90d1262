//! Who gets a connection slot (pure): `server.max_clients` in all, of which
//! the reserved slots (derived from it) only control users may take, and `server.max_clients_per_uid` for
//! any other uid, so that no other user can fill the slots and lock the owner out. (Idle
//! connections without a subscription are closed after `server.idle_timeout_s`: the session's
//! reader does it.) A reload checks the connections held again ([`recheck`]): one whose uid
//! lost its place or its role, or that is beyond its uid's new share, is closed.

use super::access::Role;
use crate::config::Limits;
use crate::protocol::ErrorCode;

/// The connections held when a new one arrives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Load {
    /// All clients connected.
    pub(super) total: usize,
    /// Clients of the newcomer's uid.
    pub(super) of_uid: usize,
}

/// Why a connection gets no slot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Full {
    /// All `max_clients` slots are taken.
    All { max: usize },
    /// The slots left are kept for control users.
    Reserved { max: usize, kept: usize },
    /// The uid holds `max_clients_per_uid` connections.
    Uid { uid: u32, max: usize },
}

impl Full {
    /// The `error` the refused peer gets.
    pub(super) fn reply(self) -> (ErrorCode, String) {
        let message = match self {
            Full::All { max } => {
                format!("the daemon serves at most {max} clients (server.max_clients)")
            }
            Full::Reserved { max, kept } => format!(
                "the daemon serves at most {max} clients, of which {kept} are kept for control users (server.max_clients: one slot in 64 is kept)"
            ),
            Full::Uid { uid, max } => {
                format!("uid {uid} already holds {max} connections (server.max_clients_per_uid)")
            }
        };
        (ErrorCode::TooManyClients, message)
    }
}

/// The slots kept for control users: `reserved_slots`, but one slot always stays open to
/// everyone.
pub(super) fn kept_slots(limits: &Limits) -> usize {
    limits
        .reserved_slots
        .min(limits.max_clients.saturating_sub(1))
}

/// Whether a newcomer of `uid` with `role` gets a slot under `load`.
pub(super) fn admit(load: Load, uid: u32, role: Role, limits: &Limits) -> Result<(), Full> {
    let max = limits.max_clients;
    if load.total >= max {
        return Err(Full::All { max });
    }
    if role == Role::Control {
        return Ok(());
    }
    let kept = kept_slots(limits);
    if load.total >= max - kept {
        return Err(Full::Reserved { max, kept });
    }
    if load.of_uid >= limits.max_clients_per_uid {
        return Err(Full::Uid {
            uid,
            max: limits.max_clients_per_uid,
        });
    }
    Ok(())
}

/// One connection held, as a reload sees it under the new rules.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Held {
    pub(super) uid: u32,
    /// The role it was admitted with.
    pub(super) admitted: Role,
    /// Whether the allow-lists let its peer connect now.
    pub(super) may_connect: bool,
    /// Its peer's role now.
    pub(super) role: Role,
}

/// Why a reload closes a connection.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Revoked {
    /// The allow-lists no longer let its uid connect.
    Place { uid: u32 },
    /// It was admitted as a control user and is one no more.
    Role { uid: u32 },
    /// Its uid holds more connections than the new per-uid cap (the newest go).
    Share { uid: u32, max: usize },
}

impl Revoked {
    pub(super) fn uid(self) -> u32 {
        match self {
            Revoked::Place { uid } | Revoked::Role { uid } | Revoked::Share { uid, .. } => uid,
        }
    }

    /// The `error` the client gets before its connection closes.
    pub(super) fn reply(self) -> (ErrorCode, String) {
        let message = match self {
            Revoked::Place { uid } => format!(
                "uid {uid} is no longer allowed to use this socket (server.allow_uids, server.allow_gids); closing"
            ),
            Revoked::Role { uid } => format!(
                "uid {uid} is no longer a control user (server.control_uids, server.control_gids); closing (a new connection may read)"
            ),
            Revoked::Share { uid, max } => format!(
                "uid {uid} may now hold {max} connections (server.max_clients_per_uid); closing its newest"
            ),
        };
        (ErrorCode::Revoked, message)
    }
}

/// What a reload does to each of `held` (oldest first) under `limits`: `Some` for the ones it
/// closes. The oldest connections of a uid keep its share.
pub(super) fn recheck(held: &[Held], limits: &Limits) -> Vec<Option<Revoked>> {
    let mut kept: std::collections::HashMap<u32, usize> = Default::default();
    held.iter()
        .map(|h| {
            let uid = h.uid;
            if !h.may_connect {
                return Some(Revoked::Place { uid });
            }
            if h.admitted == Role::Control && h.role == Role::Read {
                return Some(Revoked::Role { uid });
            }
            if h.role == Role::Control {
                return None;
            }
            let n = kept.entry(uid).or_default();
            if *n >= limits.max_clients_per_uid {
                return Some(Revoked::Share {
                    uid,
                    max: limits.max_clients_per_uid,
                });
            }
            *n += 1;
            None
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    fn limits(max_clients: usize, per_uid: usize, reserved: usize) -> Limits {
        Limits {
            max_line: 4096,
            client_queue: 16,
            max_clients,
            max_clients_per_uid: per_uid,
            reserved_slots: reserved,
            idle_timeout: Duration::from_secs(10),
            io_uring: Default::default(),
        }
    }

    fn load(total: usize, of_uid: usize) -> Load {
        Load { total, of_uid }
    }

    #[test]
    fn one_uid_cannot_take_more_than_its_share() {
        let l = limits(256, 32, 4);
        assert_eq!(admit(load(31, 31), 9, Role::Read, &l), Ok(()));
        assert_eq!(
            admit(load(32, 32), 9, Role::Read, &l),
            Err(Full::Uid { uid: 9, max: 32 })
        );
        // Another uid still gets in; a control user is not counted per uid.
        assert_eq!(admit(load(32, 0), 10, Role::Read, &l), Ok(()));
        assert_eq!(admit(load(100, 100), 0, Role::Control, &l), Ok(()));
    }

    #[test]
    fn the_reserved_slots_are_for_control_users_only() {
        let l = limits(10, 32, 4);
        assert_eq!(admit(load(5, 0), 9, Role::Read, &l), Ok(()));
        assert_eq!(
            admit(load(6, 0), 9, Role::Read, &l),
            Err(Full::Reserved { max: 10, kept: 4 })
        );
        assert_eq!(admit(load(9, 0), 0, Role::Control, &l), Ok(()));
        assert_eq!(
            admit(load(10, 0), 0, Role::Control, &l),
            Err(Full::All { max: 10 })
        );
    }

    #[test]
    fn one_slot_always_stays_open_to_everyone() {
        let l = limits(3, 32, 4);
        assert_eq!(kept_slots(&l), 2);
        assert_eq!(admit(load(0, 0), 9, Role::Read, &l), Ok(()));
        assert!(admit(load(1, 0), 9, Role::Read, &l).is_err());
        assert_eq!(kept_slots(&limits(1, 32, 4)), 0);
        assert_eq!(admit(load(0, 0), 9, Role::Read, &limits(1, 32, 4)), Ok(()));
    }

    #[test]
    fn a_refusal_names_its_setting() {
        let (code, message) = Full::Uid { uid: 9, max: 32 }.reply();
        assert_eq!(code, ErrorCode::TooManyClients);
        assert!(message.contains("server.max_clients_per_uid"), "{message}");
        let (_, message) = Full::Reserved { max: 10, kept: 4 }.reply();
        assert!(message.contains("kept for control users"), "{message}");
    }

    #[test]
    fn a_reload_closes_who_lost_its_place_its_role_or_its_share() {
        let held = |uid, admitted, may_connect, role| Held {
            uid,
            admitted,
            may_connect,
            role,
        };
        let l = limits(256, 2, 4);
        let verdicts = recheck(
            &[
                held(9, Role::Read, true, Role::Read),
                held(8, Role::Read, false, Role::Read),
                held(9, Role::Read, true, Role::Read),
                held(7, Role::Control, true, Role::Read),
                held(9, Role::Read, true, Role::Read),
                held(0, Role::Control, true, Role::Control),
                held(0, Role::Control, true, Role::Control),
                held(0, Role::Control, true, Role::Control),
            ],
            &l,
        );
        assert_eq!(
            verdicts,
            [
                None,
                Some(Revoked::Place { uid: 8 }),
                None,
                Some(Revoked::Role { uid: 7 }),
                Some(Revoked::Share { uid: 9, max: 2 }),
                None,
                None,
                None,
            ]
        );
        let (code, message) = Revoked::Share { uid: 9, max: 2 }.reply();
        assert_eq!(code, ErrorCode::Revoked);
        assert!(message.contains("server.max_clients_per_uid"), "{message}");
    }
}
