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

/// A fraction in `[0, 1]` (`slam run --resample-threshold`).
pub fn fraction(text: &str) -> Result<f64, String> {
    number_in(text, 0.0, 1.0)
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
