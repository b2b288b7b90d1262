//! The set-up's two layers (scripts/setup.sh): what building and running need (the demo's
//! command) and what the tests add (the test command), read back from the script itself.

use crate::support::root;
use std::process::Command;

fn layer(name: &str) -> Vec<String> {
    let out = Command::new("bash")
        .arg(root().join("scripts/setup.sh"))
        .args(["--list", name])
        .output()
        .expect("bash runs scripts/setup.sh");
    assert!(out.status.success(), "setup.sh --list {name}: {out:?}");
    let list: Vec<String> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(str::to_string)
        .collect();
    assert!(!list.is_empty(), "setup.sh --list {name} printed nothing");
    list
}

fn read(path: &str) -> String {
    std::fs::read_to_string(root().join(path)).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// The opencv crate's modules as Cargo.toml enables them: its features that name a module,
/// and core, which it always builds.
fn opencv_modules() -> Vec<String> {
    let manifest: toml::Table = read("Cargo.toml").parse().unwrap();
    let features = manifest["dependencies"]["opencv"]["features"]
        .as_array()
        .expect("Cargo.toml lists the opencv crate's features");
    let mut modules = vec!["core".to_string()];
    modules.extend(
        features
            .iter()
            .filter_map(|f| f.as_str())
            .filter(|f| !f.starts_with("clang"))
            .map(str::to_string),
    );
    modules
}

#[test]
fn the_run_layer_is_the_build_and_nothing_of_the_tests() {
    let run = layer("run");
    let tests = layer("tests");
    for p in &run {
        assert!(!tests.contains(p), "{p} is in both layers");
    }
    // The test lab: the VM, the package checks, the scene renderer, the viewer's terminal.
    for lab in [
        "qemu-system-x86",
        "povray",
        "lintian",
        "udev",
        "libinput-tools",
        "tmux",
        "busybox-static",
    ] {
        assert!(
            !run.contains(&lab.to_string()),
            "the run layer installs {lab}"
        );
        assert!(
            tests.contains(&lab.to_string()),
            "the test layer misses {lab}"
        );
    }
    // Not the meta package that pulls in every OpenCV module (about 1 GB on a fresh machine).
    assert!(!run.iter().any(|p| p == "libopencv-dev"), "{run:?}");
    assert!(!tests.iter().any(|p| p == "libopencv-dev"), "{tests:?}");
}

#[test]
fn the_run_layer_has_the_dev_package_of_each_opencv_module_built_and_no_other() {
    let run = layer("run");
    let modules = opencv_modules();
    let wanted: Vec<String> = modules
        .iter()
        .map(|m| format!("libopencv-{m}-dev"))
        .collect();
    let have: Vec<&String> = run.iter().filter(|p| p.starts_with("libopencv")).collect();
    assert_eq!(
        have.iter().map(|s| s.as_str()).collect::<Vec<_>>(),
        wanted.iter().map(|s| s.as_str()).collect::<Vec<_>>(),
        "setup.sh's OpenCV packages against Cargo.toml's opencv features"
    );
    // The bindings' generator (clang), bindgen's libclang, the C++ wrapper's compiler.
    for tool in ["clang", "libclang-dev", "build-essential"] {
        assert!(
            run.contains(&tool.to_string()),
            "the run layer misses {tool}"
        );
    }
    // And the opencv crate is pointed at those modules' libraries, not pkg-config's opencv4
    // (which only libopencv-dev ships).
    let config: toml::Table = read(".cargo/config.toml").parse().unwrap();
    let libs = config["env"]["OPENCV_LINK_LIBS"]["value"].as_str().unwrap();
    let linked: Vec<String> = libs
        .split(',')
        .map(|l| l.trim_start_matches("opencv_").to_string())
        .collect();
    assert_eq!(linked, modules, ".cargo/config.toml's OPENCV_LINK_LIBS");
}

#[test]
fn the_demo_installs_the_run_layer_and_the_tests_both() {
    let demo = read("scripts/demo.sh");
    let test = read("scripts/test.sh");
    let calls = |script: &str| -> Vec<String> {
        script
            .lines()
            .filter(|l| !l.trim_start().starts_with('#') && l.contains("scripts/setup.sh"))
            .map(str::to_string)
            .collect()
    };
    let demo_calls = calls(&demo);
    assert!(!demo_calls.is_empty(), "demo.sh does not run setup.sh");
    assert!(
        demo_calls.iter().all(|l| !l.contains("--tests")),
        "the demo installs the test layer: {demo_calls:?}"
    );
    let test_calls = calls(&test);
    assert!(
        test_calls.iter().any(|l| l.contains("--tests")),
        "test.sh does not install the test layer: {test_calls:?}"
    );
}

#[test]
fn setup_checks_rust_before_apt_and_names_the_fix() {
    // An old rustc first on PATH (Debian 12's is 1.63): refused before any package is
    // looked at, naming the version wanted and how to get it.
    let dir = tempfile::tempdir().unwrap();
    for (tool, out) in [("rustc", "rustc 1.63.0"), ("cargo", "cargo 1.65.0")] {
        let p = dir.path().join(tool);
        std::fs::write(&p, format!("#!/bin/sh\necho '{out}'\n")).unwrap();
        let mut perm = std::fs::metadata(&p).unwrap().permissions();
        std::os::unix::fs::PermissionsExt::set_mode(&mut perm, 0o755);
        std::fs::set_permissions(&p, perm).unwrap();
    }
    let out = Command::new("/bin/bash")
        .arg(root().join("scripts/setup.sh"))
        .args(["--tests", "--no-build"])
        .env("PATH", format!("{}:/bin:/usr/bin", dir.path().display()))
        .env("HOME", dir.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    let need = read("Cargo.toml")
        .lines()
        .find_map(|l| l.strip_prefix("rust-version = \""))
        .map(|v| v.trim_end_matches('"').to_string())
        .unwrap();
    assert!(err.contains("Rust 1.63.0"), "{err}");
    assert!(err.contains(&format!("older than {need}")), "{err}");
    assert!(err.contains("rustup"), "{err}");
    assert!(!err.contains("installing"), "apt ran first: {err}");
}

#[test]
fn the_readme_lists_the_demos_packages() {
    let readme = read("README.md");
    let (_, para) = readme
        .split_once("`scripts/demo.sh` installs")
        .expect("the README says what the demo installs");
    let para = para.split("\n\n").next().unwrap().replace('\n', " ");
    let listed: Vec<&str> = para
        .split_once('`')
        .and_then(|(_, rest)| rest.split_once('`'))
        .map(|(list, _)| list.split_whitespace().collect())
        .expect("a `package ...` list");
    assert_eq!(
        listed,
        layer("run"),
        "the README's list against setup.sh --list run"
    );
}
