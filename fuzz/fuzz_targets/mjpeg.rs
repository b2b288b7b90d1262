//! The MJPEG decoder (zune-jpeg with the standard Huffman tables spliced in) on arbitrary bytes
//! (checks in crates/camscroll-testkit/src/fuzz.rs).
//!
//! zune-jpeg itself panics on some corrupt input (a debug assertion in bitstream.rs, a slice
//! index in mcu.rs: fuzz/regressions/mjpeg/; upstream knows the class, etemesi254/zune-image
//! issues 262, 301, 309, 362, also in 0.5). camscroll's decoder contains them (catch_unwind: the
//! frame is refused), and that containment is what this target checks: libFuzzer's panic hook
//! would abort before the catch, so panics raised inside zune-jpeg's source unwind to it. Any
//! other panic still aborts and is a finding, and so is one that escapes the decoder.
#![no_main]

use camscroll_testkit::fuzz as checks;

/// A panic raised inside zune-jpeg's own source.
fn known(info: &std::panic::PanicHookInfo) -> bool {
    info.location()
        .is_some_and(|l| l.file().contains("/zune-jpeg-"))
}

libfuzzer_sys::fuzz_target!(
    init: {
        let abort = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !known(info) {
                abort(info);
            }
        }));
    },
    |data: &[u8]| checks::mjpeg(data)
);
