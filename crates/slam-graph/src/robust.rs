//! Robust kernels applied by iteratively reweighted least squares (IRLS).
//!
//! A kernel `rho(s)` replaces a factor's squared whitened error `s = r^T r`. Every kernel is
//! applied the same way: the whitened residual and Jacobians are scaled by `sqrt(w)` with
//! `w = rho'(s)` (Zhang, *Parameter estimation techniques*, 1997, sec. 5; Triggs et al.,
//! *Bundle adjustment - a modern synthesis*, 2000, sec. 4.3), and the cost is `rho(s)`.
//! The kernel parameters are on the chi2 (squared) scale as in g2o: a Huber kernel of width
//! `k` is quadratic for `sqrt(s) <= k`.

use serde::{Deserialize, Serialize};

use crate::error::{GraphError, Result};
use crate::gnc::Surrogate;

/// A robust kernel with its width parameter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum RobustKernel {
    /// Huber: `rho = s` for `s <= k^2`, else `2 k sqrt(s) - k^2` (Huber 1964).
    Huber(f64),
    /// Cauchy: `rho = c^2 ln(1 + s / c^2)`.
    Cauchy(f64),
    /// Geman-McClure: `rho = c^2 s / (c^2 + s)` (Geman & McClure 1987).
    GemanMcClure(f64),
    /// Dynamic covariance scaling: the error is scaled by `m = min(1, 2 phi / (phi + s))`,
    /// `rho = m^2 s` (Agarwal, Tipaldi, Spinello, Stachniss & Burgard, ICRA 2013, eq. 15);
    /// IRLS weight `m^2` as in g2o's `RobustKernelDCS`.
    Dcs(f64),
    /// A graduated non-convexity surrogate at control parameter `mu` with inlier threshold
    /// `threshold` (`c^2` on the chi2 scale): what [`crate::gnc::GraduatedNonConvexity`]
    /// attaches to each robustified factor during one outer step. Its IRLS weight is the
    /// closed-form GNC weight update (Yang, Antonante, Tzoumas & Carlone, RA-L 2020), see
    /// [`Surrogate::evaluate`].
    Gnc {
        /// Which robust cost is graduated.
        surrogate: Surrogate,
        /// `c^2`, the squared whitened error beyond which a factor is an outlier.
        threshold: f64,
        /// The control parameter.
        mu: f64,
    },
}

impl RobustKernel {
    /// The width a kernel named without one gets, on the whitened scale: Huber 1.345 and
    /// Cauchy 2.3849, the widths at which each keeps 95% asymptotic efficiency on Gaussian
    /// (scalar, unit-variance) errors (Zhang, *Parameter estimation techniques*, 1997,
    /// table 1); Geman-McClure 1 (its scale, Geman & McClure 1987); DCS `phi` = 1, the value
    /// Agarwal et al. (ICRA 2013) recommend.
    pub const DEFAULT_WIDTHS: [(&'static str, f64); 4] =
        [("huber", 1.345), ("cauchy", 2.3849), ("gm", 1.0), ("dcs", 1.0)];

    /// Parse `name:width` or `name` (its [`RobustKernel::DEFAULT_WIDTHS`] width), e.g.
    /// `huber`, `huber:1.345`, `cauchy:1`, `gm:1`, `dcs:1`.
    pub fn parse(spec: &str) -> Result<Self> {
        let bad = |reason: String| GraphError::InvalidParameter {
            name: "robust".into(),
            reason,
        };
        let (name, width) = match spec.split_once(':') {
            Some((name, width)) => (name.to_ascii_lowercase(), Some(width)),
            None => (spec.to_ascii_lowercase(), None),
        };
        let name = match name.as_str() {
            "geman-mcclure" | "gemanmcclure" => "gm".to_string(),
            _ => name,
        };
        let Some(&(_, default)) = Self::DEFAULT_WIDTHS.iter().find(|(n, _)| *n == name) else {
            return Err(bad(format!("unknown kernel `{name}` (huber, cauchy, gm, dcs)")));
        };
        let w: f64 = match width {
            Some(width) => width
                .parse()
                .map_err(|_| bad(format!("width `{width}` is not a number")))?,
            None => default,
        };
        if !(w.is_finite() && w > 0.0) {
            return Err(bad(format!("width {w} must be finite and > 0")));
        }
        Ok(match name.as_str() {
            "huber" => Self::Huber(w),
            "cauchy" => Self::Cauchy(w),
            "gm" => Self::GemanMcClure(w),
            _ => Self::Dcs(w),
        })
    }

    /// `(rho(s), w(s))`: the robust cost and the IRLS weight for squared error `s`.
    pub fn evaluate(&self, s: f64) -> (f64, f64) {
        match *self {
            Self::Huber(k) => {
                if s <= k * k {
                    (s, 1.0)
                } else {
                    let e = s.sqrt();
                    (2.0 * k * e - k * k, k / e)
                }
            }
            Self::Cauchy(c) => {
                let c2 = c * c;
                (c2 * (s / c2).ln_1p(), 1.0 / (1.0 + s / c2))
            }
            Self::GemanMcClure(c) => {
                let c2 = c * c;
                let d = c2 + s;
                (c2 * s / d, c2 * c2 / (d * d))
            }
            Self::Dcs(phi) => {
                if s <= phi {
                    (s, 1.0)
                } else {
                    let m = 2.0 * phi / (phi + s);
                    (m * m * s, m * m)
                }
            }
            Self::Gnc {
                surrogate,
                threshold,
                mu,
            } => surrogate.evaluate(s, threshold, mu),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_are_the_derivative_of_the_cost() {
        // DCS uses the g2o weight m^2, not d rho / ds, so it is checked separately.
        for k in [
            RobustKernel::Huber(1.3),
            RobustKernel::Cauchy(0.7),
            RobustKernel::GemanMcClure(2.0),
        ] {
            for s in [0.01, 0.5, 1.0, 3.0, 25.0] {
                let h = 1e-6 * s;
                let d = (k.evaluate(s + h).0 - k.evaluate(s - h).0) / (2.0 * h);
                let w = k.evaluate(s).1;
                assert!((d - w).abs() < 1e-6 * w.max(1.0), "{k:?} at {s}: {d} vs {w}");
            }
        }
    }

    #[test]
    fn kernels_are_quadratic_near_zero_and_down_weight_outliers() {
        for k in [
            RobustKernel::Huber(1.0),
            RobustKernel::Cauchy(1.0),
            RobustKernel::GemanMcClure(1.0),
            RobustKernel::Dcs(1.0),
        ] {
            let (c, w) = k.evaluate(1e-8);
            assert!((c - 1e-8).abs() < 1e-12 && (w - 1.0).abs() < 1e-6, "{k:?}");
            assert!(k.evaluate(100.0).1 < 0.25, "{k:?}");
        }
        // DCS scale: s = 3 phi gives m = 0.5.
        assert!((RobustKernel::Dcs(2.0).evaluate(6.0).1 - 0.25).abs() < 1e-15);
    }

    #[test]
    fn parses_specs_and_rejects_bad_ones() {
        assert_eq!(RobustKernel::parse("huber:2.5").unwrap(), RobustKernel::Huber(2.5));
        assert_eq!(RobustKernel::parse("DCS:1").unwrap(), RobustKernel::Dcs(1.0));
        // Named without a width: the default one.
        assert_eq!(RobustKernel::parse("huber").unwrap(), RobustKernel::Huber(1.345));
        assert_eq!(RobustKernel::parse("Cauchy").unwrap(), RobustKernel::Cauchy(2.3849));
        assert_eq!(
            RobustKernel::parse("geman-mcclure").unwrap(),
            RobustKernel::GemanMcClure(1.0)
        );
        assert_eq!(RobustKernel::parse("dcs").unwrap(), RobustKernel::Dcs(1.0));
        for bad in ["huber:-1", "tukey:1", "tukey", "huber:0", "huber:x", "cauchy:inf", ""] {
            assert!(RobustKernel::parse(bad).is_err(), "{bad}");
        }
    }
}
