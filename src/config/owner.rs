//! The owner check of a config file the lookup found (`~/.config/camscroll/camscroll.toml`,
//! `/etc/camscroll/camscroll.toml`; not a file named with `--config`): the file and every
//! directory above it must be the user's or root's, and writable by no one else (a sticky
//! directory such as /tmp aside), as OpenSSH checks its user files. Otherwise another local
//! user could give camscroll their settings (a socket of theirs, a recording of theirs).

use super::ConfigError;
use crate::safe_write::untrusted;
use std::os::unix::fs::MetadataExt;
use std::path::Path;

/// Checks the file at `path` (its links resolved) and the directories above it.
pub(super) fn check(path: &Path) -> Result<(), ConfigError> {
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
    for dir in real.ancestors().skip(1) {
        let m = std::fs::metadata(dir).map_err(read_error)?;
        if let Some(why) = untrusted(m.uid(), m.gid(), m.mode()) {
            return Err(refuse(format!("its directory {} {why}", dir.display())));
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
        std::fs::set_permissions(&p, PermissionsExt::from_mode(0o666)).unwrap();
        let e = check(&p).unwrap_err().to_string();
        assert!(e.contains("it is writable by every user"), "{e}");
        std::fs::set_permissions(&p, PermissionsExt::from_mode(0o644)).unwrap();
        std::fs::set_permissions(&dir, PermissionsExt::from_mode(0o777)).unwrap();
        let e = check(&p).unwrap_err().to_string();
        assert!(e.contains("is writable by every user"), "{e}");
        assert!(e.contains(dir.to_str().unwrap()), "{e}");
        assert!(e.contains("--config"), "{e}");
    }
}
