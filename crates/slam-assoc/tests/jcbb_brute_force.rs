#![allow(clippy::unwrap_used, clippy::expect_used)]
//! JCBB against brute-force enumeration of the interpretation tree, and GNN against
//! brute-force enumeration of one-to-one assignments, on small random problems.
//!
//! The joint-compatible hypotheses JCBB searches are those whose every prefix (pairings
//! added in observation order) passes the joint chi-square test (Neira & Tardos 2001,
//! section III): the brute force enumerates all hypotheses, keeps those, and takes the
//! one with the most pairings and then the smallest joint distance.

use nalgebra::{Matrix2, Vector2};
use proptest::prelude::*;
use slam_assoc::{
    Association, AssociationProblem, Associator, Candidate, Gate, Gnn, Jcbb, JointInnovation, Pairing,
    chi_square_quantile,
};
use slam_core::{LandmarkKey, Observation, WorldOffset};

/// A pose uncertainty shared by every pairing, plus per-landmark and per-observation noise.
struct SharedPose {
    pose: Matrix2<f64>,
    landmark: f64,
    noise: f64,
}

impl JointInnovation for SharedPose {
    fn covariance(&self, a: &Pairing, b: &Pairing) -> Matrix2<f64> {
        let mut block = self.pose;
        if a.candidate == b.candidate {
            block += Matrix2::identity() * self.landmark;
        }
        if a.observation == b.observation {
            block += Matrix2::identity() * self.noise;
        }
        block
    }
}

struct Case {
    observations: Vec<Observation>,
    candidates: Vec<Candidate>,
    joint: SharedPose,
}

impl Case {
    /// The association problem of this case, with the shared-pose joint covariance.
    fn problem<'a>(&'a self, model: &'a WorldOffset) -> AssociationProblem<'a> {
        AssociationProblem {
            observations: &self.observations,
            candidates: &self.candidates,
            model,
            joint: Some(&self.joint),
        }
    }
}

fn case(landmarks: Vec<(f64, f64)>, obs: Vec<(f64, f64)>, pose_sd: f64, rho: f64) -> Case {
    let pv = pose_sd * pose_sd;
    let joint = SharedPose {
        pose: Matrix2::new(pv, rho * pv, rho * pv, pv),
        landmark: 0.02,
        noise: 0.01,
    };
    let s = joint.pose + Matrix2::identity() * (joint.landmark + joint.noise);
    Case {
        candidates: landmarks
            .iter()
            .enumerate()
            .map(|(j, &(x, y))| Candidate {
                landmark: LandmarkKey::of_index(100 + j),
                id: None,
                predicted: Vector2::new(x, y),
                innovation_covariance: s,
            })
            .collect(),
        observations: obs
            .iter()
            .map(|&(x, y)| Observation {
                z: Vector2::new(x, y),
                id: None,
            })
            .collect(),
        joint,
    }
}

/// The best tree hypothesis by exhaustive enumeration.
fn brute_force(p: &AssociationProblem<'_>, gate: &Gate, joint_p: f64) -> Vec<Option<usize>> {
    let d = p.distances().unwrap();
    let n = p.observations.len();
    let m = p.candidates.len();
    let mut best: (usize, f64, Vec<Option<usize>>) = (0, 0.0, vec![None; n]);
    let total = (m + 1).pow(n as u32);
    for code in 0..total {
        let mut c = code;
        let choice: Vec<Option<usize>> = (0..n)
            .map(|_| {
                let v = c % (m + 1);
                c /= m + 1;
                (v < m).then_some(v)
            })
            .collect();
        let mut used = vec![false; m];
        let mut pairs = Vec::new();
        let mut ok = true;
        let mut distance = 0.0;
        for (i, ch) in choice.iter().enumerate() {
            if let Some(j) = *ch {
                if used[j] || !gate.accepts(d.get(i, j)) {
                    ok = false;
                    break;
                }
                used[j] = true;
                pairs.push(Pairing {
                    observation: i,
                    candidate: j,
                });
                distance = p.joint_distance(&pairs).unwrap();
                if distance >= chi_square_quantile(joint_p, 2 * pairs.len()).unwrap() {
                    ok = false;
                    break;
                }
            }
        }
        if ok && (pairs.len() > best.0 || (pairs.len() == best.0 && distance < best.1)) {
            best = (pairs.len(), distance, choice);
        }
    }
    best.2
}

/// The first hypothesis of JCBB's depth-first, nearest-first search: each observation in
/// order takes its nearest unused individually compatible candidate that keeps the prefix
/// jointly compatible, or none.
fn greedy(p: &AssociationProblem<'_>, gate: &Gate, joint_p: f64) -> Vec<Option<usize>> {
    let d = p.distances().unwrap();
    let mut pairs: Vec<Pairing> = Vec::new();
    let mut out = vec![None; p.observations.len()];
    for (i, slot) in out.iter_mut().enumerate() {
        let mut order: Vec<usize> = (0..p.candidates.len()).filter(|&j| gate.accepts(d.get(i, j))).collect();
        order.sort_by(|&a, &b| d.get(i, a).total_cmp(&d.get(i, b)));
        for j in order {
            if pairs.iter().any(|q| q.candidate == j) {
                continue;
            }
            pairs.push(Pairing {
                observation: i,
                candidate: j,
            });
            if p.joint_distance(&pairs).unwrap() < chi_square_quantile(joint_p, 2 * pairs.len()).unwrap() {
                *slot = Some(j);
                break;
            }
            pairs.pop();
        }
    }
    out
}

/// The first observation on which JCBB's decisions and a reference's pairings (candidate
/// indices, `None` for unpaired) disagree.
fn first_difference(got: &[Association], expected: &[Option<usize>], candidates: &[Candidate]) -> Option<String> {
    got.iter()
        .zip(expected)
        .enumerate()
        .find(|(_, (g, e))| match (g, e) {
            (Association::Landmark(l), Some(j)) => *l != candidates[*j].landmark,
            (Association::Landmark(_), None) | (Association::New | Association::Rejected, Some(_)) => true,
            _ => false,
        })
        .map(|(i, (g, e))| format!("observation {i}: jcbb {g:?}, reference {e:?}"))
}

fn point() -> impl Strategy<Value = (f64, f64)> {
    (0.0f64..3.0, 0.0f64..3.0)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn jcbb_equals_brute_force(
        landmarks in proptest::collection::vec(point(), 1..5),
        picks in proptest::collection::vec((0usize..5, -0.3f64..0.3, -0.3f64..0.3, proptest::bool::weighted(0.2)), 1..5),
        shift in point(),
        pose_sd in 0.2f64..1.0,
        rho in -0.8f64..0.8,
    ) {
        // Observations of random landmarks, all shifted by a common pose error, some clutter.
        let obs: Vec<(f64, f64)> = picks
            .iter()
            .map(|&(j, nx, ny, clutter)| {
                if clutter {
                    (nx * 10.0, ny * 10.0)
                } else {
                    let (x, y) = landmarks[j % landmarks.len()];
                    (x + (shift.0 - 1.5) * pose_sd + nx, y + (shift.1 - 1.5) * pose_sd + ny)
                }
            })
            .collect();
        let c = case(landmarks, obs, pose_sd, rho);
        let model = WorldOffset::new(0.1, 0.1).unwrap();
        let (p, gate) = (c.problem(&model), Gate::from_probabilities(0.99, 0.999).unwrap());
        let got = Jcbb::new(gate, 0.95).unwrap().associate(&p).unwrap();
        let expected = brute_force(&p, &gate, 0.95);
        let differs = first_difference(&got, &expected, &c.candidates);
        prop_assert!(differs.is_none(), "jcbb against brute force: {}", differs.unwrap_or_default());
    }

    /// Out of budget, JCBB returns the first complete hypothesis it reached.
    #[test]
    fn jcbb_over_its_node_budget_returns_its_first_hypothesis(
        landmarks in proptest::collection::vec(point(), 1..5),
        picks in proptest::collection::vec((0usize..5, -0.3f64..0.3, -0.3f64..0.3), 1..5),
        pose_sd in 0.2f64..1.0,
    ) {
        let obs: Vec<(f64, f64)> = picks
            .iter()
            .map(|&(j, nx, ny)| {
                let (x, y) = landmarks[j % landmarks.len()];
                (x + nx, y + ny)
            })
            .collect();
        let c = case(landmarks, obs, pose_sd, 0.3);
        let model = WorldOffset::new(0.1, 0.1).unwrap();
        let (p, gate) = (c.problem(&model), Gate::from_probabilities(0.99, 0.999).unwrap());
        let got = Jcbb::new(gate, 0.95).unwrap().with_max_nodes(1).associate(&p).unwrap();
        let expected = greedy(&p, &gate, 0.95);
        let differs = first_difference(&got, &expected, &c.candidates);
        prop_assert!(differs.is_none(), "jcbb against greedy: {}", differs.unwrap_or_default());
    }

    #[test]
    fn gnn_is_the_cheapest_one_to_one_assignment(
        landmarks in proptest::collection::vec(point(), 1..5),
        obs in proptest::collection::vec(point(), 1..5),
    ) {
        let c = case(landmarks, obs, 0.5, 0.0);
        let model = WorldOffset::new(0.1, 0.1).unwrap();
        let p = AssociationProblem { observations: &c.observations, candidates: &c.candidates, model: &model, joint: None };
        let gate = Gate::default();
        let got = Gnn::new(gate).associate(&p).unwrap();
        let d = p.distances().unwrap();
        let mut seen = Vec::new();
        let mut cost = 0.0;
        for (i, a) in got.iter().enumerate() {
            if let Association::Landmark(l) = a {
                prop_assert!(!seen.contains(l), "landmark {} taken twice: {:?}", l, got);
                seen.push(*l);
                let j = c.candidates.iter().position(|x| x.landmark == *l).unwrap();
                prop_assert!(gate.accepts(d.get(i, j)));
                cost += d.get(i, j);
            } else {
                cost += gate.association;
            }
        }
        // Exhaustive minimum over partial one-to-one gated assignments.
        let (n, m) = (c.observations.len(), c.candidates.len());
        let mut best = f64::INFINITY;
        for code in 0..(m + 1).pow(n as u32) {
            let mut k = code;
            let mut used = vec![false; m];
            let mut total = 0.0;
            let mut ok = true;
            for i in 0..n {
                let v = k % (m + 1);
                k /= m + 1;
                if v == m {
                    total += gate.association;
                } else if used[v] || !gate.accepts(d.get(i, v)) {
                    ok = false;
                } else {
                    used[v] = true;
                    total += d.get(i, v);
                }
            }
            if ok {
                best = best.min(total);
            }
        }
        prop_assert!((cost - best).abs() < 1e-9, "gnn cost {} vs optimum {}", cost, best);
    }
}
