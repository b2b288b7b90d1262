//! The simulated panel: subjects whose motor constants are drawn from published
//! distributions, so that a figure is a population's (a median and its spread), not one
//! hand's. Pure.
//!
//! Each constant of [`HandParams`], per subject (N(m, s): normal, truncated to a plausible
//! range; logN(m, s): log-normal of median m and log-standard deviation s):
//!
//! | constant | draw | source |
//! |---|---|---|
//! | reaction time, mean | N(0.25, 0.03) s | simple visual reaction time 213 ms mean over 1,469 adults (Woods et al. 2015, Front. Hum. Neurosci. 9:131), plus the choice of a direction: a target appears anywhere |
//! | reaction time, spread | N(0.04, 0.01) s | within-subject spread of reaction times (Luce 1986, "Response Times", ch. 6) |
//! | visual feedback delay | N(0.13, 0.02) s | the time a correction needs to see the hand's position: 100-135 ms (Carlton 1981, JEP:HPP 7(5); Keele and Posner 1968 put it under 190-260 ms) |
//! | submovement duration t0, c | t0 N(0.15, 0.02) s, c logN(0.12, 0.2) s | Meyer et al. 1988's T = t0 + c sqrt(D / W) |
//! | endpoint noise k | logN(0.05, 0.25) | the effective-width constant of Schmidt et al. 1979 (Psychol. Rev. 86(5)): sigma = k D / T |
//! | tremor amplitude | logN(0.12, 0.5) camera px | physiological tremor, log-normal across healthy adults (Elble 2003, Clin. Neurophysiol. 114(4)); about 0.02 degrees of camera rotation |
//! | tremor frequency | uniform 8-12 Hz | the physiological band (Elble and Koller 1990, "Tremor") |
//! | postural drift | logN(0.4, 0.4) camera px, time constant logN(1.0, 0.3) s | slow postural sway below 1 Hz of a held posture (an assumption of order: about 0.1 degree) |
//! | gain learning rate | N(0.3, 0.08), 0.1-0.6 | the fast process of visuomotor adaptation, 0.2-0.4 of an error corrected per trial (Smith, Ghazizadeh and Shadmehr 2006, PLoS Biol. 4(6)) |
//! | reach | yaw N(20, 4) and pitch N(15, 3) degrees at 5.33 camera px per degree | a comfortable wrist and forearm range, well inside the functional range of motion (Ryu et al. 1991, J. Hand Surg. 16(3)); a 320-pixel camera with a 60 degree field of view |
//! | pause key press | logN(0.28, 0.25) s | the keystroke time K of the keystroke-level model, 0.28 s for an average typist (Card, Moran and Newell 1980, CACM 23(7)) |

use super::hand::HandParams;
use crate::synth::Rng;
use serde::Serialize;

/// Camera pixels per degree of rotation: 320 pixels over a 60 degree field of view.
pub const PX_PER_DEGREE: f64 = 320.0 / 60.0;

/// One simulated subject: its index in the panel, the seed of its targets and noise, and its
/// hand.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Subject {
    pub index: usize,
    pub seed: u64,
    pub hand: HandParams,
}

/// The seed of subject `index` of a run with `seed`: its targets and its noise, the same for
/// every session (so that sessions are compared on the same subjects and targets).
pub fn subject_seed(seed: u64, index: usize) -> u64 {
    seed.wrapping_mul(1_000_003).wrapping_add(index as u64)
}

/// A normal draw, truncated (redrawn) to `lo`..`hi`.
fn normal(rng: &mut Rng, mean: f64, sd: f64, lo: f64, hi: f64) -> f64 {
    for _ in 0..32 {
        let v = mean + sd * rng.normal();
        if (lo..=hi).contains(&v) {
            return v;
        }
    }
    mean
}

/// A log-normal draw of median `median`, log-sd `s`, within a factor 3 of the median.
fn log_normal(rng: &mut Rng, median: f64, s: f64) -> f64 {
    median * normal(rng, 0.0, s, -(3f64.ln()), 3f64.ln()).exp()
}

impl HandParams {
    /// A subject's constants drawn from the panel's distributions (see the module's table).
    pub fn draw(rng: &mut Rng) -> HandParams {
        let d = HandParams::default();
        HandParams {
            reaction_s: normal(rng, 0.25, 0.03, 0.17, 0.40),
            reaction_sd_s: normal(rng, 0.04, 0.01, 0.015, 0.08),
            feedback_s: normal(rng, 0.13, 0.02, 0.08, 0.2),
            t0_s: normal(rng, 0.15, 0.02, 0.1, 0.22),
            c_s: log_normal(rng, 0.12, 0.2),
            k_s: log_normal(rng, 0.05, 0.25),
            across: d.across,
            tremor_px: log_normal(rng, 0.12, 0.5),
            tremor_hz: 8.0 + 4.0 * rng.uniform(),
            drift_px: log_normal(rng, 0.4, 0.4),
            drift_tau_s: log_normal(rng, 1.0, 0.3),
            learning: normal(rng, 0.3, 0.08, 0.1, 0.6),
            settle_px_s: d.settle_px_s,
            max_wait_s: d.max_wait_s,
            reach_x_px: normal(rng, 20.0, 4.0, 10.0, 32.0) * PX_PER_DEGREE,
            reach_y_px: normal(rng, 15.0, 3.0, 8.0, 25.0) * PX_PER_DEGREE,
            key_s: log_normal(rng, 0.28, 0.25),
        }
    }
}

/// The panel of a run: `n` subjects drawn from `seed`. The first `k` subjects of a panel of
/// `n` are those of any larger panel with the same seed.
pub fn panel(seed: u64, n: usize) -> Vec<Subject> {
    (0..n)
        .map(|index| {
            let seed = subject_seed(seed, index);
            let mut rng = Rng::new(seed ^ 0x0073_7562_6a65_6374);
            Subject {
                index,
                seed,
                hand: HandParams::draw(&mut rng),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panel_repeats_for_a_seed_and_grows_by_adding_subjects() {
        let a = panel(1, 20);
        assert_eq!(a, panel(1, 20));
        assert_eq!(&a[..5], &panel(1, 5)[..]);
        assert_ne!(a, panel(2, 20));
        // Subjects differ from one another.
        assert_ne!(a[0].hand, a[1].hand);
    }

    #[test]
    fn the_panel_spreads_as_its_distributions_say() {
        let p = panel(7, 400);
        let median = |f: &dyn Fn(&HandParams) -> f64| {
            let mut v: Vec<f64> = p.iter().map(|s| f(&s.hand)).collect();
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let near = |v: f64, want: f64, tol: f64| (v - want).abs() <= tol * want;
        assert!(near(median(&|h| h.reaction_s), 0.25, 0.03));
        assert!(near(median(&|h| h.tremor_px), 0.12, 0.15));
        assert!(near(median(&|h| h.tremor_hz), 10.0, 0.05));
        assert!(near(median(&|h| h.reach_x_px), 20.0 * PX_PER_DEGREE, 0.05));
        assert!(near(median(&|h| h.key_s), 0.28, 0.1));
        for s in &p {
            let h = &s.hand;
            assert!((8.0..=12.0).contains(&h.tremor_hz), "{h:?}");
            assert!((0.17..=0.40).contains(&h.reaction_s), "{h:?}");
            assert!(h.tremor_px > 0.0 && h.tremor_px <= 0.36 + 1e-9, "{h:?}");
        }
    }
}
