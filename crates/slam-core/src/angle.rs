//! Angle wrapping.

use std::f64::consts::PI;

/// Wrap an angle in radians to the half-open interval (-pi, pi].
///
/// Maps to [0, 2 pi) as `rem_euclid(2 pi)` does, then shifts the upper half down, so
/// `wrap_angle(PI) == PI` and `wrap_angle(-PI) == PI`. Within one turn of zero (where
/// nearly every call is) the remainder is the angle itself, plus 2 pi when negative, so
/// the floating-point `fmod` that `rem_euclid` calls is skipped; the result is the same to
/// the last bit. A non-finite input gives NaN; callers validate their inputs first.
pub fn wrap_angle(angle: f64) -> f64 {
    const TURN: f64 = 2.0 * PI;
    let a = if angle.abs() < TURN {
        if angle < 0.0 { angle + TURN } else { angle }
    } else {
        angle.rem_euclid(TURN)
    };
    if a > PI { a - TURN } else { a }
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
        /// The short path gives `rem_euclid`'s result bit for bit.
        #[test]
        fn wrap_equals_the_rem_euclid_form(a in -20.0f64..20.0) {
            let reference = {
                let r = a.rem_euclid(2.0 * PI);
                if r > PI { r - 2.0 * PI } else { r }
            };
            proptest::prop_assert_eq!(wrap_angle(a).to_bits(), reference.to_bits());
        }

        #[test]
        fn wrap_is_in_range_and_congruent(a in -1e4f64..1e4) {
            let w = wrap_angle(a);
            proptest::prop_assert!(w > -PI && w <= PI);
            let k = ((a - w) / (2.0 * PI)).round();
            proptest::prop_assert!((a - w - k * 2.0 * PI).abs() < 1e-9);
        }
    }
}
