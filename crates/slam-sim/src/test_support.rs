//! Helpers shared by the back ends' state-file (checkpoint) tests, behind the cargo feature
//! `test-support` (enabled by the test crates through their dev-dependencies):
//!
//! - [`loop_log`]: the `loop` scenario, optionally cut short and with the landmark ids removed;
//! - [`estimate_bits`] and [`estimate_bits_with_covariance`]: every number of an
//!   [`Estimate`] as bits, for bit-for-bit comparisons of a resumed and an uninterrupted run;
//! - [`BadSteps`] and [`assert_rejected_steps_leave_the_state`]: steps that every back end
//!   must refuse, and the check that refusing them leaves the saved state byte for byte.

use slam_core::{Checkpoint, Control, Estimate, Log, Step};

use crate::{Result, Scenario};

/// The [`Scenario::Loop`] log for `seed`, cut to its first `steps` steps when `steps` is
/// given, and with every observation's landmark id removed unless `ids` (unknown
/// association).
pub fn loop_log(seed: u64, steps: Option<usize>, ids: bool) -> Result<Log> {
    let mut log = Scenario::Loop.generate(seed)?;
    if let Some(steps) = steps {
        log.steps.truncate(steps);
    }
    if !ids {
        log.steps
            .iter_mut()
            .flat_map(|s| s.observations.iter_mut())
            .for_each(|o| o.id = None);
    }
    Ok(log)
}

/// The numbers of an estimate as bits: each pose's time, `x`, `y` and `theta`, then each
/// landmark's id and position. Covariances are left out (see
/// [`estimate_bits_with_covariance`]).
pub fn estimate_bits(e: &Estimate) -> Vec<u64> {
    let mut bits = Vec::new();
    for p in &e.poses {
        bits.extend([p.time, p.pose.x, p.pose.y, p.pose.theta].map(f64::to_bits));
    }
    for l in &e.landmarks {
        bits.push(l.id.0 as u64);
        bits.extend([l.position.x, l.position.y].map(f64::to_bits));
    }
    bits
}

/// Every number of an estimate as bits: as [`estimate_bits`], with each pose's and each
/// landmark's covariance after its values. `None` when a pose or a landmark has no
/// covariance.
pub fn estimate_bits_with_covariance(e: &Estimate) -> Option<Vec<u64>> {
    let mut bits = Vec::new();
    for p in &e.poses {
        bits.extend([p.time, p.pose.x, p.pose.y, p.pose.theta].map(f64::to_bits));
        bits.extend(p.covariance?.iter().map(|v| v.to_bits()));
    }
    for l in &e.landmarks {
        bits.push(l.id.0 as u64);
        bits.extend([l.position.x, l.position.y].map(f64::to_bits));
        bits.extend(l.covariance?.iter().map(|v| v.to_bits()));
    }
    Some(bits)
}

/// How [`assert_rejected_steps_leave_the_state`] spoils the steps it feeds: the component
/// of the first measurement that becomes `measurement`, and the time before the start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BadSteps {
    /// The component (0 or 1) of the first observation's `z` that is overwritten.
    pub component: usize,
    /// The value written there; a non-finite one.
    pub measurement: f64,
    /// The time given to a step that goes back before the steps already consumed.
    pub time: f64,
}

impl BadSteps {
    /// The steps a back end must refuse, made from the step at `at` (the good one) and the
    /// first step from `at` on that has observations: a NaN velocity control; the
    /// non-finite measurement; an observation without a landmark id (for a back end with
    /// known association); a step back in time. `None` when no step from `at` on has an
    /// observation.
    pub fn steps(&self, log: &Log, at: usize) -> Option<[Step; 4]> {
        let good = log.steps.get(at)?;
        let observed = log.steps.get(at..)?.iter().find(|s| !s.observations.is_empty())?;
        let mut nan_control = good.clone();
        nan_control.control = Some(Control::Velocity {
            v: f64::NAN,
            omega: 0.1,
            dt: 0.1,
        });
        let mut inf_measurement = observed.clone();
        *inf_measurement.observations.first_mut()?.z.get_mut(self.component)? = self.measurement;
        let mut no_id = observed.clone();
        no_id.observations.first_mut()?.id = None;
        let mut back_in_time = good.clone();
        back_in_time.time = self.time;
        Some([nan_control, inf_measurement, no_id, back_in_time])
    }
}

/// Step `slam` (built for `log`, nothing consumed yet) through the first `at` steps of
/// `log`, then feed it each of `spoil`'s [`BadSteps::steps`]: every one must be refused and
/// leave [`Checkpoint::state_bytes`] byte for byte as it was; the good step at `at` is
/// then accepted and changes them.
///
/// # Errors
/// An error of `slam` from a step that must be accepted, or from [`Checkpoint::state_bytes`].
///
/// # Panics
/// When a check fails, or when `log` has no step with an observation from `at` on.
pub fn assert_rejected_steps_leave_the_state<S: Checkpoint>(
    slam: &mut S,
    log: &Log,
    at: usize,
    spoil: BadSteps,
) -> std::result::Result<(), S::Error> {
    for s in &log.steps[..at] {
        slam.step(s)?;
    }
    let before = slam.state_bytes()?;
    let Some(bad_steps) = spoil.steps(log, at) else {
        panic!(
            "no step with an observation from step {at} on, or component {} out of range",
            spoil.component
        );
    };
    for bad in bad_steps {
        assert!(slam.step(&bad).is_err());
        assert_eq!(slam.state_bytes()?, before, "changed by {bad:?}");
    }
    slam.step(&log.steps[at])?;
    assert_ne!(slam.state_bytes()?, before);
    Ok(())
}
