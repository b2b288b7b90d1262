//! The file descriptors the daemon may hold (RLIMIT_NOFILE), and the clients they serve. The
//! daemon raises its soft limit to the hard one as it starts ([`raise_soft_limit`]); the
//! clients it serves at most are derived from that limit ([`clients_served`]), the slots kept
//! for control users from those ([`reserved_slots`]), and a `server.max_clients` the limit
//! cannot serve is refused (config validation, at start and on reload).
//!
//! A leaf: libc (and tracing) only.

/// Descriptors the daemon keeps for itself whatever its clients: stdio, the log, the listener,
/// the runtime's epoll and wakers, the source (a camera's descriptor, a FIFO, a file), the
/// virtual wheel, a config file being read on reload, each publishing thread's io_uring, the
/// refused clients being told why (at most 32 at once) and headroom.
pub const OWN: u64 = 128;

/// Descriptors one client may take: its socket, and a second one registered for write
/// readiness while its socket is full (a slow client).
pub const PER_CLIENT: u64 = 2;

/// The most clients the daemon serves, whatever the limit.
pub const MAX_CLIENTS: usize = 16_384;

/// The soft limit on open descriptors now (the hard one when it cannot be read).
pub fn soft_limit() -> u64 {
    limits().map_or(1024, |(soft, _)| soft)
}

/// Raises the soft limit on open descriptors to the hard one (the kernel's cap on a limit of
/// "infinity"): what the daemon may hold, then. A refusal (a seccomp filter without
/// `setrlimit`) leaves the limit as it was, and says so at debug level.
pub fn raise_soft_limit() -> u64 {
    let Some((soft, hard)) = limits() else {
        return 1024;
    };
    // RLIM_INFINITY is refused for RLIMIT_NOFILE beyond fs.nr_open.
    let want = if hard == libc::RLIM_INFINITY {
        nr_open().unwrap_or(soft)
    } else {
        hard
    };
    if want <= soft {
        return soft;
    }
    let raised = libc::rlimit {
        rlim_cur: want,
        rlim_max: hard,
    };
    // SAFETY: setrlimit reads the rlimit we pass.
    if unsafe { libc::setrlimit(libc::RLIMIT_NOFILE, &raised) } != 0 {
        tracing::debug!(
            error = %std::io::Error::last_os_error(),
            soft,
            hard,
            "cannot raise the soft limit on open files"
        );
        return soft;
    }
    want
}

/// The clients `limit` descriptors serve: what the daemon keeps for itself aside, two each.
pub fn clients_served(limit: u64) -> usize {
    let clients = limit.saturating_sub(OWN) / PER_CLIENT;
    usize::try_from(clients).map_or(MAX_CLIENTS, |c| c.min(MAX_CLIENTS))
}

/// Descriptors `clients` clients need, with the daemon's own.
pub fn needed_for(clients: usize) -> u64 {
    OWN + clients as u64 * PER_CLIENT
}

/// The slots kept for control users out of `max_clients` (so that another user who takes
/// every other one never locks the owner out): one in 64, at least 4 and at most 64, and
/// always one slot open to everyone.
pub fn reserved_slots(max_clients: usize) -> usize {
    (max_clients / 64)
        .clamp(4, 64)
        .min(max_clients.saturating_sub(1))
}

/// (soft, hard) RLIMIT_NOFILE.
fn limits() -> Option<(u64, u64)> {
    let mut l = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit writes into the rlimit we own.
    (unsafe { libc::getrlimit(libc::RLIMIT_NOFILE, &mut l) } == 0)
        .then_some((l.rlim_cur, l.rlim_max))
}

/// The kernel's cap on RLIMIT_NOFILE (fs.nr_open).
fn nr_open() -> Option<u64> {
    std::fs::read_to_string("/proc/sys/fs/nr_open")
        .ok()?
        .trim()
        .parse()
        .ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_clients_served_leave_the_daemon_its_own_descriptors() {
        assert_eq!(clients_served(1024), (1024 - 128) / 2);
        assert_eq!(clients_served(100), 0);
        assert_eq!(clients_served(u64::MAX), MAX_CLIENTS);
        assert!(needed_for(clients_served(8192)) <= 8192);
        assert!(needed_for(clients_served(8192) + 1) > 8192);
    }

    #[test]
    fn a_few_slots_are_kept_for_control_users_and_one_stays_open() {
        assert_eq!(reserved_slots(256), 4);
        assert_eq!(reserved_slots(2048), 32);
        assert_eq!(reserved_slots(16_384), 64);
        assert_eq!(reserved_slots(3), 2);
        assert_eq!(reserved_slots(1), 0);
    }

    #[test]
    fn the_soft_limit_is_raised_to_the_hard_one() {
        let raised = raise_soft_limit();
        let (soft, hard) = limits().unwrap();
        assert_eq!(raised, soft);
        assert!(
            hard == libc::RLIM_INFINITY || soft == hard,
            "{soft} of {hard}"
        );
    }
}
