//! Strategies by name, for command lines and configuration files.

use crate::error::{AssocError, Result};
use crate::gate::Gate;
use crate::{Associator, GatedKnownIds, Gnn, Jcbb, KnownIds, Mahalanobis, MaximumLikelihood, NearestNeighbor};

/// The names [`by_name`] accepts.
pub const STRATEGIES: &[&str] = &[
    "known",
    "known-gated",
    "nn",
    "mahalanobis",
    "gnn",
    "jcbb",
    "ml",
    "ml-sampled",
];

/// Euclidean gate of `nn` built by name, in measurement units (metres and radians for
/// range-bearing). Chosen on simulation: on the `loop` scenario with noise-free
/// measurements, a new landmark's first observation lies 1.03 or more from every other
/// landmark's prediction (over EKF and particle predictions), while true pairings stay
/// within 0.18 (EKF) and 0.47 (the particles' poses); 0.7 sits between. The earlier default
/// of 2.0 paired new landmarks with old ones there.
pub const DEFAULT_NN_GATE: f64 = 0.7;

/// New-landmark likelihood `p0` of `ml` and `ml-sampled` built by name. It is also the
/// `p0` FastSLAM charges a particle's weight for a new landmark by default, so that a
/// particle picks the hypothesis that maximizes its own weight: the most likely landmark,
/// or a new one when no landmark explains the observation better than `p0` (Montemerlo et
/// al., *FastSLAM*, AAAI 2002, section 4.3). Chosen on simulation, not on the datasets it
/// is reported on: of 1e-5 ... 1e-1, the largest `p0` at which the EKF, FastSLAM 1.0 and
/// 2.0 and the graph front end, with `ml` and the ids withheld, all map exactly the true
/// landmarks of the `loop` scenario (median over seeds); a larger `p0` starts landmarks
/// more readily, which guards against merging two into one, until it starts spurious ones
/// (`cargo run --release --example p0_sweep`).
pub const DEFAULT_P0: f64 = 1e-3;

/// A new-landmark likelihood `p0` checked once (finite and > 0), for
/// [`Strategy::build_with`]: the density, in measurement space, below which an observation
/// is better explained by a landmark not yet in the map than by any in it. It depends on the
/// sensor (its units are those of `1 / (range x bearing)` for a range-bearing sensor) and on
/// how often the world shows it a landmark it has not seen, so a dataset may call for
/// another value than the simulated [`DEFAULT_P0`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewLandmarkLikelihood(f64);

impl NewLandmarkLikelihood {
    /// `p0`, or an error naming it when it is not finite and > 0.
    pub fn new(p0: f64) -> Result<Self> {
        Ok(Self(crate::chi2::ensure_positive("new-landmark likelihood p0", p0)?))
    }

    /// The value.
    pub fn get(self) -> f64 {
        self.0
    }
}

impl Default for NewLandmarkLikelihood {
    /// [`DEFAULT_P0`].
    fn default() -> Self {
        Self(DEFAULT_P0)
    }
}

/// A strategy by name, parsed once ([`Strategy::parse`]) and built any number of times
/// ([`Strategy::build`], which cannot fail), e.g. once per particle and step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Strategy {
    /// [`KnownIds`].
    Known,
    /// [`GatedKnownIds::default`].
    KnownGated,
    /// [`NearestNeighbor`] with [`DEFAULT_NN_GATE`].
    Nearest,
    /// [`Mahalanobis`] with [`Gate::default`].
    Mahalanobis,
    /// [`Gnn`] with [`Gate::default`].
    Gnn,
    /// [`Jcbb::default`].
    Jcbb,
    /// [`MaximumLikelihood`] with [`DEFAULT_P0`].
    MaximumLikelihood,
    /// [`MaximumLikelihood::sampled`] with [`DEFAULT_P0`].
    MaximumLikelihoodSampled,
}

impl Strategy {
    /// The strategy named `name` (one of [`STRATEGIES`]).
    pub fn parse(name: &str) -> Result<Self> {
        Ok(match name {
            "known" => Self::Known,
            "known-gated" => Self::KnownGated,
            "nn" => Self::Nearest,
            "mahalanobis" => Self::Mahalanobis,
            "gnn" => Self::Gnn,
            "jcbb" => Self::Jcbb,
            "ml" => Self::MaximumLikelihood,
            "ml-sampled" => Self::MaximumLikelihoodSampled,
            _ => {
                return Err(AssocError::UnknownStrategy {
                    name: name.to_string(),
                    known: STRATEGIES.join(", "),
                });
            }
        })
    }

    /// The strategy with its default parameters; `seed` seeds `ml-sampled`.
    pub fn build(self, seed: u64) -> Box<dyn Associator> {
        self.build_with(seed, NewLandmarkLikelihood::default())
    }

    /// The strategy with new-landmark likelihood `p0` for `ml` and `ml-sampled` (the
    /// others have none: see [`Strategy::uses_p0`]) and its other parameters at their
    /// defaults; `seed` seeds `ml-sampled`.
    pub fn build_with(self, seed: u64, p0: NewLandmarkLikelihood) -> Box<dyn Associator> {
        let p0 = p0.get();
        match self {
            Self::Known => Box::new(KnownIds),
            Self::KnownGated => Box::new(GatedKnownIds::default()),
            Self::Nearest => Box::new(NearestNeighbor::with_valid_gate(DEFAULT_NN_GATE)),
            Self::Mahalanobis => Box::new(Mahalanobis::new(Gate::default())),
            Self::Gnn => Box::new(Gnn::new(Gate::default())),
            Self::Jcbb => Box::new(Jcbb::default()),
            Self::MaximumLikelihood => Box::new(MaximumLikelihood::with_valid_p0(p0, None)),
            Self::MaximumLikelihoodSampled => Box::new(MaximumLikelihood::with_valid_p0(p0, Some(seed))),
        }
    }
}

impl Strategy {
    /// Whether the strategy reads the observations' ids (`known`, `known-gated`); every
    /// other strategy must be given a log whose ids are withheld.
    pub fn uses_ids(self) -> bool {
        matches!(self, Self::Known | Self::KnownGated)
    }

    /// Whether the strategy weighs a new landmark against the map's with a new-landmark
    /// likelihood `p0` (`ml`, `ml-sampled`); the gated strategies decide by chi-square gates.
    pub fn uses_p0(self) -> bool {
        matches!(self, Self::MaximumLikelihood | Self::MaximumLikelihoodSampled)
    }

    /// Its command-line name, one of [`STRATEGIES`].
    pub fn name(self) -> &'static str {
        match self {
            Self::Known => "known",
            Self::KnownGated => "known-gated",
            Self::Nearest => "nn",
            Self::Mahalanobis => "mahalanobis",
            Self::Gnn => "gnn",
            Self::Jcbb => "jcbb",
            Self::MaximumLikelihood => "ml",
            Self::MaximumLikelihoodSampled => "ml-sampled",
        }
    }

    /// The strategy for `log` when none is asked for: known ids when every observation has
    /// one; otherwise maximum likelihood for a back end that associates per particle
    /// (`per_particle`, FastSLAM: each particle's own most likely hypothesis, Montemerlo et
    /// al., AAAI 2002, section 4.3), and joint compatibility for one that keeps one joint
    /// Gaussian or a graph (JCBB, Neira & Tardos 2001: it tests the pairings of a step
    /// together, through their correlations).
    pub fn default_for(log: &slam_core::Log, per_particle: bool) -> Self {
        let every_id = log.steps.iter().flat_map(|s| &s.observations).all(|o| o.id.is_some());
        match (every_id, per_particle) {
            (true, _) => Self::Known,
            (false, true) => Self::MaximumLikelihood,
            (false, false) => Self::Jcbb,
        }
    }
}

impl std::str::FromStr for Strategy {
    type Err = AssocError;
    fn from_str(name: &str) -> Result<Self> {
        Self::parse(name)
    }
}

impl std::fmt::Display for Strategy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The strategy `name` with default parameters ([`Gate::default`], 99% joint
/// compatibility ([`crate::jcbb::DEFAULT_JOINT_PROBABILITY`]), [`DEFAULT_NN_GATE`], [`DEFAULT_P0`]); `seed` seeds `ml-sampled`.
pub fn by_name(name: &str, seed: u64) -> Result<Box<dyn Associator>> {
    Ok(Strategy::parse(name)?.build(seed))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_listed_name_builds_and_others_are_named_errors() {
        for name in STRATEGIES {
            let parsed: Strategy = name.parse().unwrap();
            assert_eq!(parsed.to_string(), *name);
            let a = by_name(name, 1).unwrap();
            assert!(
                name.starts_with(a.name()) || a.name().starts_with(name),
                "{name} -> {}",
                a.name()
            );
        }
        let err = by_name("hungarian", 0).err().unwrap().to_string();
        assert!(err.contains("hungarian") && err.contains("jcbb"), "{err}");
    }

    /// One observation 2 sigma from its only candidate (unit innovation covariance): its
    /// likelihood is `exp(-2) / (2 pi) = 0.0215`, so `ml` built with a `p0` below it pairs
    /// the two and with one above it starts a landmark; the default `p0` pairs them.
    #[test]
    fn ml_built_with_a_p0_starts_a_landmark_only_below_it() {
        use crate::problem::{Association, AssociationProblem, Candidate};
        use nalgebra::{Matrix2, Vector2};
        use slam_core::{LandmarkKey, Observation, RangeBearing};
        let model = RangeBearing::new(1.0, 1.0).unwrap();
        let observations = [Observation {
            z: Vector2::new(5.0, 2.0),
            id: None,
        }];
        let key = LandmarkKey::of_index(4);
        let candidates = [Candidate {
            landmark: key,
            id: None,
            predicted: Vector2::new(5.0, 0.0),
            innovation_covariance: Matrix2::identity(),
        }];
        let problem = AssociationProblem {
            observations: &observations,
            candidates: &candidates,
            model: &model,
            joint: None,
        };
        let p = (-2.0f64).exp() / (2.0 * std::f64::consts::PI);
        let decide = |p0: NewLandmarkLikelihood| {
            Strategy::MaximumLikelihood
                .build_with(0, p0)
                .associate(&problem)
                .unwrap()
        };
        assert_eq!(
            decide(NewLandmarkLikelihood::new(0.99 * p).unwrap()),
            [Association::Landmark(key)]
        );
        assert_eq!(
            decide(NewLandmarkLikelihood::new(1.01 * p).unwrap()),
            [Association::New]
        );
        assert_eq!(decide(NewLandmarkLikelihood::default()), [Association::Landmark(key)]);
        for bad in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
            let err = NewLandmarkLikelihood::new(bad).unwrap_err().to_string();
            assert!(err.contains("p0"), "{err}");
        }
        assert!(Strategy::MaximumLikelihoodSampled.uses_p0() && !Strategy::Jcbb.uses_p0());
    }
}
