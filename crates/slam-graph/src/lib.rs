//! Graph SLAM: the whole path and map as a (sparse) least-squares problem.
//!
//! Linear Omega/Xi SLAM, nonlinear Gauss-Newton / Levenberg-Marquardt and g2o I/O arrive
//! with the graph issue.

pub mod linear;
