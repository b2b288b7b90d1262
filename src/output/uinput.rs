//! The virtual scroll wheel: a uinput device fed by its own thread (the only user of evdev).
//!
//! The daemon loop hands scroll deltas to [`Uinput::push`] (and zoom steps to
//! [`Uinput::push_zoom`]), which never block: deltas are summed until the thread takes them,
//! so a slow write loses no distance. The device is a mouse to the desktop (REL_X, REL_Y and
//! three buttons are declared, never sent, because libinput and X only take wheels from pointer
//! devices) that sends wheel events only, one report per frame, shaped by [`Wheel`] so that
//! libinput reports what was sent; with zoom on it also declares KEY_LEFTCTRL, which it holds
//! only around its own zoom notches and releases on every way out (a guard's `Drop`, so also
//! when the thread panics; the kernel releases a key that is down when the device goes away).

use super::wheel::{Report, Wheel};
use evdev::uinput::VirtualDevice;
use evdev::{AttributeSet, BusType, EventType, InputEvent, InputId, KeyCode, RelativeAxisCode};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The kernel's uinput node.
pub const UINPUT_PATH: &str = "/dev/uinput";

/// Virtual-device settings.
#[derive(Debug, Clone, PartialEq)]
pub struct UinputParams {
    /// Scroll pixels per wheel notch (120 high-resolution units).
    pub pixels_per_notch: f64,
    /// The device's name, as `libinput list-devices` shows it.
    pub name: String,
    /// Zoom steps become Ctrl + wheel notches (the device declares KEY_LEFTCTRL); off, they
    /// are dropped.
    pub zoom: bool,
}

/// The device's identity: a virtual bus, camscroll's own vendor and product numbers (not a
/// USB vendor's), product 2 when it has the Ctrl key. Quirk files match on these.
pub fn input_id(zoom: bool) -> InputId {
    InputId::new(BusType::BUS_VIRTUAL, 0x4353, if zoom { 2 } else { 1 }, 1)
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
    /// Natural log of the product of the zoom steps not taken yet.
    zoom_ln: f64,
    stop: bool,
}

impl Pending {
    fn has_work(&self) -> bool {
        self.dx != 0.0 || self.dy != 0.0 || self.zoom_ln != 0.0 || self.stop
    }
}

/// The running virtual wheel; dropping it (or [`Uinput::close`]) sends what is pending and
/// joins the thread, which destroys the device.
pub struct Uinput {
    shared: Arc<(Mutex<Pending>, Condvar)>,
    thread: Option<JoinHandle<()>>,
    node: Option<PathBuf>,
    zoom: bool,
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
        let feeder = Feeder {
            device,
            wheel: Wheel::new(params.pixels_per_notch),
            start: Instant::now(),
            failed: false,
        };
        let thread = std::thread::Builder::new()
            .name("camscroll-uinput".into())
            .spawn({
                let shared = shared.clone();
                move || feeder.run(&shared)
            })
            .map_err(OutputError::Thread)?;
        Ok(Uinput {
            shared,
            thread: Some(thread),
            node,
            zoom: params.zoom,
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
        if dx.is_finite() && dy.is_finite() {
            p.dx += dx;
            p.dy += dy;
            cv.notify_one();
        }
    }

    /// Adds one zoom step (`factor` > 1: zoom in); never blocks. Dropped unless the device
    /// was made with zoom on.
    pub fn push_zoom(&self, factor: f64) {
        if !(self.zoom && factor.is_finite() && factor > 0.0) {
            return;
        }
        let (lock, cv) = &*self.shared;
        let mut p = lock.lock().unwrap_or_else(|e| e.into_inner());
        p.zoom_ln += factor.ln();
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
    let mut keys =
        AttributeSet::from_iter([KeyCode::BTN_LEFT, KeyCode::BTN_RIGHT, KeyCode::BTN_MIDDLE]);
    if params.zoom {
        keys.insert(KeyCode::KEY_LEFTCTRL);
    }
    let create = |source| OutputError::Create { source };
    VirtualDevice::builder()
        .map_err(create)?
        .name(&params.name)
        .input_id(input_id(params.zoom))
        .with_keys(&keys)
        .map_err(create)?
        .with_relative_axes(&axes)
        .map_err(create)?
        .build()
        .map_err(create)
}

/// What the thread does next.
enum Work {
    /// Deltas (scroll dx, dy; zoom as a log), and whether to stop after them.
    Take(f64, f64, f64, bool),
    /// Nothing came for a while: settle what libinput holds.
    Settle,
}

/// The wheel's thread: the device and the conversion.
struct Feeder {
    device: VirtualDevice,
    wheel: Wheel,
    start: Instant,
    /// The last write failed (logged once until one succeeds).
    failed: bool,
}

impl Feeder {
    fn run(mut self, shared: &(Mutex<Pending>, Condvar)) {
        loop {
            match self.next(shared) {
                Work::Settle => {
                    let reports = self.wheel.settle(self.now());
                    self.send(&reports);
                }
                Work::Take(dx, dy, zoom_ln, stop) => {
                    let t = self.now();
                    if let Some(r) = self.wheel.push(dx, dy, t) {
                        self.send(&[r]);
                    }
                    if zoom_ln != 0.0 {
                        let reports = self.wheel.zoom(zoom_ln.exp(), t);
                        self.send(&reports);
                    }
                    if stop {
                        // Nothing held back when the device goes away.
                        let reports = self.wheel.settle(self.now());
                        self.send(&reports);
                        return;
                    }
                }
            }
        }
    }

    fn now(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// Waits for deltas, or until the wheel's settle is due.
    fn next(&self, shared: &(Mutex<Pending>, Condvar)) -> Work {
        let (lock, cv) = shared;
        let mut p = lock.lock().unwrap_or_else(|e| e.into_inner());
        while !p.has_work() {
            match self.wheel.settle_at() {
                None => p = cv.wait(p).unwrap_or_else(|e| e.into_inner()),
                Some(at) => {
                    let now = self.now();
                    if now >= at {
                        return Work::Settle;
                    }
                    let wait = Duration::from_secs_f64(at - now);
                    p = cv
                        .wait_timeout(p, wait)
                        .unwrap_or_else(|e| e.into_inner())
                        .0;
                }
            }
        }
        let work = Work::Take(p.dx, p.dy, p.zoom_ln, p.stop);
        (p.dx, p.dy, p.zoom_ln) = (0.0, 0.0, 0.0);
        work
    }

    fn send(&mut self, reports: &[Report]) {
        for r in reports {
            match emit(&mut self.device, r) {
                Ok(()) => self.failed = false,
                Err(e) if !self.failed => {
                    tracing::error!("cannot write to the virtual wheel: {e}");
                    self.failed = true;
                }
                Err(_) => {}
            }
        }
    }
}

/// One report's events (emit() ends them with SYN_REPORT); a zoom step between a Ctrl press
/// and its release, each in a report of its own.
fn emit(device: &mut VirtualDevice, r: &Report) -> std::io::Result<()> {
    let rel = EventType::RELATIVE.0;
    let events: Vec<InputEvent> = [
        (RelativeAxisCode::REL_WHEEL_HI_RES, r.wheel),
        (RelativeAxisCode::REL_WHEEL, r.wheel_notches),
        (RelativeAxisCode::REL_HWHEEL_HI_RES, r.hwheel),
        (RelativeAxisCode::REL_HWHEEL, r.hwheel_notches),
    ]
    .into_iter()
    .filter(|&(_, v)| v != 0)
    .map(|(code, v)| InputEvent::new(rel, code.0, v))
    .collect();
    if !r.ctrl {
        return device.emit(&events);
    }
    let held = CtrlHeld::press(device)?;
    held.0.emit(&events)
}

/// KEY_LEFTCTRL held down; released when this is dropped, whatever happens meanwhile.
struct CtrlHeld<'a>(&'a mut VirtualDevice);

impl<'a> CtrlHeld<'a> {
    fn press(device: &'a mut VirtualDevice) -> std::io::Result<CtrlHeld<'a>> {
        device.emit(&[ctrl_event(1)])?;
        Ok(CtrlHeld(device))
    }
}

impl Drop for CtrlHeld<'_> {
    fn drop(&mut self) {
        if let Err(e) = self.0.emit(&[ctrl_event(0)]) {
            tracing::error!("cannot release Ctrl on the virtual wheel: {e}");
        }
    }
}

fn ctrl_event(value: i32) -> InputEvent {
    InputEvent::new(EventType::KEY.0, KeyCode::KEY_LEFTCTRL.0, value)
}
