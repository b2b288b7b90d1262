//! Tidy checks on the source text, in the way rust-analyzer's tidy tests keep its architecture:
//! the invariants ARCHITECTURE.md states about imports and shape, checked on every `.rs` file
//! under src/ and crates/. A failure names the file and line.
//!
//! The files are read as text: comments and the insides of string and character literals are
//! blanked first (line breaks kept, so that line numbers hold), so that a doc comment or an
//! error message that names a crate is not an import.

use crate::support::root;
use std::path::Path;

/// The longest a function may be, in lines from its `fn` to its closing brace.
const MAX_FN_LINES: usize = 100;

/// Each foreign dependency, as it appears in paths, and the only place that may use it (a
/// file, or a folder ending in `/`).
const HOMES: [(&str, &[&str]); 7] = [
    ("v4l", &["src/source/v4l2.rs"]),
    ("opencv", &["src/tracker/"]),
    ("zune_jpeg", &["src/source/mjpeg.rs"]),
    ("zune_core", &["src/source/mjpeg.rs"]),
    ("evdev", &["src/output/uinput.rs"]),
    ("io_uring", &["src/server/uring.rs"]),
    (
        "crossterm",
        &["src/view.rs", "src/trial/ui.rs", "src/screen.rs"],
    ),
];

/// Modules of pure code: they do no I/O and spawn nothing, so that they are tested on values.
const PURE: [&str; 11] = [
    "src/gesture.rs",
    "src/motion.rs",
    "src/motion/fit.rs",
    "src/frame.rs",
    "src/pretty.rs",
    "src/output/wheel.rs",
    "src/daemon/demand.rs",
    "src/zoom.rs",
    "src/trial/task.rs",
    "src/trial/score.rs",
    "src/trial/hand.rs",
];

/// What pure code must not name.
const IMPURE: [&str; 8] = [
    "std::fs",
    "std::net",
    "std::os::unix::net",
    "std::thread",
    "tokio::spawn",
    "tokio::task",
    "tokio::net",
    "tokio::fs",
];

/// The protocol crate's dependencies: serde and serde_json, libc (the listener's uid, a
/// connect that gives up), and tokio behind a feature.
const PROTOCOL_DEPENDENCIES: [&str; 4] = ["serde", "serde_json", "libc", "tokio"];

/// A source file: its path from the repository's root (with `/`), and its text with comments
/// and literals blanked.
struct Source {
    path: String,
    code: String,
}

impl Source {
    /// The line (from 1) of byte offset `at`.
    fn line_of(&self, at: usize) -> usize {
        self.code[..at].matches('\n').count() + 1
    }
}

/// Every `.rs` file under src/ and crates/, in path order.
fn sources() -> Vec<Source> {
    let mut paths = Vec::new();
    for dir in ["src", "crates"] {
        collect(&root().join(dir), &mut paths);
    }
    paths.sort();
    let sources: Vec<Source> = paths
        .into_iter()
        .map(|p| Source {
            path: p
                .strip_prefix(root())
                .unwrap()
                .to_string_lossy()
                .replace('\\', "/"),
            code: blank_comments_and_literals(&std::fs::read_to_string(&p).unwrap()),
        })
        .collect();
    assert!(sources.len() > 20, "found only {} sources", sources.len());
    sources
}

fn collect(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            if path.file_name().is_some_and(|n| n != "target") {
                collect(&path, out);
            }
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

fn is_ident(c: u8) -> bool {
    c.is_ascii_alphanumeric() || c == b'_'
}

/// `text` with comments and the insides of string and character literals replaced by spaces,
/// line breaks kept. Lifetimes stay.
fn blank_comments_and_literals(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = b.to_vec();
    let blank = |out: &mut Vec<u8>, from: usize, to: usize| {
        for c in &mut out[from..to.min(b.len())] {
            if *c != b'\n' {
                *c = b' ';
            }
        }
    };
    let mut i = 0;
    while i < b.len() {
        let prev_ident = i > 0 && is_ident(b[i - 1]);
        let end = if b[i..].starts_with(b"//") {
            Some(
                b[i..]
                    .iter()
                    .position(|&c| c == b'\n')
                    .map_or(b.len(), |n| i + n),
            )
        } else if b[i..].starts_with(b"/*") {
            Some(block_comment_end(b, i))
        } else if !prev_ident && let Some(end) = raw_string_end(b, i) {
            Some(end)
        } else if b[i] == b'"' {
            Some(string_end(b, i + 1))
        } else if b[i] == b'\'' {
            char_literal_end(text, i)
        } else {
            None
        };
        match end {
            Some(end) => {
                blank(&mut out, i, end);
                i = end;
            }
            None => i += 1,
        }
    }
    String::from_utf8(out).expect("only ASCII bytes were replaced")
}

/// Past the end of the (nested) block comment starting at `i`.
fn block_comment_end(b: &[u8], mut i: usize) -> usize {
    let mut depth = 0;
    while i < b.len() {
        if b[i..].starts_with(b"/*") {
            depth += 1;
            i += 2;
        } else if b[i..].starts_with(b"*/") {
            depth -= 1;
            i += 2;
            if depth == 0 {
                return i;
            }
        } else {
            i += 1;
        }
    }
    b.len()
}

/// Past the closing quote of the string whose contents start at `i`.
fn string_end(b: &[u8], mut i: usize) -> usize {
    while i < b.len() {
        match b[i] {
            b'\\' => i += 2,
            b'"' => return i + 1,
            _ => i += 1,
        }
    }
    b.len()
}

/// Past the end of a raw string (`r"…"`, `br#"…"#`, `cr"…"`) starting at `i`, if one does.
fn raw_string_end(b: &[u8], i: usize) -> Option<usize> {
    let mut j = i;
    if j < b.len() && (b[j] == b'b' || b[j] == b'c') {
        j += 1;
    }
    if j >= b.len() || b[j] != b'r' {
        return None;
    }
    j += 1;
    let hashes = b[j..].iter().take_while(|&&c| c == b'#').count();
    j += hashes;
    if j >= b.len() || b[j] != b'"' {
        return None;
    }
    let mut close = vec![b'"'];
    close.extend(std::iter::repeat_n(b'#', hashes));
    let body = j + 1;
    Some(
        b[body..]
            .windows(close.len())
            .position(|w| w == close.as_slice())
            .map_or(b.len(), |n| body + n + close.len()),
    )
}

/// Past the end of the character literal whose quote is at `i` (`'x'`, `'\n'`, `'\u{7f}'`),
/// or `None` for a lifetime (`'a`).
fn char_literal_end(text: &str, i: usize) -> Option<usize> {
    let b = text.as_bytes();
    if b.get(i + 1) == Some(&b'\\') {
        let close = b.get(i + 3..)?.iter().position(|&c| c == b'\'')?;
        return Some(i + 3 + close + 1);
    }
    // One character (of one or more bytes), then the closing quote.
    let after = i + 1 + text[i + 1..].chars().next()?.len_utf8();
    (b.get(after) == Some(&b'\'')).then_some(after + 1)
}

/// Where `word` stands in `code` as a whole path segment (not the tail of a longer name).
fn occurrences<'a>(code: &'a str, word: &'a str) -> impl Iterator<Item = usize> + 'a {
    code.match_indices(word).map(|(at, _)| at).filter(|&at| {
        let b = code.as_bytes();
        let before = at == 0 || !is_ident(b[at - 1]);
        let after = b.get(at + word.len()).is_none_or(|&c| !is_ident(c));
        before && after
    })
}

/// A function: its name, and the lines (from 1) of its `fn` and of its closing brace.
#[derive(Debug, PartialEq)]
struct Function {
    name: String,
    first: usize,
    last: usize,
}

impl Function {
    fn lines(&self) -> usize {
        self.last - self.first + 1
    }
}

/// Every function with a body in blanked `code`, nested ones too.
fn functions(code: &str) -> Vec<Function> {
    let b = code.as_bytes();
    let line_of = |at: usize| code[..at].matches('\n').count() + 1;
    let mut found = Vec::new();
    for at in occurrences(code, "fn") {
        // `fn name`, not a function pointer type (`fn(f32) -> f32`).
        let rest = &code[at + 2..];
        let name_at = rest.len() - rest.trim_start().len();
        let name: String = rest[name_at..]
            .bytes()
            .take_while(|&c| is_ident(c))
            .map(char::from)
            .collect();
        if name_at == 0 || name.is_empty() {
            continue;
        }
        // The body's opening brace: the first `{` outside parentheses and brackets, unless a
        // `;` (a declaration without a body) comes first.
        let mut depth = 0i32;
        let mut open = None;
        for (i, &c) in b.iter().enumerate().skip(at + 2 + name_at + name.len()) {
            match c {
                b'(' | b'[' => depth += 1,
                b')' | b']' => depth -= 1,
                b';' if depth == 0 => break,
                b'{' if depth == 0 => {
                    open = Some(i);
                    break;
                }
                _ => {}
            }
        }
        let Some(open) = open else { continue };
        let mut depth = 0;
        let close = b[open..]
            .iter()
            .position(|&c| {
                depth += match c {
                    b'{' => 1,
                    b'}' => -1,
                    _ => 0,
                };
                depth == 0
            })
            .map_or(b.len(), |n| open + n);
        found.push(Function {
            name,
            first: line_of(at),
            last: line_of(close),
        });
    }
    found
}

/// Fails with every violation, one per line.
fn assert_none(what: &str, violations: Vec<String>) {
    assert!(violations.is_empty(), "{what}:\n{}", violations.join("\n"));
}

fn is_home(path: &str, homes: &[&str]) -> bool {
    homes
        .iter()
        .any(|h| path == *h || (h.ends_with('/') && path.starts_with(h)))
}

#[test]
fn each_foreign_dependency_is_used_in_its_home_only() {
    let sources = sources();
    let mut violations = Vec::new();
    for (krate, homes) in HOMES {
        for home in homes {
            assert!(
                root().join(home).exists(),
                "{home} (home of {krate}) is gone"
            );
        }
        let path = format!("{krate}::");
        for s in &sources {
            if is_home(&s.path, homes) {
                continue;
            }
            for at in occurrences(&s.code, krate).filter(|&at| s.code[at..].starts_with(&path)) {
                violations.push(format!(
                    "{}:{}: uses `{krate}`, which only {} may",
                    s.path,
                    s.line_of(at),
                    homes.join(", ")
                ));
            }
        }
    }
    assert_none("foreign dependencies out of their homes", violations);
}

#[test]
fn pure_modules_do_no_io_and_spawn_nothing() {
    let sources = sources();
    let mut violations = Vec::new();
    for path in PURE {
        let s = sources
            .iter()
            .find(|s| s.path == path)
            .unwrap_or_else(|| panic!("{path} (a pure module) is gone"));
        for word in IMPURE {
            for at in occurrences(&s.code, word) {
                violations.push(format!(
                    "{}:{}: pure code names `{word}`",
                    s.path,
                    s.line_of(at)
                ));
            }
        }
    }
    assert_none("I/O or threads in pure modules", violations);
}

#[test]
fn the_protocol_crate_depends_on_serde_alone() {
    let path = "crates/camscroll-protocol/Cargo.toml";
    let manifest: toml::Table = std::fs::read_to_string(root().join(path))
        .unwrap()
        .parse()
        .unwrap();
    for table in ["build-dependencies", "target"] {
        assert!(!manifest.contains_key(table), "{path}: [{table}]");
    }
    let deps = manifest["dependencies"].as_table().unwrap();
    for (name, spec) in deps {
        assert!(
            PROTOCOL_DEPENDENCIES.contains(&name.as_str()),
            "{path}: depends on {name}; an app that uses the protocol must need only {PROTOCOL_DEPENDENCIES:?}"
        );
        if name == "tokio" {
            assert_eq!(
                spec.get("optional").and_then(|o| o.as_bool()),
                Some(true),
                "{path}: tokio must be optional (the `tokio` feature)"
            );
        }
    }
}

#[test]
fn no_function_is_longer_than_100_lines() {
    let mut violations = Vec::new();
    let mut longest = (0, String::new());
    for s in sources() {
        for f in functions(&s.code) {
            if f.lines() > longest.0 {
                longest = (f.lines(), format!("{}:{} {}", s.path, f.first, f.name));
            }
            if f.lines() > MAX_FN_LINES {
                violations.push(format!(
                    "{}:{}: fn {} has {} lines (at most {MAX_FN_LINES})",
                    s.path,
                    f.first,
                    f.name,
                    f.lines()
                ));
            }
        }
    }
    assert_none("functions too long", violations);
    eprintln!("the longest function: {} lines, {}", longest.0, longest.1);
}

/// The scanner itself: what it blanks, and the functions it finds, on a sample that holds
/// each thing that could mislead it.
#[test]
fn the_scanner_sees_through_comments_literals_and_signatures() {
    let sample = r###"
// fn commented() { opencv::core }
/// A doc comment naming v4l::Device.
fn fourcc(f: u8) -> Option<[u8; 4]> {
    let s = "} opencv::x {";
    let r = r#"{"cmd":"x"} "# ;
    let c = ('{', '\'', '\u{7d}');
    None
}
/* block /* nested */ fn hidden() {} */
pub(crate) async fn outer<'a>(x: &'a str, g: fn(u8) -> u8) -> &'a str {
    fn inner() {
        let _ = b"{";
    }
    x
}
trait T {
    fn declared(&self) -> [u8; 2];
}
"###;
    let code = blank_comments_and_literals(sample);
    assert_eq!(code.lines().count(), sample.lines().count());
    assert_eq!(occurrences(&code, "opencv").count(), 0, "{code}");
    assert_eq!(occurrences(&code, "v4l").count(), 0, "{code}");
    assert!(code.contains("'a str"), "lifetimes stay: {code}");
    let found: Vec<(String, usize)> = functions(&code)
        .into_iter()
        .map(|f| (f.name.clone(), f.lines()))
        .collect();
    assert_eq!(
        found,
        [
            ("fourcc".into(), 6),
            ("outer".into(), 6),
            ("inner".into(), 3)
        ]
    );
}
