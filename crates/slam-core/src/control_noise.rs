//! The noise of one control, factored once for many poses.
//!
//! A particle filter draws a noisy control for every particle from `N(u, M)` and, in
//! FastSLAM 2.0, propagates every particle's pose Gaussian with `R = V M V^T` (Thrun,
//! Burgard & Fox, *Probabilistic Robotics*, 2005, table 5.3 for sampling a control, table
//! 7.1 line 6 for `R`). `M` depends on the control only ([`MotionModel::control_covariance`]),
//! so [`ControlNoise`] computes it and its square-root factor once per step, on the stack
//! (k <= 3), and every particle reuses them.

use nalgebra::{DMatrix, Matrix3, Vector3};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::data::Control;
use crate::error::{CoreError, Result};
use crate::motion::{MotionLinearization, MotionModel};

/// Largest number of noisy control components a model may have.
pub const MAX_CONTROL_DIM: usize = 3;

/// A square-root factor `A` of `M` with `A A^T = M`, stored so that a draw is `u + A n`.
#[derive(Debug, Clone, Copy, PartialEq)]
enum SquareRoot {
    /// The lower Cholesky factor `L` (M positive definite, the usual case).
    Cholesky(Matrix3<f64>),
    /// `V diag(sqrt(max(lambda, 0)))` from the eigen decomposition, for a singular `M`
    /// (a model with one noise term set to zero): a draw is `u + V (s .* n)`.
    Eigen {
        vectors: Matrix3<f64>,
        scales: Vector3<f64>,
    },
}

/// One control and its noise `N(u, M)`, `M` k x k with k = [`MotionModel::control_dim`],
/// stored in the top-left block of 3 x 3 matrices (the unused rows and columns are zero and
/// add nothing to any product).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlNoise {
    control: Control,
    dim: usize,
    mean: Vector3<f64>,
    covariance: Matrix3<f64>,
    root: SquareRoot,
}

impl ControlNoise {
    /// The noise of `control` under `model`: `M = model.control_covariance(control)` and its
    /// square-root factor. Errors on a control of another kind, a non-finite `M` or a
    /// model with more than [`MAX_CONTROL_DIM`] noisy components.
    pub fn new(model: &dyn MotionModel, control: &Control) -> Result<Self> {
        let values = control.values();
        let m = model.control_covariance(control)?;
        let dim = values.len();
        if dim > MAX_CONTROL_DIM {
            return Err(CoreError::DimensionMismatch {
                what: format!(
                    "noisy components of a {} control (at most {MAX_CONTROL_DIM})",
                    control.kind_name()
                ),
                expected: MAX_CONTROL_DIM,
                found: dim,
            });
        }
        if m.shape() != (dim, dim) {
            return Err(CoreError::DimensionMismatch {
                what: format!("rows and columns of the control covariance of `{}`", model.name()),
                expected: dim,
                found: m.nrows().max(m.ncols()),
            });
        }
        crate::error::ensure_finite("control covariance", m.iter())?;
        let pad = |d: &DMatrix<f64>| Matrix3::from_fn(|i, j| if i < dim && j < dim { d[(i, j)] } else { 0.0 });
        let root = match m.clone().cholesky() {
            Some(chol) => SquareRoot::Cholesky(pad(&chol.l())),
            None => {
                let eig = m.clone().symmetric_eigen();
                SquareRoot::Eigen {
                    vectors: pad(&eig.eigenvectors),
                    scales: Vector3::from_fn(|i, _| {
                        if i < dim {
                            eig.eigenvalues[i].max(0.0).sqrt()
                        } else {
                            0.0
                        }
                    }),
                }
            }
        };
        Ok(Self {
            control: *control,
            dim,
            mean: Vector3::from_fn(|i, _| values.get(i).copied().unwrap_or(0.0)),
            covariance: pad(&m),
            root,
        })
    }

    /// The noise-free control `u`.
    pub fn control(&self) -> &Control {
        &self.control
    }

    /// `M`, k x k.
    pub fn covariance(&self) -> DMatrix<f64> {
        DMatrix::from_fn(self.dim, self.dim, |i, j| self.covariance[(i, j)])
    }

    /// A draw `u + A n` from `N(u, M)`, `n` k standard normals from `rng`.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> Control {
        let mut n = Vector3::zeros();
        for v in n.iter_mut().take(self.dim) {
            *v = StandardNormal.sample(rng);
        }
        let noisy = match &self.root {
            SquareRoot::Cholesky(l) => self.mean + l * n,
            SquareRoot::Eigen { vectors, scales } => self.mean + vectors * n.component_mul(scales),
        };
        self.control
            .with_values(&noisy.as_slice()[..self.dim])
            .unwrap_or(self.control)
    }

    /// `R = V M V^T` (3x3, symmetrized) for the Jacobian `V = dg/du` of `lin`, the value of
    /// [`MotionModel::state_noise`] at the pose `lin` was linearized at.
    pub fn state_noise(&self, lin: &MotionLinearization) -> Matrix3<f64> {
        let v = Matrix3::from_fn(|i, j| if j < self.dim { lin.jac_control[(i, j)] } else { 0.0 });
        crate::gaussian::symmetrize(&(v * self.covariance * v.transpose()))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::motion::{OdometryIncrement, RotTransRotOdometry, VelocityMotion};
    use crate::pose::Pose2;
    use nalgebra::DVector;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// The sample mean and covariance of 20,000 draws match `u` and `M` (a Monte Carlo
    /// bound of about 4 standard errors), for a 2-component and a 3-component model.
    #[test]
    fn draws_have_the_control_as_mean_and_m_as_covariance() {
        let cases: Vec<(Box<dyn MotionModel>, Control)> = vec![
            (
                Box::new(VelocityMotion::new(0.3, 0.2).unwrap()),
                Control::Velocity {
                    v: 1.0,
                    omega: 0.1,
                    dt: 0.1,
                },
            ),
            (
                Box::new(OdometryIncrement::new(0.05, 0.02, 0.01).unwrap()),
                Control::Odometry {
                    dx: 1.0,
                    dy: 0.0,
                    dtheta: 0.2,
                },
            ),
        ];
        for (model, control) in cases {
            let noise = ControlNoise::new(model.as_ref(), &control).unwrap();
            let m = noise.covariance();
            let u = DVector::from_column_slice(&control.values());
            let k = u.len();
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            let n = 20_000;
            let draws: Vec<DVector<f64>> = (0..n)
                .map(|_| DVector::from_column_slice(&noise.sample(&mut rng).values()))
                .collect();
            let mean = draws.iter().fold(DVector::zeros(k), |a, d| a + d) / n as f64;
            let cov = draws
                .iter()
                .fold(DMatrix::zeros(k, k), |a, d| a + (d - &mean) * (d - &mean).transpose())
                / (n - 1) as f64;
            for i in 0..k {
                let se = (m[(i, i)] / n as f64).sqrt();
                assert!(
                    (mean[i] - u[i]).abs() < 4.0 * se,
                    "{}: mean {mean} against {u}",
                    model.name()
                );
                for j in 0..k {
                    let se = ((m[(i, i)] * m[(j, j)] + m[(i, j)].powi(2)) / n as f64).sqrt();
                    assert!(
                        (cov[(i, j)] - m[(i, j)]).abs() < 4.0 * se,
                        "{}: {cov} against {m}",
                        model.name()
                    );
                }
            }
        }
    }

    /// `state_noise` equals the model's own `V M V^T` at the same pose and control.
    #[test]
    fn state_noise_is_the_models() {
        let model = RotTransRotOdometry::new([0.1, 0.01, 0.2, 0.05]).unwrap();
        let control = Control::RotTransRot {
            rot1: 0.3,
            trans: 1.5,
            rot2: -0.2,
        };
        let pose = Pose2::new(1.0, -2.0, 0.7);
        let noise = ControlNoise::new(&model, &control).unwrap();
        let lin = model.linearize(&pose, &control).unwrap();
        let expected = model.state_noise(&pose, &control).unwrap();
        assert!((noise.state_noise(&lin) - expected).abs().max() <= 1e-15 * expected.abs().max());
    }

    /// A singular `M` (zero turn noise) still samples, along its non-zero directions only.
    #[test]
    fn a_singular_covariance_samples_in_its_range() {
        let model = VelocityMotion::new(0.3, 0.0).unwrap();
        let control = Control::Velocity {
            v: 1.0,
            omega: 0.1,
            dt: 0.1,
        };
        let noise = ControlNoise::new(&model, &control).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let draws: Vec<Vec<f64>> = (0..100).map(|_| noise.sample(&mut rng).values().to_vec()).collect();
        assert!(draws.iter().all(|d| d[1] == 0.1), "the turn rate has no noise");
        assert!(draws.iter().any(|d| d[0] != 1.0), "the speed has");
    }
}
