//! camscroll.toml(5) from the documented config/camscroll.toml: its comments document every
//! key, so the page is the file's sections, each key with its default and the comment above it.

use crate::roff;

/// A key line: `key = value`, or `# key = value` (an optional key, unset by default).
#[derive(Debug, PartialEq)]
struct Key {
    name: String,
    value: String,
    unset: bool,
}

/// Comment lines and the keys they describe (either may be empty).
#[derive(Debug, Default, PartialEq)]
struct Group {
    comment: Vec<String>,
    keys: Vec<Key>,
}

#[derive(Debug, Default, PartialEq)]
struct Section {
    name: String,
    groups: Vec<Group>,
}

/// The file as parsed: the comment before the first section, the sections, and a comment that
/// ends the file after a blank line.
#[derive(Debug, Default, PartialEq)]
struct Doc {
    header: Vec<String>,
    sections: Vec<Section>,
    trailer: Vec<String>,
}

fn key_line(line: &str) -> Option<Key> {
    let (unset, body) = match line.strip_prefix("# ") {
        Some(rest) => (true, rest),
        None => (false, line),
    };
    let (name, value) = body.split_once(" = ")?;
    let plain = !name.is_empty() && name.chars().all(|c| c.is_ascii_lowercase() || c == '_');
    plain.then(|| Key {
        name: name.to_string(),
        value: value.trim().to_string(),
        unset,
    })
}

fn parse(toml: &str) -> Doc {
    let mut doc = Doc::default();
    let mut group = Group::default();
    let flush = |doc: &mut Doc, group: &mut Group| {
        let g = std::mem::take(group);
        if g.comment.is_empty() && g.keys.is_empty() {
            return;
        }
        match doc.sections.last_mut() {
            Some(s) => s.groups.push(g),
            None => doc.header.extend(g.comment),
        }
    };
    for line in toml.lines().map(str::trim_end) {
        if line.is_empty() {
            flush(&mut doc, &mut group);
        } else if let Some(name) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            flush(&mut doc, &mut group);
            doc.sections.push(Section {
                name: name.to_string(),
                groups: Vec::new(),
            });
        } else if let Some(key) = key_line(line) {
            group.keys.push(key);
        } else if let Some(text) = line.strip_prefix('#') {
            if !group.keys.is_empty() {
                flush(&mut doc, &mut group);
            }
            group
                .comment
                .push(text.strip_prefix(' ').unwrap_or(text).to_string());
        }
    }
    // A last comment block without keys, after a blank line, is about the whole file.
    if group.keys.is_empty() {
        doc.trailer = std::mem::take(&mut group.comment);
    }
    flush(&mut doc, &mut group);
    doc
}

/// Comment lines as roff: runs of text as filled paragraphs; runs of lines indented by two
/// spaces or more (aligned lists, command lines) as [`kept`] or, inside a tagged entry
/// (`nested`), as [`reflowed`]. `first_macro` starts the first paragraph (empty inside an
/// entry).
fn comment(out: &mut String, lines: &[String], first_macro: &str, nested: bool) {
    let indented = |l: &String| l.starts_with("  ");
    let mut macro_ = first_macro;
    let mut rest = lines;
    while let Some(first) = rest.first() {
        let n = rest
            .iter()
            .position(|l| indented(l) != indented(first))
            .unwrap_or(rest.len());
        let (run, tail) = rest.split_at(n);
        match (indented(first), nested) {
            (true, false) => kept(out, run),
            (true, true) => reflowed(out, run),
            (false, _) => out.push_str(&format!("{macro_}{}\n", roff::inline(&run.join(" ")))),
        }
        macro_ = "";
        rest = tail;
    }
}

/// Indented lines as they are (a command line), indented.
fn kept(out: &mut String, lines: &[String]) {
    out.push_str(".RS 2\n.nf\n");
    for l in lines {
        out.push_str(&roff::code(l.strip_prefix("  ").unwrap_or(l)));
        out.push('\n');
    }
    out.push_str(".fi\n.RE\n");
}

/// An aligned list inside a tagged entry: each item (a line at the list's indent, with the
/// deeper-indented lines that follow it) filled on lines of its own.
fn reflowed(out: &mut String, lines: &[String]) {
    let depth = |l: &str| l.len() - l.trim_start().len();
    let base = lines.iter().map(|l| depth(l)).min().unwrap_or(0);
    let mut items: Vec<String> = Vec::new();
    for l in lines {
        match items.last_mut() {
            Some(item) if depth(l) > base => {
                item.push(' ');
                item.push_str(l.trim());
            }
            _ => items.push(l.trim().to_string()),
        }
    }
    for item in items {
        out.push_str(&format!(".br\n{}\n", roff::inline(&item)));
    }
}

fn group(out: &mut String, g: &Group) {
    if g.keys.is_empty() {
        comment(out, &g.comment, ".PP\n", false);
        return;
    }
    for (i, k) in g.keys.iter().enumerate() {
        let tag = format!("\\fB{}\\fR = {}", roff::code(&k.name), roff::code(&k.value));
        out.push_str(if i == 0 { ".TP\n" } else { ".TQ\n" });
        out.push_str(&tag);
        out.push('\n');
    }
    comment(out, &g.comment, "", true);
    let unset: Vec<&str> = g
        .keys
        .iter()
        .filter(|k| k.unset)
        .map(|k| k.name.as_str())
        .collect();
    if !unset.is_empty() {
        let what = if unset.len() == 1 {
            "is unset by default: the value shown is an example"
        } else {
            "are unset by default: the values shown are examples"
        };
        out.push_str(&format!(
            "(\\fB{}\\fR {what}.)\n",
            roff::code(&unset.join(", "))
        ));
    }
}

const FILES: &str = r#".SH FILES
.TP
.I /etc/camscroll/camscroll.toml
The configuration of the system service (camscroll.service passes it with \fB\-\-config\fR);
installed by the package as a configuration file, kept on upgrades when changed.
.TP
.I /usr/share/doc/camscroll/examples/camscroll.toml
The file as shipped, every key at its default.
"#;

const SEE_ALSO: &str = ".SH SEE ALSO\n\\fBcamscroll\\fR(1), \\fBcamscroll-run\\fR(1), \
\\fBcamscroll-calibrate\\fR(1), \\fBcamscroll-ctl\\fR(1), \\fBcamscroll-protocol\\fR(7)\n";

/// The whole page camscroll.toml(5) for the text of config/camscroll.toml.
pub fn page(toml: &str, version: &str, date: &str) -> String {
    let doc = parse(toml);
    let mut out = roff::title("CAMSCROLL.TOML", "5", date, version, "File Formats Manual");
    out.push_str(".SH NAME\ncamscroll.toml \\- camscroll's configuration file\n");
    out.push_str(".SH SYNOPSIS\n.I /etc/camscroll/camscroll.toml\n.br\n");
    out.push_str("\\fBcamscroll\\fR \\fIcommand\\fR \\fB\\-\\-config\\fR \\fIFILE\\fR [\\fB\\-\\-set\\fR \\fIKEY\\fR=\\fIVALUE\\fR]...\n");
    out.push_str(".SH DESCRIPTION\n");
    comment(&mut out, &doc.header, ".PP\n", false);
    out.push_str(".PP\nThe sections and keys follow, each with its default.\n");
    for s in &doc.sections {
        out.push_str(&format!(".SS\n[{}]\n", roff::code(&s.name)));
        for g in &s.groups {
            group(&mut out, g);
        }
    }
    if !doc.trailer.is_empty() {
        out.push_str(".SH LIVE CHANGES\n");
        comment(&mut out, &doc.trailer, ".PP\n", false);
    }
    out.push_str(FILES);
    out.push_str(SEE_ALSO);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const SAMPLE: &str = "# Head.\n#   camscroll run --set a.b=1\n\n[source]\n# Camera.\n# device = \"/dev/video0\"\n# Size.\nwidth = 640\nheight = 480\n\n[output]\n# Outputs.\n\n[output.uinput]\nenabled = false\n\n# Last words.\n";

    #[test]
    fn sections_groups_and_unset_keys() {
        let doc = parse(SAMPLE);
        assert_eq!(doc.header, vec!["Head.", "  camscroll run --set a.b=1"]);
        assert_eq!(doc.trailer, vec!["Last words."]);
        let names: Vec<&str> = doc.sections.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, ["source", "output", "output.uinput"]);
        let source = &doc.sections[0].groups;
        assert_eq!(source.len(), 2);
        assert_eq!(source[0].comment, ["Camera."]);
        assert!(source[0].keys[0].unset && source[0].keys[0].name == "device");
        assert_eq!(source[1].keys.len(), 2);
        assert_eq!(doc.sections[1].groups[0].keys.len(), 0);
    }

    #[test]
    fn the_page_has_a_tagged_entry_per_key() {
        let p = page(SAMPLE, "1.0", "");
        assert!(
            p.contains(".TP\n\\fBwidth\\fR = 640\n.TQ\n\\fBheight\\fR = 480\nSize.\n"),
            "{p}"
        );
        assert!(p.contains("(\\fBdevice\\fR is unset by default"), "{p}");
        assert!(p.contains(".nf\ncamscroll run \\-\\-set a.b=1\n.fi"), "{p}");
        assert!(p.contains(".SH LIVE CHANGES\n.PP\nLast words.\n"), "{p}");
    }

    /// The shipped file: every key line and every section is on the page.
    #[test]
    fn every_key_of_the_shipped_config_is_documented() {
        let toml = include_str!("../../config/camscroll.toml");
        let p = page(toml, "1.0", "");
        let mut keys = 0;
        for line in toml.lines() {
            if let Some(k) = key_line(line) {
                keys += 1;
                let tag = format!(
                    "\\fB{}\\fR = {}\n",
                    roff::code(&k.name),
                    roff::code(&k.value)
                );
                assert!(p.contains(&tag), "{line:?} is not on the page");
            } else if line.starts_with('[') {
                assert!(
                    p.contains(&format!(".SS\n{}\n", roff::code(line))),
                    "{line}"
                );
            }
        }
        assert!(keys > 60, "{keys} keys");
        // Every key has a description above it.
        for s in parse(toml).sections {
            let bare: Vec<_> = s.groups.iter().filter(|g| g.comment.is_empty()).collect();
            assert!(bare.is_empty(), "[{}]: {bare:?} have no comment", s.name);
        }
    }
}
