//! Frames as they travel from a source to the tracker: the luma plane only, plus the
//! source's own sequence number and timestamp.
//!
//! Pure data: no foreign dependency. A [`Frame`] owns its pixel buffer so that the buffer can
//! be recycled between the capture thread and the flow worker instead of being allocated for
//! every frame.

use std::time::Duration;

/// The pixel formats and what a source reports live in the protocol crate (they are on the
/// wire, in `hello` and `status`); re-exported here, where the sources use them.
pub use camscroll_protocol::{PixelFormat, SourceInfo};

/// One luma (Y) plane, `width * height` bytes, rows packed without padding.
#[derive(Debug, Clone, Default)]
pub struct Frame {
    /// The source's sequence number: frame index in a file, the driver's counter for V4L2.
    pub seq: u64,
    /// Source timestamp: frame index / fps for files, the driver's buffer timestamp for V4L2.
    pub timestamp: Duration,
    pub width: u32,
    pub height: u32,
    /// Packed luma, `width * height` bytes.
    pub luma: Vec<u8>,
}

impl Frame {
    /// Resizes the buffer for a `width` x `height` frame, reusing its allocation when it is
    /// large enough already.
    pub fn reshape(&mut self, width: u32, height: u32) {
        self.width = width;
        self.height = height;
        self.luma.resize(width as usize * height as usize, 0);
    }
}
