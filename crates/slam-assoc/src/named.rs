//! Strategies by name, for command lines and configuration files.

use crate::error::{AssocError, Result};
use crate::gate::Gate;
use crate::{Associator, Gnn, Jcbb, KnownIds, Mahalanobis, MaximumLikelihood, NearestNeighbor};

/// The names [`by_name`] accepts.
pub const STRATEGIES: &[&str] = &["known", "nn", "mahalanobis", "gnn", "jcbb", "ml", "ml-sampled"];

/// Euclidean gate of `nn` built by name, in measurement units.
pub const DEFAULT_NN_GATE: f64 = 2.0;

/// New-landmark likelihood `p0` of `ml` and `ml-sampled` built by name. It is also the
/// `p0` FastSLAM charges a particle's weight for a new landmark by default, so that a
/// particle picks the hypothesis that maximizes its own weight: the most likely landmark,
/// or a new one when no landmark explains the observation better than `p0` (Montemerlo et
/// al., *FastSLAM*, AAAI 2002, section 4.3). On Victoria Park raw over seeds 0-9 this
/// lowered the mean position RMSE of FastSLAM 1.0 / 2.0 from 3.29 / 3.31 m (with `1e-4`
/// here) to 3.05 / 3.09 m.
pub const DEFAULT_P0: f64 = 1e-3;

/// The strategy `name` with default parameters ([`Gate::default`], 99% joint
/// compatibility ([`crate::jcbb::DEFAULT_JOINT_PROBABILITY`]), [`DEFAULT_NN_GATE`], [`DEFAULT_P0`]); `seed` seeds `ml-sampled`.
pub fn by_name(name: &str, seed: u64) -> Result<Box<dyn Associator>> {
    Ok(match name {
        "known" => Box::new(KnownIds),
        "nn" => Box::new(NearestNeighbor::new(DEFAULT_NN_GATE)?),
        "mahalanobis" => Box::new(Mahalanobis::new(Gate::default())),
        "gnn" => Box::new(Gnn::new(Gate::default())),
        "jcbb" => Box::new(Jcbb::default()),
        "ml" => Box::new(MaximumLikelihood::new(DEFAULT_P0)?),
        "ml-sampled" => Box::new(MaximumLikelihood::sampled(DEFAULT_P0, seed)?),
        _ => {
            return Err(AssocError::UnknownStrategy {
                name: name.to_string(),
                known: STRATEGIES.join(", "),
            });
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_listed_name_builds_and_others_are_named_errors() {
        for name in STRATEGIES {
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
}
