//! Integration tests: one binary, shared helpers in `support`.

mod accuracy;
mod calibrate;
mod camera;
#[path = "../../bench/accuracy_cases.rs"]
mod cases;
mod clients;
mod docs;
mod errors;
mod examples;
mod fanout;
mod fixtures;
#[path = "../../fuzz/checks.rs"]
mod fuzz_checks;
mod fuzz_regressions;
mod gesture;
mod hostile_access;
mod hostile_inputs;
mod hostile_phases;
mod install;
mod journal;
mod ondemand;
mod replay;
mod service;
mod setup;
mod socket;
#[path = "../../bench/stress.rs"]
mod stress;
mod support;
mod systemd;
mod tidy;
mod trial;
mod view;
mod zoom;
