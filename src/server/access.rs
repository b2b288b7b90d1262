//! Who a peer is and what it may do: its credentials as the kernel took them at `connect`
//! (SO_PEERCRED, SO_PEERGROUPS), whether the allow-lists let it connect, and its role: every
//! admitted client may read (status, get, subscriptions...), only control users may steer
//! (pause, resume, toggle, recenter, set).
//!
//! Control users: the daemon's own uid, root, `server.control_uids`, and members of
//! `server.control_gids`. Groups come from SO_PEERGROUPS (the peer's groups when it
//! connected, race-free). On a kernel without it, they are read from `/proc/<pid>/status`
//! after the fact, which a process that exits and whose pid is reused can fool: such groups
//! count for the allow-lists (their uid and gid must match the credentials), never for the
//! control role (the safe side).

use crate::config::Access;
use crate::protocol::ClientCommand;
use std::io;
use std::os::fd::AsRawFd;

/// A connected peer's credentials.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) struct Peer {
    pub(super) uid: u32,
    pub(super) gid: u32,
    pub(super) pid: Option<i32>,
    groups: Groups,
}

/// A peer's supplementary groups, and how far they can be trusted.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Groups {
    /// Taken by the kernel at `connect` (SO_PEERGROUPS).
    Kernel(Vec<u32>),
    /// Read from `/proc/<pid>/status` afterwards (racy: for the allow-lists only).
    Proc(Vec<u32>),
}

/// What a client may do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Role {
    /// Hello, subscriptions, poll, status, get.
    Read,
    /// Reading, and pause, resume, toggle, recenter, set.
    Control,
}

impl Peer {
    /// The credentials of `stream`'s peer.
    pub(super) fn of(stream: &tokio::net::UnixStream) -> io::Result<Peer> {
        let cred = stream.peer_cred()?;
        let (uid, gid, pid) = (cred.uid(), cred.gid(), cred.pid());
        let groups = match peer_groups(stream.as_raw_fd()) {
            Ok(g) => Groups::Kernel(g),
            Err(_) => Groups::Proc(pid.map(|p| proc_groups(p, uid, gid)).unwrap_or_default()),
        };
        Ok(Peer {
            uid,
            gid,
            pid,
            groups,
        })
    }

    /// A peer with groups the kernel vouched for (for tests of the rules).
    #[cfg(test)]
    pub(super) fn kernel(uid: u32, gid: u32, groups: &[u32]) -> Peer {
        Peer {
            uid,
            gid,
            pid: None,
            groups: Groups::Kernel(groups.to_vec()),
        }
    }

    /// Whether the primary group or any supplementary group known is in `gids`.
    fn in_any(&self, gids: &[u32]) -> bool {
        let (Groups::Kernel(g) | Groups::Proc(g)) = &self.groups;
        gids.contains(&self.gid) || g.iter().any(|x| gids.contains(x))
    }

    /// Whether the primary group or a supplementary group the kernel vouched for is in `gids`.
    fn in_trusted(&self, gids: &[u32]) -> bool {
        match &self.groups {
            Groups::Kernel(g) => gids.contains(&self.gid) || g.iter().any(|x| gids.contains(x)),
            Groups::Proc(_) => gids.contains(&self.gid),
        }
    }
}

/// The daemon's own (effective) uid.
pub(super) fn own_uid() -> u32 {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() }
}

/// Whether the allow-lists let `peer` connect: no lists, the daemon's own user, root, an
/// allowed user, or an allowed group (primary or supplementary).
pub(super) fn may_connect(a: &Access, peer: &Peer, own_uid: u32) -> bool {
    if a.allow_uids.is_empty() && a.allow_gids.is_empty() {
        return true;
    }
    peer.uid == own_uid
        || peer.uid == 0
        || a.allow_uids.contains(&peer.uid)
        || peer.in_any(&a.allow_gids)
}

/// What `peer` may do.
pub(super) fn role(a: &Access, peer: &Peer, own_uid: u32) -> Role {
    let control = peer.uid == own_uid
        || peer.uid == 0
        || a.control_uids.contains(&peer.uid)
        || peer.in_trusted(&a.control_gids);
    if control { Role::Control } else { Role::Read }
}

/// The name of `command` if it steers the daemon (the control role's commands).
pub(super) fn steering(command: &ClientCommand) -> Option<&'static str> {
    match command {
        ClientCommand::Pause => Some("pause"),
        ClientCommand::Resume => Some("resume"),
        ClientCommand::Toggle => Some("toggle"),
        ClientCommand::Recenter => Some("recenter"),
        ClientCommand::Set { .. } => Some("set"),
        ClientCommand::Subscribe { .. }
        | ClientCommand::Unsubscribe
        | ClientCommand::Poll
        | ClientCommand::Status
        | ClientCommand::Get => None,
    }
}

/// The supplementary groups of the peer of socket `fd` when it connected (SO_PEERGROUPS).
fn peer_groups(fd: i32) -> io::Result<Vec<u32>> {
    let mut groups: Vec<libc::gid_t> = vec![0; 64];
    loop {
        let mut len = (groups.len() * size_of::<libc::gid_t>()) as libc::socklen_t;
        // SAFETY: `groups` is valid for `len` bytes, and `len` for the call's write.
        let rc = unsafe {
            libc::getsockopt(
                fd,
                libc::SOL_SOCKET,
                libc::SO_PEERGROUPS,
                groups.as_mut_ptr().cast(),
                &mut len,
            )
        };
        let n = len as usize / size_of::<libc::gid_t>();
        if rc == 0 {
            groups.truncate(n);
            return Ok(groups);
        }
        let e = io::Error::last_os_error();
        // ERANGE: `len` says how much room the list needs (NGROUPS_MAX bounds it).
        if e.raw_os_error() == Some(libc::ERANGE) && n > groups.len() && n <= 65_536 {
            groups.resize(n, 0);
            continue;
        }
        return Err(e);
    }
}

/// The supplementary groups of process `pid`, from /proc, if its uid and gid are still `uid`
/// and `gid` (empty otherwise, or when it is gone).
fn proc_groups(pid: i32, uid: u32, gid: u32) -> Vec<u32> {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .map(|s| groups_of_status(&s, uid, gid))
        .unwrap_or_default()
}

/// The `Groups:` of a /proc status text whose effective uid and gid are `uid` and `gid`.
fn groups_of_status(status: &str, uid: u32, gid: u32) -> Vec<u32> {
    let ids = |prefix: &str| -> Vec<u32> {
        status
            .lines()
            .find_map(|l| l.strip_prefix(prefix))
            .map(|v| {
                v.split_whitespace()
                    .filter_map(|n| n.parse().ok())
                    .collect()
            })
            .unwrap_or_default()
    };
    // Uid: real effective saved fs; SO_PEERCRED holds the effective ids.
    if ids("Uid:").get(1) != Some(&uid) || ids("Gid:").get(1) != Some(&gid) {
        return Vec::new();
    }
    ids("Groups:")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn access(allow: (&[u32], &[u32]), control: (&[u32], &[u32])) -> Access {
        Access {
            allow_uids: allow.0.to_vec(),
            allow_gids: allow.1.to_vec(),
            control_uids: control.0.to_vec(),
            control_gids: control.1.to_vec(),
            ..Access::default()
        }
    }

    #[test]
    fn by_default_everyone_reads_and_only_the_owner_and_root_steer() {
        let a = Access::default();
        let (owner, other) = (
            Peer::kernel(1000, 1000, &[]),
            Peer::kernel(1001, 100, &[100]),
        );
        assert!(may_connect(&a, &other, 1000));
        assert_eq!(role(&a, &owner, 1000), Role::Control);
        assert_eq!(role(&a, &Peer::kernel(0, 0, &[]), 1000), Role::Control);
        assert_eq!(role(&a, &other, 1000), Role::Read);
    }

    #[test]
    fn control_lists_add_users_and_groups() {
        let a = access((&[], &[]), (&[1001], &[50]));
        assert_eq!(role(&a, &Peer::kernel(1001, 1001, &[]), 7), Role::Control);
        assert_eq!(role(&a, &Peer::kernel(1002, 50, &[]), 7), Role::Control);
        assert_eq!(
            role(&a, &Peer::kernel(1003, 1003, &[9, 50]), 7),
            Role::Control
        );
        assert_eq!(role(&a, &Peer::kernel(1004, 1004, &[9]), 7), Role::Read);
    }

    #[test]
    fn groups_read_from_proc_never_give_control() {
        let a = access((&[], &[50]), (&[], &[50]));
        let racy = Peer {
            uid: 1003,
            gid: 1003,
            pid: Some(1),
            groups: Groups::Proc(vec![50]),
        };
        assert!(may_connect(&a, &racy, 7));
        assert_eq!(role(&a, &racy, 7), Role::Read);
        let primary = Peer {
            gid: 50,
            ..racy.clone()
        };
        assert_eq!(role(&a, &primary, 7), Role::Control);
    }

    #[test]
    fn allow_lists_keep_out_everyone_else_but_the_owner_and_root() {
        let a = access((&[1001], &[60]), (&[], &[]));
        assert!(may_connect(&a, &Peer::kernel(1001, 1001, &[]), 7));
        assert!(may_connect(&a, &Peer::kernel(1002, 1002, &[60]), 7));
        assert!(may_connect(&a, &Peer::kernel(7, 7, &[]), 7));
        assert!(may_connect(&a, &Peer::kernel(0, 0, &[]), 7));
        assert!(!may_connect(&a, &Peer::kernel(1002, 1002, &[61]), 7));
    }

    #[test]
    fn only_the_control_commands_steer() {
        let set = ClientCommand::Set {
            settings: serde_json::Map::new(),
        };
        for (c, name) in [
            (ClientCommand::Pause, "pause"),
            (ClientCommand::Resume, "resume"),
            (ClientCommand::Toggle, "toggle"),
            (ClientCommand::Recenter, "recenter"),
            (set, "set"),
        ] {
            assert_eq!(steering(&c), Some(name));
        }
        for c in [
            ClientCommand::Status,
            ClientCommand::Get,
            ClientCommand::Poll,
        ] {
            assert_eq!(steering(&c), None);
        }
    }

    #[test]
    fn proc_groups_count_only_while_the_ids_match() {
        let status =
            "Name:\tx\nUid:\t1000\t1000\t1000\t1000\nGid:\t100\t100\t100\t100\nGroups:\t4 24 27\n";
        assert_eq!(groups_of_status(status, 1000, 100), [4, 24, 27]);
        assert!(groups_of_status(status, 1001, 100).is_empty());
        assert!(groups_of_status(status, 1000, 101).is_empty());
    }

    #[test]
    fn the_kernel_reports_this_process_groups_for_a_socket_pair() {
        let (a, _b) = std::os::unix::net::UnixStream::pair().unwrap();
        let groups = peer_groups(a.as_raw_fd()).expect("SO_PEERGROUPS");
        // SAFETY: getgroups(0, NULL) only counts.
        let n = unsafe { libc::getgroups(0, std::ptr::null_mut()) };
        assert_eq!(groups.len(), n as usize);
    }
}
