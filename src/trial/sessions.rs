//! The settings a simulated run compares: built-in sessions named after what they change
//! from the defaults, and sessions of the user's (`--session NAME=K=V,...`, `--set`, a config
//! file). Every session's settings pass the config's own validation.

use crate::config::{self, ConfigError, Overrides, Settings};

/// The paper's rule (section 3): scroll = scale * motion per axis above the threshold, else
/// nothing: no smoothing, no hysteresis, no axis lock, no acceleration, no inertia.
pub const PAPER: [&str; 5] = [
    "scroll.smoothing.enabled=false",
    "scroll.hysteresis=0",
    "scroll.axis_lock.enabled=false",
    "scroll.acceleration.enabled=false",
    "scroll.inertia.enabled=false",
];

/// The built-in sessions: name, and the `--set` pairs over the defaults.
pub const BUILT_IN: [(&str, &[&str]); 4] = [
    ("default", &[]),
    ("paper", &PAPER),
    ("linear", &["scroll.acceleration.enabled=false"]),
    ("inertia", &["scroll.inertia.enabled=true"]),
];

/// One session's settings.
#[derive(Debug, Clone)]
pub struct SessionSpec {
    pub name: String,
    /// The pairs applied over the base (the defaults, or the config file).
    pub set: Vec<String>,
    pub settings: Settings,
}

/// Settings from `base` (a config file's text, empty for the defaults) with `set` on top.
pub fn settings(base: &str, origin: &str, set: &[String]) -> Result<Settings, ConfigError> {
    let overrides = Overrides {
        set: set.to_vec(),
        ..Overrides::default()
    };
    config::from_str(base, origin, &overrides)
}

/// A built-in session by name.
pub fn built_in(name: &str) -> Result<SessionSpec, String> {
    let (_, pairs) = BUILT_IN.iter().find(|(n, _)| *n == name).ok_or_else(|| {
        let names: Vec<&str> = BUILT_IN.iter().map(|(n, _)| *n).collect();
        format!(
            "unknown session '{name}' (built in: {}; define more with --session NAME=KEY=VALUE,...)",
            names.join(", ")
        )
    })?;
    let set: Vec<String> = pairs.iter().map(|s| s.to_string()).collect();
    let settings = settings("", "built-in defaults", &set).map_err(|e| e.to_string())?;
    Ok(SessionSpec {
        name: name.to_string(),
        set,
        settings,
    })
}

/// A `--session NAME=KEY=VALUE[,KEY=VALUE...]` definition, over the defaults.
pub fn defined(spec: &str) -> Result<SessionSpec, ConfigError> {
    let bad = || {
        ConfigError::Usage(format!(
            "--session '{spec}': expected NAME=KEY=VALUE[,KEY=VALUE...]"
        ))
    };
    let (name, pairs) = spec.split_once('=').ok_or_else(bad)?;
    if name.trim().is_empty() || pairs.trim().is_empty() {
        return Err(bad());
    }
    let set: Vec<String> = pairs.split(',').map(|p| p.trim().to_string()).collect();
    let settings = settings("", &format!("session {name}"), &set)?;
    Ok(SessionSpec {
        name: name.trim().to_string(),
        set,
        settings,
    })
}

/// The settings in force, as recorded with the results: the tracker and scroll sections.
pub fn recorded(settings: &Settings) -> serde_json::Value {
    let view = settings.view();
    serde_json::json!({
        "tracker": view.get("tracker"),
        "scroll": view.get("scroll"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_session_switches_the_stages_off() {
        let p = built_in("paper").unwrap().settings.scroll;
        assert!(!p.smoothing.enabled && !p.axis_lock.enabled && !p.acceleration.enabled);
        assert!(!p.inertia.enabled);
        assert_eq!(p.hysteresis, 0.0);
        let d = built_in("default").unwrap().settings.scroll;
        assert_eq!(d, crate::gesture::ScrollParams::default());
        assert!(built_in("inertia").unwrap().settings.scroll.inertia.enabled);
        let e = built_in("nope").unwrap_err();
        assert!(e.contains("nope") && e.contains("paper"), "{e}");
    }

    #[test]
    fn defined_sessions_are_validated_and_named() {
        let s = defined("fast=scroll.scale_x=3,scroll.scale_y=3").unwrap();
        assert_eq!(s.name, "fast");
        assert_eq!(s.settings.scroll.scale_y, 3.0);
        let e = defined("x=scroll.nope=1").unwrap_err().to_string();
        assert!(e.contains("nope"), "{e}");
        assert!(defined("justaname").is_err());
    }
}
