//! Dotted keys (`scroll.smoothing.beta`) set in a TOML table: the command line's `--set`, and a
//! client's `set`.

use super::ConfigError;

/// Applies one `key=value`: the value is TOML (`40`, `true`, `"median"`, `[1, 2]`), or a bare
/// string when it does not parse as TOML (`median`, `/dev/video0`).
pub(super) fn apply_set(table: &mut toml::Table, arg: &str) -> Result<(), ConfigError> {
    let (key, raw) = arg
        .split_once('=')
        .filter(|(k, _)| !k.trim().is_empty())
        .ok_or_else(|| ConfigError::SetSyntax { arg: arg.into() })?;
    let key = key.trim();
    let raw = raw.trim();
    let value = format!("v = {raw}")
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()));
    set_value(table, key, value, arg)
}

/// Sets dotted `key` in `table`; `arg` names the request in errors.
pub(super) fn set_value(
    table: &mut toml::Table,
    key: &str,
    value: toml::Value,
    arg: &str,
) -> Result<(), ConfigError> {
    let parts: Vec<&str> = key.split('.').collect();
    let mut node = table;
    for (i, part) in parts.iter().enumerate() {
        if part.is_empty() {
            return Err(ConfigError::SetSyntax { arg: arg.into() });
        }
        if i + 1 == parts.len() {
            node.insert(part.to_string(), value);
            return Ok(());
        }
        let entry = node
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        node = match entry {
            toml::Value::Table(t) => t,
            _ => {
                return Err(ConfigError::Key {
                    origin: "--set".into(),
                    key: parts[..=i].join("."),
                    message: "is a value, not a section".into(),
                });
            }
        };
    }
    unreachable!("split always yields at least one part")
}
