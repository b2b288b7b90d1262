//! Writing roff (man(7) macros) by hand, for the pages that do not come from clap.

/// Escapes text for a roff text line: backslashes, and a control character at the start.
pub fn text(s: &str) -> String {
    let s = s.replace('\\', "\\e");
    if s.starts_with('.') || s.starts_with('\'') {
        format!("\\&{s}")
    } else {
        s
    }
}

/// Escapes literal text (code, keys, options): as [`text`], with `-` as a real minus sign, so
/// that it can be copied and searched for.
pub fn code(s: &str) -> String {
    text(s).replace('-', "\\-")
}

/// Inline markdown to roff: `code` in bold, **strong** in bold, the rest as [`text`].
pub fn inline(s: &str) -> String {
    let mut out = String::new();
    let mut rest = s;
    while let Some(i) = rest.find(['`', '*']) {
        let (before, from) = rest.split_at(i);
        out.push_str(&text_part(before));
        let (mark, close) = if from.starts_with("**") {
            ("**", "**")
        } else if from.starts_with('`') {
            ("`", "`")
        } else {
            out.push('*');
            rest = &from[1..];
            continue;
        };
        let body = &from[mark.len()..];
        match body.find(close) {
            Some(end) => {
                let inner = &body[..end];
                let inner = if mark == "`" {
                    code_part(inner)
                } else {
                    text_part(inner)
                };
                out.push_str(&format!("\\fB{inner}\\fR"));
                rest = &body[end + close.len()..];
            }
            None => {
                out.push_str(&text_part(from));
                rest = "";
            }
        }
    }
    out.push_str(&text_part(rest));
    let out = out.trim_end().to_string();
    if out.starts_with('.') || out.starts_with('\'') {
        format!("\\&{out}")
    } else {
        out
    }
}

fn text_part(s: &str) -> String {
    s.replace('\\', "\\e")
}

fn code_part(s: &str) -> String {
    text_part(s).replace('-', "\\-")
}

/// A `.TH` line: title, section, date (may be empty), source, manual.
pub fn title(name: &str, section: &str, date: &str, version: &str, manual: &str) -> String {
    format!(".TH \"{name}\" \"{section}\" \"{date}\" \"camscroll {version}\" \"{manual}\"\n")
}

/// The page's date (YYYY-MM-DD) from SOURCE_DATE_EPOCH, for reproducible pages, else today's.
pub fn date_from_env() -> String {
    let now = || {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs() as i64)
    };
    let secs = std::env::var("SOURCE_DATE_EPOCH")
        .ok()
        .and_then(|s| s.trim().parse::<i64>().ok())
        .unwrap_or_else(now);
    date_of_epoch(secs)
}

/// The UTC date of a Unix time, YYYY-MM-DD (days to civil date, after Howard Hinnant).
pub fn date_of_epoch(secs: i64) -> String {
    let z = secs.div_euclid(86_400) + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}-{month:02}-{day:02}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inline_markup_becomes_bold_and_code_keeps_its_minus_signs() {
        assert_eq!(
            inline("run `camscroll run --uinput` **now**, a well-known way"),
            "run \\fBcamscroll run \\-\\-uinput\\fR \\fBnow\\fR, a well-known way"
        );
        assert_eq!(inline("`.` first"), "\\fB.\\fR first");
        assert_eq!(inline(".hidden macro"), "\\&.hidden macro");
        assert_eq!(inline("a \\n b"), "a \\en b");
        assert_eq!(inline("x * y, `unclosed"), "x * y, `unclosed");
    }

    #[test]
    fn epoch_dates() {
        assert_eq!(date_of_epoch(0), "1970-01-01");
        assert_eq!(date_of_epoch(951_782_400), "2000-02-29");
        assert_eq!(date_of_epoch(1_767_225_599), "2025-12-31");
    }
}
