//! camscroll: scroll by moving the camera.
//!
//! The daemon reads frames (a V4L2 camera or a recording), estimates the camera's own motion
//! with OpenCV's pyramidal Lucas-Kanade tracker, maps it to scroll deltas and streams them as
//! JSON lines to clients on a Unix socket. ARCHITECTURE.md gives the map; in short:
//!
//! - [`source`]: frame sources (V4L2, `.y4m`, raw `.yuv`); [`frame`]: the frame type.
//! - [`capture`]: the capture thread and the newest-frame-wins slot.
//! - [`tracker`]: KLT with OpenCV (the only OpenCV user); [`motion`]: vectors to one motion.
//! - [`gesture`]: motion to scroll (pure).
//! - [`pipeline`]: source to messages, shared by the daemon and replay.
//! - [`protocol`]: the JSON messages; [`server`]: the socket.
//! - [`daemon`]: `run` and `replay`; [`config`]: settings; [`cli`]: the command line.
//! - [`synth`]: deterministic synthetic clips for fixtures, tests and benchmarks.

pub(crate) mod calibrate;
pub(crate) mod capture;
pub mod cli;
pub mod config;
pub mod daemon;
pub mod frame;
pub(crate) mod gesture;
pub mod motion;
pub(crate) mod output;
pub mod pipeline;
pub(crate) mod pretty;
pub mod protocol;
pub(crate) mod record;
pub mod server;
pub mod source;
pub mod synth;
pub mod tracker;
pub(crate) mod view;
