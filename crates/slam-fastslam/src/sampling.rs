//! Random streams and pose draws: every particle draws from its own ChaCha stream seeded
//! from (seed, step, particle), so a run repeats bit for bit whatever the thread count.

use nalgebra::{Matrix3, Vector3};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use slam_core::Pose2;

/// A draw from `N(mean, cov)` on the pose's coordinates, `mean (+) L n` with `L L^T = cov`
/// from [`semidefinite_cholesky`], for a symmetric positive semi-definite 3x3 `cov` (a
/// singular one too, e.g. the rank-2 noise of a two-component control).
pub(crate) fn sample_pose<R: Rng + ?Sized>(mean: &Pose2, cov: &Matrix3<f64>, rng: &mut R) -> Pose2 {
    let n = Vector3::from_fn(|_, _| StandardNormal.sample(rng));
    let d = semidefinite_cholesky(cov) * n;
    Pose2::new(mean.x + d[0], mean.y + d[1], mean.theta + d[2])
}

/// The lower-triangular `L` with `L L^T = a` of a symmetric positive semi-definite 3x3 `a`:
/// the Cholesky recursion, a pivot at or below `1e-12 max_i a_ii` taken as zero and its
/// column left zero (in exact arithmetic the whole column of a zero pivot of a
/// semi-definite matrix is zero; Higham, *Accuracy and Stability of Numerical Algorithms*,
/// 2nd ed., 2002, section 10.3). One pass, no pivoting, no eigen decomposition.
pub(crate) fn semidefinite_cholesky(a: &Matrix3<f64>) -> Matrix3<f64> {
    let tolerance = 1e-12 * a[(0, 0)].max(a[(1, 1)]).max(a[(2, 2)]).max(0.0);
    let mut l = Matrix3::zeros();
    for j in 0..3 {
        let pivot = a[(j, j)] - (0..j).map(|k| l[(j, k)] * l[(j, k)]).sum::<f64>();
        if pivot <= tolerance {
            continue;
        }
        let d = pivot.sqrt();
        l[(j, j)] = d;
        for i in j + 1..3 {
            l[(i, j)] = (a[(i, j)] - (0..j).map(|k| l[(i, k)] * l[(j, k)]).sum::<f64>()) / d;
        }
    }
    l
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `L L^T` reproduces positive definite matrices and singular ones of rank 2 and 1,
    /// including a rank-2 matrix whose null direction is along no axis.
    #[test]
    fn the_factor_reproduces_definite_and_singular_matrices() {
        let j = nalgebra::Matrix3x2::new(0.1, -0.02, 0.05, 0.03, 0.0, 0.2);
        let m = nalgebra::Matrix2::new(0.04, 0.001, 0.001, 0.09);
        let v = Vector3::new(0.3, -0.4, 0.5);
        let cases = [
            Matrix3::new(4.0, 1.0, 0.5, 1.0, 3.0, -0.2, 0.5, -0.2, 2.0),
            j * m * j.transpose(),
            v * v.transpose(),
            Matrix3::zeros(),
        ];
        for a in cases {
            let l = semidefinite_cholesky(&a);
            let scale = a.abs().max().max(1e-300);
            assert!((l * l.transpose() - a).abs().max() <= 1e-9 * scale, "{a} -> {l}");
            assert!(
                l.upper_triangle() == Matrix3::from_diagonal(&l.diagonal()),
                "{l} is lower triangular"
            );
        }
    }
}
