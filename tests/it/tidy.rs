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
    ("io_uring", &["src/server/fanout/uring.rs"]),
    (
        "crossterm",
        &["src/view.rs", "src/trial/ui.rs", "src/screen.rs"],
    ),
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

/// The offset of the `}` that closes the `{` at `open` (comments and literals already blanked).
fn matching_brace(b: &[u8], open: usize) -> Option<usize> {
    let mut depth = 0i32;
    b[open..]
        .iter()
        .position(|&c| {
            depth += match c {
                b'{' => 1,
                b'}' => -1,
                _ => 0,
            };
            depth == 0
        })
        .map(|n| open + n)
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
        let close = matching_brace(b, open).unwrap_or(b.len());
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

/// ARCHITECTURE.md's text, and one of its `## ` sections.
fn architecture() -> String {
    std::fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap()
}

fn section<'a>(doc: &'a str, heading: &str) -> &'a str {
    let start = doc
        .find(&format!("\n## {heading}\n"))
        .unwrap_or_else(|| panic!("ARCHITECTURE.md has no section {heading:?}"));
    let rest = &doc[start + heading.len() + 4..];
    &rest[..rest.find("\n## ").unwrap_or(rest.len())]
}

/// The words between backticks in `text`.
fn ticked(text: &str) -> Vec<&str> {
    text.split('`').skip(1).step_by(2).collect()
}

/// The pure modules the doc names (the invariant that begins "Pure modules"), as paths from the
/// root: the doc gives them from `src/`.
fn pure_modules(doc: &str) -> Vec<String> {
    let invariants = section(doc, "Invariants");
    let start = invariants
        .find("- Pure modules")
        .expect("the invariants name the pure modules");
    let bullet = &invariants[start..];
    let bullet = &bullet[..bullet[2..].find("\n- ").map_or(bullet.len(), |e| e + 2)];
    let list = &bullet[..bullet
        .find(". They")
        .expect("the list ends with \". They\"")];
    ticked(list).iter().map(|m| format!("src/{m}")).collect()
}

#[test]
fn pure_modules_do_no_io_and_spawn_nothing() {
    let sources = sources();
    let pure = pure_modules(&architecture());
    assert!(pure.len() >= 10, "the doc names only {pure:?}");
    let mut violations = Vec::new();
    for path in &pure {
        let Some(s) = sources.iter().find(|s| &s.path == path) else {
            violations.push(format!(
                "{path}: named pure in ARCHITECTURE.md, but not a source file"
            ));
            continue;
        };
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

/// The code map's rows: the paths of the first cell, and the whole row's text.
fn code_map(doc: &str) -> Vec<(Vec<String>, String)> {
    section(doc, "Code map")
        .lines()
        .filter(|l| l.starts_with("| `"))
        .map(|row| {
            let first = row[1..].split(" | ").next().unwrap_or("");
            let paths = ticked(first).iter().map(|p| p.to_string()).collect();
            (paths, row.to_string())
        })
        .collect()
}

/// Whether the code map names `path`: a row for the file itself, or a row for a folder above
/// it that names the file by its path inside that folder.
fn mapped(map: &[(Vec<String>, String)], path: &str) -> bool {
    map.iter().any(|(paths, row)| {
        paths.iter().any(|p| {
            p == path
                || (p.ends_with('/')
                    && path
                        .strip_prefix(p.as_str())
                        .is_some_and(|inside| row.contains(&format!("`{inside}`"))))
        })
    })
}

#[test]
fn every_source_file_is_in_the_code_map() {
    let map = code_map(&architecture());
    assert!(map.len() > 20, "the code map has only {} rows", map.len());
    let missing: Vec<String> = sources()
        .iter()
        .filter(|s| !mapped(&map, &s.path))
        .map(|s| format!("{}: not in ARCHITECTURE.md's code map", s.path))
        .collect();
    assert_none("source files missing from the code map", missing);
    let stale: Vec<String> = map
        .iter()
        .flat_map(|(paths, _)| paths)
        .filter(|p| !p.contains('*') && !root().join(p.as_str()).exists())
        .map(|p| format!("{p}: in the code map, but not in the repository"))
        .collect();
    assert_none("code map rows for what is gone", stale);
}

#[test]
fn the_code_map_check_reads_folder_rows() {
    let doc = "x\n## Code map\n\n| path | concern |\n|---|---|\n| `src/a.rs` | one |\n\
               | `src/b/` | `mod.rs`: the surface; `c.rs`: the rest |\n\n## Invariants\n\n\
               - Pure modules (tidy): `a.rs`, `b/c.rs`. They do nothing.\n- Other.\n";
    let map = code_map(doc);
    assert!(mapped(&map, "src/a.rs"));
    assert!(mapped(&map, "src/b/mod.rs"));
    assert!(mapped(&map, "src/b/c.rs"));
    assert!(!mapped(&map, "src/b/d.rs"));
    assert!(!mapped(&map, "src/ab.rs"));
    assert_eq!(pure_modules(doc), ["src/a.rs", "src/b/c.rs"]);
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

/// Modules below `config`: config imports their parameter types, so they must not import it
/// (their keys are checked with `settings`, a leaf). A file, or a folder ending in `/`.
const BELOW_CONFIG: [&str; 11] = [
    "src/tracker/",
    "src/motion.rs",
    "src/motion/",
    "src/gesture/",
    "src/zoom.rs",
    "src/source/",
    "src/output/",
    "src/frame.rs",
    "src/settings.rs",
    "src/pretty.rs",
    "src/protocol.rs",
];

/// The module path of a file under src/ (`src/server/hub.rs` -> `["server", "hub"]`,
/// `src/config/mod.rs` -> `["config"]`, `src/lib.rs` -> `[]`).
fn module_of(path: &str) -> Option<Vec<String>> {
    let rest = path.strip_prefix("src/")?.strip_suffix(".rs")?;
    let mut parts: Vec<String> = rest.split('/').map(String::from).collect();
    if matches!(
        parts.last().map(String::as_str),
        Some("mod" | "lib" | "main")
    ) {
        parts.pop();
    }
    Some(parts)
}

/// The paths a `use` tree (or a plain path) names, from `at`, the first byte after a root
/// segment's `::`: `a::{b, c::d}` gives `[a, b]` and `[a, c, d]`.
fn use_paths(code: &str, at: usize) -> Vec<Vec<String>> {
    fn tree(b: &[u8], i: &mut usize, prefix: Vec<String>, out: &mut Vec<Vec<String>>) {
        let skip_space = |i: &mut usize| {
            while *i < b.len() && b[*i].is_ascii_whitespace() {
                *i += 1;
            }
        };
        let mut path = prefix;
        loop {
            skip_space(i);
            if *i < b.len() && b[*i] == b'{' {
                *i += 1;
                loop {
                    tree(b, i, path.clone(), out);
                    skip_space(i);
                    match b.get(*i) {
                        Some(b',') => *i += 1,
                        Some(b'}') => {
                            *i += 1;
                            return;
                        }
                        _ => return,
                    }
                    skip_space(i);
                    if b.get(*i) == Some(&b'}') {
                        *i += 1;
                        return;
                    }
                }
            }
            let start = *i;
            while *i < b.len() && is_ident(b[*i]) {
                *i += 1;
            }
            if *i == start {
                out.push(path);
                return;
            }
            path.push(String::from_utf8_lossy(&b[start..*i]).into_owned());
            skip_space(i);
            if b[*i..].starts_with(b"::") {
                *i += 2;
            } else {
                out.push(path);
                return;
            }
        }
    }
    let mut out = Vec::new();
    tree(code.as_bytes(), &mut at.clone(), Vec::new(), &mut out);
    out
}

/// The file under src/ that holds the longest prefix of `module` (a module path).
fn file_of(
    module: &[String],
    files: &std::collections::BTreeMap<Vec<String>, String>,
) -> Option<String> {
    (1..=module.len())
        .rev()
        .find_map(|n| files.get(&module[..n]).cloned())
}

/// The crate's own imports, file to file: every `crate::`, `super::` and `self::` path in
/// each file under src/, resolved to the file that defines its module. A child's import of
/// its own parent (`super::Item` from `server/hub.rs` to `server/mod.rs`) is the module's face,
/// not an edge.
fn import_graph(
    sources: &[Source],
) -> std::collections::BTreeMap<String, std::collections::BTreeSet<String>> {
    let files: std::collections::BTreeMap<Vec<String>, String> = sources
        .iter()
        .filter(|s| s.path != "src/main.rs")
        .filter_map(|s| Some((module_of(&s.path)?, s.path.clone())))
        .collect();
    let mut graph = std::collections::BTreeMap::new();
    for s in sources
        .iter()
        .filter(|s| s.path.starts_with("src/") && s.path != "src/main.rs")
    {
        let here = module_of(&s.path).unwrap();
        // `super` from a file's own module: a `mod.rs` is its folder's module.
        let mut edges = std::collections::BTreeSet::new();
        for root in ["crate", "super", "self"] {
            for at in occurrences(&s.code, root) {
                if !s.code[at + root.len()..].starts_with("::") {
                    continue;
                }
                let base: Vec<String> = match root {
                    "crate" => Vec::new(),
                    "super" => here[..here.len().saturating_sub(1)].to_vec(),
                    _ => here.clone(),
                };
                for tail in use_paths(&s.code, at + root.len() + 2) {
                    let mut module = base.clone();
                    let mut tail = tail.as_slice();
                    while tail.first().is_some_and(|t| t == "super") {
                        module.pop();
                        tail = &tail[1..];
                    }
                    module.extend(tail.iter().cloned());
                    let Some(target) = file_of(&module, &files) else {
                        continue;
                    };
                    let target_module = module_of(&target).unwrap();
                    let is_ancestor = here.starts_with(&target_module);
                    if target != s.path && !is_ancestor {
                        edges.insert(target);
                    }
                }
            }
        }
        graph.insert(s.path.clone(), edges);
    }
    graph
}

/// The import circles of `graph`: its strongly connected components of more than one file
/// (Tarjan's algorithm).
fn circles(
    graph: &std::collections::BTreeMap<String, std::collections::BTreeSet<String>>,
) -> Vec<Vec<String>> {
    struct Walk<'a> {
        graph: &'a std::collections::BTreeMap<String, std::collections::BTreeSet<String>>,
        index: std::collections::HashMap<&'a str, (usize, usize)>,
        stack: Vec<&'a str>,
        on_stack: std::collections::HashSet<&'a str>,
        found: Vec<Vec<String>>,
    }
    impl<'a> Walk<'a> {
        fn visit(&mut self, v: &'a str) -> usize {
            let n = self.index.len();
            self.index.insert(v, (n, n));
            self.stack.push(v);
            self.on_stack.insert(v);
            let mut low = n;
            for w in self.graph.get(v).into_iter().flatten() {
                let w = w.as_str();
                if let Some(&(wi, _)) = self.index.get(w) {
                    if self.on_stack.contains(w) {
                        low = low.min(wi);
                    }
                } else {
                    low = low.min(self.visit(w));
                }
            }
            if low == n {
                let mut component = Vec::new();
                while let Some(w) = self.stack.pop() {
                    self.on_stack.remove(w);
                    component.push(w.to_string());
                    if w == v {
                        break;
                    }
                }
                if component.len() > 1 {
                    component.sort();
                    self.found.push(component);
                }
            }
            low
        }
    }
    let mut walk = Walk {
        graph,
        index: Default::default(),
        stack: Vec::new(),
        on_stack: Default::default(),
        found: Vec::new(),
    };
    for v in graph.keys() {
        if !walk.index.contains_key(v.as_str()) {
            walk.visit(v);
        }
    }
    walk.found
}

#[test]
fn no_source_file_is_in_an_import_circle() {
    let graph = import_graph(&sources());
    let edges: usize = graph.values().map(|e| e.len()).sum();
    assert!(edges > 100, "the scan found only {edges} imports");
    let found: Vec<String> = circles(&graph)
        .into_iter()
        .map(|c| {
            let ties: Vec<String> = c
                .iter()
                .flat_map(|a| {
                    graph[a]
                        .iter()
                        .filter(|b| c.contains(b))
                        .map(move |b| format!("{a} -> {b}"))
                })
                .collect();
            format!("a circle of {} files: {}", c.len(), ties.join(", "))
        })
        .collect();
    assert_none("import circles", found);
}

#[test]
fn modules_below_config_do_not_import_it() {
    let sources = sources();
    let graph = import_graph(&sources);
    let mut violations = Vec::new();
    for (file, edges) in &graph {
        if !is_home(file, &BELOW_CONFIG) {
            continue;
        }
        for target in edges.iter().filter(|t| t.starts_with("src/config/")) {
            violations.push(format!(
                "{file} imports {target}: check keys with crate::settings"
            ));
        }
    }
    for home in BELOW_CONFIG {
        assert!(root().join(home).exists(), "{home} is gone");
    }
    assert_none("imports of config from below it", violations);
}

/// The import scan itself, on a sample with nested use trees, `super`, and inline paths.
#[test]
fn the_import_scan_resolves_use_trees_and_relative_paths() {
    let code = blank_comments_and_literals(
        "use crate::{config::{self, Settings}, frame::Frame};\n\
         use super::hub::Item;\n\
         fn f() { crate::pretty::number(1.0); let s = \"crate::zoom\"; }\n",
    );
    let at = code.find("crate::").unwrap() + "crate::".len();
    assert_eq!(
        use_paths(&code, at),
        [
            vec!["config".to_string(), "self".into()],
            vec!["config".into(), "Settings".into()],
            vec!["frame".into(), "Frame".into()],
        ]
    );
    let sources = vec![
        Source {
            path: "src/server/deliver.rs".into(),
            code,
        },
        Source {
            path: "src/server/hub.rs".into(),
            code: "use super::deliver::X;".into(),
        },
        Source {
            path: "src/server/mod.rs".into(),
            code: "mod hub; use hub::Y;".into(),
        },
        Source {
            path: "src/config/mod.rs".into(),
            code: String::new(),
        },
        Source {
            path: "src/frame.rs".into(),
            code: String::new(),
        },
        Source {
            path: "src/pretty.rs".into(),
            code: String::new(),
        },
        Source {
            path: "src/zoom.rs".into(),
            code: String::new(),
        },
    ];
    let graph = import_graph(&sources);
    let names = |f: &str| graph[f].iter().cloned().collect::<Vec<_>>();
    assert_eq!(
        names("src/server/deliver.rs"),
        [
            "src/config/mod.rs",
            "src/frame.rs",
            "src/pretty.rs",
            "src/server/hub.rs"
        ]
    );
    assert_eq!(names("src/server/hub.rs"), ["src/server/deliver.rs"]);
    assert_eq!(
        circles(&graph),
        [vec![
            "src/server/deliver.rs".to_string(),
            "src/server/hub.rs".into()
        ]]
    );
}

/// What writes a file, as it appears in code: only `src/safe_write.rs` may (every file written
/// goes through the safe writer). `write(true)` opens an existing file for writing in place.
const WRITES: [&str; 12] = [
    "File::create",
    "fs::write",
    "fs::copy",
    "fs::rename",
    "fs::hard_link",
    "create(true)",
    "create_new(true)",
    "truncate(true)",
    "append(true)",
    "write(true)",
    "O_CREAT",
    "O_TRUNC",
];

/// The writer, and the places that open something for writing that is not a file (a device).
const WRITERS: [(&str, &str); 2] = [
    ("src/safe_write.rs", ""),
    ("src/output/uinput.rs", "write(true)"),
];

/// `code` with every `#[cfg(test)]` item (a test module, a test helper) blanked.
fn without_tests(code: &str) -> String {
    let mut out = code.to_string();
    let b = code.as_bytes();
    for (at, _) in code.match_indices("#[cfg(test)]") {
        let Some(n) = b[at..].iter().position(|&c| c == b'{' || c == b';') else {
            continue;
        };
        let open = at + n;
        let end = if b[open] == b';' {
            open
        } else {
            matching_brace(b, open).unwrap_or(b.len() - 1)
        };
        let blank: String = code[at..=end]
            .chars()
            .map(|c| if c == '\n' { '\n' } else { ' ' })
            .collect();
        out.replace_range(at..=end, &blank);
    }
    out
}

#[test]
fn every_file_written_goes_through_the_safe_writer() {
    let mut violations = Vec::new();
    for s in sources() {
        if s.path.ends_with("_tests.rs") || !s.path.starts_with("src/") {
            continue;
        }
        let code = without_tests(&s.code);
        for word in WRITES {
            if WRITERS.contains(&(s.path.as_str(), ""))
                || WRITERS.contains(&(s.path.as_str(), word))
            {
                continue;
            }
            let head = word.split(['(', ':']).next().unwrap();
            for at in occurrences(&code, head).filter(|&at| code[at..].starts_with(word)) {
                violations.push(format!(
                    "{}:{}: writes a file with `{word}`; use crate::safe_write",
                    s.path,
                    s.line_of(at)
                ));
            }
        }
    }
    assert_none("files written outside the safe writer", violations);
    // The scan sees through test code, and only test code.
    let code = "fn a() { std::fs::write(p, b) }\n#[cfg(test)]\nmod tests { fn b() { std::fs::write(p, b) } }\n";
    let kept = without_tests(code);
    assert_eq!(occurrences(&kept, "fs").count(), 1);
    assert_eq!(kept.lines().count(), code.lines().count());
}
