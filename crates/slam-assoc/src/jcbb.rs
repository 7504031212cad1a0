//! Joint compatibility branch and bound (Neira & Tardos, *Data association in stochastic
//! mapping using the joint compatibility test*, IEEE T-RA 17(6):890-897, 2001).

use crate::chi2::{chi_square_quantile, ensure_probability};
use crate::error::Result;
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
            let joint = self.problem.joint_distance(&self.hypothesis)?;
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
