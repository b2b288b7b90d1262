//! The YUV4MPEG2 reader on arbitrary bytes (checks in crates/camscroll-testkit/src/fuzz.rs).
#![no_main]

use camscroll_testkit::fuzz as checks;

libfuzzer_sys::fuzz_target!(|data: &[u8]| checks::y4m(data));
