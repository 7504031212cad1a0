//! The README's result tables rendered from `results.json` ([`crate::results`]), and put
//! between their `<!-- results:NAME -->` markers.

use std::collections::BTreeMap;

use crate::results::Results;
use crate::settings::{
    BACKENDS, OTHER_DATASETS, SEEDS, SIM_HYPOTHESES, UTIAS_DECISIONS, UTIAS_HYPOTHESES, UTIAS_SAMPLED, UTIAS_UNKNOWN,
    VICTORIA_PARK, particles_of, sim_hypotheses_key, utias_hypotheses_key, utias_sampled_key,
    utias_sampled_reference_key, victoria_park_key,
};

fn fmt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "-".into(), |x| format!("{x:.digits$}"))
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// The README tables, by marker name, rendered from `r`. A table whose runs are missing
/// from `r` is left out (its README section is then left as it is).
pub fn render(r: &Results) -> BTreeMap<&'static str, String> {
    let mut out = BTreeMap::new();
    let have = |keys: &[String]| keys.iter().all(|k| r.get(k).is_some());
    // The default job.
    let keys: Vec<String> = BACKENDS.iter().map(|b| format!("default-job/{b}")).collect();
    if have(&keys) {
        let mut t = String::from(
            "| back end  | ATE RMSE m | landmark RMSE m | landmarks | NEES mean | time |\n|-----------|-----------:|----------------:|----------:|----------:|-----:|\n",
        );
        for (b, k) in BACKENDS.iter().zip(&keys) {
            let seconds = r.num(k, "seconds").unwrap_or(f64::NAN);
            let per_step = seconds / r.num(k, "steps").unwrap_or(1.0) * 1e6;
            let per_step = if per_step < 100.0 {
                format!("{per_step:.1} us/step")
            } else {
                format!("{per_step:.0} us/step")
            };
            let time = match *b {
                "fastslam1" | "fastslam2" => format!("{per_step} (100 particles)"),
                "graph" => format!("{:.1} ms for the whole batch", seconds * 1e3),
                "ekf-graph" => format!("{:.1} ms (EKF association, then the batch)", seconds * 1e3),
                _ => per_step,
            };
            t += &format!(
                "| {b:<9} | {} | {} | {} | {} | {time} |\n",
                fmt(r.num(k, "ate_rmse"), 3),
                fmt(r.num(k, "landmark_rmse"), 3),
                r.num(k, "landmarks").unwrap_or(0.0),
                fmt(r.num(k, "nees_mean"), 2),
            );
        }
        out.insert("default-job", t);
    }
    // Every back end on every dataset.
    let row = |label: &str, backend: &str, k: &str| {
        format!(
            "| {label} | {backend} | {} | {} | {} | {} |\n",
            fmt(r.num(k, "ate_rmse"), 3),
            fmt(r.num(k, "landmark_rmse"), 3),
            r.num(k, "landmarks").unwrap_or(0.0),
            fmt(r.num(k, "seconds"), 2)
        )
    };
    let mut keys: Vec<String> = Vec::new();
    let mut t = String::from(
        "| dataset | back end | ATE m | landmark RMSE m | landmarks | run time s |\n|---|---|---:|---:|---:|---:|\n",
    );
    for robot in 1..=5 {
        let skipped = match robot {
            3 => "; 2 unknown barcodes skipped",
            5 => "; 1 unknown barcode skipped",
            _ => "",
        };
        for (i, b) in BACKENDS.iter().enumerate() {
            let k = format!("utias/robot{robot}/{b}");
            let label = if i == 0 {
                format!("UTIAS MRCLAM 1, robot {robot} (75,000 steps, ids{skipped})")
            } else {
                String::new()
            };
            t += &row(&label, b, &k);
            keys.push(k);
        }
    }
    for (i, b) in BACKENDS.iter().enumerate() {
        let of = |field: &str| {
            median(
                (1..=5)
                    .filter_map(|n| r.num(&format!("utias/robot{n}/{b}"), field))
                    .collect(),
            )
        };
        let label = if i == 0 {
            "UTIAS MRCLAM 1, median over robots 1-5"
        } else {
            ""
        };
        t += &format!(
            "| {label} | {b} | {} | {} | {} | {} |\n",
            fmt(of("ate_rmse"), 3),
            fmt(of("landmark_rmse"), 3),
            of("landmarks").unwrap_or(0.0),
            fmt(of("seconds"), 2)
        );
    }
    for (label, spec, _) in OTHER_DATASETS {
        for (i, b) in BACKENDS.iter().enumerate() {
            let k = format!("{spec}/{b}");
            t += &row(if i == 0 { label } else { "" }, b, &k);
            keys.push(k);
        }
    }
    for (i, (b, a)) in VICTORIA_PARK.iter().enumerate() {
        let k = victoria_park_key(b, *a);
        let label = if i == 0 {
            "Victoria Park raw vs GPS (68,890 steps, unknown ids)"
        } else {
            ""
        };
        let backend = a.map_or_else(|| b.to_string(), |a| format!("{b} `--assoc {a}`"));
        t += &row(label, &backend, &k);
        keys.push(k);
    }
    if have(&keys) {
        out.insert("datasets", t);
    }
    // UTIAS with the ids withheld.
    let keys: Vec<String> = (1..=5)
        .flat_map(|n| {
            UTIAS_UNKNOWN
                .iter()
                .map(move |(b, a)| format!("utias-unknown/robot{n}/{b}/{a}"))
        })
        .collect();
    if have(&keys) {
        let mut t = String::from(
            "| robot | ekf known | ekf `known-gated` | ekf `mahalanobis` | ekf `jcbb` | fastslam2 known | fastslam2 `ml` |\n|---|---|---|---|---|---|---|\n",
        );
        for n in 1..=5 {
            t += &format!("| {n} |");
            for (b, a) in UTIAS_UNKNOWN {
                let k = format!("utias-unknown/robot{n}/{b}/{a}");
                t += &format!(
                    " {} m, {} lm ({} matched), map {} m |",
                    fmt(r.num(&k, "ate_rmse"), 3),
                    r.num(&k, "landmarks").unwrap_or(0.0),
                    r.num(&k, "matched_landmarks").unwrap_or(0.0),
                    fmt(r.num(&k, "landmark_rmse"), 3)
                );
            }
            t += "\n";
        }
        out.insert("utias-unknown", t);
    }
    // The EKF's hypothesis bank, against the single EKF with known ids.
    let keys: Vec<String> = (1..=5)
        .flat_map(|n| {
            UTIAS_HYPOTHESES
                .iter()
                .map(move |(setting, _)| utias_hypotheses_key(setting, n))
                .chain(std::iter::once(format!("utias-unknown/robot{n}/ekf/known")))
        })
        .collect();
    if have(&keys) {
        let mut t = String::from("| robot | ekf known |");
        for (_, extra) in UTIAS_HYPOTHESES {
            t += &format!(" `{}` |", extra[..4].join(" "));
        }
        t += "\n|---|---|";
        t += &"---|".repeat(UTIAS_HYPOTHESES.len());
        t += "\n";
        for n in 1..=5 {
            let reference = format!("utias-unknown/robot{n}/ekf/known");
            let known = r.num(&reference, "ate_rmse");
            t += &format!(
                "| {n} | {} m, map {} m |",
                fmt(known, 3),
                fmt(r.num(&reference, "landmark_rmse"), 3)
            );
            for (setting, _) in UTIAS_HYPOTHESES {
                let k = utias_hypotheses_key(setting, n);
                let ate = r.num(&k, "ate_rmse");
                t += &format!(
                    " {} m ({}x), {} lm ({} matched), map {} m |",
                    fmt(ate, 3),
                    fmt(ate.zip(known).map(|(a, b)| a / b), 2),
                    r.num(&k, "landmarks").unwrap_or(0.0),
                    r.num(&k, "matched_landmarks").unwrap_or(0.0),
                    fmt(r.num(&k, "landmark_rmse"), 3)
                );
            }
            t += "\n";
        }
        out.insert("utias-hypotheses", t);
    }
    // The bank and the single EKF on the simulated worlds, over seeds.
    let keys: Vec<String> = SIM_HYPOTHESES
        .iter()
        .flat_map(|(scenario, _)| {
            SEEDS.flat_map(move |s| [false, true].map(|bank| sim_hypotheses_key(scenario, bank, s)))
        })
        .collect();
    if have(&keys) {
        let mut t =
            String::from("| world | EKF `jcbb` | median ATE | landmarks by seed (median) |\n|---|---|---:|---|\n");
        for (scenario, existence) in SIM_HYPOTHESES {
            for bank in [false, true] {
                let field = |f: &str| -> Vec<f64> {
                    SEEDS
                        .filter_map(|s| r.num(&sim_hypotheses_key(scenario, bank, s), f))
                        .collect()
                };
                let landmarks = field("landmarks");
                let by_seed: Vec<String> = landmarks.iter().map(|x| format!("{x}")).collect();
                let filter = if bank {
                    format!("`--hypotheses 10 --existence {existence}`")
                } else {
                    "single filter".into()
                };
                t += &format!(
                    "| `{scenario}` | {filter} | {} m | {} ({}) |\n",
                    fmt(median(field("ate_rmse")), 3),
                    by_seed.join(" / "),
                    fmt(median(landmarks), 1)
                );
            }
        }
        out.insert("sim-hypotheses", t);
    }
    // FastSLAM 2.0 with sampled association over seeds, against its known-id run.
    let keys: Vec<String> = UTIAS_SAMPLED
        .iter()
        .flat_map(|(setting, extra)| {
            (1..=5).flat_map(move |n| {
                SEEDS
                    .map(move |s| utias_sampled_key(setting, n, s))
                    .chain(std::iter::once(utias_sampled_reference_key(particles_of(extra), n)))
            })
        })
        .collect();
    if have(&keys) {
        let mut t = String::from(
            "| robot | settings | ATE by seed (m) | median ATE | / known ids | seeds within 1.5x | median landmarks (matched) | median map RMSE |\n|---|---|---|---:|---:|---:|---:|---:|\n",
        );
        for n in 1..=5 {
            for (setting, extra) in UTIAS_SAMPLED {
                let known = r.num(&utias_sampled_reference_key(particles_of(extra), n), "ate_rmse");
                let field = |f: &str| -> Vec<f64> {
                    SEEDS
                        .filter_map(|s| r.num(&utias_sampled_key(setting, n, s), f))
                        .collect()
                };
                let ate = field("ate_rmse");
                let by_seed: Vec<String> = ate.iter().map(|x| format!("{x:.3}")).collect();
                let ratio = median(ate.clone()).zip(known).map(|(a, k)| a / k);
                let within = known.map_or(0, |k| ate.iter().filter(|&&a| a <= 1.5 * k).count());
                t += &format!(
                    "| {n} | `{}` | {} | {} m | {}x | {within}/{} | {} ({}) | {} m |\n",
                    extra.join(" "),
                    by_seed.join(" / "),
                    fmt(median(ate.clone()), 3),
                    fmt(ratio, 1),
                    ate.len(),
                    fmt(median(field("landmarks")), 1),
                    fmt(median(field("matched_landmarks")), 1),
                    fmt(median(field("landmark_rmse")), 3)
                );
            }
        }
        out.insert("utias-sampled", t);
    }
    for (name, key, _) in UTIAS_DECISIONS {
        if let Some(text) = r.get(&format!("utias-decisions/{key}")).and_then(|v| v.get("text")) {
            out.insert(name, format!("{}\n", text.as_str().unwrap_or_default()));
        }
    }
    if !r.date.is_empty() {
        out.insert(
            "measured",
            format!(
                "Tables between `results` markers: measured on {}, {}, by `cargo xtask results`\n(accuracy pinned by `cargo xtask results --check` in CI; times regenerated, never asserted).\n",
                r.date, r.machine
            ),
        );
    }
    // FastSLAM over seeds on Victoria Park raw.
    let keys: Vec<String> = ["fastslam1", "fastslam2"]
        .iter()
        .flat_map(|b| SEEDS.map(move |s| format!("victoria-park-seeds/{b}/{s}")))
        .collect();
    if have(&keys) {
        let mut t = String::from("| seed |");
        for s in SEEDS {
            t += &format!(" {s} |");
        }
        t += " median |\n|---|";
        t += &"---:|".repeat(SEEDS.count() + 1);
        t += "\n";
        for b in ["fastslam1", "fastslam2"] {
            let v: Vec<f64> = SEEDS
                .filter_map(|s| r.num(&format!("victoria-park-seeds/{b}/{s}"), "ate_rmse"))
                .collect();
            t += &format!("| {b} (m) |");
            for x in &v {
                t += &format!(" {x:.2} |");
            }
            t += &format!(" {} |\n", fmt(median(v), 2));
        }
        out.insert("victoria-park-seeds", t);
    }
    out
}

/// The README with every rendered table put between its markers. Errors name a marker
/// that is missing or unclosed.
pub(crate) fn splice(readme: &str, tables: &BTreeMap<&str, String>) -> Result<String, String> {
    let mut text = readme.to_string();
    for (name, table) in tables {
        let (open, close) = (
            format!("<!-- results:{name} -->\n"),
            format!("<!-- /results:{name} -->"),
        );
        let start = text
            .find(&open)
            .ok_or_else(|| format!("README.md has no `{}` marker", open.trim()))?
            + open.len();
        let end = text[start..]
            .find(&close)
            .ok_or_else(|| format!("README.md: `{}` is not closed", open.trim()))?
            + start;
        text.replace_range(start..end, table);
    }
    Ok(text)
}
