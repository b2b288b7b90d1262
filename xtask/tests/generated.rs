//! The generated pages and completions, checked with the real tools: man (groff) renders every
//! page without a warning, and bash loads the completion and completes with it.

use std::path::{Path, PathBuf};
use std::process::Command;

fn out(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn every_man_page_renders_without_a_warning() {
    let dir = out("man");
    let pages = xtask::man::write_all(
        xtask::camscroll_command(),
        xtask::CONFIG,
        xtask::PROTOCOL,
        "2026-01-01",
        &dir,
    )
    .unwrap();
    let names: Vec<String> = pages
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    for sub in xtask::camscroll_command().get_subcommands() {
        let page = format!("camscroll-{}.1", sub.get_name());
        assert!(names.contains(&page), "no {page} in {names:?}");
    }
    for page in ["camscroll.1", "camscroll.toml.5", "camscroll-protocol.7"] {
        assert!(names.iter().any(|n| n == page), "no {page} in {names:?}");
    }
    for page in &pages {
        // As lintian checks them: groff's warnings on, 80 columns.
        let run = Command::new("man")
            .args(["--warnings", "-E", "UTF-8", "-l", "-Tutf8", "-Z"])
            .arg(page)
            .env("MANWIDTH", "80")
            .env("LC_ALL", "C.UTF-8")
            .output()
            .expect("man (Debian package man-db) must be installed");
        let warnings = String::from_utf8_lossy(&run.stderr);
        assert!(
            run.status.success() && warnings.is_empty(),
            "{}: {warnings}",
            page.display()
        );
        assert!(
            run.stdout.len() > 500,
            "{}: {} bytes",
            page.display(),
            run.stdout.len()
        );
    }
    let root = std::fs::read_to_string(dir.join("man1/camscroll.1")).unwrap();
    assert!(
        root.contains(".SH FILES") && root.contains("camscroll\\-run(1)"),
        "{root}"
    );
}

/// What bash completes for a command line (the words typed so far, the last one being
/// completed), with the generated script loaded as bash-completion would.
fn complete(script: &Path, words: &[&str]) -> Vec<String> {
    let cword = words.len() - 1;
    let line = words.join(" ");
    let quoted: Vec<String> = words.iter().map(|w| format!("'{w}'")).collect();
    let prog = format!(
        "source '{}' && complete -p camscroll >/dev/null && COMP_WORDS=({}) && COMP_CWORD={cword} \
         && COMP_LINE='{line}' && COMP_POINT=${{#COMP_LINE}} && _camscroll camscroll '{}' '{}' \
         && printf '%s\\n' \"${{COMPREPLY[@]}}\"",
        script.display(),
        quoted.join(" "),
        words[cword],
        words[cword.saturating_sub(1)],
    );
    let run = Command::new("bash")
        .args(["--norc", "-c", &prog])
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    String::from_utf8_lossy(&run.stdout)
        .lines()
        .map(str::to_string)
        .collect()
}

#[test]
fn bash_loads_the_completion_and_completes_subcommands_and_options() {
    let dir = out("completions");
    let files =
        xtask::completions::write_all(&xtask::camscroll_command(), "camscroll", &dir).unwrap();
    assert_eq!(files.len(), 3);
    let bash = dir.join("bash/camscroll");
    let subs = complete(&bash, &["camscroll", ""]);
    for sub in ["run", "replay", "watch", "ctl", "calibrate", "view"] {
        assert!(subs.iter().any(|s| s == sub), "{sub} not in {subs:?}");
    }
    let opts = complete(&bash, &["camscroll", "run", "--"]);
    for opt in ["--device", "--replay", "--socket", "--uinput", "--config"] {
        assert!(opts.iter().any(|s| s == opt), "{opt} not in {opts:?}");
    }
    let ctl = complete(&bash, &["camscroll", "ctl", "re"]);
    assert!(
        ctl.contains(&"resume".to_string()) && ctl.contains(&"recenter".to_string()),
        "{ctl:?}"
    );
    let zsh = std::fs::read_to_string(dir.join("zsh/_camscroll")).unwrap();
    assert!(zsh.starts_with("#compdef camscroll"), "{}", &zsh[..40]);
    let fish = std::fs::read_to_string(dir.join("fish/camscroll.fish")).unwrap();
    assert!(fish.contains("complete -c camscroll"), "{}", &fish[..200]);
}
