//! Settings a release removed: a config file (or `--set`) that still gives one loads with a
//! warning that names the key and says what took its place, for one release; a client's live
//! `set` of one is refused with the same words. Then the key goes from the list, and an old
//! file gets the unknown-key error.

/// Each removed key (dotted), and what took its place. Sorted by key.
pub const REMOVED: &[(&str, &str)] = &[
    (
        "scroll.acceleration.speed_high",
        "a constant, 600 camera px/s, chosen on the simulated panel (docs/bench/feel.md); scroll.acceleration.max_gain sets how much faster fast moves go",
    ),
    (
        "scroll.acceleration.speed_low",
        "a constant, 100 camera px/s, chosen on the simulated panel (docs/bench/feel.md); slower moves keep gain 1",
    ),
    (
        "scroll.auto_pause.resume_after_s",
        "a constant, 0.5 s of stable tracking; scroll.auto_pause.after_s is the cover time",
    ),
    (
        "scroll.axis_lock.angle_deg",
        "a constant, 12 degrees; scroll.axis_lock.enabled switches the lock",
    ),
    (
        "scroll.inertia.min_speed",
        "a constant, 400 px/s; scroll.inertia.friction sets how far a fling goes",
    ),
    (
        "scroll.inertia.stop_speed",
        "a constant, 30 px/s; scroll.inertia.friction sets how far a fling goes",
    ),
    (
        "scroll.inertia.window_s",
        "a constant, 0.1 s; scroll.inertia.friction sets how far a fling goes",
    ),
    (
        "scroll.smoothing.beta",
        "a constant of the 1-euro filter; scroll.smoothing.enabled switches it",
    ),
    (
        "scroll.smoothing.d_cutoff",
        "a constant of the 1-euro filter; scroll.smoothing.enabled switches it",
    ),
    (
        "scroll.smoothing.min_cutoff",
        "a constant, 4 Hz: less smoothing let tremor scroll at rest on the simulated panel (docs/bench/feel.md); scroll.smoothing.enabled switches it",
    ),
    (
        "server.max_requests_per_second",
        "a constant: 100 requests a second per client, bursts of as many",
    ),
    (
        "server.reserved_slots",
        "derived from server.max_clients: one slot in 64 kept for control users, 4 to 64",
    ),
    (
        "tracker.glitch_jump",
        "a frame is set aside when its motion jumps by more than 1/16 of the tracking width",
    ),
    (
        "zoom.hysteresis",
        "a constant, 0.5; zoom.threshold sets the dead zone",
    ),
    ("zoom.smoothing", "a constant, 0.05 s"),
];

/// What took the place of `key`, if this release removed it.
pub fn why_removed(key: &str) -> Option<&'static str> {
    find(REMOVED, key)
}

fn find(list: &[(&str, &'static str)], key: &str) -> Option<&'static str> {
    list.iter().find(|(k, _)| *k == key).map(|(_, why)| *why)
}

/// Takes every key of `list` out of `table`, and says what was taken, one line a key.
pub(super) fn strip(table: &mut toml::Table, list: &[(&str, &str)]) -> Vec<String> {
    let mut warnings = Vec::new();
    for (key, why) in list {
        if remove_dotted(table, key) {
            warnings.push(format!(
                "{key} is no longer a setting ({why}); it is ignored"
            ));
        }
    }
    warnings
}

/// Removes the dotted `key` from `table`; whether it was there.
fn remove_dotted(table: &mut toml::Table, key: &str) -> bool {
    match key.split_once('.') {
        None => table.remove(key).is_some(),
        Some((section, rest)) => match table.get_mut(section) {
            Some(toml::Value::Table(inner)) => remove_dotted(inner, rest),
            _ => false,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIST: &[(&str, &str)] = &[
        ("scroll.smoothing.d_cutoff", "derived from the frame rate"),
        ("tracker.epsilon", "a constant now"),
    ];

    #[test]
    fn removed_keys_are_taken_out_with_one_warning_each() {
        let mut table: toml::Table = "[tracker]\nepsilon = 0.1\nfeatures = 40\n\
             [scroll.smoothing]\nd_cutoff = 2.0\nbeta = 0.1\n"
            .parse()
            .unwrap();
        let warnings = strip(&mut table, LIST);
        assert_eq!(warnings.len(), 2, "{warnings:?}");
        assert!(
            warnings[0].contains("scroll.smoothing.d_cutoff"),
            "{warnings:?}"
        );
        assert!(
            warnings[0].contains("derived from the frame rate"),
            "{warnings:?}"
        );
        assert!(warnings[1].contains("tracker.epsilon"), "{warnings:?}");
        assert_eq!(table["tracker"].as_table().unwrap().len(), 1);
        assert!(table["tracker"].get("features").is_some());
        assert!(table["scroll"]["smoothing"].get("beta").is_some());
        assert!(table["scroll"]["smoothing"].get("d_cutoff").is_none());
        // Nothing to take: no warning, the table as it was.
        let mut plain: toml::Table = "[tracker]\nfeatures = 40\n".parse().unwrap();
        let before = plain.clone();
        assert!(strip(&mut plain, LIST).is_empty());
        assert_eq!(plain, before);
        assert_eq!(find(LIST, "tracker.epsilon"), Some("a constant now"));
        assert_eq!(find(LIST, "tracker.features"), None);
    }

    #[test]
    fn the_list_is_sorted_and_names_each_key_once() {
        let keys: Vec<&str> = REMOVED.iter().map(|(k, _)| *k).collect();
        let mut sorted = keys.clone();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(keys, sorted);
        assert!(
            REMOVED
                .iter()
                .all(|(k, why)| k.contains('.') && !why.is_empty())
        );
    }
}
