//! Integration tests: one binary, shared helpers in `support`.

mod accuracy;
mod calibrate;
mod camera;
mod clients;
mod docs;
mod errors;
mod examples;
mod fanout;
mod fixtures;
mod fuzz_regressions;
mod gesture;
mod hostile_access;
mod hostile_files;
mod hostile_inputs;
mod hostile_phases;
mod install;
mod journal;
mod ondemand;
mod replay;
mod service;
mod setup;
mod socket;
mod systemd;
mod tidy;
mod trial;
mod view;
mod zoom;

// What the tests share with the benchmarks and the fuzz targets (crates/camscroll-testkit).
use camscroll_testkit::{cases, fuzz as fuzz_checks, support};
