//! camscroll: scroll by moving the camera.
//!
//! The daemon reads frames (a V4L2 camera or a recording), estimates the camera's own motion
//! with OpenCV's pyramidal Lucas-Kanade tracker, maps it to scroll deltas and streams them as
//! JSON lines to clients on a Unix socket. ARCHITECTURE.md gives the map; in short:
//!
//! - [`source`]: frame sources (V4L2, MJPEG decoding, `.y4m`, raw `.yuv`); [`frame`]: the
//!   frame type.
//! - `capture`: the capture thread, the newest-frame-wins slot and the source's on/off gate.
//! - [`tracker`]: KLT with OpenCV (the only OpenCV user: downscaling, feature selection, LK);
//!   [`motion`]: the features' vectors to one motion.
//! - `gesture`: motion to scroll, and the auto-pause (pure).
//! - [`pipeline`]: source to messages, shared by the daemon and replay: the flow worker's
//!   state machine, its thread, the live figures.
//! - [`protocol`]: the JSON messages, re-exported from the `camscroll-protocol` crate
//!   (crates/camscroll-protocol: serde only, with the client `Connection`); [`server`]: the
//!   socket (listener, the clients' hub, sessions).
//! - [`daemon`]: `run` (its state apart from its machinery), `replay` and `record`;
//!   [`config`]: settings, one type per section, live changes; [`cli`]: the command line, one
//!   function per subcommand.
//! - [`output`]: the virtual scroll wheel (public for the VM tests' zoom driver); [`zoom`]:
//!   per-frame zoom to zoom steps (pure); `record`: recordings; `calibrate`, `view`, `pretty`:
//!   the commands of those names.
//! - `safe_write`: the one writer of every file camscroll writes (a temporary beside the
//!   target, renamed over it); `safe_read`: the bounded reader of every whole file it reads.
//! - [`trial`]: the paper's usability test (`camscroll trial`), with a simulated hand.
//! - [`synth`]: deterministic synthetic clips for fixtures, tests and benchmarks.
//!
//! The modules without a link are the crate's own; the others are public for the binary, the
//! tests, the benchmarks and the fuzz targets.

pub(crate) mod calibrate;
pub(crate) mod capture;
pub mod cli;
pub mod config;
pub mod daemon;
pub mod frame;
pub(crate) mod gesture;
pub mod motion;
pub mod output;
pub mod pipeline;
pub(crate) mod pretty;
pub mod protocol;
pub(crate) mod record;
pub(crate) mod safe_read;
pub(crate) mod safe_write;
pub(crate) mod screen;
pub mod server;
pub mod settings;
pub mod source;
pub mod synth;
pub mod tracker;
pub mod trial;
pub(crate) mod view;
pub mod zoom;
