//! The Bayes tree's re-elimination of its top, the commit of the new cliques, and the
//! wildfire back-substitution (Kaess et al., IJRR 2012, Algorithms 4-7).
//!
//! The top is eliminated in two passes. The symbolic pass finds every variable's
//! separator (the union of its factors' and its children's variables not yet eliminated);
//! consecutive variables form one clique (a fundamental supernode: Liu, Ng & Peyton, *On
//! finding supernodes for sparse matrix computations*, SIAM J. Matrix Anal. Appl. 14(1),
//! 1993) when the first is the only variable eliminated before the second's separator
//! grows, i.e. its separator is the second plus the second's separator. The numeric pass
//! eliminates each clique's frontal variables together (one dense partial Cholesky), so
//! the marginals passed up the tree are as few as the cliques.

use super::hessian::{EliminationScratch, HessianFactor, eliminate};
use super::{Clique, IncrementalSmoother, Source};
use crate::error::{GraphError, Result};

impl IncrementalSmoother {
    /// Eliminate the top in `order` (`at[v]`: the position of variable `v` in it): the new
    /// cliques, children first, each clique's parent an index into the same list.
    pub(super) fn eliminate_top(
        &self,
        order: &[usize],
        sources: &[(Source, Vec<usize>)],
        fresh: &[HessianFactor],
        at: &[usize],
    ) -> Result<Vec<Clique>> {
        let m = order.len();
        let first_of = |vars: &[usize]| vars.iter().map(|&v| at[v]).min();
        // Symbolic elimination: every variable's separator, in elimination order.
        let mut structure: Vec<Vec<usize>> = vec![Vec::new(); m];
        for (_, vars) in sources {
            if let Some(first) = first_of(vars) {
                structure[first].extend_from_slice(vars);
            }
        }
        let mut separators: Vec<Vec<usize>> = Vec::with_capacity(m);
        for (p, &v) in order.iter().enumerate() {
            let mut separator = std::mem::take(&mut structure[p]);
            separator.retain(|&u| u != v);
            separator.sort_unstable_by_key(|&u| at[u]);
            separator.dedup();
            if let Some(&first) = separator.first() {
                structure[at[first]].extend_from_slice(&separator);
            }
            separators.push(separator);
        }
        // Supernodes: the start position of each clique.
        let mut starts: Vec<usize> = Vec::new();
        let mut clique_at = vec![0; m];
        for p in 0..m {
            let joins = p > 0
                && separators[p - 1].first() == Some(&order[p])
                && separators[p - 1].len() == separators[p].len() + 1;
            if !joins {
                starts.push(p);
            }
            clique_at[p] = starts.len() - 1;
        }
        // Numeric elimination, clique by clique.
        let mut buckets: Vec<Vec<Source>> = vec![Vec::new(); starts.len()];
        for (source, vars) in sources {
            if let Some(first) = first_of(vars) {
                buckets[clique_at[first]].push(*source);
            }
        }
        let mut made: Vec<Clique> = Vec::with_capacity(starts.len());
        let mut scratch = EliminationScratch::default();
        for (k, &start) in starts.iter().enumerate() {
            let end = starts.get(k + 1).copied().unwrap_or(m);
            let frontals = order[start..end].to_vec();
            let separator = std::mem::take(&mut separators[end - 1]);
            let factors: Vec<&HessianFactor> = buckets[k]
                .iter()
                .filter_map(|source| match *source {
                    Source::Cached(f) => self.linearized.get(f),
                    Source::Fresh(i) => fresh.get(i),
                    Source::Orphan(c) => self.cliques[c].as_ref().map(|c| &c.marginal),
                    Source::Made(i) => made.get(i).map(|c| &c.marginal),
                })
                .collect();
            let with_dims =
                |vars: &[usize]| -> Vec<(usize, usize)> { vars.iter().map(|&u| (u, self.dims[u])).collect() };
            let (conditional, marginal) =
                eliminate(&with_dims(&frontals), &with_dims(&separator), &factors, &mut scratch).map_err(|pivot| {
                    // The frontal variable whose scalar column failed.
                    let mut column = pivot.0;
                    let failed = frontals
                        .iter()
                        .find(|&&v| {
                            let inside = column < self.dims[v];
                            column = column.saturating_sub(self.dims[v]);
                            inside
                        })
                        .unwrap_or(&frontals[0]);
                    GraphError::Indeterminate {
                        key: self.keys[*failed],
                        reason: "its information is not positive definite when it is eliminated (no prior anchors \
                                 it, or its factors leave a direction free)"
                            .into(),
                    }
                })?;
            let parent = separator.first().map(|&u| clique_at[at[u]]);
            if let Some(p) = parent {
                buckets[p].push(Source::Made(k));
            }
            made.push(Clique {
                frontals,
                separator,
                conditional,
                marginal,
                parent,
                children: Vec::new(),
            });
        }
        Ok(made)
    }

    /// Replace the `removed` cliques by `made` (eliminated in `order`) and hang the orphans
    /// on their new parents; returns the ids of the new cliques.
    pub(super) fn commit(
        &mut self,
        order: &[usize],
        made: Vec<Clique>,
        removed: &[usize],
        orphans: &[usize],
    ) -> Vec<usize> {
        for (p, &v) in order.iter().enumerate() {
            self.position[v] = self.next_position + p as u64;
        }
        self.next_position += order.len() as u64;
        for &c in removed {
            self.cliques[c] = None;
            self.free_cliques.push(c);
        }
        let ids: Vec<usize> = made
            .iter()
            .map(|_| {
                self.free_cliques.pop().unwrap_or_else(|| {
                    self.cliques.push(None);
                    self.cliques.len() - 1
                })
            })
            .collect();
        for (k, mut clique) in made.into_iter().enumerate() {
            clique.parent = clique.parent.map(|p| ids[p]);
            for &v in &clique.frontals {
                self.clique_of[v] = ids[k];
            }
            self.cliques[ids[k]] = Some(clique);
        }
        let mut links: Vec<(usize, usize)> = ids
            .iter()
            .filter_map(|&c| self.cliques[c].as_ref().and_then(|q| q.parent).map(|p| (p, c)))
            .collect();
        for &o in orphans {
            let parent = self.cliques[o].as_ref().and_then(|c| {
                c.separator
                    .iter()
                    .min_by_key(|&&u| self.position[u])
                    .map(|&u| self.clique_of[u])
            });
            if let Some(c) = self.cliques[o].as_mut() {
                c.parent = parent;
            }
            if let Some(p) = parent {
                links.push((p, o));
            }
        }
        for (p, c) in links {
            if let Some(q) = self.cliques[p].as_mut() {
                q.children.push(c);
            }
        }
        ids
    }

    /// Back-substitution from the roots of the new cliques `made`, wildfire-limited;
    /// `moved` were relinearized. Returns the number of cliques recomputed.
    pub(super) fn back_substitute(&mut self, made: &[usize], moved: impl Iterator<Item = usize>) -> usize {
        let reeliminated = self.next_generation();
        for &c in made {
            self.clique_mark[c] = reeliminated;
        }
        let changed = self.next_generation();
        for v in moved {
            self.mark[v] = changed;
        }
        let mut stack: Vec<usize> = made
            .iter()
            .copied()
            .filter(|&c| self.cliques[c].as_ref().is_some_and(|q| q.parent.is_none()))
            .collect();
        let mut count = 0;
        while let Some(c) = stack.pop() {
            let Some(clique) = self.cliques[c].as_ref() else {
                continue;
            };
            let again =
                self.clique_mark[c] == reeliminated || clique.separator.iter().any(|&u| self.mark[u] == changed);
            if !again {
                continue;
            }
            let (separator, step) = &mut self.buffer;
            separator.clear();
            for &u in &clique.separator {
                let o = self.offsets[u];
                separator.extend_from_slice(&self.delta[o..o + self.dims[u]]);
            }
            step.resize(clique.conditional.d.len(), 0.0);
            clique.conditional.solve_into(separator, step);
            let mut at = 0;
            for &v in &clique.frontals {
                let (o, d) = (self.offsets[v], self.dims[v]);
                let new = &step[at..at + d];
                let moved_by = self.delta[o..o + d]
                    .iter()
                    .zip(new)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                self.delta[o..o + d].copy_from_slice(new);
                if !self.unchecked_mark[v] {
                    self.unchecked_mark[v] = true;
                    self.unchecked.push(v);
                }
                if moved_by > self.params.wildfire_threshold {
                    self.mark[v] = changed;
                }
                at += d;
            }
            count += 1;
            stack.extend(clique.children.iter().copied());
        }
        count
    }
}
