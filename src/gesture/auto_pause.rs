//! The auto-pause: a long loss of tracking (the lens covered, a blank wall, the light off)
//! holds scrolling off until tracking has been stable again for a while. Not the clutch: that
//! is the user's own pause (`camscroll ctl pause`, `resume`), the flow worker's.

use super::params::AutoPauseParams;

/// What the auto-pause says about the current frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AutoPauseState {
    /// Scrolling follows tracking.
    Engaged,
    /// Held off after a long loss; nothing scrolls, whatever tracking says.
    Held,
}

/// The auto-pause state machine: `after` seconds of continuous loss hold scrolling off;
/// `resume_after` seconds of continuous tracking release it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AutoPause {
    params: AutoPauseParams,
    state: AutoPauseState,
    /// When the current run of lost (while engaged) or tracking (while held) frames began.
    since: Option<f64>,
}

impl AutoPause {
    pub fn new(params: AutoPauseParams) -> AutoPause {
        AutoPause {
            params,
            state: AutoPauseState::Engaged,
            since: None,
        }
    }
    pub fn state(&self) -> AutoPauseState {
        self.state
    }
    pub fn params(&self) -> AutoPauseParams {
        self.params
    }
    /// Feeds one measured frame (`tracking`: its motion is reliable) at time `t`; returns the
    /// new state when it changed.
    pub fn update(&mut self, tracking: bool, t: f64) -> Option<AutoPauseState> {
        if !self.params.enabled {
            return None;
        }
        // The run that counts: loss while engaged, tracking while held.
        let counting = match self.state {
            AutoPauseState::Engaged => !tracking,
            AutoPauseState::Held => tracking,
        };
        if !counting {
            self.since = None;
            return None;
        }
        let since = *self.since.get_or_insert(t);
        let needed = match self.state {
            AutoPauseState::Engaged => self.params.after,
            AutoPauseState::Held => self.params.resume_after,
        };
        if t - since >= needed - 1e-9 {
            self.state = match self.state {
                AutoPauseState::Engaged => AutoPauseState::Held,
                AutoPauseState::Held => AutoPauseState::Engaged,
            };
            self.since = None;
            return Some(self.state);
        }
        None
    }
    /// Back to engaged (a client resumed or recentered, the source restarted).
    pub fn reset(&mut self) {
        self.state = AutoPauseState::Engaged;
        self.since = None;
    }
}
