//! `slam optimize` and `slam replay` driven as a user would: the binary on the public g2o
//! files, its JSON summary checked against the data README's reference chi2 values
//! (section 3.2). `replay` feeds a pose graph pose by pose through the incremental
//! smoother; its timing is reported by the command and in the README, never asserted.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

use slam::datasets::dataset_path;

fn optimize(args: &[&str]) -> (bool, String, String) {
    slam_command("optimize", args)
}

fn replay(args: &[&str]) -> (bool, String, String) {
    slam_command("replay", args)
}

/// `slam COMMAND ARGS...`: success, stdout, stderr.
fn slam_command(command: &str, args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_slam"))
        .arg(command)
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

fn last_json(stdout: &str) -> serde_json::Value {
    serde_json::from_str(stdout.lines().last().unwrap()).unwrap()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b
}

/// The path of a data file, or `None` after printing why it is skipped.
fn data(file: &str) -> Option<String> {
    match dataset_path(file) {
        Ok(p) => Some(p.to_str().unwrap().to_string()),
        Err(reason) => {
            println!("skipping: {reason}");
            None
        }
    }
}

#[test]
fn sphere2500_reaches_the_reference_chi2_and_writes_g2o_and_tum() {
    let Some(file) = data("pose_graph_3d/sphere2500.g2o") else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("slam-sphere-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (g2o, tum, plot) = (dir.join("out.g2o"), dir.join("out.tum"), dir.join("plot.svg"));
    let (ok, stdout, stderr) = optimize(&[
        &file,
        "--json",
        "--out",
        g2o.to_str().unwrap(),
        "--out-tum",
        tum.to_str().unwrap(),
        "--plot",
        plot.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    let svg = std::fs::read_to_string(&plot).unwrap();
    assert!(
        svg.contains("(x-y projection)") && svg.contains(">optimized<"),
        "{}",
        &svg[..600]
    );
    let j = last_json(&stdout);
    assert_eq!(j["vertices"], 2500);
    assert_eq!(j["edges"], 4949);
    assert_eq!(j["format"], "g2o");
    assert!(rel(j["initial_chi2"].as_f64().unwrap(), 2547810.8990) < 1e-6, "{j}");
    assert!(rel(j["final_chi2"].as_f64().unwrap(), 727.149667) < 1e-6, "{j}");
    // The written graph reads back at the optimum, and the TUM file has a line per pose.
    let (ok, stdout, stderr) = optimize(&[g2o.to_str().unwrap(), "--max-iterations", "0", "--json"]);
    assert!(ok, "{stderr}");
    assert!(rel(last_json(&stdout)["initial_chi2"].as_f64().unwrap(), 727.149667) < 1e-6);
    let text = std::fs::read_to_string(&tum).unwrap();
    assert_eq!(text.lines().count(), 2500);
    assert!(text.lines().all(|l| l.split_whitespace().count() == 8));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn marginals_are_written_for_every_free_variable() {
    let Some(file) = data("pose_graph_2d/intel.g2o") else {
        return;
    };
    let out = std::env::temp_dir().join(format!("slam-marginals-{}.txt", std::process::id()));
    let (ok, stdout, stderr) = optimize(&[&file, "--marginals", out.to_str().unwrap()]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("(1727 marginal covariances)"), "{stdout}");
    let text = std::fs::read_to_string(&out).unwrap();
    std::fs::remove_file(&out).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[0].starts_with('#'));
    // The first pose anchors the gauge and has no marginal; every other pose has one.
    assert_eq!(lines.len(), 1 + 1727);
    assert!(lines[1].starts_with("pose 1 3 "), "{}", lines[1]);
    for line in &lines[1..] {
        let f: Vec<&str> = line.split_whitespace().collect();
        assert_eq!(f.len(), 3 + 6, "{line}");
        let c: Vec<f64> = f[3..].iter().map(|v| v.parse().unwrap()).collect();
        // The upper triangle of a 3x3 SPD matrix: positive diagonal, positive determinant.
        let (c11, c12, c13, c22, c23, c33) = (c[0], c[1], c[2], c[3], c[4], c[5]);
        let det = c11 * (c22 * c33 - c23 * c23) - c12 * (c12 * c33 - c23 * c13) + c13 * (c12 * c23 - c22 * c13);
        assert!(c11 > 0.0 && c22 > 0.0 && c33 > 0.0 && det > 0.0, "{line}");
    }
}

#[test]
fn torus3d_with_chordal_initialization_reaches_the_global_minimum() {
    let Some(file) = data("pose_graph_3d/torus3D.g2o") else {
        return;
    };
    let (ok, stdout, stderr) = optimize(&[&file, "--init", "chordal", "--json"]);
    assert!(ok, "{stderr}");
    let j = last_json(&stdout);
    assert!(rel(j["final_chi2"].as_f64().unwrap(), 14574.7464) < 1e-6, "{j}");
    assert_eq!(j["converged"], true);
}

#[test]
fn cubicle_is_refused_with_the_edge_line_and_repaired_on_request() {
    let Some(file) = data("pose_graph_3d/cubicle.g2o") else {
        return;
    };
    let (ok, _, stderr) = optimize(&[&file, "--json"]);
    assert!(!ok);
    // The first indefinite edge is on line 5753 (the first edge after 5750 vertices... and
    // two earlier edges whose information is definite).
    assert!(
        stderr.contains("cubicle.g2o:5753: information matrix is not positive definite")
            && stderr.contains("smallest eigenvalue -1.57"),
        "{stderr}"
    );
    let (ok, stdout, stderr) = optimize(&[
        &file,
        "--repair-information",
        "nearest-spd",
        "--init",
        "chordal",
        "--json",
    ]);
    assert!(ok, "{stderr}");
    let j = last_json(&stdout);
    // README 1.2: 5021 of the 16869 edges are indefinite.
    assert_eq!(j["repaired_information"], 5021);
    assert!(stderr.contains("repaired 5021 information matri(ces)"), "{stderr}");
    assert!(j["final_chi2"].as_f64().unwrap().is_finite());
}

#[test]
fn a_file_mixing_2d_and_3d_records_is_refused_naming_both_lines() {
    let path = std::env::temp_dir().join(format!("slam-mixed-{}.g2o", std::process::id()));
    std::fs::write(&path, "VERTEX_SE2 0 0 0 0\nVERTEX_SE3:QUAT 1 0 0 0 0 0 0 1\n").unwrap();
    let (ok, _, stderr) = optimize(&[path.to_str().unwrap()]);
    std::fs::remove_file(&path).unwrap();
    assert!(!ok);
    assert!(
        stderr.contains(
            ":2: VERTEX_SE3:QUAT is a 3-D record, but the file started with 2-D records (VERTEX_SE2 at line 1)"
        ),
        "{stderr}"
    );
}

/// `--json`: standard output holds the JSON object alone; the iteration table, the gauge and
/// the summary line go to standard error, and without `--json` to standard output.
#[test]
fn json_output_is_the_json_object_alone() {
    let path = std::env::temp_dir().join(format!("slam-json-only-{}.g2o", std::process::id()));
    let g2o = "VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1.1 0 0\nVERTEX_SE2 2 2.0 0.1 0\n\
               EDGE_SE2 0 1 1 0 0 100 0 0 100 0 100\nEDGE_SE2 1 2 1 0 0 100 0 0 100 0 100\n";
    std::fs::write(&path, g2o).unwrap();
    let (ok, stdout, stderr) = optimize(&[path.to_str().unwrap(), "--json"]);
    assert!(ok, "{stderr}");
    assert_eq!(stdout.lines().count(), 1, "{stdout}");
    let json = last_json(&stdout);
    assert!(json["final_chi2"].as_f64().unwrap() < 1e-9, "{json}");
    assert!(stderr.contains("iter") && stderr.contains("gauge:"), "{stderr}");
    let (ok, stdout, _) = optimize(&[path.to_str().unwrap()]);
    std::fs::remove_file(&path).unwrap();
    assert!(ok && stdout.contains("iter") && stdout.contains("chi2"), "{stdout}");
}

#[test]
fn chord_steps_are_counted_and_reach_the_same_optimum() {
    let Some(file) = data("pose_graph_2d/intel.g2o") else {
        return;
    };
    let run = |extra: &[&str]| {
        let mut args = vec![file.as_str(), "--json"];
        args.extend_from_slice(extra);
        let (ok, stdout, stderr) = optimize(&args);
        assert!(ok, "{stderr}");
        (last_json(&stdout), stderr)
    };
    let (reused, log) = run(&["--reuse-factor"]);
    let (factored, _) = run(&[]);
    // intel at the default rule: 5 iterations, the 3rd and the 5th on the last factor.
    assert!(reused["reused_factor_iterations"].as_u64().unwrap() >= 1, "{reused}");
    assert!(log.contains(" kept "), "{log}");
    assert_eq!(factored["reused_factor_iterations"], 0, "{factored}");
    let (a, b) = (
        reused["final_chi2"].as_f64().unwrap(),
        factored["final_chi2"].as_f64().unwrap(),
    );
    assert!(rel(a, 45.004696) < 1e-6 && rel(a, b) < 1e-9, "{a} and {b}");
}

#[test]
fn formats_are_detected_by_content_and_can_be_forced() {
    let Some(file) = data("landmark_2d/city_trees/cityTrees10000.txt") else {
        return;
    };
    let (ok, stdout, stderr) = optimize(&[&file, "--max-iterations", "0", "--json"]);
    assert!(ok, "{stderr}");
    assert_eq!(last_json(&stdout)["format"], "isam");
    let (ok, _, stderr) = optimize(&[&file, "--format", "g2o"]);
    assert!(!ok);
    assert!(stderr.contains("unsupported tags"), "{stderr}");
}

#[test]
fn mit_chordal_initialization_escapes_the_local_minimum() {
    let path = match dataset_path("pose_graph_2d/MIT.g2o") {
        Ok(p) => p,
        Err(reason) => {
            println!("skipping: {reason}");
            return;
        }
    };
    let file = path.to_str().unwrap();
    let (ok, stdout, stderr) = optimize(&[file, "--json"]);
    assert!(ok, "{stderr}");
    let from_file = last_json(&stdout);
    assert_eq!(from_file["vertices"], 808);
    assert_eq!(from_file["edges"], 827);
    assert!(rel(from_file["initial_chi2"].as_f64().unwrap(), 4414181662.5) < 1e-6);
    // File-initialized LM stops in the local minimum near 770.66 (README 3.2, 3.4).
    let local = from_file["final_chi2"].as_f64().unwrap();
    assert!(rel(local, 770.66350) < 1e-4, "{local}");

    let (ok, stdout, stderr) = optimize(&[file, "--init", "chordal", "--json"]);
    assert!(ok, "{stderr}");
    let chordal = last_json(&stdout);
    let global = chordal["final_chi2"].as_f64().unwrap();
    assert!(rel(global, 41.1632688) < 1e-6, "{global}");
    assert_eq!(chordal["converged"], true);
    assert!(chordal["iterations"].as_u64().unwrap() >= 1);
    assert!(chordal["solve_seconds"].as_f64().unwrap() > 0.0);
    // With --json the iteration log goes to stderr and stdout is the JSON line alone.
    assert!(stderr.contains("lambda") && stdout.lines().count() == 1, "{stdout}");
}

#[test]
fn manhattan_without_vertices_is_initialized_by_odometry() {
    let path = match dataset_path("pose_graph_2d/manhattan.g2o") {
        Ok(p) => p,
        Err(reason) => {
            println!("skipping: {reason}");
            return;
        }
    };
    let (ok, stdout, stderr) = optimize(&[path.to_str().unwrap(), "--solver", "gn", "--json"]);
    assert!(ok, "{stderr}");
    let j = last_json(&stdout);
    assert!(stderr.contains("initialised by composing odometry"), "{stderr}");
    assert_eq!(j["vertices"], 3500);
    assert!(rel(j["final_chi2"].as_f64().unwrap(), 3549.03680) < 1e-6, "{j}");
}

#[test]
fn written_result_reads_back_at_the_optimum() {
    let path = match dataset_path("pose_graph_2d/intel.g2o") {
        Ok(p) => p,
        Err(reason) => {
            println!("skipping: {reason}");
            return;
        }
    };
    let out = std::env::temp_dir().join(format!("slam-graph-cli-{}.g2o", std::process::id()));
    let (ok, _, stderr) = optimize(&[path.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(ok, "{stderr}");
    let back = slam::graph::io::g2o::read(&out).unwrap();
    let chi2 = back.graph.chi2(&back.values).unwrap();
    assert!(rel(chi2, 45.0046958) < 1e-6, "{chi2}");
    std::fs::remove_file(&out).unwrap();
}

#[test]
fn an_output_over_the_input_is_refused_and_a_failed_write_keeps_the_old_file() {
    let dir = std::env::temp_dir().join(format!("slam-overwrite-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let input = dir.join("in.g2o");
    let text = "VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1.1 0 0\nEDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\n";
    std::fs::write(&input, text).unwrap();
    for flag in ["--out", "--out-tum"] {
        let (ok, _, stderr) = optimize(&[input.to_str().unwrap(), flag, input.to_str().unwrap()]);
        assert!(!ok && stderr.contains("would overwrite the input"), "{stderr}");
        assert_eq!(std::fs::read_to_string(&input).unwrap(), text);
    }
    // An output into a folder that does not exist fails without creating anything.
    let missing = dir.join("no-such-folder").join("out.g2o");
    let (ok, _, stderr) = optimize(&[input.to_str().unwrap(), "--out", missing.to_str().unwrap()]);
    assert!(!ok && stderr.contains("out.g2o"), "{stderr}");
    // A good write leaves no temporary file next to the output.
    let out = dir.join("out.g2o");
    let (ok, _, stderr) = optimize(&[input.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(ok, "{stderr}");
    let names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `--rejected`: the factors GNC rejects on intel with 10% random outlier loop closures are
/// exactly the outliers `slam outliers` added, each named by its line in the input.
#[test]
fn gnc_writes_the_rejected_edges_with_their_input_lines() {
    let Some(file) = data("pose_graph_2d/intel.g2o") else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("slam-rejected-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (noisy, indices, rejected) = (dir.join("noisy.g2o"), dir.join("indices.txt"), dir.join("rejected.txt"));
    let out = Command::new(env!("CARGO_BIN_EXE_slam"))
        .args(["outliers", &file, "--fraction", "0.1", "--seed", "1", "--out"])
        .arg(&noisy)
        .arg("--indices")
        .arg(&indices)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (svg, png) = (dir.join("plot.svg"), dir.join("plot.png"));
    let (ok, _, stderr) = optimize(&[
        noisy.to_str().unwrap(),
        "--robust",
        "gnc",
        "--rejected",
        rejected.to_str().unwrap(),
        "--plot",
        svg.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    // The plot draws the 79 rejected edges in red, apart from the loop closures kept.
    let plot = std::fs::read_to_string(&svg).unwrap();
    assert!(plot.contains(">rejected by GNC (79)<"), "{}", &plot[..400]);
    assert_eq!(plot.matches(r##"stroke="#e02020""##).count(), 79 + 1);
    let (ok, _, stderr) = optimize(&[
        noisy.to_str().unwrap(),
        "--robust",
        "gnc",
        "--plot",
        png.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    let image = slam::sim::export::png::tiny_skia::Pixmap::decode_png(&std::fs::read(&png).unwrap()).unwrap();
    let red = image
        .pixels()
        .iter()
        .filter(|p| p.red() > 180 && p.green() < 120 && p.blue() < 120)
        .count();
    assert!(red > 1000, "{red} red pixels in the PNG");
    // The input line of every edge, by edge index.
    let text = std::fs::read_to_string(&noisy).unwrap();
    let edge_lines: Vec<usize> = (1..)
        .zip(text.lines())
        .filter(|(_, l)| l.starts_with("EDGE"))
        .map(|(n, _)| n)
        .collect();
    let mut expected: Vec<usize> = std::fs::read_to_string(&indices)
        .unwrap()
        .lines()
        .map(|l| edge_lines[l.trim().parse::<usize>().unwrap()])
        .collect();
    let mut written: Vec<usize> = std::fs::read_to_string(&rejected)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            let fields: Vec<&str> = l.split_whitespace().collect();
            assert_eq!(fields.len(), 4, "{l}");
            assert!(
                fields[1].starts_with("pose:") && fields[3].parse::<f64>().unwrap() < 0.5,
                "{l}"
            );
            fields[0].parse().unwrap()
        })
        .collect();
    std::fs::remove_dir_all(&dir).unwrap();
    expected.sort_unstable();
    written.sort_unstable();
    assert_eq!(written.len(), 79);
    assert_eq!(written, expected);
    let (ok, _, stderr) = optimize(&[&file, "--rejected", "/tmp/never.txt"]);
    assert!(!ok && stderr.contains("needs --robust gnc"), "{stderr}");
}

#[test]
fn bad_input_fails_with_a_message_not_a_panic() {
    let dir = std::env::temp_dir().join(format!("slam-graph-cli-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.g2o");
    std::fs::write(
        &bad,
        "VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1 0 0\nEDGE_SE2 0 1 1 0 0 1 0 0 -1 0 1\n",
    )
    .unwrap();
    let (ok, _, stderr) = optimize(&[bad.to_str().unwrap()]);
    assert!(!ok);
    assert!(
        stderr.contains("bad.g2o:3:") && stderr.contains("not positive definite"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    let (ok, _, stderr) = optimize(&[dir.join("missing.g2o").to_str().unwrap()]);
    assert!(!ok && stderr.contains("missing.g2o"), "{stderr}");
    let (ok, _, stderr) = optimize(&[bad.to_str().unwrap(), "--robust", "huber:-2"]);
    assert!(!ok && stderr.contains("robust"), "{stderr}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Replay `file` and check its steps and its chi2 against the batch optimum `reference`:
/// never below it (beyond round-off) and within 0.5% above it.
fn check(file: &str, steps: u64, reference: f64) {
    let Some(path) = data(file) else {
        return;
    };
    let (ok, stdout, stderr) = replay(&[&path, "--json"]);
    assert!(ok, "{stderr}");
    let json: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    let chi2 = json["chi2"].as_f64().unwrap();
    println!("{file}: chi2 {chi2} (optimum {reference}), {} s", json["total_s"]);
    assert_eq!(json["steps"].as_u64(), Some(steps));
    assert!(
        chi2 >= reference * (1.0 - 1e-9) && chi2 <= reference * 1.005,
        "{file}: chi2 {chi2} vs {reference}"
    );
    for key in ["total_s", "max_step_s", "p99_step_s", "growth_last_first_tenth"] {
        assert!(json[key].as_f64().is_some_and(f64::is_finite), "{key}");
    }
}

#[test]
fn intel_ends_within_half_a_percent_of_the_batch_optimum() {
    check("pose_graph_2d/intel.g2o", 1728, 45.0046958);
}

#[test]
fn step_times_list_every_update_and_sum_to_the_total() {
    let Some(path) = data("pose_graph_2d/intel.g2o") else {
        return;
    };
    let csv = std::env::temp_dir().join(format!("slam-replay-steps-{}.csv", std::process::id()));
    let (ok, stdout, stderr) = replay(&[&path, "--json", "--step-times", csv.to_str().unwrap()]);
    assert!(ok, "{stderr}");
    let json: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    let text = std::fs::read_to_string(&csv).unwrap();
    std::fs::remove_file(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("step,seconds,factors,relinearized,reeliminated,back_substituted")
    );
    let rows: Vec<(usize, f64, [usize; 4])> = lines
        .map(|l| {
            let mut cells = l.split(',');
            let k = cells.next().unwrap().parse().unwrap();
            let s = cells.next().unwrap().parse().unwrap();
            let counts: Vec<usize> = cells.map(|c| c.parse().unwrap()).collect();
            (k, s, counts.try_into().unwrap())
        })
        .collect();
    assert_eq!(rows.len(), 1728);
    assert!(
        rows.iter()
            .enumerate()
            .all(|(i, &(k, s, _))| k == i && s.is_finite() && s > 0.0)
    );
    let (sum, max) = rows.iter().fold((0.0, 0.0_f64), |(t, m), &(_, s, _)| (t + s, m.max(s)));
    let total = json["total_s"].as_f64().unwrap();
    assert!((sum - total).abs() <= 1e-9 * total, "sum {sum} vs total {total}");
    assert_eq!(max, json["max_step_s"].as_f64().unwrap());
    // The counts: every edge of the file once, plus the prior the replay adds on the first
    // pose; the per-update counts sum to the report's totals.
    let column = |c: usize| rows.iter().map(|r| r.2[c]).sum::<usize>();
    let edges = std::fs::read_to_string(&path)
        .unwrap()
        .lines()
        .filter(|l| l.starts_with("EDGE"))
        .count();
    assert_eq!(column(0), edges + 1);
    assert_eq!(column(1) as u64, json["relinearized"].as_u64().unwrap());
    assert_eq!(column(2) as u64, json["reeliminated"].as_u64().unwrap());
    assert!(json["odometry_growth_last_first_tenth"].as_f64().unwrap().is_finite());
}

#[test]
fn m3500_ends_within_half_a_percent_of_the_batch_optimum() {
    check("pose_graph_2d/M3500.g2o", 3500, 137.912951);
}

#[test]
#[ignore = "about a minute in release; run with --include-ignored"]
fn ais2klinik_and_sphere2500_end_within_half_a_percent_of_the_batch_optimum() {
    check("pose_graph_2d/ais2klinik.g2o", 15115, 172.815579);
    check("pose_graph_3d/sphere2500.g2o", 2500, 727.149667);
}

#[test]
fn a_landmark_graph_is_refused_naming_the_variable() {
    let path = std::env::temp_dir().join(format!("slam-replay-landmarks-{}.g2o", std::process::id()));
    std::fs::write(
        &path,
        "VERTEX_SE2 0 0 0 0\nVERTEX_XY 1 1 0\nEDGE_SE2_XY 0 1 1 0 1 0 1\n",
    )
    .unwrap();
    let (ok, _, stderr) = replay(&[path.to_str().unwrap()]);
    std::fs::remove_file(&path).unwrap();
    assert!(!ok);
    assert!(
        stderr.contains("replay takes pose graphs") && stderr.contains("landmark 1"),
        "{stderr}"
    );
}

/// A 2-D pose graph of `n` poses around a circle of radius 10 m, its vertices at dead
/// reckoning with a 0.05 rad heading bias per step (so the loop closures pull them far), the
/// odometry exact, loop closures from pose 0 to every fifth pose, and one wrong loop
/// closure (8 m off).
fn biased_circle(n: usize) -> String {
    let step = std::f64::consts::TAU / n as f64;
    let chord = 2.0 * 10.0 * (step / 2.0).sin();
    let mut text = String::new();
    let (mut x, mut y, mut theta) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..n {
        text.push_str(&format!("VERTEX_SE2 {i} {x} {y} {theta}\n"));
        x += chord * theta.cos();
        y += chord * theta.sin();
        theta += step + 0.05;
    }
    let info = "100 0 0 100 0 1000";
    for i in 1..n {
        text.push_str(&format!("EDGE_SE2 {} {i} {chord} 0 {step} {info}\n", i - 1));
    }
    // The truth: pose i at angle i * step on the circle, heading tangent.
    let truth = |i: usize| {
        let a = i as f64 * step;
        (10.0 * a.sin(), 10.0 * (1.0 - a.cos()), a)
    };
    for j in (5..n).step_by(5) {
        let ((x0, y0, t0), (xj, yj, tj)) = (truth(0), truth(j));
        let (dx, dy) = (xj - x0, yj - y0);
        let (c, s) = (t0.cos(), t0.sin());
        let dt = (tj - t0).sin().atan2((tj - t0).cos());
        text.push_str(&format!(
            "EDGE_SE2 0 {j} {} {} {dt} {info}\n",
            c * dx + s * dy,
            -s * dx + c * dy
        ));
    }
    text.push_str(&format!("EDGE_SE2 3 {} 8 8 0 {info}\n", n / 2));
    text
}

/// `slam optimize ARGS...`: the exit status, and stdout followed by stderr.
fn optimize_status(args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_slam"))
        .arg("optimize")
        .args(args)
        .output()
        .unwrap();
    let text = [out.stdout, out.stderr].concat();
    (out.status.code(), String::from_utf8(text).unwrap())
}

#[test]
fn a_run_that_does_not_converge_exits_with_status_3_unless_allowed() {
    let dir = std::env::temp_dir().join(format!("slam-unconverged-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (file, out) = (dir.join("circle.g2o"), dir.join("out.g2o"));
    std::fs::write(&file, biased_circle(40)).unwrap();
    let (file, out) = (file.to_str().unwrap(), out.to_str().unwrap());
    for solver in ["gn", "lm"] {
        // Converged with the default cap: status 0.
        let (status, stderr) = optimize_status(&[file, "--solver", solver, "-q"]);
        assert_eq!(status, Some(0), "{solver}: {stderr}");
        // One iteration is not enough: status 3, the reason, and the output still written.
        let _ = std::fs::remove_file(out);
        let (status, stderr) = optimize_status(&[file, "--solver", solver, "--max-iterations", "1", "--out", out]);
        assert_eq!(status, Some(3), "{solver}: {stderr}");
        assert!(
            stderr.contains("not converged: iteration cap reached after 1 iterations"),
            "{stderr}"
        );
        assert!(std::fs::read_to_string(out).unwrap().contains("EDGE_SE2"));
        let (status, stderr) =
            optimize_status(&[file, "--solver", solver, "--max-iterations", "1", "--allow-unconverged"]);
        assert_eq!(status, Some(0), "{solver}: {stderr}");
    }
    // GNC: --max-iterations caps its least-squares solves too (and its outer loop: the
    // unit test `the_outer_cap_ends_gnc_unconverged`); with the default cap it converges and
    // rejects the wrong loop closure.
    let (status, stderr) = optimize_status(&[file, "--robust", "gnc", "--max-iterations", "2"]);
    assert_eq!(status, Some(3), "{stderr}");
    let (status, stderr) = optimize_status(&[file, "--robust", "gnc"]);
    assert!(
        stderr.contains("1 of 8 robustified factors classified outliers"),
        "{stderr}"
    );
    assert_eq!(status, Some(0), "{stderr}");
    std::fs::remove_dir_all(&dir).unwrap();
}
