//! A small markdown-to-roff conversion, enough for docs/protocol.md: headings, paragraphs,
//! lists, fenced code, tables, `code` and **strong**. Not a general markdown parser: what it
//! does not know is kept as text.

use crate::roff;

/// One block of the document.
#[derive(Debug, PartialEq)]
enum Block {
    Title(String),
    Section(String),
    Subsection(String),
    Paragraph(String),
    Item { mark: String, text: String },
    Code(Vec<String>),
    Table(Vec<Vec<String>>),
}

/// The blocks of a markdown text, in order.
fn blocks(md: &str) -> Vec<Block> {
    let mut out = Vec::new();
    let mut lines = md.lines().peekable();
    while let Some(line) = lines.next() {
        let trimmed = line.trim_end();
        if trimmed.is_empty() {
            continue;
        }
        if trimmed.starts_with("```") {
            let mut code = Vec::new();
            for l in lines.by_ref() {
                if l.trim_end().starts_with("```") {
                    break;
                }
                code.push(l.to_string());
            }
            out.push(Block::Code(code));
        } else if let Some(h) = trimmed.strip_prefix("### ") {
            out.push(Block::Subsection(h.to_string()));
        } else if let Some(h) = trimmed.strip_prefix("## ") {
            out.push(Block::Section(h.to_string()));
        } else if let Some(h) = trimmed.strip_prefix("# ") {
            out.push(Block::Title(h.to_string()));
        } else if trimmed.starts_with('|') {
            let mut rows = vec![cells(trimmed)];
            while let Some(l) = lines.next_if(|l| l.trim_start().starts_with('|')) {
                rows.push(cells(l.trim()));
            }
            rows.retain(|r| {
                !r.iter()
                    .all(|c| !c.is_empty() && c.chars().all(|ch| ch == '-' || ch == ':'))
            });
            out.push(Block::Table(rows));
        } else {
            let mark = item_mark(trimmed);
            let mut text = match &mark {
                Some(m) => trimmed[m.len()..].trim_start().to_string(),
                None => trimmed.to_string(),
            };
            // Continuation lines: up to a blank line, a heading, a fence, a table or a new item.
            while let Some(l) = lines.next_if(|l| {
                let t = l.trim();
                !t.is_empty()
                    && !t.starts_with('#')
                    && !t.starts_with("```")
                    && !t.starts_with('|')
                    && item_mark(t).is_none()
            }) {
                text.push(' ');
                text.push_str(l.trim());
            }
            out.push(match mark {
                Some(mark) => Block::Item { mark, text },
                None => Block::Paragraph(text),
            });
        }
    }
    out
}

/// `- ` or `N. ` at the start of a list item.
fn item_mark(line: &str) -> Option<String> {
    if line.starts_with("- ") {
        return Some("-".into());
    }
    let digits = line.chars().take_while(char::is_ascii_digit).count();
    (digits > 0 && line[digits..].starts_with(". ")).then(|| line[..=digits].to_string())
}

fn cells(row: &str) -> Vec<String> {
    let row = row.trim().trim_start_matches('|').trim_end_matches('|');
    row.split('|').map(|c| c.trim().to_string()).collect()
}

/// The roff body of a markdown document (everything after NAME): the text before the first
/// `##` heading under DESCRIPTION; the `#` title is left out (it is the page's NAME).
pub fn to_roff(md: &str) -> String {
    let mut out = String::new();
    let mut described = false;
    for block in blocks(md) {
        if !described && !matches!(block, Block::Title(_) | Block::Section(_)) {
            out.push_str(".SH DESCRIPTION\n");
        }
        described = true;
        match block {
            Block::Title(_) => described = false,
            Block::Section(h) => {
                out.push_str(&format!(".SH\n{}\n", roff::inline(&h.to_uppercase())))
            }
            Block::Subsection(h) => out.push_str(&format!(".SS\n{}\n", roff::inline(&h))),
            Block::Paragraph(p) => paragraph(&mut out, &p),
            Block::Item { mark, text } => {
                let (mark, indent) = if mark == "-" {
                    ("\\(bu", 2)
                } else {
                    (mark.as_str(), 4)
                };
                out.push_str(&format!(".IP {mark} {indent}\n{}\n", roff::inline(&text)));
            }
            Block::Code(lines) => code(&mut out, &lines),
            Block::Table(rows) => table(&mut out, &rows),
        }
    }
    out
}

fn paragraph(out: &mut String, p: &str) {
    // A paragraph that is one code span (an example message) is shown as code.
    let single = p.len() > 2
        && p.starts_with('`')
        && p.ends_with('`')
        && p[1..p.len() - 1].find('`').is_none();
    if single {
        code(out, &[p[1..p.len() - 1].to_string()]);
    } else {
        out.push_str(&format!(".PP\n{}\n", roff::inline(p)));
    }
}

fn code(out: &mut String, lines: &[String]) {
    out.push_str(".PP\n.RS 2\n.nf\n");
    for l in lines {
        out.push_str(&roff::code(l));
        out.push('\n');
    }
    out.push_str(".fi\n.RE\n");
}

/// A table as a tagged list: the first column is the tag; with more than two columns each
/// other cell is introduced by its column's header.
fn table(out: &mut String, rows: &[Vec<String>]) {
    let Some((header, body)) = rows.split_first() else {
        return;
    };
    for row in body {
        let tag = row.first().map(String::as_str).unwrap_or_default();
        // A tag too long for a line (an example command) is not filled: it cannot be broken.
        if tag.len() > 40 {
            out.push_str(&format!(".TP\n.nf\n{}\n.fi\n", roff::inline(tag)));
        } else {
            out.push_str(&format!(".TP\n{}\n", roff::inline(tag)));
        }
        let rest: Vec<String> = row
            .iter()
            .enumerate()
            .skip(1)
            .filter(|(_, c)| !c.is_empty())
            .map(|(i, c)| match (header.len(), header.get(i)) {
                (3.., Some(h)) => format!("\\fI{}\\fR: {}", roff::inline(h), roff::inline(c)),
                _ => roff::inline(c),
            })
            .collect();
        out.push_str(&rest.join("\n.br\n"));
        out.push('\n');
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_of_a_small_document() {
        let md = "# Title\n\nIntro `x`\ngoes on.\n\n## Part\n\n- one\n  more\n- two\n1. first\n\n```\n.a -b\n```\n\n| k | v |\n|---|---|\n| `a` | b |\n";
        assert_eq!(
            blocks(md),
            vec![
                Block::Title("Title".into()),
                Block::Paragraph("Intro `x` goes on.".into()),
                Block::Section("Part".into()),
                Block::Item {
                    mark: "-".into(),
                    text: "one more".into()
                },
                Block::Item {
                    mark: "-".into(),
                    text: "two".into()
                },
                Block::Item {
                    mark: "1.".into(),
                    text: "first".into()
                },
                Block::Code(vec![".a -b".into()]),
                Block::Table(vec![
                    vec!["k".into(), "v".into()],
                    vec!["`a`".into(), "b".into()]
                ]),
            ]
        );
        let roff = to_roff(md);
        assert!(
            roff.starts_with(".SH DESCRIPTION\n.PP\nIntro \\fBx\\fR goes on.\n.SH\nPART\n"),
            "{roff}"
        );
        assert!(roff.contains(".IP \\(bu 2\none more\n"), "{roff}");
        assert!(roff.contains(".nf\n\\&.a \\-b\n.fi\n"), "{roff}");
        assert!(roff.contains(".TP\n\\fBa\\fR\nb\n"), "{roff}");
    }

    #[test]
    fn a_three_column_table_names_its_columns() {
        let roff = to_roff("| code | when | connection |\n|---|---|---|\n| x | often | open |\n");
        assert!(
            roff.contains(".TP\nx\n\\fIwhen\\fR: often\n.br\n\\fIconnection\\fR: open\n"),
            "{roff}"
        );
    }
}
