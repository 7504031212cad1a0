//! Joint compatibility branch and bound (Neira & Tardos, *Data association in stochastic
//! mapping using the joint compatibility test*, IEEE T-RA 17(6):890-897, 2001).

use nalgebra::Matrix2;

use crate::chi2::{chi_square_quantile, ensure_probability};
use crate::error::{AssocError, Result};
use crate::gate::Gate;
use crate::problem::{Association, AssociationProblem, Associator, MEASUREMENT_DIM, Pairing, PairwiseDistances};

/// JCBB: a depth-first search of the interpretation tree (observation `i` paired with
/// each individually compatible, unused candidate, or with none), keeping only nodes
/// whose hypothesis `H` is jointly compatible, `D^2_H = nu_H^T S_H^-1 nu_H <
/// chi2_{p}(2 |H|)` (eq. 10-11 of the paper), and pruning a "none" branch that cannot
/// reach as many pairings as the best hypothesis so far. The result has the most
/// pairings, ties broken by the smallest `D^2_H`. `S_H` comes from the back end's
/// [`crate::JointInnovation`] (EKF: the correlations through the pose), or block-diagonal
/// when absent. Unpaired observations are decided by [`Gate::unpaired_excluding`]: the
/// landmarks the hypothesis gave to other observations do not make them ambiguous.
///
/// The search is exponential in the worst case: where every observation is individually
/// compatible with tens of landmarks (a gate as wide as the odometry drift of a long loop),
/// one step can take hundreds of thousands of nodes. It therefore stops after
/// [`DEFAULT_MAX_NODES`] nodes (see [`Jcbb::with_max_nodes`]) and returns the best hypothesis
/// found so far: the search is depth first with each observation's nearest candidate first,
/// so the first complete hypothesis is the joint-compatible nearest neighbour, and the budget
/// only cuts the comparison against less likely ones.
#[derive(Debug, Clone, PartialEq)]
pub struct Jcbb {
    gate: Gate,
    joint_probability: f64,
    max_nodes: usize,
    /// `chi2_p(2k)` for k = 1, 2, ..., filled on demand.
    joint_thresholds: Vec<f64>,
}

/// The default joint-compatibility probability: that of the default individual gate
/// ([`Gate::default`], 99%), so a one-pairing hypothesis passes the joint test exactly when
/// it passes the individual one. At 95% a consistent filter would reject one correct
/// hypothesis in twenty that every individual test accepts.
pub const DEFAULT_JOINT_PROBABILITY: f64 = 0.99;

/// Nodes of the interpretation tree one search may visit. The EKF on Victoria Park raw
/// (68,890 steps) needs at most 1,052, so it never reaches the budget; the graph front end's
/// wider odometry-drift gates needed up to 360,000 on the same data before the budget.
pub const DEFAULT_MAX_NODES: usize = 10_000;

impl Default for Jcbb {
    /// [`Gate::default`] and [`DEFAULT_JOINT_PROBABILITY`].
    fn default() -> Self {
        Self {
            gate: Gate::default(),
            joint_probability: DEFAULT_JOINT_PROBABILITY,
            max_nodes: DEFAULT_MAX_NODES,
            joint_thresholds: Vec::new(),
        }
    }
}

impl Jcbb {
    /// A strategy with individual gate `gate` and joint-compatibility probability
    /// `joint_probability` (e.g. [`DEFAULT_JOINT_PROBABILITY`]).
    pub fn new(gate: Gate, joint_probability: f64) -> Result<Self> {
        ensure_probability("joint compatibility probability", joint_probability)?;
        Ok(Self {
            gate,
            joint_probability,
            max_nodes: DEFAULT_MAX_NODES,
            joint_thresholds: Vec::new(),
        })
    }

    /// The same strategy with a search budget of `max_nodes` interpretation-tree nodes per
    /// step (at least 1; `usize::MAX`: the exhaustive search of the paper).
    pub fn with_max_nodes(mut self, max_nodes: usize) -> Self {
        self.max_nodes = max_nodes.max(1);
        self
    }

    /// The joint gate for `pairs` pairings, `chi2_p(2 pairs)`.
    fn joint_threshold(&mut self, pairs: usize) -> Result<f64> {
        while self.joint_thresholds.len() < pairs {
            let k = self.joint_thresholds.len() + 1;
            self.joint_thresholds
                .push(chi_square_quantile(self.joint_probability, MEASUREMENT_DIM * k)?);
        }
        Ok(self.joint_thresholds[pairs - 1])
    }
}

/// The Cholesky factor `L` of a hypothesis's joint innovation covariance `S_H` and its
/// whitened innovation `y = L^-1 nu_H`, grown by one pairing per level of the search, so
/// that `D^2_H = |y|^2` costs `O(k^2)` for a `k`-th pairing instead of forming `S_H` and
/// factoring it whole (`O(k^3)`, [`AssociationProblem::joint_distance`]). With the new
/// pairing's blocks `B` (against the hypothesis) and `C` (its own), the factor of the
/// extended matrix is `[[L, 0], [W, L_c]]` with `L W^T = B^T` and `L_c L_c^T = C - W W^T`
/// (the bordering method, Golub & Van Loan, *Matrix Computations*, 4th ed., 4.2.5), and the
/// new part of `y` is `L_c^-1 (nu - W y)`.
struct JointFactor {
    /// The rows of `L`, packed: row `r` has `r + 1` entries and starts at [`row_start`]`(r)`;
    /// `2k` rows for a hypothesis of `k` pairings.
    rows: Vec<f64>,
    /// `y`, and `|y|^2` of each prefix: `squared[k]` is the distance of the first `k` pairings.
    whitened: Vec<f64>,
    squared: Vec<f64>,
    /// Scratch: the new pairing's blocks against the held ones.
    blocks: Vec<Matrix2<f64>>,
}

/// Where row `r` of a packed lower-triangular matrix starts.
fn row_start(r: usize) -> usize {
    r * (r + 1) / 2
}

impl JointFactor {
    fn new(observations: usize) -> Self {
        let dim = MEASUREMENT_DIM * observations;
        Self {
            rows: vec![0.0; row_start(dim)],
            whitened: vec![0.0; dim],
            squared: vec![0.0; observations + 1],
            blocks: Vec::with_capacity(observations),
        }
    }

    /// `D^2` of `hypothesis`, whose pairings but the last are those this factor holds: the
    /// last one's rows are (re)written. An error names the hypothesis when `S_H` is not
    /// positive definite.
    fn extend(&mut self, problem: &AssociationProblem<'_>, hypothesis: &[Pairing]) -> Result<f64> {
        let Some((p, held)) = hypothesis.split_last() else {
            return Ok(0.0);
        };
        let k = held.len();
        let base = MEASUREMENT_DIM * k;
        // `W`: row `r` solves `L w = b_r`, `b_r` the row `r` of `B = S(p, held)`.
        self.blocks.clear();
        self.blocks.extend(held.iter().map(|q| problem.pair_covariance(p, q)));
        let (factor, new) = self.rows.split_at_mut(row_start(base));
        for r in 0..MEASUREMENT_DIM {
            let at = row_start(base + r) - row_start(base);
            let w = &mut new[at..at + base];
            for i in 0..base {
                let row = &factor[row_start(i)..=row_start(i) + i];
                let b = self.blocks[i / MEASUREMENT_DIM][(r, i % MEASUREMENT_DIM)];
                let dot: f64 = row[..i].iter().zip(&w[..i]).map(|(a, b)| a * b).sum();
                w[i] = (b - dot) / row[i];
            }
        }
        let own = problem.pair_covariance(p, p);
        let (r0, r1) = (row_start(base), row_start(base + 1));
        let (w0, w1) = (&self.rows[r0..r0 + base], &self.rows[r1..r1 + base]);
        let dot = |a: &[f64], b: &[f64]| -> f64 { a.iter().zip(b).map(|(x, y)| x * y).sum() };
        let schur = [
            own[(0, 0)] - dot(w0, w0),
            own[(1, 0)] - dot(w1, w0),
            own[(1, 1)] - dot(w1, w1),
        ];
        let nu = problem.innovation(p.observation, p.candidate);
        let y = &self.whitened[..base];
        let residual = [nu[0] - dot(w0, y), nu[1] - dot(w1, y)];
        let l00 = schur[0].sqrt();
        let l10 = schur[1] / l00;
        let l11 = (schur[2] - l10 * l10).sqrt();
        if !(l00 > 0.0 && l11 > 0.0 && l00.is_finite() && l11.is_finite()) {
            return Err(AssocError::NotPositiveDefinite {
                what: format!("the joint hypothesis {hypothesis:?}"),
            });
        }
        let y0 = residual[0] / l00;
        let y1 = (residual[1] - l10 * y0) / l11;
        self.rows[r0 + base] = l00;
        self.rows[r1 + base] = l10;
        self.rows[r1 + base + 1] = l11;
        self.whitened[base] = y0;
        self.whitened[base + 1] = y1;
        self.squared[k + 1] = self.squared[k] + y0 * y0 + y1 * y1;
        Ok(self.squared[k + 1])
    }
}

/// The state of one branch-and-bound search.
struct Search<'p, 'a> {
    problem: &'p AssociationProblem<'a>,
    /// Individually compatible candidates of each observation, nearest first.
    compatible: Vec<Vec<usize>>,
    used: Vec<bool>,
    hypothesis: Vec<Pairing>,
    best: Vec<Pairing>,
    best_distance: f64,
    /// Nodes visited so far.
    nodes: usize,
    /// The budget ([`Jcbb::with_max_nodes`]).
    max_nodes: usize,
    /// Whether a complete hypothesis (every observation decided) has been reached.
    found: bool,
    /// The factor of `hypothesis`'s joint innovation covariance.
    factor: JointFactor,
}

impl Search<'_, '_> {
    fn explore(&mut self, jcbb: &mut Jcbb, observation: usize, distance: f64) -> Result<()> {
        let n = self.problem.observations.len();
        self.nodes += 1;
        // Over budget, only the first complete hypothesis is still sought.
        if self.nodes > self.max_nodes && self.found {
            return Ok(());
        }
        if observation == n {
            self.found = true;
            let better = self.hypothesis.len() > self.best.len()
                || (self.hypothesis.len() == self.best.len() && distance < self.best_distance);
            if better {
                self.best.clone_from(&self.hypothesis);
                self.best_distance = distance;
            }
            return Ok(());
        }
        for a in 0..self.compatible[observation].len() {
            let candidate = self.compatible[observation][a];
            if self.used[candidate] {
                continue;
            }
            self.hypothesis.push(Pairing { observation, candidate });
            let joint = self.factor.extend(self.problem, &self.hypothesis)?;
            if joint < jcbb.joint_threshold(self.hypothesis.len())? {
                self.used[candidate] = true;
                self.explore(jcbb, observation + 1, joint)?;
                self.used[candidate] = false;
            }
            self.hypothesis.pop();
        }
        // Leave this observation unpaired only if that can still tie the best count.
        if self.hypothesis.len() + (n - observation - 1) >= self.best.len() {
            self.explore(jcbb, observation + 1, distance)?;
        }
        Ok(())
    }
}

fn compatible_candidates(d: &PairwiseDistances, gate: &Gate, observation: usize) -> Vec<usize> {
    let mut c: Vec<usize> = (0..d.candidates)
        .filter(|&j| gate.accepts(d.get(observation, j)))
        .collect();
    c.sort_by(|&a, &b| d.get(observation, a).total_cmp(&d.get(observation, b)));
    c
}

impl Associator for Jcbb {
    fn name(&self) -> &'static str {
        "jcbb"
    }

    fn uses_joint_innovation(&self) -> bool {
        true
    }

    fn associate(&mut self, problem: &AssociationProblem<'_>) -> Result<Vec<Association>> {
        let d = problem.distances()?;
        let n = problem.observations.len();
        let mut search = Search {
            problem,
            compatible: (0..n).map(|i| compatible_candidates(&d, &self.gate, i)).collect(),
            used: vec![false; problem.candidates.len()],
            hypothesis: Vec::with_capacity(n),
            best: Vec::new(),
            best_distance: 0.0,
            nodes: 0,
            max_nodes: self.max_nodes,
            found: false,
            factor: JointFactor::new(n),
        };
        search.explore(self, 0, 0.0)?;
        let mut taken = vec![false; problem.candidates.len()];
        for p in &search.best {
            taken[p.candidate] = true;
        }
        let mut out: Vec<Association> = (0..n).map(|i| self.gate.unpaired_excluding(&d, i, &taken)).collect();
        for p in &search.best {
            out[p.observation] = Association::Landmark(problem.candidates[p.candidate].landmark);
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{Matrix2x3, Matrix3, Vector2, Vector3};
    use slam_core::{LandmarkKey, Observation, WorldOffset};

    use super::*;
    use crate::problem::Candidate;
    use crate::shared_pose::{OnePose, SharedPoseInnovation, SharedPoseTerm};

    #[test]
    fn the_bordered_factor_gives_the_distance_of_the_whole_joint_matrix() {
        // Four observations, five candidates whose innovations share one pose error: every
        // prefix of several pairing orders, grown one pairing at a time (and re-grown after
        // a backtrack, as the search does), against the matrix factored whole.
        let model = WorldOffset::new(0.1, 0.2).unwrap();
        let p = Matrix3::from_diagonal(&Vector3::new(0.04, 0.09, 0.0025)) + Matrix3::from_element(0.001);
        let terms: Vec<SharedPoseTerm<()>> = (0..5)
            .map(|c| {
                let t = c as f64;
                SharedPoseTerm {
                    jac_pose: Matrix2x3::new(-1.0, 0.0, 0.3 * t, 0.0, -1.0, -0.2 * t + 0.1),
                    landmark: Matrix2::new(0.02 + 0.01 * t, 0.003, 0.003, 0.015),
                    anchor: (),
                }
            })
            .collect();
        let joint = SharedPoseInnovation {
            correlation: OnePose(p),
            noise: Matrix2::new(0.01, 0.0, 0.0, 0.04),
            terms,
        };
        let candidates: Vec<Candidate> = (0..5)
            .map(|c| Candidate {
                landmark: LandmarkKey(c as u64),
                id: None,
                predicted: Vector2::new(c as f64, 0.5 * c as f64),
                innovation_covariance: joint.innovation_covariance(c),
            })
            .collect();
        let observations: Vec<Observation> = (0..4)
            .map(|i| Observation {
                z: Vector2::new(i as f64 + 0.1 * (i as f64).sin(), 0.5 * i as f64 - 0.07),
                id: None,
            })
            .collect();
        for with_joint in [true, false] {
            let problem = AssociationProblem {
                observations: &observations,
                candidates: &candidates,
                model: &model,
                joint: with_joint.then_some(&joint as &dyn crate::JointInnovation),
            };
            let mut factor = JointFactor::new(observations.len());
            for order in [[0, 1, 2, 3], [4, 2, 0, 1], [3, 0, 4, 2], [1, 3, 2, 0]] {
                let mut hypothesis = Vec::new();
                for (observation, candidate) in order.into_iter().enumerate() {
                    hypothesis.push(Pairing { observation, candidate });
                    let grown = factor.extend(&problem, &hypothesis).unwrap();
                    let whole = problem.joint_distance(&hypothesis).unwrap();
                    assert!(
                        (grown - whole).abs() <= 1e-10 * whole.max(1.0),
                        "joint {with_joint}, {hypothesis:?}: {grown} against {whole}"
                    );
                }
            }
        }
    }
}
