//! The gesture pipeline's settings: [`ScrollParams`], also the `[scroll]` config section, and
//! each stage's own (its `[scroll.*]` sub-section), with their defaults and checks.

use crate::settings::{KeyError, Section};
use serde::{Deserialize, Serialize};

/// 1-euro filter settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SmoothingParams {
    pub enabled: bool,
    /// Cutoff frequency at rest, Hz: lower is steadier and lags more. Not a setting (4 Hz:
    /// twice it let tremor scroll at rest on the panel, docs/bench/feel.md).
    #[serde(skip)]
    pub min_cutoff: f64,
    /// How fast the cutoff rises with the rate of change of the motion, Hz per (px/frame/s):
    /// higher lags less on fast moves. Not a setting.
    #[serde(skip)]
    pub beta: f64,
    /// Cutoff of the filter on the rate of change itself, Hz. Not a setting.
    #[serde(skip)]
    pub d_cutoff: f64,
}

/// Acceleration curve: gain 1 up to `speed_low`, rising linearly to `max_gain` at
/// `speed_high`, flat above. Speeds in source pixels per second.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AccelerationParams {
    pub enabled: bool,
    /// The curve's knees: not settings (chosen on the simulated panel, docs/bench/feel.md).
    #[serde(skip)]
    pub speed_low: f64,
    #[serde(skip)]
    pub speed_high: f64,
    /// The gain of fast moves: how much further than slow ones they scroll.
    pub max_gain: f64,
}

/// Axis lock: a motion within `angle_deg` of the x or y axis keeps only that axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AxisLockParams {
    pub enabled: bool,
    /// Not a setting (12 degrees).
    #[serde(skip)]
    pub angle_deg: f64,
}

/// Fling on release. Speeds in scroll pixels per second.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InertiaParams {
    pub enabled: bool,
    /// Exponential decay rate of the fling speed, 1/s (a fling travels `speed / friction`).
    pub friction: f64,
    /// A release faster than this (averaged over `window`) flings; slower ones just stop.
    /// Not a setting.
    #[serde(skip)]
    pub min_speed: f64,
    /// The fling ends below this speed. Not a setting.
    #[serde(skip)]
    pub stop_speed: f64,
    /// Seconds before the release over which its speed is averaged. Not a setting.
    #[serde(skip)]
    pub window: f64,
}

/// Auto-pause: after `after` seconds lost, scrolling stays off until tracking has been
/// stable for `resume_after` seconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AutoPauseParams {
    pub enabled: bool,
    #[serde(rename = "after_s")]
    pub after: f64,
    /// Not a setting (0.5 s).
    #[serde(skip)]
    pub resume_after: f64,
}

/// Scroll settings: also the `[scroll]` config section (config/camscroll.toml), whose
/// sub-sections `[scroll.smoothing]`, `[scroll.acceleration]`, ... are each stage's settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScrollParams {
    /// lambda: scroll pixels per source pixel of device motion.
    pub scale_x: f64,
    pub scale_y: f64,
    /// delta: motion at or below this magnitude (source pixels per frame) does not scroll.
    pub threshold_x: f64,
    pub threshold_y: f64,
    pub invert_x: bool,
    pub invert_y: bool,
    /// An axis starts scrolling above `threshold * (1 + hysteresis)`.
    pub hysteresis: f64,
    /// Start with scrolling paused (the clutch out) until a client sends `resume`; read once,
    /// at start (the gesture pipeline ignores it).
    pub start_paused: bool,
    pub smoothing: SmoothingParams,
    pub acceleration: AccelerationParams,
    pub axis_lock: AxisLockParams,
    pub inertia: InertiaParams,
    pub auto_pause: AutoPauseParams,
}

impl Default for ScrollParams {
    fn default() -> Self {
        ScrollParams {
            scale_x: 1.0,
            scale_y: 1.0,
            threshold_x: 0.25,
            threshold_y: 0.25,
            invert_x: false,
            invert_y: false,
            hysteresis: 0.5,
            start_paused: false,
            smoothing: SmoothingParams {
                enabled: true,
                min_cutoff: 4.0,
                beta: 0.02,
                d_cutoff: 1.0,
            },
            // Chosen on the simulated panel (docs/bench/feel.md): a wrist reaches about 100
            // camera pixels either way, so at gain 1 a target across the page takes three
            // clutches; a gain that grows to 4 on fast moves halves them and keeps slow moves
            // (the last few pixels, tremor) at 1.
            acceleration: AccelerationParams {
                enabled: true,
                speed_low: 100.0,
                speed_high: 600.0,
                max_gain: 4.0,
            },
            axis_lock: AxisLockParams {
                enabled: true,
                angle_deg: 12.0,
            },
            inertia: InertiaParams {
                enabled: false,
                friction: 4.0,
                min_speed: 400.0,
                stop_speed: 30.0,
                window: 0.1,
            },
            auto_pause: AutoPauseParams {
                enabled: true,
                after: 1.0,
                resume_after: 0.5,
            },
        }
    }
}

// Each stage's settings are also its `[scroll.*]` config section; their defaults are the
// pipeline's.
macro_rules! default_from_scroll {
    ($($ty:ident => $field:ident),*) => {
        $(impl Default for $ty {
            fn default() -> Self {
                ScrollParams::default().$field
            }
        })*
    };
}
default_from_scroll!(
    SmoothingParams => smoothing,
    AccelerationParams => acceleration,
    AxisLockParams => axis_lock,
    InertiaParams => inertia,
    AutoPauseParams => auto_pause
);

impl ScrollParams {
    /// Checks every key of the `[scroll]` section and its sub-sections; an error names the key.
    pub fn validate(&self) -> Result<(), KeyError> {
        let s = Section("scroll");
        s.range("scale_x", self.scale_x, -1e6, 1e6)?;
        s.range("scale_y", self.scale_y, -1e6, 1e6)?;
        s.range("threshold_x", self.threshold_x, 0.0, 1e6)?;
        s.range("threshold_y", self.threshold_y, 0.0, 1e6)?;
        s.range("hysteresis", self.hysteresis, 0.0, 10.0)?;
        self.smoothing.validate()?;
        self.acceleration.validate()?;
        self.axis_lock.validate()?;
        self.inertia.validate()?;
        self.auto_pause.validate()
    }
}

impl SmoothingParams {
    /// Checks `[scroll.smoothing]`.
    pub fn validate(&self) -> Result<(), KeyError> {
        // Its constants are not read from a file; kept sane for the code that sets them.
        let s = Section("scroll.smoothing");
        s.range("min_cutoff", self.min_cutoff, 0.01, 1000.0)?;
        s.range("beta", self.beta, 0.0, 1000.0)?;
        s.range("d_cutoff", self.d_cutoff, 0.01, 1000.0)
    }
}

impl AccelerationParams {
    /// Checks `[scroll.acceleration]`.
    pub fn validate(&self) -> Result<(), KeyError> {
        let s = Section("scroll.acceleration");
        s.range("speed_low", self.speed_low, 0.0, 1e6)?;
        s.range("speed_high", self.speed_high, 0.0, 1e6)?;
        s.range("max_gain", self.max_gain, 0.01, 100.0)?;
        if self.speed_high <= self.speed_low {
            return Err(s.error(
                "speed_high",
                format!(
                    "{} is not above {} ({})",
                    self.speed_high,
                    s.key("speed_low"),
                    self.speed_low
                ),
            ));
        }
        Ok(())
    }
}

impl AxisLockParams {
    /// Checks `[scroll.axis_lock]`.
    pub fn validate(&self) -> Result<(), KeyError> {
        Section("scroll.axis_lock").range("angle_deg", self.angle_deg, 0.0, 44.0)
    }
}

impl InertiaParams {
    /// Checks `[scroll.inertia]`.
    pub fn validate(&self) -> Result<(), KeyError> {
        let s = Section("scroll.inertia");
        s.range("friction", self.friction, 0.01, 1000.0)?;
        s.range("min_speed", self.min_speed, 0.0, 1e6)?;
        s.range("stop_speed", self.stop_speed, 0.001, 1e6)?;
        s.range("window_s", self.window, 0.01, 2.0)
    }
}

impl AutoPauseParams {
    /// Checks `[scroll.auto_pause]`.
    pub fn validate(&self) -> Result<(), KeyError> {
        let s = Section("scroll.auto_pause");
        s.range("after_s", self.after, 0.05, 3600.0)?;
        s.range("resume_after_s", self.resume_after, 0.0, 3600.0)
    }
}
