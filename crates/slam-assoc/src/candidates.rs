//! Landmark candidate tracking: provisional landmarks that must be confirmed, and
//! confirmed landmarks that are dropped when repeatedly not seen while in view.
//!
//! The scheme is the landmark "quality" bookkeeping of Dissanayake et al., *A solution
//! to the simultaneous localization and map building (SLAM) problem*, IEEE T-RA 17(3),
//! 2001, section V-B (a tentative list promoted after repeated sightings, features removed
//! when not re-observed), with explicit counts.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::error::{AssocError, Result};
use slam_core::LandmarkKey;

/// Parameters of [`CandidateTracker`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct CandidatePolicy {
    /// A new landmark is confirmed once seen this many times (including its first) ...
    pub confirm_after: usize,
    /// ... within this many steps of its creation; otherwise it is dropped.
    pub window: u64,
    /// A landmark (provisional or confirmed) that was in view but not seen this many
    /// consecutive times is dropped; `None` never drops for misses.
    pub drop_after_misses: Option<usize>,
}

impl CandidatePolicy {
    /// Check the counts (`confirm_after >= 1`, `window >= 1`, misses >= 1).
    pub fn validate(&self) -> Result<()> {
        let bad = |name, value: usize| AssocError::InvalidParameter {
            name,
            value: value as f64,
            reason: "must be at least 1",
        };
        if self.confirm_after == 0 {
            return Err(bad("confirm_after", 0));
        }
        if self.window == 0 {
            return Err(bad("window", 0));
        }
        if self.drop_after_misses == Some(0) {
            return Err(bad("drop_after_misses", 0));
        }
        Ok(())
    }
}

/// Where a tracked landmark stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TrackStatus {
    /// Not yet seen `confirm_after` times.
    Provisional,
    /// Seen enough times; part of the map.
    Confirmed,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct Track {
    created: u64,
    sightings: usize,
    misses: usize,
    status: TrackStatus,
}

/// What one [`CandidateTracker::update`] decided.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TrackerEvents {
    /// Landmarks promoted to [`TrackStatus::Confirmed`] this step.
    pub confirmed: Vec<LandmarkKey>,
    /// Landmarks the back end should remove from its map; no longer tracked.
    pub dropped: Vec<LandmarkKey>,
}

/// Bookkeeping of landmark candidates, keyed by the back end's landmark key. The back end
/// calls [`CandidateTracker::start`] when it creates a landmark and
/// [`CandidateTracker::update`] once per step with the landmarks it associated and the
/// landmarks that were in the sensor's view, and removes the ones reported dropped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CandidateTracker {
    policy: CandidatePolicy,
    tracks: BTreeMap<LandmarkKey, Track>,
}

impl CandidateTracker {
    /// A tracker with a checked policy.
    pub fn new(policy: CandidatePolicy) -> Result<Self> {
        policy.validate()?;
        Ok(Self {
            policy,
            tracks: BTreeMap::new(),
        })
    }

    /// The policy.
    pub fn policy(&self) -> &CandidatePolicy {
        &self.policy
    }

    /// Start tracking landmark `key`, created (and seen once) at `step`.
    pub fn start(&mut self, key: LandmarkKey, step: u64) {
        let status = if self.policy.confirm_after <= 1 {
            TrackStatus::Confirmed
        } else {
            TrackStatus::Provisional
        };
        self.tracks.insert(
            key,
            Track {
                created: step,
                sightings: 1,
                misses: 0,
                status,
            },
        );
    }

    /// The status of landmark `key`, if tracked.
    pub fn status(&self, key: LandmarkKey) -> Option<TrackStatus> {
        self.tracks.get(&key).map(|t| t.status)
    }

    /// Record step `step`: `seen` are the landmarks associated with an observation,
    /// `in_view` those the sensor should have seen. Returns promotions and drops.
    pub fn update(&mut self, step: u64, seen: &[LandmarkKey], in_view: &[LandmarkKey]) -> TrackerEvents {
        let mut events = TrackerEvents::default();
        for &key in seen {
            if let Some(t) = self.tracks.get_mut(&key) {
                if t.created != step {
                    t.sightings += 1;
                }
                t.misses = 0;
                if t.status == TrackStatus::Provisional && t.sightings >= self.policy.confirm_after {
                    t.status = TrackStatus::Confirmed;
                    events.confirmed.push(key);
                }
            }
        }
        for &key in in_view {
            if seen.contains(&key) {
                continue;
            }
            if let Some(t) = self.tracks.get_mut(&key) {
                t.misses += 1;
            }
        }
        let policy = self.policy;
        self.tracks.retain(|&key, t| {
            let missed = policy.drop_after_misses.is_some_and(|m| t.misses >= m);
            let expired = t.status == TrackStatus::Provisional && step.saturating_sub(t.created) >= policy.window;
            if missed || expired {
                events.dropped.push(key);
            }
            !(missed || expired)
        });
        events
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tracker(k: usize, window: u64, m: Option<usize>) -> CandidateTracker {
        CandidateTracker::new(CandidatePolicy {
            confirm_after: k,
            window,
            drop_after_misses: m,
        })
        .unwrap()
    }

    #[test]
    fn confirms_after_k_sightings_within_the_window() {
        let mut t = tracker(3, 5, None);
        t.start(LandmarkKey(7), 0);
        assert_eq!(
            t.update(0, &[LandmarkKey(7)], &[LandmarkKey(7)]),
            TrackerEvents::default()
        );
        assert_eq!(t.status(LandmarkKey(7)), Some(TrackStatus::Provisional));
        t.update(1, &[LandmarkKey(7)], &[LandmarkKey(7)]);
        let e = t.update(3, &[LandmarkKey(7)], &[LandmarkKey(7)]);
        assert_eq!(e.confirmed, vec![LandmarkKey(7)]);
        assert_eq!(t.status(LandmarkKey(7)), Some(TrackStatus::Confirmed));
        // Confirmed landmarks do not expire.
        assert!(t.update(100, &[], &[]).dropped.is_empty());
    }

    #[test]
    fn drops_provisional_landmarks_that_are_not_confirmed_in_time() {
        let mut t = tracker(3, 4, None);
        t.start(LandmarkKey(1), 10);
        t.update(10, &[LandmarkKey(1)], &[LandmarkKey(1)]);
        t.update(12, &[LandmarkKey(1)], &[LandmarkKey(1)]);
        assert!(t.update(13, &[], &[]).dropped.is_empty());
        assert_eq!(t.update(14, &[], &[]).dropped, vec![LandmarkKey(1)]);
        assert_eq!(t.status(LandmarkKey(1)), None);
    }

    #[test]
    fn drops_landmarks_missed_m_times_in_view() {
        let mut t = tracker(1, 1, Some(2));
        t.start(LandmarkKey(4), 0);
        t.start(LandmarkKey(5), 0);
        assert_eq!(t.status(LandmarkKey(4)), Some(TrackStatus::Confirmed));
        // Out of view: no miss counted.
        assert!(t.update(1, &[], &[]).dropped.is_empty());
        assert!(
            t.update(2, &[LandmarkKey(5)], &[LandmarkKey(4), LandmarkKey(5)])
                .dropped
                .is_empty()
        );
        // Seen again resets the count.
        t.update(3, &[LandmarkKey(4)], &[LandmarkKey(4), LandmarkKey(5)]);
        assert_eq!(
            t.update(4, &[], &[LandmarkKey(4), LandmarkKey(5)]).dropped,
            vec![LandmarkKey(5)]
        );
        assert!(
            CandidateTracker::new(CandidatePolicy {
                confirm_after: 0,
                window: 1,
                drop_after_misses: None
            })
            .is_err()
        );
    }
}
