//! The virtual scroll wheel: a uinput device fed by its own thread (the only user of evdev).
//!
//! The daemon loop hands scroll deltas to [`Uinput::push`], which never blocks: deltas are
//! summed until the thread takes them, so a slow write loses no distance. The device is a
//! mouse to the desktop (REL_X, REL_Y and three buttons are declared, never sent, because
//! libinput and X only take wheels from pointer devices) that sends wheel events only.

use super::wheel::{Axis, Wheel};
use evdev::uinput::VirtualDevice;
use evdev::{AttributeSet, EventType, InputEvent, KeyCode, RelativeAxisCode};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;

/// The kernel's uinput node.
pub const UINPUT_PATH: &str = "/dev/uinput";

/// Virtual-device settings.
#[derive(Debug, Clone, PartialEq)]
pub struct UinputParams {
    /// Scroll pixels per wheel notch (120 high-resolution units).
    pub pixels_per_notch: f64,
    /// The device's name, as `libinput list-devices` shows it.
    pub name: String,
}

/// Why the virtual wheel cannot be made or fed.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error(
        "{UINPUT_PATH} does not exist: load the uinput module (sudo modprobe uinput; at every boot: echo uinput | sudo tee /etc/modules-load.d/uinput.conf)"
    )]
    Missing,
    #[error(
        "{UINPUT_PATH} is not writable by this user ({source}): install the udev rule (sudo cp systemd/70-camscroll-uinput.rules /etc/udev/rules.d/ && sudo udevadm control --reload && sudo udevadm trigger {UINPUT_PATH}) and add the user to group camscroll (sudo usermod -aG camscroll $USER, then log in again)"
    )]
    Denied {
        #[source]
        source: std::io::Error,
    },
    #[error("cannot create the virtual wheel on {UINPUT_PATH}: {source}")]
    Create {
        #[source]
        source: std::io::Error,
    },
    #[error("cannot start the uinput thread: {0}")]
    Thread(#[source] std::io::Error),
}

#[derive(Default)]
struct Pending {
    dx: f64,
    dy: f64,
    stop: bool,
}

/// The running virtual wheel; dropping it (or [`Uinput::close`]) sends what is pending and
/// joins the thread, which destroys the device.
pub struct Uinput {
    shared: Arc<(Mutex<Pending>, Condvar)>,
    thread: Option<JoinHandle<()>>,
    node: Option<PathBuf>,
}

impl Uinput {
    /// Creates the device and starts its thread.
    pub fn open(params: &UinputParams) -> Result<Uinput, OutputError> {
        let mut device = create(params)?;
        let node = device
            .enumerate_dev_nodes_blocking()
            .ok()
            .and_then(|mut nodes| nodes.next())
            .and_then(Result::ok);
        let shared = Arc::new((Mutex::new(Pending::default()), Condvar::new()));
        let wheel = Wheel::new(params.pixels_per_notch);
        let thread = std::thread::Builder::new()
            .name("camscroll-uinput".into())
            .spawn({
                let shared = shared.clone();
                move || feed(device, wheel, &shared)
            })
            .map_err(OutputError::Thread)?;
        Ok(Uinput {
            shared,
            thread: Some(thread),
            node,
        })
    }

    /// The device's /dev/input/event* node, when the kernel told it.
    pub fn node(&self) -> Option<&Path> {
        self.node.as_deref()
    }

    /// Adds one scroll delta (page pixels); never blocks.
    pub fn push(&self, dx: f64, dy: f64) {
        let (lock, cv) = &*self.shared;
        let mut p = lock.lock().unwrap_or_else(|e| e.into_inner());
        p.dx += dx;
        p.dy += dy;
        cv.notify_one();
    }

    /// Sends what is pending, destroys the device and joins the thread.
    pub fn close(mut self) {
        self.stop();
    }

    fn stop(&mut self) {
        if let Some(thread) = self.thread.take() {
            {
                let (lock, cv) = &*self.shared;
                lock.lock().unwrap_or_else(|e| e.into_inner()).stop = true;
                cv.notify_one();
            }
            if thread.join().is_err() {
                tracing::error!("the uinput thread panicked");
            }
        }
    }
}

impl Drop for Uinput {
    fn drop(&mut self) {
        self.stop();
    }
}

fn create(params: &UinputParams) -> Result<VirtualDevice, OutputError> {
    // Name the two common problems before evdev's bare errno does.
    if let Err(e) = std::fs::OpenOptions::new().write(true).open(UINPUT_PATH) {
        return Err(match e.kind() {
            std::io::ErrorKind::NotFound => OutputError::Missing,
            std::io::ErrorKind::PermissionDenied => OutputError::Denied { source: e },
            _ => OutputError::Create { source: e },
        });
    }
    let axes = AttributeSet::from_iter([
        RelativeAxisCode::REL_X,
        RelativeAxisCode::REL_Y,
        RelativeAxisCode::REL_WHEEL,
        RelativeAxisCode::REL_HWHEEL,
        RelativeAxisCode::REL_WHEEL_HI_RES,
        RelativeAxisCode::REL_HWHEEL_HI_RES,
    ]);
    let keys =
        AttributeSet::from_iter([KeyCode::BTN_LEFT, KeyCode::BTN_RIGHT, KeyCode::BTN_MIDDLE]);
    let create = |source| OutputError::Create { source };
    VirtualDevice::builder()
        .map_err(create)?
        .name(&params.name)
        .with_keys(&keys)
        .map_err(create)?
        .with_relative_axes(&axes)
        .map_err(create)?
        .build()
        .map_err(create)
}

fn feed(mut device: VirtualDevice, mut wheel: Wheel, shared: &(Mutex<Pending>, Condvar)) {
    let (lock, cv) = shared;
    let mut failed = false;
    loop {
        let (dx, dy, stop) = {
            let mut p = lock.lock().unwrap_or_else(|e| e.into_inner());
            while p.dx == 0.0 && p.dy == 0.0 && !p.stop {
                p = cv.wait(p).unwrap_or_else(|e| e.into_inner());
            }
            let taken = (p.dx, p.dy, p.stop);
            p.dx = 0.0;
            p.dy = 0.0;
            taken
        };
        for r in wheel.push(dx, dy) {
            let (hi, legacy) = match r.axis {
                Axis::Vertical => (
                    RelativeAxisCode::REL_WHEEL_HI_RES,
                    RelativeAxisCode::REL_WHEEL,
                ),
                Axis::Horizontal => (
                    RelativeAxisCode::REL_HWHEEL_HI_RES,
                    RelativeAxisCode::REL_HWHEEL,
                ),
            };
            let rel = EventType::RELATIVE.0;
            let mut events = vec![InputEvent::new(rel, hi.0, r.hi_res)];
            if r.notches != 0 {
                events.push(InputEvent::new(rel, legacy.0, r.notches));
            }
            // emit() ends the report with SYN_REPORT: one axis per report.
            match device.emit(&events) {
                Ok(()) => failed = false,
                Err(e) if !failed => {
                    tracing::error!("cannot write to the virtual wheel: {e}");
                    failed = true;
                }
                Err(_) => {}
            }
        }
        if stop {
            return;
        }
    }
}
