//! The owner check of a config file the lookup found (`~/.config/camscroll/camscroll.toml`,
//! `/etc/camscroll/camscroll.toml`; not a file named with `--config`): the file and the
//! directories above it must be the user's or root's, and writable by no one else (a sticky
//! directory such as /tmp aside), as OpenSSH checks its user files. Otherwise another local
//! user could give camscroll their settings (a socket of theirs, a recording of theirs).
//!
//! A user's file is checked up to their home directory (or up to / when it lies outside it),
//! the system's up to /. In a user namespace that does not map root (a user unit's
//! `PrivateUsers=`), root's files show as the overflow uid, as every other user's do: there the
//! system's file, root's by definition, is not checked (root's cannot be told from another's),
//! while a user's file still must be the user's, up to their home.

use super::{ConfigError, SYSTEM_CONFIG};
use crate::safe_write::untrusted;
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

/// Checks the file the lookup found at `path`.
pub(super) fn check(path: &Path) -> Result<(), ConfigError> {
    if path == Path::new(SYSTEM_CONFIG) {
        if !root_is_mapped() {
            return Ok(());
        }
        return check_up_to(path, None);
    }
    let home = std::env::var_os("HOME")
        .map(PathBuf::from)
        .filter(|h| h.is_absolute())
        .and_then(|h| std::fs::canonicalize(h).ok());
    check_up_to(path, home.as_deref())
}

/// Whether root (uid 0 outside) has a uid in this process's user namespace.
fn root_is_mapped() -> bool {
    let Ok(map) = std::fs::read_to_string("/proc/self/uid_map") else {
        return true;
    };
    map.lines()
        .any(|l| l.split_whitespace().nth(1) == Some("0"))
}

/// Checks the file at `path` (its links resolved) and the directories above it, up to `stop`
/// (included) when the file lies below it, else up to /.
fn check_up_to(path: &Path, stop: Option<&Path>) -> Result<(), ConfigError> {
    let read_error = |source| ConfigError::Read {
        path: path.to_path_buf(),
        source,
    };
    let real = std::fs::canonicalize(path).map_err(read_error)?;
    let refuse = |what: String| ConfigError::Untrusted {
        path: path.to_path_buf(),
        what,
    };
    let m = std::fs::metadata(&real).map_err(read_error)?;
    if let Some(why) = untrusted(m.uid(), m.gid(), m.mode()) {
        let it = if real == path {
            "it".to_string()
        } else {
            format!("it is a link to {}, which", real.display())
        };
        return Err(refuse(format!("{it} {why}")));
    }
    let stop = stop.filter(|s| real.starts_with(s));
    for dir in real.ancestors().skip(1) {
        let m = std::fs::metadata(dir).map_err(read_error)?;
        if let Some(why) = untrusted(m.uid(), m.gid(), m.mode()) {
            return Err(refuse(format!("its directory {} {why}", dir.display())));
        }
        if Some(dir) == stop {
            break;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    #[test]
    fn a_config_others_can_change_is_refused() {
        let d = tempfile::tempdir().unwrap();
        let dir = d.path().join("camscroll");
        std::fs::create_dir(&dir).unwrap();
        let p = dir.join("camscroll.toml");
        std::fs::write(&p, "").unwrap();
        check(&p).unwrap();
        assert!(root_is_mapped());
        std::fs::set_permissions(&p, PermissionsExt::from_mode(0o666)).unwrap();
        let e = check(&p).unwrap_err().to_string();
        assert!(e.contains("it is writable by every user"), "{e}");
        std::fs::set_permissions(&p, PermissionsExt::from_mode(0o644)).unwrap();
        std::fs::set_permissions(&dir, PermissionsExt::from_mode(0o777)).unwrap();
        let e = check(&p).unwrap_err().to_string();
        assert!(e.contains("is writable by every user"), "{e}");
        assert!(e.contains(dir.to_str().unwrap()), "{e}");
        assert!(e.contains("--config"), "{e}");
        // Checked up to the home directory only: what is above it is the system's.
        std::fs::set_permissions(&dir, PermissionsExt::from_mode(0o755)).unwrap();
        std::fs::set_permissions(d.path(), PermissionsExt::from_mode(0o777)).unwrap();
        assert!(check_up_to(&p, None).is_err());
        check_up_to(&p, Some(&dir)).unwrap();
    }
}
