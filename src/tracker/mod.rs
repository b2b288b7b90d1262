//! KLT motion estimation with OpenCV: the only module (with its submodules) that imports
//! `opencv`.
//!
//! Per frame: the frame is halved while wider than `max_width` (`downscale`); one image
//! pyramid (with derivatives) is built and serves the forward LK pass from the previous frame,
//! the backward pass of the consistency check, and the next frame's forward pass (`lk`).
//! Features come from `goodFeaturesToTrack`'s corners (`features`) and are tracked from frame
//! to frame; they are re-selected when too few survive, after the frame's estimate is handed
//! on ([`Tracker::prepare_next`]: the motion does not wait for them). Deciding what the
//! vectors mean is [`crate::motion`]'s job. All OpenCV state stays on the thread that owns the tracker.

mod downscale;
mod features;
mod glitch;
mod light;
mod lk;
mod params;
mod prior;

pub use params::TrackerParams;

use crate::frame::Frame;
use crate::motion::{self, FeatureVector, FrameMotion, Model, Readout};
use downscale::Downscale;
use features::Features;
use glitch::Held;
use light::Light;
use lk::Lk;
use opencv::core::{Mat, Point2f, Size, ToInputArray, Vector};
use opencv::prelude::MatTraitConst;
use prior::Priors;

/// Errors of the tracker: OpenCV refused an operation.
#[derive(Debug, thiserror::Error)]
pub enum TrackerError {
    #[error("OpenCV {what} failed: {source}")]
    OpenCv {
        what: &'static str,
        #[source]
        source: opencv::Error,
    },
    #[error("frame size changed from {old_w}x{old_h} to {new_w}x{new_h}")]
    SizeChanged {
        old_w: u32,
        old_h: u32,
        new_w: u32,
        new_h: u32,
    },
}

fn cv(what: &'static str) -> impl FnOnce(opencv::Error) -> TrackerError {
    move |source| TrackerError::OpenCv { what, source }
}

/// What the tracker measured on one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Device motion (the negated image motion), source pixels per frame. Zero unless the
    /// verdict is [`Verdict::Tracking`].
    pub vx: f64,
    pub vy: f64,
    /// Rotation of the image content, radians per frame, counter-clockwise on screen positive
    /// (see [`Model::rotation`]); zero unless tracking with a model fit.
    pub rotation: f64,
    /// Relative scale change of the image content per frame (0.01: it grew 1 %; see
    /// [`Model::zoom`]); zero unless tracking with a model fit.
    pub zoom: f64,
    /// Good features behind the estimate (found again and consistent forward-backward).
    pub tracked: usize,
    /// Those of them that agree with the estimate (within the inlier radius).
    pub inliers: usize,
    pub requested: usize,
    /// Median distance of the features' vectors from the estimate (the model), source pixels:
    /// the frame's residual scale.
    pub spread: f64,
    /// The standard error of the motion (per axis, source pixels; see
    /// [`motion::standard_error`]) when it was measured from the features; infinite otherwise.
    pub se: f64,
    /// The squared standard errors of the translation measured (0 unless measured).
    pub z2: f64,
    /// What the frame's motion is worth.
    pub verdict: Verdict,
    /// Whether features were selected anew on this frame.
    pub redetected: bool,
    /// The frame disagreed violently with the one before (a torn or glitched frame, or an
    /// abrupt start): it is `Tracking` with zero motion, set aside until the next frame tells.
    pub glitch: bool,
    /// The device motion (source pixels) of the frame set aside before this one, found real on
    /// this frame (the next frame went on from it): to be scrolled with this frame's motion.
    /// Zero otherwise (when the set-aside frame was a glitch, this frame's motion is measured
    /// from the frame before it, and nothing is released).
    pub released: (f64, f64),
}

/// The tracker's verdict on one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The first frame of a track: nothing to compare with yet, so no motion was measured;
    /// neither `tracking` nor `lost`.
    First,
    /// The motion was measured and can be trusted (state `tracking`).
    Tracking,
    /// The motion was measured but cannot be trusted (state `lost`), for this reason.
    Lost(LostReason),
}

impl Estimate {
    /// The confidence in the motion, 0 to 1: the probability that the reported motion is
    /// within [`QUALITY_TOLERANCE`] source pixels of the true one (both axes together), were its
    /// error Gaussian with the standard error [`Estimate::se`]; 0 unless tracking.
    pub fn quality(&self) -> f64 {
        if self.verdict != Verdict::Tracking || !self.se.is_finite() {
            return 0.0;
        }
        if self.se <= 0.0 {
            return 1.0;
        }
        let k = QUALITY_TOLERANCE / self.se;
        1.0 - (-0.5 * k * k).exp()
    }

    /// Whether motion was measured: false on the first frame of a track.
    pub fn measured(&self) -> bool {
        self.verdict != Verdict::First
    }

    /// Whether the estimate can be trusted (state `tracking`).
    pub fn reliable(&self) -> bool {
        self.verdict == Verdict::Tracking
    }

    /// Why the estimate is not reliable, if it was measured and is not.
    pub fn lost_reason(&self) -> Option<LostReason> {
        match self.verdict {
            Verdict::Lost(r) => Some(r),
            Verdict::First | Verdict::Tracking => None,
        }
    }
}

/// The slowest last motion (tracking pixels per frame) that seeds the next frame's forward
/// pass (see [`Tracker::track`]).
const SEED_MIN: f64 = 2.0;

/// The most frames a stall may drop and the frame after it still be measured against the one
/// before (at 30 fps, 2 s); a longer gap is measured as one of this many frames (the
/// prediction of the motion over it stops growing).
const MAX_GAP: u64 = 60;

/// The error (source pixels) within which [`Estimate::quality`] is the probability of the
/// motion: the scroll's dead zone.
pub const QUALITY_TOLERANCE: f64 = 0.25;

/// Why a frame is `lost`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LostReason {
    /// Too few trackable features (blank wall, darkness, blur).
    TooFewFeatures,
    /// The features' vectors disagree (noise, independent motion everywhere).
    Inconsistent,
    /// The features agree on no motion that stands out of their noise, and that noise is too
    /// large to tell rest from a slow move (darkness, a noisy sensor).
    Noise,
}

impl LostReason {
    pub fn describe(self) -> &'static str {
        match self {
            LostReason::TooFewFeatures => "too few trackable features",
            LostReason::Inconsistent => "feature motions disagree",
            LostReason::Noise => "the motion is lost in the noise (dark or noisy image)",
        }
    }
}

/// KLT tracker state: pyramids, points and scratch buffers, all reused across frames.
pub struct Tracker {
    params: TrackerParams,
    /// The previous frame's size; `None` before the first frame of a track.
    size: Option<(u32, u32)>,
    down: Downscale,
    light: Light,
    /// The last reliable image motion per frame (tracking pixels), for the forward pass's
    /// prediction and the glitch rule.
    last_motion: Option<Model>,
    /// The last frame was set aside (see [`Estimate::glitch`]): its jump and the frame before.
    held: Option<Held>,
    /// The pyramid of the frame before a frame set aside.
    held_pyr: Vector<Mat>,
    held_vectors: Vec<FeatureVector>,
    features: Features,
    lk: Lk,
    prev_pyr: Vector<Mat>,
    cur_pyr: Vector<Mat>,
    /// The features to track from the previous frame into the current one.
    prev_pts: Vector<Point2f>,
    /// The previous frame called for features selected anew, on this level of its pyramid
    /// (`prev_pyr`), not yet done ([`Tracker::prepare_next`]).
    select_due: Option<usize>,
    vectors: Vec<FeatureVector>,
    /// Per-feature scores from the frames before (the moving-object prior).
    priors: Priors,
    /// Which of the vectors' features go on to the next frame.
    kept: Vec<bool>,
    scratch: motion::Scratch,
    /// The rolling readout: its estimate and correction (see [`motion::Readout`]).
    readout: Readout,
    /// The previous frame's sequence number, and the frames from it to this one (1 unless
    /// frames were dropped between them: a stall).
    last_seq: Option<u64>,
    gap: u64,
}

impl Tracker {
    pub fn new(params: TrackerParams) -> Result<Tracker, TrackerError> {
        opencv::core::set_num_threads(params.threads as i32).map_err(cv("setNumThreads"))?;
        Ok(Tracker {
            lk: Lk::new(&params)?,
            prev_pts: Vector::with_capacity(params.features),
            select_due: None,
            vectors: Vec::with_capacity(params.features),
            scratch: motion::Scratch::default(),
            priors: Priors::default(),
            kept: Vec::with_capacity(params.features),
            held_vectors: Vec::with_capacity(params.features),
            readout: Readout::new(params.readout_ms),
            last_seq: None,
            gap: 1,
            params,
            size: None,
            down: Downscale::new(),
            light: Light::new(),
            last_motion: None,
            held: None,
            held_pyr: Vector::new(),
            features: Features::new(),
            prev_pyr: Vector::new(),
            cur_pyr: Vector::new(),
        })
    }

    pub fn params(&self) -> &TrackerParams {
        &self.params
    }

    /// The per-feature vectors of the last processed frame (empty after the first frame), in
    /// tracking pixels (frames wider than `max_width` are halved first; see `downscale`).
    pub fn vectors(&self) -> &[FeatureVector] {
        &self.vectors
    }

    /// Forgets the previous frame: the next frame starts a new track (after a gap or a rewind).
    pub fn reset(&mut self) {
        self.size = None;
        self.last_seq = None;
        self.last_motion = None;
        self.held = None;
        self.select_due = None;
        self.prev_pts.clear();
        self.vectors.clear();
        self.priors.reset();
        self.light.reset();
        self.readout.reset();
    }

    /// The rolling readout's estimate (see [`motion::Readout`]).
    pub fn readout(&self) -> &Readout {
        &self.readout
    }

    /// Estimates the device motion between the previous frame and `frame`. Features to track
    /// into the next frame that this frame calls for ([`Estimate::redetected`]) are selected by
    /// [`Tracker::prepare_next`]: call it once the estimate is handed on (the motion does not
    /// wait for them); else the next call selects them first.
    pub fn process(&mut self, frame: &Frame) -> Result<Estimate, TrackerError> {
        self.prepare_next()?;
        let (w, h) = (frame.width, frame.height);
        self.readout.frame_time(frame.timestamp.as_secs_f64());
        let image = Mat::new_rows_cols_with_data::<u8>(h as i32, w as i32, &frame.luma)
            .map_err(cv("Mat from frame"))?;
        let (size, detect_level) = self.build(&image, (w, h))?;
        let first = self.starts_track(w, h)?;
        self.gap = self
            .last_seq
            .map_or(1, |s| frame.seq.saturating_sub(s).clamp(1, MAX_GAP));
        self.last_seq = Some(frame.seq);
        self.vectors.clear();
        let mut estimate = Estimate {
            vx: 0.0,
            vy: 0.0,
            rotation: 0.0,
            zoom: 0.0,
            tracked: 0,
            inliers: 0,
            requested: self.params.features,
            spread: 0.0,
            se: f64::INFINITY,
            z2: 0.0,
            verdict: if first {
                Verdict::First
            } else {
                Verdict::Lost(LostReason::TooFewFeatures)
            },
            redetected: false,
            glitch: false,
            released: (0.0, 0.0),
        };
        if !first && !self.prev_pts.is_empty() {
            self.measure(&mut estimate, size)?;
        }
        let survivors = self.prev_pts.len() as f64;
        if estimate.verdict != Verdict::Tracking
            || survivors < self.params.redetect_below * estimate.requested as f64
        {
            // Selected on this frame's pyramid for the next frame, by `prepare_next`.
            self.select_due = Some(detect_level);
            estimate.redetected = true;
        }
        self.size = Some((w, h));
        if estimate.glitch {
            // The frame before a frame set aside is kept, to measure the next frame against.
            std::mem::swap(&mut self.held_pyr, &mut self.prev_pyr);
        }
        std::mem::swap(&mut self.prev_pyr, &mut self.cur_pyr);
        Ok(estimate)
    }

    /// Selects features anew on the last frame (its pyramid level `detect_level`) if it called
    /// for it; nothing otherwise. The features are the same whenever it runs before the next
    /// [`Tracker::process`] (which runs it itself if it was not).
    pub fn prepare_next(&mut self) -> Result<(), TrackerError> {
        let Some(level) = self.select_due.take() else {
            return Ok(());
        };
        let image = self.prev_pyr.get(2 * level).map_err(cv("pyramid level"))?;
        self.priors.before_select(&self.prev_pts);
        self.features
            .select(&image, level, &self.params, &mut self.prev_pts)?;
        self.priors.after_select(&self.prev_pts);
        Ok(())
    }

    /// Builds the current pyramid of `image` (`width` x `height`), halved to `max_width`
    /// first; returns the tracking size and the pyramid level on which to select features.
    fn build(
        &mut self,
        image: &(impl MatTraitConst + ToInputArray),
        (width, height): (u32, u32),
    ) -> Result<((u32, u32), usize), TrackerError> {
        let win = lk::window(&self.params);
        let levels = self.params.pyramid_levels as i32;
        let light_params = (self.params.normalise_sigma, self.params.deband);
        // The content's predicted vertical motion since the previous frame, tracking pixels.
        let dy = self.last_motion.map_or(0.0, |m| m.ty);
        let (light, pyr) = (&mut self.light, &mut self.cur_pyr);
        let (size, built) = match self.down.apply(image, width, self.params.max_width)? {
            None => (
                (width, height),
                prepare(light, image, (light_params, dy), pyr, win, levels)?,
            ),
            Some(m) => {
                let size = downscale::size_of(m);
                (
                    size,
                    prepare(light, m, (light_params, dy), pyr, win, levels)?,
                )
            }
        };
        let detect_level = (self.params.detect_level as usize).min(built.max(0) as usize);
        Ok((size, detect_level))
    }

    /// Whether a `w` x `h` frame starts a new track; an error if the track's frames were of
    /// another size.
    fn starts_track(&self, w: u32, h: u32) -> Result<bool, TrackerError> {
        match self.size {
            None => Ok(true),
            Some((pw, ph)) if (pw, ph) != (w, h) => Err(TrackerError::SizeChanged {
                old_w: pw,
                old_h: ph,
                new_w: w,
                new_h: h,
            }),
            Some(_) => Ok(false),
        }
    }

    /// Tracks the previous frame's features into the current pyramid (a `size` tracking
    /// image) and fills in `estimate`; keeps the good features for the next frame. A frame
    /// set aside is resolved here (see [`glitch`]).
    fn measure(&mut self, estimate: &mut Estimate, size: (u32, u32)) -> Result<(), TrackerError> {
        let scale = self.down.scale();
        // The source frame's centre, in tracking pixels (see `Downscale::to_tracking`);
        // `self.size` is the track's source size (the previous frame's, and so this one's).
        let (w, h) = self.size.unwrap_or(size);
        let half = |n: u32| self.down.to_tracking((f64::from(n) - 1.0) / 2.0);
        let centre = (half(w), half(h));
        // A stall (frames dropped before this one): one measurement across the gap, no glitch
        // rule (a frame set aside before it is given up).
        let gap = self.gap;
        let held = self.held.take().filter(|_| gap == 1);
        let check = match &held {
            Some(h) => Some(self.track_held(h, centre)?),
            None => None,
        };
        let (mut motion, mut span) = if gap > 1 {
            (self.track_gap(centre, gap)?, gap as f64)
        } else {
            (self.track(centre)?, 1.0)
        };
        let rows = 2.0 * centre.1 + 1.0;
        if let (Some(h), Some(d)) = (&held, check) {
            if h.was_glitch(&d, centre) {
                // This frame, measured from the frame before the glitch: two frames' motion.
                (motion, span) = (d, 2.0);
                self.readout.break_chain();
            } else if h.coherent {
                let c = self.readout.correct(&h.jump, &h.stretch, rows, 1.0, true);
                estimate.released = (-c.tx * scale, -c.ty * scale);
            }
        } else if gap == 1 && self.is_suspect(&motion, f64::from(size.0)) {
            self.hold(&motion, centre);
            estimate.glitch = true;
        }
        estimate.tracked = motion.tracked;
        estimate.inliers = motion.inliers;
        estimate.spread = motion.spread * scale;
        estimate.z2 = motion.z2;
        if estimate.glitch {
            estimate.verdict = Verdict::Tracking;
        } else {
            self.last_motion = motion.reliable.then_some(motion.model.times(1.0 / span));
            if motion.reliable && span == 1.0 && self.params.aggregate.model().is_some() {
                self.priors
                    .update(&self.vectors, &motion.model, motion.radius);
            }
            let learn = motion.reliable && span == 1.0;
            let c = (self.readout).correct(&motion.model, &motion.stretch, rows, span, learn);
            if motion.reliable {
                estimate.vx = -c.tx * scale;
                estimate.vy = -c.ty * scale;
                estimate.rotation = c.rotation;
                estimate.zoom = c.zoom;
                estimate.se = motion.se() * scale;
                estimate.verdict = Verdict::Tracking;
            } else if motion.noisy {
                estimate.verdict = Verdict::Lost(LostReason::Noise);
            } else if motion.tracked >= self.params.min_tracked {
                estimate.verdict = Verdict::Lost(LostReason::Inconsistent);
            }
        }
        let (pts, kept) = (&mut self.prev_pts, &mut self.kept);
        self.lk.keep_good(&self.vectors, size, pts, kept);
        self.priors.keep(kept);
        Ok(())
    }

    /// Tracks `prev_pts` into the current pyramid and aggregates their vectors about `centre`.
    ///
    /// The forward pass starts from the last motion only when that was at least [`SEED_MIN`]
    /// pixels: LK on an image with little signal (darkness) stays where it starts, so a
    /// prediction from a slow frame's noise would come back as this frame's motion, coherent
    /// and significant, and the noise would feed itself (the dark rest scrolled hundreds of
    /// pixels so). Slower motion is within the reach of the first pass from rest.
    fn track(&mut self, centre: (f64, f64)) -> Result<FrameMotion, TrackerError> {
        let prediction = self
            .last_motion
            .filter(|m| m.tx.hypot(m.ty) >= SEED_MIN)
            .unwrap_or(Model::translation(centre, 0.0, 0.0));
        self.track_from(centre, (&prediction, false))
    }

    /// Tracks `prev_pts` into the current pyramid `gap` frames after them (a stall dropped the
    /// frames between): on every pyramid level, from the last motion kept up over the gap,
    /// then, if that finds no coherent motion, from rest.
    fn track_gap(&mut self, centre: (f64, f64), gap: u64) -> Result<FrameMotion, TrackerError> {
        let still = Model::translation(centre, 0.0, 0.0);
        let kept_up = self.last_motion.map(|m| m.times(gap as f64));
        let mut motion = None;
        for prediction in kept_up.into_iter().chain([still]) {
            self.vectors.clear();
            let m = self.track_from(centre, (&prediction, true))?;
            if m.reliable {
                return Ok(m);
            }
            motion = Some(m);
        }
        Ok(motion.expect("tracked from rest at least"))
    }

    /// Tracks `prev_pts` into the current pyramid from `prediction` (on every level if
    /// `full`) and aggregates their vectors about `centre`.
    fn track_from(
        &mut self,
        centre: (f64, f64),
        prediction: (&Model, bool),
    ) -> Result<FrameMotion, TrackerError> {
        let pyramids = (&self.prev_pyr, &self.cur_pyr);
        let (pts, params) = (&self.prev_pts, &self.params);
        self.lk
            .track(pyramids, pts, prediction, params, &mut self.vectors)?;
        self.priors.apply(&mut self.vectors);
        Ok(motion::aggregate(
            &self.vectors,
            self.params.aggregate,
            &self.params.rules(),
            centre,
            &mut self.scratch,
        ))
    }
}

/// Builds the LK pyramid of `image` after the light handling (`normalise_sigma` and
/// `deband`, the content's predicted vertical motion `dy`; see [`light`]).
fn prepare(
    light: &mut Light,
    image: &(impl MatTraitConst + ToInputArray),
    (params, dy): ((f64, f64), f64),
    pyramid: &mut Vector<Mat>,
    win: Size,
    levels: i32,
) -> Result<i32, TrackerError> {
    match light.apply(image, params, dy)? {
        Some(m) => lk::build_pyramid(m, pyramid, win, levels),
        None => lk::build_pyramid(image, pyramid, win, levels),
    }
}

#[cfg(test)]
mod model_tests;

#[cfg(test)]
mod readout_tests;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::Aggregate;
    use crate::synth::GrayImage;
    use std::path::Path;

    fn photo(name: &str) -> GrayImage {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("fixtures/photos")
            .join(name);
        GrayImage::load_pgm(&path).unwrap()
    }

    /// The `w` x `h` window of `photo` whose top-left corner is at (`x`, `y`), as frame `seq`.
    fn window(photo: &GrayImage, (x, y): (usize, usize), (w, h): (u32, u32), seq: u64) -> Frame {
        let mut luma = Vec::with_capacity(w as usize * h as usize);
        for row in y..y + h as usize {
            let start = row * photo.width as usize + x;
            luma.extend_from_slice(&photo.data[start..start + w as usize]);
        }
        Frame {
            seq,
            timestamp: Default::default(),
            width: w,
            height: h,
            luma,
        }
    }

    /// The tracker's estimate of a window moved by `shift` (whole pixels) over the photo.
    fn shifted(
        params: TrackerParams,
        photo: &GrayImage,
        size: (u32, u32),
        shift: (i32, i32),
    ) -> (Estimate, Tracker) {
        let start = (100usize, 60usize);
        let moved = (
            start.0.checked_add_signed(shift.0 as isize).unwrap(),
            start.1.checked_add_signed(shift.1 as isize).unwrap(),
        );
        let mut tracker = Tracker::new(params).unwrap();
        let first = tracker.process(&window(photo, start, size, 0)).unwrap();
        assert_eq!(first.verdict, Verdict::First);
        assert_eq!((first.vx, first.vy, first.tracked), (0.0, 0.0, 0));
        assert!(first.redetected);
        let e = tracker.process(&window(photo, moved, size, 1)).unwrap();
        (e, tracker)
    }

    #[test]
    fn a_window_moved_by_whole_pixels_is_measured_exactly() {
        let coffee = photo("coffee.pgm");
        for aggregate in [Aggregate::Consensus, Aggregate::Median, Aggregate::Mean] {
            let params = TrackerParams {
                aggregate,
                ..TrackerParams::default()
            };
            // The window moves right and up: so did the camera.
            let (e, tracker) = shifted(params, &coffee, (160, 120), (3, -2));
            assert_eq!(e.verdict, Verdict::Tracking, "{aggregate:?}: {e:?}");
            assert!(e.measured() && e.reliable() && e.lost_reason().is_none());
            assert!((e.vx - 3.0).abs() < 0.05, "{aggregate:?}: {e:?}");
            assert!((e.vy + 2.0).abs() < 0.05, "{aggregate:?}: {e:?}");
            assert!(
                e.tracked >= 20 && e.quality() >= 0.5,
                "{aggregate:?}: {e:?}"
            );
            assert_eq!(tracker.down.scale(), 1.0);
            assert_eq!(tracker.vectors().len(), e.requested);
        }
    }

    #[test]
    fn a_wide_frame_is_tracked_halved_and_measured_in_source_pixels() {
        let wide = photo("coffee.pgm").mirror_tiled(900, 640);
        let (e, tracker) = shifted(TrackerParams::default(), &wide, (640, 480), (-6, 4));
        assert_eq!(tracker.down.scale(), 2.0);
        assert_eq!(e.verdict, Verdict::Tracking, "{e:?}");
        assert!((e.vx + 6.0).abs() < 0.1, "{e:?}");
        assert!((e.vy - 4.0).abs() < 0.1, "{e:?}");
    }

    /// Mean |error| of the vertical motion over frames 3-11 of a window of the coffee photo
    /// panned 2 rows a frame under rolling flicker bands (±23 %), with `deband` (with it, every
    /// frame must be tracking).
    fn banded_pan_error(deband: f64) -> f64 {
        let params = TrackerParams {
            deband,
            ..TrackerParams::default()
        };
        let mut tracker = Tracker::new(params).unwrap();
        let mut errors = Vec::new();
        for k in 0..12 {
            let frame = Frame {
                seq: k as u64,
                timestamp: Default::default(),
                width: 160,
                height: 120,
                luma: light::tests::banded_frame(k, 2, 0.23),
            };
            let e = tracker.process(&frame).unwrap();
            if k >= 3 {
                // The window moves down the photo: the camera moved down. A frame not
                // tracking reports zero motion (its error is the whole 2 px).
                assert!(deband == 0.0 || e.reliable(), "frame {k}: {e:?}");
                errors.push((e.vy - 2.0).abs());
            }
        }
        errors.iter().sum::<f64>() / errors.len() as f64
    }

    #[test]
    fn debanding_takes_the_flicker_bias_out_of_a_vertical_pan() {
        let (off, on) = (banded_pan_error(0.0), banded_pan_error(0.1));
        eprintln!("banded pan: mean |vy error| {off:.4} px without debanding, {on:.4} px with");
        // Measured: every frame lost without (2 px), about 0.02 px with.
        assert!(on < 0.1 && on < 0.1 * off, "{off} -> {on}");
    }

    #[test]
    fn selecting_after_the_estimate_changes_nothing() {
        // A pan over the photo with a jump the features cannot follow (so features are
        // selected anew on several frames), tracked with the selection right after each
        // estimate and left to the next frame's start.
        let coffee = photo("coffee.pgm");
        let at = |k: usize| {
            if k == 9 {
                (150, 90)
            } else {
                (20 + 3 * k, 10 + k)
            }
        };
        let frames: Vec<Frame> = (0..16)
            .map(|k| window(&coffee, at(k), (160, 120), k as u64))
            .collect();
        let run = |after: bool| {
            let mut tracker = Tracker::new(TrackerParams::default()).unwrap();
            let mut out = Vec::new();
            for f in &frames {
                let e = tracker.process(f).unwrap();
                if after {
                    tracker.prepare_next().unwrap();
                }
                out.push((e, tracker.vectors().to_vec()));
            }
            out
        };
        let (now, lazily) = (run(true), run(false));
        let selected = now.iter().filter(|(e, _)| e.redetected).count();
        assert!(selected >= 3, "{selected} selections");
        assert_eq!(now, lazily);
    }

    #[test]
    fn a_blank_frame_is_lost_with_zero_motion() {
        let blank = Frame {
            seq: 0,
            timestamp: Default::default(),
            width: 160,
            height: 120,
            luma: vec![128; 160 * 120],
        };
        let mut tracker = Tracker::new(TrackerParams::default()).unwrap();
        assert_eq!(tracker.process(&blank).unwrap().verdict, Verdict::First);
        for seq in 1..4 {
            let e = tracker
                .process(&Frame {
                    seq,
                    ..blank.clone()
                })
                .unwrap();
            assert_eq!(e.verdict, Verdict::Lost(LostReason::TooFewFeatures));
            assert_eq!(e.lost_reason(), Some(LostReason::TooFewFeatures));
            assert!(e.measured() && !e.reliable());
            assert_eq!((e.vx, e.vy, e.tracked), (0.0, 0.0, 0));
            assert!(e.redetected);
        }
    }

    #[test]
    fn a_new_size_is_an_error_until_the_track_is_reset() {
        let coffee = photo("coffee.pgm");
        let mut tracker = Tracker::new(TrackerParams::default()).unwrap();
        tracker
            .process(&window(&coffee, (0, 0), (160, 120), 0))
            .unwrap();
        let other = window(&coffee, (0, 0), (120, 90), 1);
        let err = tracker.process(&other).unwrap_err();
        assert!(
            matches!(
                err,
                TrackerError::SizeChanged {
                    old_w: 160,
                    old_h: 120,
                    new_w: 120,
                    new_h: 90
                }
            ),
            "{err}"
        );
        tracker.reset();
        assert_eq!(tracker.process(&other).unwrap().verdict, Verdict::First);
        assert!(tracker.vectors().is_empty());
    }
}
