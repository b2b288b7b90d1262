//! Writing values into a config file's text, its comments and layout kept (`calibrate --write`).

use super::{ConfigError, Overrides, from_str};

/// `text` (a config file) with the dotted `values` set, its comments and layout kept; the
/// result is validated as a config file is. `origin` names the text in errors.
pub fn edit_text(text: &str, origin: &str, values: &[(&str, f64)]) -> Result<String, ConfigError> {
    let mut doc: toml_edit::DocumentMut =
        text.parse()
            .map_err(|e: toml_edit::TomlError| ConfigError::Syntax {
                origin: origin.to_string(),
                message: e.to_string().trim_end().to_string(),
            })?;
    for (key, value) in values {
        let parts: Vec<&str> = key.split('.').collect();
        let (last, sections) = parts.split_last().expect("a key has a name");
        let mut table = doc.as_table_mut();
        for (i, part) in sections.iter().enumerate() {
            let entry = table
                .entry(part)
                .or_insert_with(|| toml_edit::Item::Table(toml_edit::Table::new()));
            table = entry.as_table_mut().ok_or_else(|| ConfigError::Key {
                origin: origin.to_string(),
                key: parts[..=i].join("."),
                message: "is a value, not a section".into(),
            })?;
        }
        match table.get_mut(last).and_then(|i| i.as_value_mut()) {
            Some(v) => {
                // The new value with the old one's comments and spacing.
                let decor = v.decor().clone();
                *v = toml_edit::Value::from(*value);
                *v.decor_mut() = decor;
            }
            None => {
                table.insert(last, toml_edit::value(*value));
            }
        }
    }
    let out = doc.to_string();
    from_str(&out, origin, &Overrides::default())?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::tests::parse;

    #[test]
    fn edits_keep_comments_and_are_validated() {
        let text =
            "# mine\n[scroll]\n# lambda\nscale_x = 1.0 # per axis\n\n[tracker]\nfeatures = 50\n";
        let out = edit_text(
            text,
            "t.toml",
            &[("scroll.scale_x", 2.5), ("scroll.threshold_y", 0.04)],
        )
        .unwrap();
        assert!(out.contains("# mine") && out.contains("# lambda"), "{out}");
        assert!(out.contains("scale_x = 2.5 # per axis"), "{out}");
        assert!(out.contains("features = 50"), "{out}");
        let s = parse(&out, &[]).unwrap();
        assert_eq!((s.scroll.scale_x, s.scroll.threshold_y), (2.5, 0.04));
        // A new section when the file has none; an invalid result is refused.
        let out = edit_text("", "t.toml", &[("scroll.scale_y", 3.0)]).unwrap();
        assert_eq!(parse(&out, &[]).unwrap().scroll.scale_y, 3.0);
        let e = edit_text("", "t.toml", &[("scroll.threshold_x", -1.0)]).unwrap_err();
        assert!(e.to_string().contains("scroll.threshold_x"), "{e}");
        let e = edit_text("scroll = 1\n", "t.toml", &[("scroll.scale_x", 1.0)]).unwrap_err();
        assert!(e.to_string().contains("not a section"), "{e}");
    }
}
