//! The YUV4MPEG2 reader on arbitrary bytes: every frame it delivers has the header's size; it
//! ends with End or an error, never a panic or an unbounded allocation.
#![no_main]

use camscroll::frame::Frame;
use camscroll::source::y4m::Y4mSource;
use camscroll::source::{FrameSource, Read};
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let cursor = std::io::Cursor::new(data.to_vec());
    let Ok(mut source) = Y4mSource::from_reader(Path::new("fuzz.y4m"), Box::new(cursor)) else {
        return;
    };
    let (w, h) = (source.info().width, source.info().height);
    let mut frame = Frame::default();
    for _ in 0..64 {
        match source.read_frame(&mut frame) {
            Ok(Read::Frame) => {
                assert_eq!((frame.width, frame.height), (w, h));
                assert_eq!(frame.luma.len(), w as usize * h as usize);
            }
            Ok(_) | Err(_) => break,
        }
    }
});
