//! The documents against the program (issue 31): the settings tables' defaults against the
//! built-in defaults, the README's binary size against the stripped binary, the man pages'
//! exit statuses and paths against what the binary does and reads, the help's summaries
//! against the subcommands, and the natural-scrolling page against the settings it names.

use crate::support::*;
use serde_json::Value;
use std::process::{Command, Stdio};

fn read(path: &str) -> String {
    std::fs::read_to_string(root().join(path)).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// The built-in defaults, as `camscroll ctl get` reports them.
fn defaults() -> Value {
    camscroll::config::from_str("", "defaults", &camscroll::config::Overrides::default())
        .unwrap()
        .view()
}

fn lookup<'a>(v: &'a Value, key: &str) -> Option<&'a Value> {
    key.split('.').try_fold(v, |v, k| v.get(k))
}

/// The README and every page under docs/ (not the benchmarks' reports, whose tables are
/// measurements of named variants).
fn documents() -> Vec<(String, String)> {
    let mut out = vec![("README.md".to_string(), read("README.md"))];
    for entry in std::fs::read_dir(root().join("docs")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "md") {
            let name = format!("docs/{}", path.file_name().unwrap().to_string_lossy());
            out.push((name.clone(), read(&name)));
        }
    }
    out
}

/// A documented default as it compares with the JSON value: `None` when it is words
/// ("unset", "see above", "on: ...") rather than a value.
fn documented_value(cell: &str) -> Option<Value> {
    let c = cell.trim();
    let bare = c.trim_matches('`').trim_matches('"');
    if c == "empty" {
        return Some(Value::Array(Vec::new()));
    }
    if let Ok(n) = bare.parse::<f64>() {
        return Some(serde_json::json!(n));
    }
    match bare {
        "true" => return Some(Value::Bool(true)),
        "false" => return Some(Value::Bool(false)),
        _ => {}
    }
    let word = !bare.is_empty() && !bare.contains(' ') && !bare.contains(':');
    (word && (c.starts_with('`') || c.starts_with('/'))).then(|| Value::String(bare.into()))
}

fn same(doc: &Value, actual: &Value) -> bool {
    match (doc, actual) {
        (Value::Number(a), Value::Number(b)) => a.as_f64() == b.as_f64(),
        (Value::Array(a), Value::Null) => a.is_empty(),
        _ => doc == actual,
    }
}

#[test]
fn the_settings_tables_give_the_built_in_defaults() {
    let defaults = defaults();
    let mut checked = 0;
    for (doc, text) in documents() {
        let mut in_table = false;
        for line in text.lines() {
            if line.starts_with("| key | default |") {
                in_table = true;
                continue;
            }
            if !line.starts_with('|') {
                in_table = false;
                continue;
            }
            if !in_table || line.starts_with("|---") {
                continue;
            }
            let cells: Vec<&str> = line.trim_matches('|').split(" | ").collect();
            // The dotted keys in backticks (a note such as "(and `_gids`)" names none).
            let keys: Vec<&str> = cells[0]
                .split('`')
                .skip(1)
                .step_by(2)
                .filter(|k| k.contains('.'))
                .collect();
            for key in &keys {
                if let Some(section) = key.strip_suffix(".*") {
                    assert!(
                        lookup(&defaults, section).is_some_and(Value::is_object),
                        "{doc}: `{key}` is not a section of the settings"
                    );
                } else {
                    assert!(
                        lookup(&defaults, key).is_some(),
                        "{doc}: `{key}` is not a setting"
                    );
                }
            }
            // One value for every key of the row, or one each.
            let mut values: Vec<&str> = cells[1].split(", ").collect();
            if values.len() == 1 {
                values = vec![values[0]; keys.len()];
            }
            if values.len() != keys.len() {
                continue;
            }
            for (key, cell) in keys.iter().zip(values) {
                // An unset key (null) has a default derived at run time, in words.
                let (Some(doc_value), Some(actual)) = (
                    documented_value(cell),
                    lookup(&defaults, key).filter(|v| !v.is_null()),
                ) else {
                    continue;
                };
                assert!(
                    same(&doc_value, actual),
                    "{doc}: `{key}` is documented as {cell}, its default is {actual}"
                );
                checked += 1;
            }
        }
    }
    // The table is there and most of its rows are values (not words).
    assert!(checked >= 8, "only {checked} defaults checked");
}

/// Every key of the documented config file (camscroll.toml(5)), dotted, with its value.
fn leaves(prefix: &str, table: &toml::Table, out: &mut Vec<(String, toml::Value)>) {
    for (k, v) in table {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(t) => leaves(&key, t, out),
            v => out.push((key, v.clone())),
        }
    }
}

#[test]
fn the_documented_config_file_gives_the_built_in_defaults() {
    let file: toml::Table = read("config/camscroll.toml").parse().unwrap();
    let mut keys = Vec::new();
    leaves("", &file, &mut keys);
    let defaults = defaults();
    assert!(keys.len() > 20, "{keys:?}");
    for (key, value) in keys {
        let actual = lookup(&defaults, &key)
            .unwrap_or_else(|| panic!("config/camscroll.toml: {key} is not a setting"));
        let doc = serde_json::to_value(&value).unwrap();
        assert!(
            same(&doc, actual),
            "config/camscroll.toml gives {key} = {value}, its default is {actual}"
        );
    }
}

#[test]
fn the_readme_gives_the_stripped_binarys_size() {
    let docs: String = documents().into_iter().map(|(_, text)| text).collect();
    let (_, after) = docs
        .split_once("binary is stripped (")
        .expect("the README or docs/ give the stripped binary's size");
    let mb: f64 = after
        .split_once(" MB)")
        .and_then(|(n, _)| n.parse().ok())
        .expect("as N.N MB");
    let dir = tempfile::tempdir().unwrap();
    let stripped = dir.path().join("camscroll");
    let out = Command::new("strip")
        .arg("--strip-all")
        .arg(bin())
        .arg("-o")
        .arg(&stripped)
        .output()
        .expect("strip (binutils) runs");
    assert!(out.status.success(), "{out:?}");
    let actual = std::fs::metadata(&stripped).unwrap().len() as f64 / 1e6;
    // Within 10 %: the figure is rounded and moves a little with every change.
    assert!(
        (actual - mb).abs() <= 0.1 * actual,
        "the README says {mb} MB, the stripped binary is {actual:.1} MB"
    );
}

/// The man pages' EXIT STATUS paragraph (the root page's, as xtask writes it): each status and
/// what it says it is for.
fn exit_statuses() -> Vec<(u8, String)> {
    let man = read("xtask/src/man.rs");
    let (_, para) = man
        .split_once(".SH EXIT STATUS\n")
        .expect("an EXIT STATUS section");
    let para = para.split("\"#").next().unwrap().replace('\n', " ");
    let mut out = Vec::new();
    for part in para.split(',').flat_map(|p| p.split(" and ")) {
        let part = part.trim().trim_end_matches('.');
        let (n, what) = part.split_once(" on ").unwrap_or(("", part));
        match n.trim().parse::<u8>() {
            Ok(n) => out.push((n, what.to_string())),
            Err(_) => {
                if let Some(last) = out.last_mut() {
                    last.1.push_str(", ");
                    last.1.push_str(part);
                }
            }
        }
    }
    out
}

fn status_for(statuses: &[(u8, String)], what: &str) -> Option<u8> {
    statuses
        .iter()
        .find(|(_, s)| s.contains(what))
        .map(|(n, _)| *n)
}

#[test]
fn the_exit_statuses_documented_are_those_of_the_binary() {
    let statuses = exit_statuses();
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let code = |args: &[&str]| {
        camscroll()
            .args(args)
            .stdin(Stdio::null())
            .output()
            .unwrap()
            .status
            .code()
    };
    let s = sock.to_str().unwrap();
    // A camera that cannot be opened.
    let camera = code(&["run", "--device", "/dev/no-such-camera", "--socket", s]);
    assert_eq!(
        camera.map(|c| c as u8),
        status_for(&statuses, "camera"),
        "the man page: {statuses:?}"
    );
    // A daemon that is not there: a runtime failure.
    assert_eq!(
        code(&["ctl", "--socket", s, "status"]).map(|c| c as u8),
        status_for(&statuses, "runtime"),
        "{statuses:?}"
    );
    // Usage and configuration errors.
    assert_eq!(
        code(&["run", "--no-such-option"]).map(|c| c as u8),
        status_for(&statuses, "usage"),
        "{statuses:?}"
    );
    assert_eq!(
        code(&["replay", "--set", "tracker.windw=3", "/dev/null"]).map(|c| c as u8),
        status_for(&statuses, "configuration"),
        "{statuses:?}"
    );
}

#[test]
fn the_man_pages_name_the_config_files_camscroll_reads() {
    let man = read("xtask/src/man.rs");
    let (_, files) = man.split_once(".SH FILES\n").expect("a FILES section");
    let files = files.split(".SH ").next().unwrap();
    assert!(files.contains(camscroll::config::SYSTEM_CONFIG), "{files}");
    // The user's, as config::find looks for it.
    assert!(
        files.contains("$XDG_CONFIG_HOME/camscroll/camscroll.toml"),
        "{files}"
    );
    assert!(
        files.contains("~/.config/camscroll/camscroll.toml"),
        "{files}"
    );
    // And --config (in camscroll-run(1) and every page with it) points at them, not at a
    // file of the source tree.
    let help = String::from_utf8(run_bin(&["run", "--help"]).stdout).unwrap();
    let config = help
        .lines()
        .skip_while(|l| !l.contains("--config"))
        .take_while(|l| !l.trim_start().starts_with("--set"))
        .collect::<Vec<_>>()
        .join(" ");
    assert!(!config.contains("config/camscroll.toml"), "{config}");
    assert!(
        config.contains("~/.config/camscroll/camscroll.toml"),
        "{config}"
    );
    assert!(
        config.contains(camscroll::config::SYSTEM_CONFIG),
        "{config}"
    );
}

#[test]
fn the_summaries_name_every_action() {
    let top = String::from_utf8(run_bin(&["--help"]).stdout).unwrap();
    let ctl_line = top
        .lines()
        .find(|l| l.trim_start().starts_with("ctl "))
        .expect("camscroll --help lists ctl");
    let ctl = String::from_utf8(run_bin(&["ctl", "--help"]).stdout).unwrap();
    let actions: Vec<&str> = ctl
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|a| *a != "help")
        .collect();
    assert!(actions.len() >= 7, "{ctl}");
    for a in actions {
        assert!(
            ctl_line.contains(a),
            "the ctl summary leaves out {a}: {ctl_line}"
        );
    }
}

#[test]
fn the_natural_scrolling_page_is_linked_and_names_real_settings() {
    let page = read("docs/natural-scrolling.md");
    assert!(read("README.md").contains("docs/natural-scrolling.md"));
    let defaults = defaults();
    let name = lookup(&defaults, "output.uinput.name")
        .and_then(Value::as_str)
        .unwrap();
    assert!(
        page.contains(&format!("`{name}`")),
        "the wheel's name {name}"
    );
    for word in page.split('`').skip(1).step_by(2) {
        let key = word.split('=').next().unwrap().trim();
        let dotted = key.starts_with("scroll.") || key.starts_with("output.");
        if dotted && !key.contains(' ') {
            assert!(lookup(&defaults, key).is_some(), "{key} is not a setting");
        }
    }
}
