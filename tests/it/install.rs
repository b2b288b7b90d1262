//! What an installed camscroll offers beside the daemon: shell completions from the clap
//! definitions (`camscroll completions SHELL`), and the config file it found, reported by
//! `ctl status` and the start-up log.

use crate::support::{Process, camscroll, fixture, wait_for};
use std::process::{Command, Stdio};
use std::time::Duration;

#[test]
fn completions_are_printed_for_each_shell_and_bash_loads_them() {
    for shell in ["bash", "zsh", "fish"] {
        let out = camscroll().args(["completions", shell]).output().unwrap();
        assert!(out.status.success(), "{shell}: {out:?}");
        let text = String::from_utf8(out.stdout).unwrap();
        for sub in ["run", "replay", "ctl", "toggle", "completions"] {
            assert!(text.contains(sub), "{shell} completion lacks {sub}");
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("camscroll.bash");
    let out = camscroll().args(["completions", "bash"]).output().unwrap();
    std::fs::write(&script, out.stdout).unwrap();
    // Loaded into bash, it completes `camscroll ct` to `ctl`.
    let probe = format!(
        "source {}; COMP_WORDS=(camscroll ct); COMP_CWORD=1; _camscroll camscroll ct camscroll; printf '%s\\n' \"${{COMPREPLY[@]}}\"",
        script.display()
    );
    let out = Command::new("bash").args(["-c", &probe]).output().unwrap();
    assert!(out.status.success(), "{out:?}");
    let replies = String::from_utf8(out.stdout).unwrap();
    assert!(replies.lines().any(|l| l == "ctl"), "{replies:?}");
    // An unknown shell is a usage error.
    let out = camscroll().args(["completions", "tcsh"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "{out:?}");
}

#[test]
fn status_and_the_log_name_the_config_file_in_use() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("my.toml");
    std::fs::write(&config, "[scroll]\nscale_x = 2.0\n").unwrap();
    let sock = dir.path().join("s.sock");
    let mut daemon = Process::daemon(
        &[
            "--replay",
            fixture("rectangle.y4m").to_str().unwrap(),
            "--loop",
            "--realtime",
            "--config",
            config.to_str().unwrap(),
        ],
        &sock,
        &[("RUST_LOG", "info")],
    );
    wait_for(&sock);
    let out = camscroll()
        .args(["ctl", "--socket", sock.to_str().unwrap(), "status"])
        .stderr(Stdio::inherit())
        .output()
        .unwrap();
    assert!(out.status.success(), "{out:?}");
    let status: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(status["config"], config.to_str().unwrap(), "{status}");
    daemon.signal(libc::SIGTERM);
    assert!(daemon.wait_exit(Duration::from_secs(10)).success());
    let log = daemon.stderr();
    assert!(
        log.contains(&format!("config={}", config.display())),
        "{log}"
    );
}
