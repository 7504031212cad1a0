//! Range-checked parsers for the numeric command-line arguments: a value outside its range
//! is refused by clap at parse time, with the range in the message, before any work starts
//! (so no argument can overflow a capacity or exhaust memory).

/// Most particles `--particles` takes.
pub const MAX_PARTICLES: usize = 1_000_000;

/// Most outliers `slam outliers --count` adds.
pub const MAX_OUTLIERS: usize = 10_000_000;

/// Largest `slam outliers --fraction` (outliers per loop closure of the input).
pub const MAX_OUTLIER_FRACTION: f64 = 100.0;

/// Largest `slam outliers --max-translation`, metres.
pub const MAX_TRANSLATION: f64 = 1e6;

/// A whole number in `min..=max`.
fn count_in(text: &str, min: usize, max: usize) -> Result<usize, String> {
    let value: usize = text
        .trim()
        .parse()
        .map_err(|_| format!("`{text}` is not a whole number in {min}..={max}"))?;
    if (min..=max).contains(&value) {
        Ok(value)
    } else {
        Err(format!("{value} is outside {min}..={max}"))
    }
}

/// A finite number in `[min, max]`.
fn number_in(text: &str, min: f64, max: f64) -> Result<f64, String> {
    let value: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("`{text}` is not a number in [{min}, {max}]"))?;
    if value.is_finite() && (min..=max).contains(&value) {
        Ok(value)
    } else {
        Err(format!("{value} is outside [{min}, {max}]"))
    }
}

/// `--particles`: 1 to [`MAX_PARTICLES`]; a larger count is refused with the memory its
/// particle set alone would take.
pub fn particles(text: &str) -> Result<usize, String> {
    count_in(text, 1, MAX_PARTICLES).map_err(|e| match text.trim().parse::<u128>() {
        Ok(n) if n > MAX_PARTICLES as u128 => {
            let bytes = n as f64 * std::mem::size_of::<slam::fastslam::Particle>() as f64;
            format!(
                "{e}: {n} particles need about {:.1} GB for the particles alone",
                bytes / 1e9
            )
        }
        _ => e,
    })
}

/// `slam run --p0`: a new-landmark likelihood, finite and above 0
/// ([`slam::assoc::NewLandmarkLikelihood`]).
pub fn p0(text: &str) -> Result<slam::assoc::NewLandmarkLikelihood, String> {
    let value: f64 = text.trim().parse().map_err(|_| format!("`{text}` is not a number"))?;
    slam::assoc::NewLandmarkLikelihood::new(value).map_err(|e| e.to_string())
}

/// `slam run --merge D2`: a squared Mahalanobis distance, finite and above 0
/// ([`slam::fastslam::FastSlamConfig::merge_gate`]).
pub fn merge_gate(text: &str) -> Result<f64, String> {
    let value: f64 = text.trim().parse().map_err(|_| format!("`{text}` is not a number"))?;
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(format!(
            "{value} is not a squared distance: need a finite number above 0"
        ))
    }
}

/// A fraction in `[0, 1]` (`slam run --resample-threshold`).
pub fn fraction(text: &str) -> Result<f64, String> {
    number_in(text, 0.0, 1.0)
}

/// `slam run --existence RANGE,HALF_ANGLE,REMOVE_BELOW[,DETECTION]`: FastSLAM's negative
/// evidence ([`slam::fastslam::ExistenceModel`]) with a sensor view of `RANGE` metres (above
/// 0; `MIN..MAX` for a sensor that sees nothing closer than `MIN`) and `HALF_ANGLE` radians
/// (0 to pi) either side of its axis; a new landmark's count
/// starts at 1, and it is removed when the count falls below `REMOVE_BELOW` (an integer).
/// `DETECTION`, a probability strictly between 0 and 1, also weighs each particle by it for
/// every landmark in view it observed and by its complement for every one it did not.
pub fn existence(text: &str) -> Result<slam::fastslam::ExistenceModel, String> {
    let parts: Vec<&str> = text.split(',').collect();
    let (range, half_angle, remove_below, detection) = match parts[..] {
        [r, h, b] => (r, h, b, None),
        [r, h, b, d] => (r, h, b, Some(d)),
        _ => {
            return Err(format!(
                "`{text}` is not RANGE,HALF_ANGLE,REMOVE_BELOW[,DETECTION] (three or four comma-separated numbers)"
            ));
        }
    };
    let (min_range, max_range) = match range.split_once("..") {
        Some((min, max)) => (
            min.trim().parse().unwrap_or(f64::NAN),
            max.trim().parse().unwrap_or(f64::NAN),
        ),
        None => (0.0, range.trim().parse().unwrap_or(f64::NAN)),
    };
    if !(max_range.is_finite() && max_range > 0.0) {
        return Err(format!(
            "RANGE: `{range}` is not a number above 0 (metres), or MIN..MAX"
        ));
    }
    if !(min_range >= 0.0 && min_range < max_range) {
        return Err(format!(
            "RANGE: `{range}` has a smallest range that is not a number from 0 to below the largest"
        ));
    }
    let half_angle = number_in(half_angle, 0.0, std::f64::consts::PI).map_err(|e| format!("HALF_ANGLE: {e}"))?;
    let remove_below: i32 = remove_below
        .trim()
        .parse()
        .map_err(|_| format!("REMOVE_BELOW: `{remove_below}` is not an integer"))?;
    let detection_probability = match detection {
        None => None,
        Some(d) => {
            let p = number_in(d, 0.0, 1.0).map_err(|e| format!("DETECTION: {e}"))?;
            if p == 0.0 || p == 1.0 {
                return Err(format!("DETECTION: {p} must be strictly between 0 and 1"));
            }
            Some(p)
        }
    };
    Ok(slam::fastslam::ExistenceModel {
        view: slam::core::FieldOfView {
            min_range,
            max_range,
            half_angle,
        },
        initial: 1,
        remove_below,
        detection_probability,
    })
}

/// `slam outliers --count`: 0 to [`MAX_OUTLIERS`].
pub fn outlier_count(text: &str) -> Result<usize, String> {
    count_in(text, 0, MAX_OUTLIERS)
}

/// `slam outliers --fraction`: 0 to [`MAX_OUTLIER_FRACTION`].
pub fn outlier_fraction(text: &str) -> Result<f64, String> {
    number_in(text, 0.0, MAX_OUTLIER_FRACTION)
}

/// `slam outliers --max-translation`: above 0, at most [`MAX_TRANSLATION`] m.
pub fn translation(text: &str) -> Result<f64, String> {
    let value = number_in(text, 0.0, MAX_TRANSLATION)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(format!("{value} must be above 0 (and at most {MAX_TRANSLATION})"))
    }
}

#[cfg(test)]
mod tests {
    use super::existence;

    #[test]
    fn existence_reads_range_half_angle_and_threshold_and_names_a_bad_part() {
        let e = existence("4,0.45,-1").unwrap();
        assert_eq!(
            (e.view.max_range, e.view.half_angle, e.initial, e.remove_below),
            (4.0, 0.45, 1, -1)
        );
        assert_eq!(e.detection_probability, None);
        assert_eq!(existence("4,0.45,-1,0.59").unwrap().detection_probability, Some(0.59));
        let near = existence("1..4,0.45,-1").unwrap().view;
        assert_eq!((near.min_range, near.max_range), (1.0, 4.0));
        assert_eq!(e.view.min_range, 0.0);
        for (text, part) in [
            ("0,0.45,-1", "RANGE"),
            ("NaN,0.45,-1", "RANGE"),
            ("4..1,0.45,-1", "RANGE"),
            ("-1..4,0.45,-1", "RANGE"),
            ("x..4,0.45,-1", "RANGE"),
            ("4,4,-1", "HALF_ANGLE"),
            ("4,-0.1,-1", "HALF_ANGLE"),
            ("4,0.45,-1.5", "REMOVE_BELOW"),
            ("4,0.45", "RANGE,HALF_ANGLE,REMOVE_BELOW"),
            ("4,0.45,-1,1", "DETECTION"),
            ("4,0.45,-1,0", "DETECTION"),
            ("4,0.45,-1,x", "DETECTION"),
            ("4,0.45,-1,0.5,2", "RANGE,HALF_ANGLE,REMOVE_BELOW[,DETECTION]"),
        ] {
            let error = existence(text).unwrap_err();
            assert!(error.contains(part), "{text}: {error}");
        }
    }
}
