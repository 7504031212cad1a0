//! Angle wrapping.

use std::f64::consts::PI;

/// Wrap an angle in radians to the half-open interval (-pi, pi].
///
/// Uses `rem_euclid(2 pi)`, which maps to [0, 2 pi), then shifts the upper half down,
/// so `wrap_angle(PI) == PI` and `wrap_angle(-PI) == PI`. A non-finite input gives NaN;
/// callers validate their inputs first.
pub fn wrap_angle(angle: f64) -> f64 {
    let a = angle.rem_euclid(2.0 * PI);
    if a > PI { a - 2.0 * PI } else { a }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn wraps_into_half_open_interval() {
        assert_eq!(wrap_angle(PI), PI);
        assert_eq!(wrap_angle(-PI), PI);
        assert_abs_diff_eq!(wrap_angle(3.0 * PI / 2.0), -PI / 2.0, epsilon = 1e-15);
        assert_abs_diff_eq!(wrap_angle(-3.0 * PI / 2.0), PI / 2.0, epsilon = 1e-15);
        assert_abs_diff_eq!(wrap_angle(7.0 * PI + 0.25), -PI + 0.25, epsilon = 1e-12);
        assert_eq!(wrap_angle(0.3), 0.3);
        assert!(wrap_angle(f64::NAN).is_nan());
    }

    proptest::proptest! {
        #[test]
        fn wrap_is_in_range_and_congruent(a in -1e4f64..1e4) {
            let w = wrap_angle(a);
            proptest::prop_assert!(w > -PI && w <= PI);
            let k = ((a - w) / (2.0 * PI)).round();
            proptest::prop_assert!((a - w - k * 2.0 * PI).abs() < 1e-9);
        }
    }
}
