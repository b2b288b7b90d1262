//! The glitch rule (issue 12): a single frame that disagrees violently with the one before
//! (a torn frame, a buffer glitch) must neither scroll nor lose the motion around it.
//!
//! Such a frame (a jump from the last motion of more than [`JUMP_SHARE`] of the tracking
//! image's width, and more than the last motion itself, or an incoherent frame right after a
//! tracked one) is set aside: it reports zero motion, and the frame before it is kept. The next frame tells what
//! it was. It is tracked as usual from the frame set aside, and also from the frame before
//! it: if it agrees with the frame before (the jump came back), the frame set aside was a
//! glitch, and this frame's motion is measured from the frame before it (two frames' worth,
//! nothing scrolled for the glitch); otherwise the jump was real (an abrupt start) and its
//! motion is released to be scrolled with this frame's (and reported in its motion line). Never
//! two frames in a row.

/// The jump that sets a frame aside, as a share of the tracking image's width: 20 pixels at
/// 320 (a 640x480 frame is tracked at 320: 40 of its pixels). A flick from rest to 13-20 px per
/// frame at 320x240 (20 at 640x480) is scored on its own frame; a buffer rotated by 40 bytes
/// (the content jumps 40 px) is set aside. Measured on the stress clips (docs/bench/stress.md).
pub(super) const JUMP_SHARE: f64 = 1.0 / 16.0;

use super::{Tracker, TrackerError, prior};
use crate::motion::{self, FrameMotion, Model, Stretch};
use opencv::core::{Point2f, Vector};

/// A frame set aside.
pub(super) struct Held {
    /// Its image motion (tracking pixels), if it was coherent.
    pub(super) jump: Model,
    /// Its fit's stretch (for the rolling readout, if its jump was real).
    pub(super) stretch: Stretch,
    pub(super) coherent: bool,
    /// The motion per frame before it, if it was tracked.
    before: Option<Model>,
    /// The features of the frame before it, and their priors.
    pts: Vector<Point2f>,
    priors: Vec<f32>,
}

impl Held {
    /// Whether the frame after it (`d`, measured from the frame before it) says it was a
    /// glitch: `d` is coherent and within half the jump of two frames at the motion before.
    pub(super) fn was_glitch(&self, d: &FrameMotion, centre: (f64, f64)) -> bool {
        if !d.reliable {
            return false;
        }
        let p = self.before.unwrap_or(Model::translation(centre, 0.0, 0.0));
        if !self.coherent {
            return true;
        }
        let jump = (self.jump.tx - p.tx).hypot(self.jump.ty - p.ty);
        (d.mx - 2.0 * p.tx).hypot(d.my - 2.0 * p.ty) <= 0.5 * jump
    }
}

impl Tracker {
    /// Whether `m`, measured on a frame after a tracked one (and not after a frame set aside),
    /// disagrees violently with it (`width`: the tracking image's). Model fits only.
    pub(super) fn is_suspect(&self, m: &FrameMotion, width: f64) -> bool {
        let Some(last) = self.last_motion else {
            return false;
        };
        if self.params.aggregate.model().is_none() {
            return false;
        }
        if !m.reliable {
            // Noise is no glitch: it is `lost` as it comes.
            return !m.noisy && m.tracked >= self.params.min_tracked;
        }
        let change = (m.mx - last.tx).hypot(m.my - last.ty);
        change > (JUMP_SHARE * width).max(last.tx.hypot(last.ty))
    }

    /// Sets aside the frame whose motion is `m`: its features (`prev_pts`, still the frame
    /// before's) are kept, and the next frame is predicted from its jump, if coherent.
    pub(super) fn hold(&mut self, m: &FrameMotion, centre: (f64, f64)) {
        let before = self.last_motion;
        self.held = Some(Held {
            jump: if m.reliable {
                m.model
            } else {
                Model::translation(centre, 0.0, 0.0)
            },
            stretch: m.stretch,
            coherent: m.reliable,
            before,
            pts: self.prev_pts.clone(),
            priors: self.priors.scores().to_vec(),
        });
        if m.reliable {
            self.last_motion = Some(m.model);
        }
    }

    /// Tracks the features of the frame before the one set aside (`h`) into the current
    /// pyramid, two frames on.
    pub(super) fn track_held(
        &mut self,
        h: &Held,
        centre: (f64, f64),
    ) -> Result<FrameMotion, TrackerError> {
        let prediction = h
            .before
            .unwrap_or(Model::translation(centre, 0.0, 0.0))
            .times(2.0);
        self.held_vectors.clear();
        let pyramids = (&self.held_pyr, &self.cur_pyr);
        self.lk.track(
            pyramids,
            &h.pts,
            (&prediction, false),
            &self.params,
            &mut self.held_vectors,
        )?;
        prior::apply(&h.priors, &mut self.held_vectors);
        Ok(motion::aggregate(
            &self.held_vectors,
            self.params.aggregate,
            &self.params.rules(),
            centre,
            &mut self.scratch,
        ))
    }
}
