//! The config file's layout: one serde type per section, each with the check of its keys.
//! `[tracker]` is [`TrackerParams`] and `[scroll]` (with its sub-sections) is
//! [`ScrollParams`]: the types the pipeline runs with, defaults in their `Default`.

use crate::frame::PixelFormat;
use crate::gesture::ScrollParams;
use crate::protocol::DEFAULT_MAX_LINE;
use crate::settings::{KeyError, Section};
use crate::tracker::TrackerParams;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The largest config file read, bytes (1 MiB: the documented config is 10 KiB).
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;
/// How long reading the config file may take (a file on a stalled network file system).
pub const CONFIG_READ_TIMEOUT: Duration = crate::safe_read::READ_TIMEOUT;

/// Reads the config file at `path` through the bounded reader ([`crate::safe_read`]), within
/// [`CONFIG_READ_TIMEOUT`]: a regular file (a FIFO, a device or a directory is refused, naming
/// what it is) of at most [`MAX_CONFIG_BYTES`], in UTF-8.
pub fn read_config(path: &Path) -> Result<String, super::ConfigError> {
    crate::safe_read::read_text(path, MAX_CONFIG_BYTES, "a config file").map_err(|source| {
        super::ConfigError::Read {
            path: path.to_path_buf(),
            source,
        }
    })
}

/// The file's layout. Every section and key is optional; defaults are built in.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ConfigFile {
    pub source: SourceSection,
    pub replay: ReplaySection,
    pub tracker: TrackerParams,
    pub scroll: ScrollParams,
    pub server: ServerSection,
    pub output: OutputSection,
    pub zoom: crate::zoom::ZoomParams,
}

/// `[output]`: outputs besides the socket.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSection {
    pub uinput: UinputSection,
}

impl OutputSection {
    /// Checks `[output.*]`.
    pub fn validate(&self) -> Result<(), KeyError> {
        self.uinput.validate()
    }
}

/// `[output.uinput]`: the virtual scroll wheel.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct UinputSection {
    pub enabled: bool,
    /// Scroll pixels per wheel notch (120 high-resolution units).
    pub pixels_per_notch: f64,
    /// The virtual device's name.
    pub name: String,
    /// Zoom steps as Ctrl + wheel notches (the device gets a Ctrl key).
    pub zoom: bool,
}

impl Default for UinputSection {
    fn default() -> Self {
        UinputSection {
            enabled: false,
            pixels_per_notch: 60.0,
            name: "camscroll wheel".into(),
            zoom: false,
        }
    }
}

impl UinputSection {
    /// Checks `[output.uinput]`.
    pub fn validate(&self) -> Result<(), KeyError> {
        let s = Section("output.uinput");
        s.range("pixels_per_notch", self.pixels_per_notch, 0.1, 100_000.0)?;
        if self.name.trim().is_empty() || self.name.len() > 79 {
            return Err(s.error("name", "must be 1 to 79 bytes (the kernel's limit)"));
        }
        Ok(())
    }
}

/// `[source]`: the camera.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SourceSection {
    /// Camera device node or stable path (/dev/v4l/by-id/...).
    pub device: Option<PathBuf>,
    pub width: u32,
    pub height: u32,
    pub fps: u32,
    /// Pixel formats in order of preference.
    pub formats: Vec<PixelFormat>,
    pub buffers: u32,
    pub timeout_ms: u64,
    /// Seconds the source stays open after its last consumer left (a subscriber to scroll or
    /// motion, or the virtual wheel); then it is closed (a camera's LED goes off) until the
    /// next one comes. 0 keeps it open.
    pub idle_close_s: f64,
}

impl Default for SourceSection {
    fn default() -> Self {
        SourceSection {
            device: None,
            width: 640,
            height: 480,
            fps: 30,
            formats: vec![
                PixelFormat::Gray,
                PixelFormat::Nv12,
                PixelFormat::Yuv420p,
                PixelFormat::Yvu420p,
                PixelFormat::Yuyv,
                PixelFormat::Uyvy,
                PixelFormat::Mjpeg,
            ],
            buffers: 4,
            timeout_ms: 200,
            idle_close_s: 3.0,
        }
    }
}

impl SourceSection {
    /// Checks `[source]`.
    pub fn validate(&self) -> Result<(), KeyError> {
        let s = Section("source");
        s.range("width", f64::from(self.width), 16.0, 16384.0)?;
        s.range("height", f64::from(self.height), 16.0, 16384.0)?;
        s.range("fps", f64::from(self.fps), 1.0, 1000.0)?;
        s.range("buffers", f64::from(self.buffers), 2.0, 32.0)?;
        s.range("timeout_ms", self.timeout_ms as f64, 10.0, 60_000.0)?;
        s.range("idle_close_s", self.idle_close_s, 0.0, 86_400.0)?;
        if self.formats.is_empty() {
            return Err(s.error("formats", "the list is empty"));
        }
        if let Some(bad) = self
            .formats
            .iter()
            .find(|f| crate::source::v4l2::fourcc_of(**f).is_none())
        {
            return Err(s.error(
                "formats",
                format!(
                    "{bad} is not a camera format (expected gray, nv12, yuv420p, yvu420p, yuyv, uyvy, mjpeg)"
                ),
            ));
        }
        Ok(())
    }
}

/// `[replay]`: a recording instead of the camera (checked with the command line's options,
/// which win over it, when the source is chosen).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ReplaySection {
    /// A recording to replay instead of a camera.
    pub file: Option<PathBuf>,
    /// Pace frames at the file's rate instead of as fast as possible.
    pub realtime: bool,
    /// Start over at the end of the file.
    #[serde(rename = "loop")]
    pub looped: bool,
    /// Raw .yuv only: "WxH", pixel format and rate.
    pub size: Option<String>,
    pub pixel_format: Option<PixelFormat>,
    pub fps: Option<f64>,
}

/// Lines all clients' queues may hold at once (`server.client_queue` × `server.max_clients`):
/// what bounds the memory the queues can take (about 13 MB of entries at most, the lines shared).
pub const MAX_QUEUED: usize = 262_144;

/// `[server]`: the socket and what each client may do.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServerSection {
    /// Socket path; default `$XDG_RUNTIME_DIR/camscroll.sock`, or `/run/camscroll.sock` for root.
    pub socket: Option<PathBuf>,
    /// Longest request line, bytes.
    pub max_line: usize,
    /// Messages queued per client; beyond it, its scroll deltas are merged and its motion
    /// lines dropped (and counted) until it catches up.
    pub client_queue: usize,
    /// Clients connected at once; one more gets an error line and is closed.
    pub max_clients: usize,
    /// Requests per second per client (a burst of as many is allowed); more get an error.
    pub max_requests_per_second: u32,
    /// Group of the socket file (a name or a number); default: the daemon's own group.
    pub socket_group: Option<String>,
    /// When either list is non-empty, only these users (uids) and groups (gids, primary or
    /// supplementary) may connect; the daemon's own uid always may.
    pub allow_uids: Vec<u32>,
    pub allow_gids: Vec<u32>,
    /// Besides the daemon's own uid and root, these users and groups (primary or
    /// supplementary) may use the control commands (pause, resume, toggle, recenter, set);
    /// every other client may only read.
    pub control_uids: Vec<u32>,
    pub control_gids: Vec<u32>,
    /// Connections one uid may hold at once (control users are bound by `max_clients` only).
    pub max_clients_per_uid: usize,
    /// Of `max_clients`, the slots only control users may take (at most `max_clients - 1`
    /// are kept), so that no other user can lock the owner out.
    pub reserved_slots: usize,
    /// Seconds a connection without a subscription may go without a complete request before
    /// it is closed.
    pub idle_timeout_s: f64,
    /// Seconds with no client connected after which the daemon exits cleanly (status 0), for
    /// socket activation: systemd starts it again on the next connection. 0: never. The
    /// virtual wheel keeps the daemon running.
    pub idle_exit_s: f64,
    /// How a message goes to many clients: `auto` batches the sends with io_uring where the
    /// kernel allows it (else, with one warning, one send per client), `off` never uses it.
    pub io_uring: IoUringMode,
}

/// `server.io_uring`: whether the fan-out batches its sends with io_uring.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum IoUringMode {
    /// io_uring where the kernel allows it, plain sends otherwise.
    #[default]
    Auto,
    /// Plain sends only.
    Off,
}

impl Default for ServerSection {
    fn default() -> Self {
        ServerSection {
            socket: None,
            max_line: DEFAULT_MAX_LINE,
            client_queue: 256,
            max_clients: 256,
            max_requests_per_second: 100,
            socket_group: None,
            allow_uids: Vec::new(),
            allow_gids: Vec::new(),
            control_uids: Vec::new(),
            control_gids: Vec::new(),
            max_clients_per_uid: 32,
            reserved_slots: 4,
            idle_timeout_s: 10.0,
            idle_exit_s: 0.0,
            io_uring: IoUringMode::Auto,
        }
    }
}

impl ServerSection {
    /// Checks `[server]`.
    pub fn validate(&self) -> Result<(), KeyError> {
        let s = Section("server");
        s.range("max_line", self.max_line as f64, 64.0, 1_048_576.0)?;
        s.range("client_queue", self.client_queue as f64, 16.0, 16_384.0)?;
        s.range("max_clients", self.max_clients as f64, 1.0, 4096.0)?;
        if self.client_queue * self.max_clients > MAX_QUEUED {
            return Err(s.error(
                "client_queue",
                format!(
                    "{} lines for each of {} clients (server.max_clients) is more than the {MAX_QUEUED} lines the daemon may hold queued; lower one of them",
                    self.client_queue, self.max_clients
                ),
            ));
        }
        let per_uid = self.max_clients_per_uid as f64;
        s.range("max_clients_per_uid", per_uid, 1.0, 4096.0)?;
        s.range("reserved_slots", self.reserved_slots as f64, 0.0, 4096.0)?;
        s.range("idle_timeout_s", self.idle_timeout_s, 0.1, 3600.0)?;
        let rate = f64::from(self.max_requests_per_second);
        s.range("max_requests_per_second", rate, 1.0, 1_000_000.0)?;
        s.range("idle_exit_s", self.idle_exit_s, 0.0, 31_536_000.0)?;
        if let Some(g) = &self.socket_group
            && g.trim().is_empty()
        {
            return Err(s.error("socket_group", "the name is empty"));
        }
        Ok(())
    }
}
