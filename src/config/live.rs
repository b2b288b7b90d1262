//! Settings changed while the daemon runs: a client's `set`, and SIGHUP's reload of the file.
//! Both refuse or ignore the same keys: those [`restart_only`] names.

use super::table::set_value;
use super::{ConfigError, Settings, from_table, load, origin_of};

/// Keys (sections or single keys) a running daemon cannot change: the source, the replay
/// mode, the socket and its group, the outputs besides the socket.
pub const RESTART_ONLY: [&str; 5] = [
    "source",
    "replay",
    "server.socket",
    "server.socket_group",
    "output",
];

/// The section a client's `set` may never change, whatever the key: the server's settings
/// and its access rules change only through the file and SIGHUP.
const CLIENT_NEVER: &str = "server";

/// Whether dotted key `section` is `key` or a section holding it.
fn covers(section: &str, key: &str) -> bool {
    key.strip_prefix(section)
        .is_some_and(|rest| rest.is_empty() || rest.starts_with('.'))
}

/// The command line's `--set` argument (`key=value`) that pins `key`: the same key, a section
/// holding it, or a key inside it (a `set` of a whole section would change it).
fn pinned<'a>(key: &str, sets: &'a [String]) -> Option<&'a str> {
    sets.iter().map(String::as_str).find(|arg| {
        let pin = arg.split_once('=').map_or(*arg, |(k, _)| k).trim();
        covers(pin, key) || covers(key, pin)
    })
}

/// The entry of [`RESTART_ONLY`] that covers the dotted `key` (the key itself or a section
/// holding it), if a running daemon cannot change it.
pub fn restart_only(key: &str) -> Option<&'static str> {
    RESTART_ONLY.into_iter().find(|r| covers(r, key))
}

/// `current` with `changes` (dotted key, JSON value) applied, validated as at start. Refused
/// (nothing applied): any `server` key, keys that only take effect on
/// restart, and keys the command line's `--set` pins (they win over the file and over `set`).
pub fn with_changes(
    current: &Settings,
    changes: &[(String, serde_json::Value)],
) -> Result<Settings, ConfigError> {
    let mut table = current.origin.table.clone();
    for (key, value) in changes {
        let refused = |message: String| ConfigError::Key {
            origin: "set".into(),
            key: key.clone(),
            message,
        };
        if let Some(why) = super::why_removed(key) {
            return Err(refused(format!("no longer a setting ({why})")));
        }
        if covers(CLIENT_NEVER, key) || covers(key, CLIENT_NEVER) {
            return Err(refused(format!(
                "'{CLIENT_NEVER}' settings (the socket, its limits and who may connect or steer) never change from a client; edit the config file and send SIGHUP"
            )));
        }
        if let Some(section) = restart_only(key) {
            return Err(refused(format!(
                "'{section}' takes effect on restart only; edit the config file and restart"
            )));
        }
        if let Some(pin) = pinned(key, &current.origin.overrides.set) {
            return Err(refused(format!(
                "pinned by the command line (--set {pin}), which wins over live changes; restart the daemon without it to change it live"
            )));
        }
        let value = json_to_toml(value).ok_or_else(|| {
            refused("null has no meaning here; give a number, boolean, string or list".into())
        })?;
        set_value(&mut table, key, value, &format!("{key}=..."))?;
    }
    let mut settings = from_table(table, "set", &current.origin.overrides)?;
    settings.origin.file = current.origin.file.clone();
    settings.origin.found = current.origin.found;
    settings.listen_fd = current.listen_fd;
    Ok(settings)
}

/// The settings a reload (SIGHUP) puts into effect.
#[derive(Debug, Clone, PartialEq)]
pub struct Reloaded {
    /// The file's settings, with the running values of the `restart_only` keys.
    pub settings: Settings,
    /// The restart-only keys whose values in the file differ from the running ones (they
    /// take effect on the next start).
    pub ignored: Vec<String>,
}

/// Reads the config file again (SIGHUP) with the same command-line overrides. Live `set`
/// changes are forgotten: the file is the truth again, except for what only a restart can
/// change, which keeps its running value.
pub fn reload(current: &Settings) -> Result<Reloaded, ConfigError> {
    let file = current.origin.file.as_deref();
    if let Some(path) = file.filter(|_| current.origin.found) {
        super::owner::check(path)?;
    }
    let read = load(file, &current.origin.overrides)?;
    let ignored = current
        .changed_keys(&read)
        .into_iter()
        .filter(|k| restart_only(k).is_some())
        .collect();
    let mut table = read.origin.table;
    keep_restart_only(&mut table, &current.origin.table, "");
    let mut settings = from_table(table, &origin_of(file), &current.origin.overrides)?;
    settings.origin.file = current.origin.file.clone();
    settings.origin.found = current.origin.found;
    settings.listen_fd = current.listen_fd;
    Ok(Reloaded { settings, ignored })
}

/// Gives `table` (the keys under `prefix`) the values `running` has for the restart-only keys,
/// or their absence.
fn keep_restart_only(table: &mut toml::Table, running: &toml::Table, prefix: &str) {
    let mut keys: Vec<String> = table.keys().chain(running.keys()).cloned().collect();
    keys.sort();
    keys.dedup();
    let none = toml::Table::new();
    for key in keys {
        let full = if prefix.is_empty() {
            key.clone()
        } else {
            format!("{prefix}.{key}")
        };
        let old = running.get(&key);
        if restart_only(&full).is_some() {
            match old {
                Some(v) => table.insert(key, v.clone()),
                None => table.remove(&key),
            };
            continue;
        }
        let old = old.and_then(toml::Value::as_table).unwrap_or(&none);
        match table.get_mut(&key) {
            Some(toml::Value::Table(t)) => keep_restart_only(t, old, &full),
            None => {
                let mut t = toml::Table::new();
                keep_restart_only(&mut t, old, &full);
                if !t.is_empty() {
                    table.insert(key, toml::Value::Table(t));
                }
            }
            Some(_) => {}
        }
    }
}

fn json_to_toml(v: &serde_json::Value) -> Option<toml::Value> {
    Some(match v {
        serde_json::Value::Null => return None,
        serde_json::Value::Bool(b) => toml::Value::Boolean(*b),
        serde_json::Value::Number(n) => match n.as_i64() {
            Some(i) => toml::Value::Integer(i),
            None => toml::Value::Float(n.as_f64()?),
        },
        serde_json::Value::String(s) => toml::Value::String(s.clone()),
        serde_json::Value::Array(a) => {
            toml::Value::Array(a.iter().map(json_to_toml).collect::<Option<_>>()?)
        }
        serde_json::Value::Object(o) => toml::Value::Table(
            o.iter()
                .map(|(k, v)| Some((k.clone(), json_to_toml(v)?)))
                .collect::<Option<_>>()?,
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Overrides, from_str};
    use serde_json::json;

    #[test]
    fn restart_only_covers_whole_sections_and_single_keys() {
        assert_eq!(restart_only("source"), Some("source"));
        assert_eq!(restart_only("source.width"), Some("source"));
        assert_eq!(restart_only("replay.loop"), Some("replay"));
        assert_eq!(restart_only("output.uinput.enabled"), Some("output"));
        assert_eq!(restart_only("server.socket"), Some("server.socket"));
        assert_eq!(
            restart_only("server.socket_group"),
            Some("server.socket_group")
        );
        for live in [
            "server",
            "server.max_clients",
            "server.sockets",
            "sourcex",
            "scroll.scale_x",
            "tracker.features",
            "scroll.smoothing.min_cutoff",
        ] {
            assert_eq!(restart_only(live), None, "{live}");
        }
    }

    #[test]
    fn set_refuses_restart_only_keys_and_applies_the_rest() {
        let s = from_str("", "t", &Overrides::default()).unwrap();
        let e = with_changes(&s, &[("output.uinput.enabled".into(), json!(true))]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "set: output.uinput.enabled: 'output' takes effect on restart only; edit the config file and restart"
        );
        let new = with_changes(&s, &[("scroll.smoothing.beta".into(), json!(0.5))]).unwrap();
        assert_eq!(new.scroll.smoothing.beta, 0.5);
        assert_eq!(s.changed_keys(&new), ["scroll.smoothing.beta"]);
    }

    #[test]
    fn set_never_changes_the_server_section() {
        let s = from_str("", "t", &Overrides::default()).unwrap();
        for key in [
            "server",
            "server.allow_uids",
            "server.max_clients",
            "server.socket",
        ] {
            let e = with_changes(&s, &[(key.into(), json!([]))]).unwrap_err();
            assert_eq!(
                e.to_string(),
                format!(
                    "set: {key}: 'server' settings (the socket, its limits and who may connect or steer) never change from a client; edit the config file and send SIGHUP"
                )
            );
        }
        let whole = json!({"socket": "/tmp/x.sock"});
        assert!(with_changes(&s, &[("server".into(), whole)]).is_err());
        // Not a prefix of a word: `serverx` is an unknown section, refused by validation.
        let e = with_changes(&s, &[("serverx.a".into(), json!(1))]).unwrap_err();
        assert!(!e.to_string().contains("never change"), "{e}");
    }

    #[test]
    fn set_of_a_key_pinned_by_the_command_line_is_refused_naming_the_pin() {
        let overrides = Overrides {
            set: vec!["scroll.scale_x = 2".into(), "tracker.features=80".into()],
            ..Overrides::default()
        };
        let s = from_str("", "t", &overrides).unwrap();
        let e = with_changes(&s, &[("scroll.scale_x".into(), json!(3.0))]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "set: scroll.scale_x: pinned by the command line (--set scroll.scale_x = 2), which wins over live changes; restart the daemon without it to change it live"
        );
        // A whole section holding a pinned key is refused too; its neighbours are not.
        let e = with_changes(&s, &[("tracker".into(), json!({"features": 90}))]).unwrap_err();
        assert!(e.to_string().contains("--set tracker.features=80"), "{e}");
        let new = with_changes(&s, &[("scroll.scale_y".into(), json!(3.0))]).unwrap();
        assert_eq!(new.scroll.scale_y, 3.0);
        assert_eq!(pinned("scroll.scale", &overrides.set), None);
        assert_eq!(pinned("scroll", &overrides.set), Some("scroll.scale_x = 2"));
    }

    #[test]
    fn reload_keeps_the_running_restart_only_keys() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.toml");
        let write = |text: &str| std::fs::write(&path, text).unwrap();
        write("[server]\nsocket = \"/tmp/a.sock\"\n[source]\nwidth = 320\n");
        let running = load(Some(&path), &Overrides::default()).unwrap();
        write(
            "[scroll]\nscale_x = 3.0\n[output.uinput]\nenabled = true\n[server]\nmax_clients = 5\n",
        );
        let Reloaded { settings, ignored } = reload(&running).unwrap();
        assert_eq!(
            ignored,
            ["output.uinput.enabled", "server.socket", "source.width"]
        );
        assert_eq!(
            running.changed_keys(&settings),
            ["scroll.scale_x", "server.max_clients"]
        );
        assert_eq!(settings.source, running.source);
        assert_eq!(settings.socket, running.socket);
        assert!(settings.uinput.is_none());
        // A later `set` starts from the kept values too.
        let table = &settings.origin.table;
        assert_eq!(table["server"]["socket"].as_str(), Some("/tmp/a.sock"));
        assert_eq!(table["source"]["width"].as_integer(), Some(320));
        assert!(table.get("output").is_none());
        write("[scroll\n");
        assert!(reload(&running).is_err());
    }
}
