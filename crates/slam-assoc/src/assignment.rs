//! Minimum-cost one-to-one assignment (the Hungarian method in its shortest augmenting
//! path form with row and column potentials: Kuhn, *The Hungarian method for the
//! assignment problem*, 1955; Jonker & Volgenant, *A shortest augmenting path algorithm
//! for dense and sparse linear assignment problems*, Computing 38, 1987). O(n^2 m).

/// Assign each of `rows` rows to a distinct column of the `rows x cols` row-major `cost`
/// matrix (`rows <= cols`, finite costs), minimising the total cost. Returns the column of
/// each row.
pub fn min_cost_assignment(cost: &[f64], rows: usize, cols: usize) -> Vec<usize> {
    debug_assert!(rows <= cols && cost.len() == rows * cols);
    // Index 0 is a virtual column/row that starts each augmenting path; real rows and
    // columns are 1-based. `row_of[j]` is the row holding column j (0 = free).
    let mut row_potential = vec![0.0; rows + 1];
    let mut col_potential = vec![0.0; cols + 1];
    let mut row_of = vec![0usize; cols + 1];
    let mut previous = vec![0usize; cols + 1];
    let mut slack = vec![0.0; cols + 1];
    let mut visited = vec![false; cols + 1];
    for row in 1..=rows {
        row_of[0] = row;
        let mut col = 0;
        slack.fill(f64::INFINITY);
        visited.fill(false);
        // Grow a shortest-path tree (reduced costs) until a free column is reached.
        loop {
            visited[col] = true;
            let r = row_of[col];
            let mut delta = f64::INFINITY;
            let mut next = 0;
            for j in 1..=cols {
                if visited[j] {
                    continue;
                }
                let reduced = cost[(r - 1) * cols + (j - 1)] - row_potential[r] - col_potential[j];
                if reduced < slack[j] {
                    slack[j] = reduced;
                    previous[j] = col;
                }
                if slack[j] < delta {
                    delta = slack[j];
                    next = j;
                }
            }
            for j in 0..=cols {
                if visited[j] {
                    row_potential[row_of[j]] += delta;
                    col_potential[j] -= delta;
                } else {
                    slack[j] -= delta;
                }
            }
            col = next;
            if row_of[col] == 0 {
                break;
            }
        }
        // Flip the augmenting path back to the root.
        while col != 0 {
            let before = previous[col];
            row_of[col] = row_of[before];
            col = before;
        }
    }
    let mut assignment = vec![0; rows];
    for j in 1..=cols {
        if row_of[j] != 0 {
            assignment[row_of[j] - 1] = j - 1;
        }
    }
    assignment
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn brute_force(cost: &[f64], rows: usize, cols: usize) -> f64 {
        fn go(cost: &[f64], rows: usize, cols: usize, r: usize, used: &mut Vec<bool>) -> f64 {
            if r == rows {
                return 0.0;
            }
            let mut best = f64::INFINITY;
            for c in 0..cols {
                if !used[c] {
                    used[c] = true;
                    best = best.min(cost[r * cols + c] + go(cost, rows, cols, r + 1, used));
                    used[c] = false;
                }
            }
            best
        }
        go(cost, rows, cols, 0, &mut vec![false; cols])
    }

    proptest! {
        #[test]
        fn matches_brute_force(rows in 1usize..5, extra in 0usize..3, seed in proptest::collection::vec(0.0f64..10.0, 64)) {
            let cols = rows + extra;
            let cost: Vec<f64> = seed[..rows * cols].to_vec();
            let a = min_cost_assignment(&cost, rows, cols);
            let mut seen = a.clone();
            seen.sort_unstable();
            seen.dedup();
            prop_assert_eq!(seen.len(), rows, "columns must be distinct: {:?}", a);
            let total: f64 = a.iter().enumerate().map(|(r, &c)| cost[r * cols + c]).sum();
            prop_assert!((total - brute_force(&cost, rows, cols)).abs() < 1e-9);
        }
    }
}
