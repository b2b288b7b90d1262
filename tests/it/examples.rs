//! The example clients (examples/): Python, socat and Rust, against a real daemon. Each one's
//! running total ends at the exact sum of the scroll deltas the daemon emitted.

use crate::support::*;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};

/// An example beside this test binary (target/<profile>/examples): `cargo test` builds the
/// examples, a test run alone (`--test it`) may not have, so it is built then.
fn example_bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let profile_dir = exe.parent().unwrap().parent().unwrap();
    let path = profile_dir.join("examples").join(name);
    if !path.exists() {
        let mut cargo = Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()));
        cargo.current_dir(root()).args(["build", "--example", name]);
        if profile_dir.ends_with("release") {
            cargo.arg("--release");
        }
        let status = cargo.status().unwrap();
        assert!(status.success(), "cargo build --example {name}");
    }
    path
}

fn spawn(cmd: &mut Command) -> Child {
    cmd.stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{cmd:?}: {e}"))
}

/// The last "total X Y" a client printed.
fn last_total(out: &str) -> (f64, f64) {
    let line = out
        .lines()
        .rev()
        .find(|l| l.contains(" total "))
        .unwrap_or_else(|| panic!("no total in {out}"));
    let v: Vec<f64> = line
        .split(" total ")
        .nth(1)
        .unwrap()
        .split_whitespace()
        .map(|w| w.parse().unwrap())
        .collect();
    (v[0], v[1])
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_example_clients_add_up_to_what_the_daemon_sent() {
    let clip = fixture("rectangle.y4m");
    let reference = Reference::of(&clip).await;
    assert!(reference.deltas > 20);
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("cs.sock");
    let daemon =
        TestDaemon::start(TestSettings::replay(&clip).socket(&sock).paused().build()).await;
    let mut watcher = subscribed(&sock, r#"{"cmd":"subscribe","streams":["status"]}"#).await;
    // The clients connect through a relay that sees their subscriptions acknowledged.
    let relay = Relay::start(&sock, &dir.path().join("relay.sock"));
    let s = relay.path().to_str().unwrap();
    let clients = [
        (
            "python",
            spawn(
                Command::new("python3")
                    .arg(root().join("examples/client.py"))
                    .arg(s),
            ),
        ),
        (
            "socat",
            spawn(
                Command::new("sh")
                    .arg(root().join("examples/socat.sh"))
                    .arg(s),
            ),
        ),
        ("rust", spawn(Command::new(example_bin("client")).arg(s))),
    ];
    // All three subscribed: play the file.
    relay.wait_for_subscriptions(3).await;
    resume(&sock).await;
    watcher.next_state("ended").await;
    daemon.stop().await;
    for (name, child) in clients {
        let out = tokio::task::spawn_blocking(move || child.wait_with_output())
            .await
            .unwrap()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout).to_string();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{name}: {:?} {err}", out.status);
        let (x, y) = if name == "socat" {
            let msgs = parse_lines(&out.stdout);
            assert_eq!(msgs[0]["type"], "hello", "{text}");
            of_type(&msgs, "scroll")
                .iter()
                .fold((0.0, 0.0), |(x, y), m| (x + f(m, "dx"), y + f(m, "dy")))
        } else {
            assert!(text.contains("status ended"), "{name}: {text}");
            last_total(&text)
        };
        // Two decimals printed by the Python and Rust clients; the JSON sum is exact.
        let tol = if name == "socat" { 1e-9 } else { 0.006 };
        assert!(
            reference.same_sum(x, y, tol),
            "{name}: ({x}, {y}) against {reference:?}"
        );
    }
}
