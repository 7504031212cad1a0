//! What the README's result tables run: the back ends, datasets and settings, and the keys
//! of their runs in `results.json` ([`crate::results`] runs them, [`crate::tables`] renders
//! them).

/// Every back end of `slam run`, in table order.
pub(crate) const BACKENDS: [&str; 6] = ["odometry", "ekf", "fastslam1", "fastslam2", "graph", "ekf-graph"];

/// The configurations of the UTIAS association table: (back end, strategy), the known-id
/// references (`known`, and `known-gated`, which rejects misread barcodes) and the
/// strategies that withhold the ids.
pub(crate) const UTIAS_UNKNOWN: [(&str, &str); 6] = [
    ("ekf", "known"),
    ("ekf", "known-gated"),
    ("ekf", "mahalanobis"),
    ("ekf", "jcbb"),
    ("fastslam2", "known"),
    ("fastslam2", "ml"),
];

/// The settings of the UTIAS runs with sampled association, `(name, slam run arguments)`:
/// negative evidence (`--existence`) with the view and threshold chosen on robot 2 alone,
/// with the detection probability measured on robot 2 against its ground truth, with the
/// new-landmark likelihood `--p0` chosen on robot 2, then at ten times the default particle
/// count, and last with the merge of landmarks the sensor cannot tell apart (`--merge`, its
/// gate chosen on robot 2; README).
pub(crate) const UTIAS_SAMPLED: [(&str, &[&str]); 5] = [
    ("counts", &["--existence", "4,0.45,-1"]),
    ("detection", &["--existence", "4,0.45,-1,0.59"]),
    ("detection-p0", &["--existence", "4,0.45,-1,0.59", "--p0", "1e-4"]),
    (
        "detection-p0-1000",
        &["--existence", "4,0.45,-1,0.59", "--p0", "1e-4", "--particles", "1000"],
    ),
    (
        "detection-p0-merge-1000",
        &[
            "--existence",
            "4,0.45,-1,0.59",
            "--p0",
            "1e-4",
            "--merge",
            "4",
            "--particles",
            "1000",
        ],
    ),
];

/// Key of a UTIAS run of FastSLAM 2.0 with sampled association and negative evidence.
pub(crate) fn utias_sampled_key(setting: &str, robot: usize, seed: u64) -> String {
    format!("utias-sampled/{setting}/robot{robot}/{seed}")
}

/// The particle count a setting's arguments give (`--particles N`), when not the default.
pub(crate) fn particles_of<'a>(extra: &[&'a str]) -> Option<&'a str> {
    let i = extra.iter().position(|a| *a == "--particles")?;
    extra.get(i + 1).copied()
}

/// Key of the known-id run that a sampled setting of `robot` with `particles` (`None`: the
/// default) is compared with: FastSLAM 2.0 with the same particle count (seed 0).
pub(crate) fn utias_sampled_reference_key(particles: Option<&str>, robot: usize) -> String {
    match particles {
        Some(p) => format!("utias-sampled/known-{p}/robot{robot}"),
        None => format!("utias-unknown/robot{robot}/fastslam2/known"),
    }
}

/// The settings of the UTIAS runs of the EKF's hypothesis bank, `(name, slam run arguments)`:
/// the beam width (a computing budget: 5, 10, 20) with `jcbb`, and 10 with `mahalanobis`; the
/// negative evidence and its detection probability as FastSLAM's, chosen and measured on
/// robot 2 alone; `p0` the default (chosen on the simulated `loop`). The EKF is deterministic:
/// one run per robot.
pub(crate) const UTIAS_HYPOTHESES: [(&str, &[&str]); 4] = [
    (
        "jcbb-5",
        &["--assoc", "jcbb", "--hypotheses", "5", "--existence", "4,0.45,-1,0.59"],
    ),
    (
        "jcbb-10",
        &["--assoc", "jcbb", "--hypotheses", "10", "--existence", "4,0.45,-1,0.59"],
    ),
    (
        "jcbb-20",
        &["--assoc", "jcbb", "--hypotheses", "20", "--existence", "4,0.45,-1,0.59"],
    ),
    (
        "mahalanobis-10",
        &[
            "--assoc",
            "mahalanobis",
            "--hypotheses",
            "10",
            "--existence",
            "4,0.45,-1,0.59",
        ],
    ),
];

/// The simulated worlds of the hypothesis bank's table, `(scenario, --existence)`: the
/// sensor's view (20 m all around) and detection probability as the simulator makes them
/// (`loop` reports every landmark in range, 0.99 keeping `1 - P_D` positive; `clutter`
/// misses 10%).
pub(crate) const SIM_HYPOTHESES: [(&str, &str); 2] = [("loop", "20,3.14159,-1,0.99"), ("clutter", "20,3.14159,-1,0.9")];

/// Key of a simulated run of the EKF, `bank`: with `--hypotheses 10`.
pub(crate) fn sim_hypotheses_key(scenario: &str, bank: bool, seed: u64) -> String {
    let filter = if bank { "hypotheses-10" } else { "single" };
    format!("sim-hypotheses/{scenario}/{filter}/{seed}")
}

/// Key of a UTIAS run of the EKF's hypothesis bank.
pub(crate) fn utias_hypotheses_key(setting: &str, robot: usize) -> String {
    format!("utias-hypotheses/{setting}/robot{robot}")
}

/// The decision tables of UTIAS robot 1: (README marker, key under `utias-decisions/`,
/// `slam run` arguments).
pub(crate) const UTIAS_DECISIONS: [(&str, &str, &[&str]); 4] = [
    (
        "decisions-ekf-mahalanobis",
        "ekf/mahalanobis",
        &["--backend", "ekf", "--assoc", "mahalanobis"],
    ),
    (
        "decisions-ekf-jcbb",
        "ekf/jcbb",
        &["--backend", "ekf", "--assoc", "jcbb"],
    ),
    (
        "decisions-fastslam2-ml",
        "fastslam2/ml",
        &["--backend", "fastslam2", "--assoc", "ml"],
    ),
    (
        "decisions-ekf-jcbb-hypotheses",
        "ekf/jcbb-hypotheses-10",
        &[
            "--backend",
            "ekf",
            "--assoc",
            "jcbb",
            "--hypotheses",
            "10",
            "--existence",
            "4,0.45,-1,0.59",
        ],
    ),
];

/// Victoria Park raw rows: (back end, strategy).
pub(crate) const VICTORIA_PARK: [(&str, Option<&str>); 8] = [
    ("odometry", None),
    ("ekf", Some("mahalanobis")),
    ("ekf", Some("jcbb")),
    ("fastslam1", Some("ml")),
    ("fastslam2", Some("ml")),
    ("ekf-graph", Some("mahalanobis")),
    ("ekf-graph", Some("jcbb")),
    ("graph", Some("jcbb")),
];

/// Seeds of the FastSLAM tables over seeds (Victoria Park raw, UTIAS sampled association).
pub(crate) const SEEDS: std::ops::Range<u64> = 0..10;

/// Loaded datasets with known ids, after UTIAS: (label, `--dataset` spec, data folder).
pub(crate) const OTHER_DATASETS: [(&str, &str, &str); 3] = [
    (
        "Freiburg course (331 steps, ids, no reference path)",
        "freiburg",
        "landmark_2d/freiburg_course",
    ),
    (
        "City Trees 10000 (10,000 steps, ids)",
        "city-trees",
        "landmark_2d/city_trees",
    ),
    (
        "Victoria Park iSAM (6,969 steps, ids, no reference path)",
        "victoria-park-isam",
        "landmark_2d/victoria_park",
    ),
];

/// The data folder of UTIAS MRCLAM Dataset 1's robot `robot`.
pub(crate) fn utias_folder(robot: usize) -> String {
    format!("landmark_2d/utias_mrclam/MRCLAM_Dataset1_Robot{robot}")
}

/// Key of a Victoria Park raw run of `backend` with `assoc` (`None`: the back end's default).
pub(crate) fn victoria_park_key(backend: &str, assoc: Option<&str>) -> String {
    format!("victoria-park/{backend}/{}", assoc.unwrap_or("-"))
}
