//! The bundled fixtures are what the generator in the repository makes.

use crate::support::*;

#[test]
fn fixtures_are_reproducible() {
    let dir = tempfile::tempdir().unwrap();
    camscroll::synth::write_fixtures(&root().join("fixtures/photos"), dir.path()).unwrap();
    for (name, ..) in camscroll::synth::fixture_specs() {
        for ext in ["y4m", "truth.json"] {
            let file = format!("{name}.{ext}");
            let made = std::fs::read(dir.path().join(&file)).unwrap();
            let committed = std::fs::read(fixture(&file)).unwrap();
            assert!(
                made == committed,
                "fixtures/{file} differs from what the generator makes; rerun `cargo run --example gen_fixtures`"
            );
        }
    }
}

#[test]
fn fixtures_stay_small() {
    let total: u64 = std::fs::read_dir(root().join("fixtures"))
        .unwrap()
        .chain(std::fs::read_dir(root().join("fixtures/photos")).unwrap())
        .map(|e| e.unwrap().metadata().unwrap())
        .filter(|m| m.is_file())
        .map(|m| m.len())
        .sum();
    assert!(total < 4 << 20, "fixtures hold {total} bytes");
}

/// Every JSON example in docs/protocol.md is a message or command of the protocol as built.
#[test]
fn the_protocol_reference_examples_parse() {
    use camscroll::protocol::{ServerMessage, parse_command};
    let doc = std::fs::read_to_string(root().join("docs/protocol.md")).unwrap();
    let (mut messages, mut commands) = (0, 0);
    for line in doc.split(['`', '\n']) {
        let line = line
            .trim()
            .trim_start_matches("S: ")
            .trim_start_matches("C: ");
        if line.starts_with("{\"type\"") {
            serde_json::from_str::<ServerMessage>(line)
                .unwrap_or_else(|e| panic!("docs/protocol.md: {line}: {e}"));
            messages += 1;
        } else if line.starts_with("{\"cmd\"") {
            parse_command(line.as_bytes())
                .unwrap_or_else(|e| panic!("docs/protocol.md: {line}: {e:?}"));
            commands += 1;
        }
    }
    assert!(
        messages >= 12 && commands >= 10,
        "{messages} messages, {commands} commands"
    );
}

/// config/camscroll.toml documents every key with its built-in default.
#[test]
fn the_example_config_shows_the_defaults() {
    use camscroll::config::{self, Overrides};
    let path = root().join("config/camscroll.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let example = config::from_str(&text, "example", &Overrides::default()).unwrap();
    let defaults = config::from_str("", "defaults", &Overrides::default()).unwrap();
    assert_eq!(example.effective, defaults.effective);
    // Every key of every section (and subsection) is written out (or shown commented out, for
    // paths).
    fn check(text: &str, section: &str, keys: &serde_json::Value) {
        assert!(
            text.contains(&format!("[{section}]")),
            "[{section}] missing"
        );
        for (key, value) in keys.as_object().unwrap() {
            if value.is_object() {
                check(text, &format!("{section}.{key}"), value);
                continue;
            }
            let shown = text.lines().any(|l| {
                let l = l.trim_start_matches("# ").trim_start();
                l.starts_with(&format!("{key} ="))
            });
            assert!(shown, "{section}.{key} is not in config/camscroll.toml");
        }
    }
    let all = serde_json::to_value(&defaults.effective).unwrap();
    // Keys as the config file spells them: `replay.loop` (the field `looped`, renamed).
    assert_eq!(all["replay"]["loop"], false, "{}", all["replay"]);
    assert!(all["replay"].get("looped").is_none(), "{}", all["replay"]);
    for (section, keys) in all.as_object().unwrap() {
        check(&text, section, keys);
    }
}
