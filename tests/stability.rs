//! Stiff and extreme cases, end to end:
//! 1. the f32 GPU model (`model::gpu::evaluate`) against the f64 reference on the grid of
//!    `rrfit stability`, through the binary, and the evaluator's chunking and channels;
//! 2. fits of synthetic scenes made with `rrfit synth` from the thesis' most extreme fitted
//!    parameters: each reaches the noise floor, is finite, states its stop reason, flags
//!    parameters at bounds and reports cond(J^T J);
//! 3. bad input (malformed, empty, 10^6 rows, non-UTF-8, NaN) through every command: exit code
//!    2 and a message with file and line, no panic; interrupted runs leave no partial output;
//!    GPU failures are clear errors that suggest `--backend cpu`.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use rrfit::data::{self, SceneSelector};
use rrfit::fit::{AT_BOUND_FRACTION, FitMode, FitOptions, fit_scene};
use rrfit::gpu::GpuError;
use rrfit::model::gpu::evaluate::Evaluator;
use rrfit::model::{
    Channel, Convention, EvalPoint, Geometry, ModelKind, ModelSpec, PARAM_NAMES, ParamSpace,
    PointTerms,
};
use rrfit::search::Backend;
use rrfit::stability::Grid;
use tempfile::TempDir;

/// The target: |ln f_gpu - ln f_cpu| on the whole grid.
const TARGET_LN_F: f64 = 1e-3;
/// Away from the documented regions lavapipe measures 2.3e-5 (f32 logs of terms up to ~40 in
/// magnitude); 1e-4 leaves room for GPUs whose log/exp are less exact (Vulkan allows 3 ulp).
const ELSEWHERE_LN_F: f64 = 1e-4;
/// Two pipelines of the same kernel, specialized differently, round differently: each is
/// within ~1.1e-5 max(|ln|, 1) of the f64 reference on the grid (the logs of terms up to ~40
/// that cancel), so they agree to twice that and a margin.
const SAME_KERNEL_TOL: f32 = 3e-5;
/// The grid has to cover at least this many values (the issue asks for 10^5).
const MIN_VALUES: u64 = 100_000;
/// Noise of the synthetic scenes: sigma of ln x.
const NOISE: f64 = 0.02;
/// A perfect fit leaves delta = mean |sigma z| = sigma sqrt(2 / pi) = 0.016.
const NOISE_FLOOR: f64 = NOISE * 0.797_884_560_802_865_4;
/// The mean of 171 values of |sigma z| scatters by sigma sqrt(1 - 2/pi) / sqrt(171) = 5.8 % of
/// the floor; 15 % is 2.6 such deviations.
const NOISE_FLOOR_MARGIN: f64 = 1.15;
/// A 10^6-row file (24 MB) must be loaded or rejected within this. Measured on two shared
/// cores: 1.8-2.6 s per command (scenes, search, fit, cross, bench, each checked), up to 8 s
/// while the other tests of this file run.
const HUGE_FILE_SECONDS: f64 = 30.0;
const HEADER: &str = "material,wavelength_um,polarization,theta_i_deg,theta_s_deg,phi_s_deg,brdf";
const PARAMS: &str = "rho_d=0.05,rho_s=1.3,s=0.2,q=2,n=1.5,kappa=0.01";

fn rrfit_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rrfit"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("the rrfit binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

// ---- 1. the stability report ----

#[test]
fn stability_command_meets_its_targets_and_writes_the_report() {
    let Some(_gpu) = common::gpu() else { return };
    let dir = TempDir::new().expect("temp dir");
    let out = rrfit_in(
        dir.path(),
        &["stability", "--json", "report.json", "--out", "out"],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let text = std::fs::read_to_string(dir.path().join("report.json")).expect("report.json");
    let doc: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    for key in [
        "values",
        "nonfinite_unexpected",
        "max_abs_err_ln_f",
        "max_rel_err",
        "worst",
        "regions",
    ] {
        assert!(doc.get(key).is_some(), "key {key} missing");
    }
    for key in ["q_ss", "q_pp", "ln_d"] {
        assert!(doc["max_rel_err"][key].is_f64(), "max_rel_err.{key}");
    }
    assert!(doc["values"].as_u64().unwrap() >= MIN_VALUES);
    assert_eq!(doc["nonfinite_unexpected"], 0);
    assert_eq!(doc["nonfinite_mismatch"], 0);
    let max = doc["max_abs_err_ln_f"].as_f64().unwrap();
    assert!(max <= TARGET_LN_F, "max |ln f_gpu - ln f_cpu| = {max:e}");
    let elsewhere = doc["elsewhere"]["max_abs_err_ln_f"].as_f64().unwrap();
    assert!(
        elsewhere <= ELSEWHERE_LN_F,
        "outside the regions: {elsewhere:e}"
    );
    let regions = doc["regions"].as_array().unwrap();
    assert!(regions.len() >= 5);
    for r in regions {
        assert!(
            r["values"].as_u64().unwrap() > 0,
            "empty region {}",
            r["name"]
        );
        assert!(!r["handling"].as_str().unwrap().is_empty());
    }
    let worst = doc["worst"].as_array().unwrap();
    assert!(!worst.is_empty());
    assert!(worst[0]["theta_i_deg"].is_f64() && worst[0]["params"]["n"].is_f64());
    // --out writes the same JSON and the Markdown table.
    let md = std::fs::read_to_string(dir.path().join("out/stability.md")).expect("md");
    assert!(
        md.contains("| region |") && md.contains("n~ near 1"),
        "{md}"
    );
    assert_eq!(
        std::fs::read_to_string(dir.path().join("out/stability.json")).unwrap(),
        text
    );
}

/// The classic model's Fresnel r_p numerator (eps + 1) cos^2 td - 1 cancels in f32 for n~ near
/// 1 and td near 45 deg (0.36 in ln f); written (eps - 1) cos^2 td + cos 2td with cos 2td from
/// f64 it meets the same targets as the rr model (lavapipe: 6.0e-5, 1.3e-5 elsewhere).
#[test]
fn classic_model_meets_the_stability_targets() {
    let Some(gpu) = common::gpu() else { return };
    let ev = Evaluator::new(gpu.context()).expect("evaluator");
    let spec = ModelSpec {
        kind: ModelKind::Classic,
        convention: Convention::Thesis,
    };
    let report = rrfit::stability::run(&ev, spec, &Grid::standard()).expect("report");
    assert_eq!(report.nonfinite_unexpected, 0);
    assert_eq!(report.nonfinite_mismatch, 0);
    let max = report.max_abs_err_ln_f;
    assert!(max <= TARGET_LN_F, "max |ln f_gpu - ln f_cpu| = {max:e}");
    let elsewhere = report.elsewhere.max_abs_err_ln_f;
    assert!(
        elsewhere <= ELSEWHERE_LN_F,
        "outside the regions: {elsewhere:e}"
    );
}

#[test]
fn evaluator_chunks_and_channels_agree_with_the_reference() {
    let Some(gpu) = common::gpu() else { return };
    let ev = Evaluator::new(gpu.context()).expect("evaluator");
    let mut grid = Grid::standard();
    grid.params = grid.params.into_iter().step_by(97).collect();
    let spec = ModelSpec::default();
    // Every point in its own channel (CHANNEL = per point) against one pipeline per channel.
    let points: Vec<EvalPoint> = grid
        .geometries
        .iter()
        .enumerate()
        .map(|(i, g)| EvalPoint {
            terms: PointTerms::new(Geometry::from_degrees(g[0], g[1], g[2])),
            channel: Channel::ALL[i % 5],
            ln_x: 0.0,
        })
        .collect();
    let mixed = ev
        .evaluate(spec, None, &grid.params, &points)
        .expect("per-point channels");
    // Chunks of 3 parameter sets (whole rows of points) give the same values.
    let small = Evaluator::new(gpu.context())
        .expect("evaluator")
        .with_chunk_pairs(3 * points.len() as u64);
    let chunked = small
        .evaluate(spec, None, &grid.params, &points)
        .expect("chunked");
    assert_eq!(mixed, chunked);
    assert_eq!(mixed.len(), grid.params.len() * points.len());
    for channel in Channel::ALL {
        let one = ev
            .evaluate(spec, Some(channel), &grid.params, &points)
            .expect("one channel");
        for (k, p) in grid.params.iter().enumerate() {
            for (i, pt) in points.iter().enumerate() {
                let idx = k * points.len() + i;
                if pt.channel == channel {
                    // Specialized and per-point pipelines may round differently (the
                    // compiler folds the channel constant), never by more than f32 noise.
                    let (a, b) = (one[idx], mixed[idx]);
                    for (x, y) in [(a.ln_f, b.ln_f), (a.ln_q, b.ln_q), (a.ln_d, b.ln_d)] {
                        assert!(
                            x == y || (x - y).abs() <= SAME_KERNEL_TOL * x.abs().max(1.0),
                            "{p} {channel}: {x} vs {y}"
                        );
                    }
                }
                let want = rrfit::model::ln_f(spec, p, channel, &pt.terms);
                let got = one[idx].ln_f as f64;
                if want.is_finite() {
                    assert!(
                        (got - want).abs() <= TARGET_LN_F,
                        "{p} {channel}: {got} {want}"
                    );
                } else {
                    assert_eq!(got, want, "{p} {channel}");
                }
            }
        }
    }
    // Nothing to evaluate is not an error.
    assert!(ev.evaluate(spec, None, &[], &points).unwrap().is_empty());
}

// ---- 2. stiff fits ----

/// A stiff scene from the thesis' fitted parameters (Tables 28, 30, 31, 40, 42).
struct Stiff {
    name: &'static str,
    params: &'static str,
    channel: &'static str,
    theta_i: &'static str,
    mode: FitMode,
}

const STIFF: [Stiff; 6] = [
    Stiff {
        name: "PNT 01014 NIR pp 'all' (s = 0.001, q = 1.5)",
        params: "rho_d=0.005,rho_s=0.651,s=0.001,q=1.5,n=1.444,kappa=0.021",
        channel: "pp",
        theta_i: "20,60,75",
        mode: FitMode::All,
    },
    Stiff {
        name: "PNT 36375 NIR ss 80 deg (rho_s = 197)",
        params: "rho_d=0.123,rho_s=197.035,s=0.873,q=1.654,n=1.0,kappa=0.032",
        channel: "ss",
        theta_i: "80",
        mode: FitMode::PerAngle,
    },
    Stiff {
        name: "PNT 01014 NIR pp 75 deg (rho_s = 935.7)",
        params: "rho_d=0.004,rho_s=935.699,s=0.001,q=2.169,n=1.577,kappa=0.003",
        channel: "pp",
        theta_i: "75",
        mode: FitMode::PerAngle,
    },
    Stiff {
        name: "PNT 01006 NIR ss 20 deg (n = 99.96, kappa = 100)",
        params: "rho_d=0.384,rho_s=0.063,s=0.005,q=10,n=99.963,kappa=100",
        channel: "ss",
        theta_i: "20",
        mode: FitMode::PerAngle,
    },
    Stiff {
        name: "PNT 36495 VIS pp 85 deg",
        params: "rho_d=0.235,rho_s=1.037,s=1.403,q=1.5,n=1.0,kappa=0.068",
        channel: "pp",
        theta_i: "85",
        mode: FitMode::PerAngle,
    },
    Stiff {
        name: "PNT 36495 VIS ss 85 deg",
        params: "rho_d=0.251,rho_s=1.159,s=0.995,q=10,n=2.14,kappa=0.016",
        channel: "ss",
        theta_i: "85",
        mode: FitMode::PerAngle,
    },
];

#[test]
fn stiff_thesis_scenes_are_fitted_to_the_noise_floor() {
    let gpu = common::gpu();
    let dir = TempDir::new().expect("temp dir");
    let space = ParamSpace::default();
    let opts = FitOptions {
        candidates: 1 << 14,
        top_k: 32,
        ..Default::default()
    };
    for (i, s) in STIFF.iter().enumerate() {
        let file = format!("stiff{i}.csv");
        let noise = NOISE.to_string();
        let out = rrfit_in(
            dir.path(),
            &[
                "synth",
                "--params",
                s.params,
                "--theta-i",
                s.theta_i,
                "--channels",
                s.channel,
                "--noise",
                &noise,
                "--floor",
                "0",
                "--seed",
                &(11 + i).to_string(),
                "--out",
                &file,
            ],
        );
        assert!(out.status.success(), "{}: {}", s.name, stderr(&out));
        let ds = data::load_file(&dir.path().join(&file)).expect("synthetic data loads");
        let scene = ds.select(&SceneSelector::default()).expect("one scene");
        for backend in backends(&gpu) {
            let on = match backend {
                Backend::Cpu => "CPU search",
                Backend::Gpu(_) => "GPU search",
            };
            let name = format!("{} ({on})", s.name);
            let sf = fit_scene(
                &backend,
                &scene,
                ModelSpec::default(),
                &space,
                s.mode,
                &opts,
                &mut |_| {},
            )
            .unwrap_or_else(|e| panic!("{name}: {e}"));
            check_stiff_fit(&name, &sf, &space);
        }
    }
}

/// The search backends to fit with: the CPU twin, and the GPU where there is one.
fn backends(gpu: &Option<rrfit::search::GpuSearcher>) -> Vec<Backend<'_>> {
    let mut out = vec![Backend::Cpu];
    if let Some(g) = gpu {
        out.push(Backend::Gpu(g));
    }
    out
}

fn check_stiff_fit(name: &str, sf: &rrfit::fit::SceneFits, space: &ParamSpace) {
    assert_eq!(sf.fits.len(), 1, "{}", name);
    let f = &sf.fits[0];
    eprintln!(
        "{}: delta {:.4} (floor {NOISE_FLOOR:.4}), {}, stop {:?} after {} iterations, cond(JtJ) {:.2e}, at bounds {:?}",
        name, f.log_error, f.params, f.stop_reason, f.iterations, f.condition_jtj, f.at_bounds
    );
    assert!(
        f.log_error.is_finite() && f.log_error <= NOISE_FLOOR * NOISE_FLOOR_MARGIN,
        "{}: delta {} above the noise floor {NOISE_FLOOR}",
        name,
        f.log_error
    );
    assert!(
        f.params.to_array().iter().all(|v| v.is_finite()),
        "{}: {}",
        name,
        f.params
    );
    assert!(
        !f.condition_jtj.is_nan() && f.condition_jtj >= 1.0,
        "{}",
        name
    );
    assert!(
        f.stderr.values().flatten().all(|v| !v.is_nan()),
        "{}: {:?}",
        name,
        f.stderr
    );
    assert!(f.iterations >= 1, "{}", name);
    // Every free parameter within AT_BOUND_FRACTION of a bound is flagged, and no other.
    let v = f.params.to_array();
    let mut expect = Vec::new();
    for k in 0..6 {
        let tol = AT_BOUND_FRACTION * (space.hi[k] - space.lo[k]);
        if v[k] <= space.lo[k] + tol {
            expect.push(format!("{}=lo", PARAM_NAMES[k]));
        } else if v[k] >= space.hi[k] - tol {
            expect.push(format!("{}=hi", PARAM_NAMES[k]));
        }
    }
    assert_eq!(f.at_bounds, expect, "{}", name);
    // The JSON report states the stop reason, the bound flags and the condition number,
    // with no NaN anywhere (serde_json writes NaN as null; a null delta would hide one).
    let json = serde_json::to_value(f).expect("fit result serializes");
    assert!(
        json["stop_reason"].is_string(),
        "{}: {}",
        name,
        json["stop_reason"]
    );
    assert!(json["at_bounds"].is_array() && json["log_error"].is_f64());
    assert!(json["condition_jtj"].is_number() || f.condition_jtj.is_infinite());
}

// ---- 3. bad input ----

/// Writes the bad files of one kind into `dir`: (file name, what it is, the line the message
/// must name).
fn bad_files(dir: &Path) -> Vec<(String, &'static str, u64)> {
    let files: [(&str, &str, Vec<u8>, u64); 7] = [
        ("empty.csv", "empty", Vec::new(), 1),
        (
            "header_only.csv",
            "header without rows",
            format!("{HEADER}\n").into_bytes(),
            2,
        ),
        (
            "malformed.csv",
            "a row with 5 of 7 columns",
            format!("{HEADER}\nm,1,ss,20,10,0,0.1\nm,1,ss,20,10\n").into_bytes(),
            3,
        ),
        (
            "garbage.csv",
            "not a CSV at all",
            b"\x00\x01PK\x03\x04 zip? \n\n\"unterminated,".to_vec(),
            1,
        ),
        (
            "non_utf8.csv",
            "a non-UTF-8 angle",
            [
                format!("{HEADER}\nm,1,ss,20,10,0,0.1\nm,1,ss,2").into_bytes(),
                vec![0xff, 0xfe],
                b",11,0,0.1\n".to_vec(),
            ]
            .concat(),
            3,
        ),
        (
            "nan.csv",
            "NaN angles and values",
            format!("{HEADER}\nm,1,ss,20,10,0,0.1\nm,1,ss,20,NaN,0,nan\nm,1,ss,20,12,0,inf\n")
                .into_bytes(),
            3,
        ),
        (
            "nan_brdf.csv",
            "a NaN measurement",
            format!("{HEADER}\nm,1,ss,20,10,0,0.1\nm,1,ss,20,11,0,0.1\nm,1,ss,20,12,0,NaN\n")
                .into_bytes(),
            4,
        ),
    ];
    files
        .into_iter()
        .map(|(name, what, bytes, line)| {
            std::fs::write(dir.join(name), bytes).expect("write bad file");
            (name.to_string(), what, line)
        })
        .collect()
}

/// Every command that reads a data file, with the arguments that come before it. `eval` reads
/// only the angle columns, so a bad brdf value is no error for it.
fn commands(dir: &Path) -> Vec<(&'static str, Vec<String>)> {
    let report = dir.join("report.json").display().to_string();
    let owned = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    vec![
        ("scenes", owned(&["scenes"])),
        (
            "eval",
            owned(&["eval", "--params", PARAMS, "--polarization", "ss"]),
        ),
        (
            "search",
            owned(&["search", "--backend", "cpu", "--candidates", "64"]),
        ),
        (
            "fit",
            owned(&["fit", "--backend", "cpu", "--candidates", "64", "--quiet"]),
        ),
        ("cross", vec!["cross".to_string(), report]),
        ("bench", owned(&["bench", "--candidates", "64"])),
    ]
}

/// A small valid data set, good.csv (33 points a channel: more than 4 per free parameter, so
/// it is fitted), and the report.json of its 'all' fit, for `cross`.
fn good_report(dir: &Path) {
    let out = rrfit_in(
        dir,
        &[
            "synth",
            "--params",
            PARAMS,
            "--theta-i",
            "30",
            "--theta-s",
            "-80:80:5",
            "--channels",
            "ss,pp",
            "--out",
            "good.csv",
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let out = rrfit_in(
        dir,
        &[
            "fit",
            "good.csv",
            "--polarization",
            "ss",
            "--mode",
            "all",
            "--backend",
            "cpu",
            "--candidates",
            "64",
            "--top-k",
            "2",
            "--quiet",
            "--json",
            "report.json",
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out));
}

fn assert_input_error(o: &Output, what: &str, file: &str, line: u64) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(2), "{what}: {err}");
    assert!(!err.contains("panicked"), "{what}: {err}");
    let located = format!("{file}:{line}");
    assert!(
        err.contains(&located),
        "{what}: the message does not name {located}: {err}"
    );
    assert_eq!(
        err.trim_end().lines().count(),
        1,
        "{what}: one message: {err}"
    );
}

#[test]
fn every_command_rejects_bad_files_with_file_and_line() {
    let dir = TempDir::new().expect("temp dir");
    good_report(dir.path());
    let files = bad_files(dir.path());
    for (cmd, args) in commands(dir.path()) {
        for (file, what, line) in &files {
            if cmd == "eval" && *file == "nan_brdf.csv" {
                continue;
            }
            let mut a: Vec<&str> = args.iter().map(String::as_str).collect();
            a.push(file);
            let o = rrfit_in(dir.path(), &a);
            assert_input_error(&o, &format!("{cmd} on {what}"), file, *line);
        }
    }
    // The same bad bytes as a fit report for `cross`.
    for (file, what, _) in &files {
        let o = rrfit_in(dir.path(), &["cross", file, "good.csv"]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "cross report {what}: {err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(err.contains(file.as_str()), "cross report {what}: {err}");
    }
    let trunc = dir.path().join("truncated.json");
    std::fs::write(&trunc, "{\n  \"scene\": {\n    \"material\": ").unwrap();
    let o = rrfit_in(dir.path(), &["cross", "truncated.json", "good.csv"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("truncated.json: line 3"), "{err}");
    // `synth` reads no file: its output folder must exist (an output that cannot be written
    // is exit 1, docs/CLI.md's "anything else", found before the work).
    let o = rrfit_in(
        dir.path(),
        &["synth", "--params", PARAMS, "--out", "missing/x.csv"],
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("found before the work started"),
        "{}",
        stderr(&o)
    );
    assert!(stderr(&o).contains("missing"), "{}", stderr(&o));
    // A missing file is named.
    let o = rrfit_in(dir.path(), &["scenes", "nowhere.csv"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("nowhere.csv"), "{}", stderr(&o));
}

/// A data file of `rows` valid rows (10 incident angles, 100,000 scatter angles each), then
/// `tail`.
fn huge_file(rows: usize, tail: &str) -> Vec<u8> {
    let mut text = String::with_capacity(rows * 26 + 100);
    text.push_str(HEADER);
    text.push('\n');
    for k in 0..rows {
        let ti = 20 + 5 * (k / 100_000);
        let ts = -85.0 + (k % 100_000) as f64 * 0.0017;
        text.push_str(&format!("m,1,ss,{ti},{ts:.4},0,0.1\n"));
    }
    text.push_str(tail);
    text.into_bytes()
}

#[test]
fn a_million_rows_load_quickly_and_a_bad_last_row_is_found() {
    const ROWS: usize = 1_000_000;
    let dir = TempDir::new().expect("temp dir");
    std::fs::write(dir.path().join("huge.csv"), huge_file(ROWS, "")).expect("write");
    let t = Instant::now();
    let o = rrfit_in(dir.path(), &["scenes", "huge.csv"]);
    let load_s = t.elapsed().as_secs_f64();
    assert!(o.status.success(), "{}", stderr(&o));
    let summary = String::from_utf8_lossy(&o.stdout);
    assert!(summary.contains("1000000 rows"), "{summary}");
    assert!(load_s < HUGE_FILE_SECONDS, "10^6 rows took {load_s:.1} s");
    eprintln!("scenes on 10^6 rows: {load_s:.2} s");
    // The same rows with a NaN in the last one: the whole file is read and the line named.
    // (Every command loads files through `data::load_file`, and each run here is a full load
    // of 24 MB, so `fit` stands for all of them; the small bad files of
    // `every_command_rejects_bad_files_with_file_and_line` go through each command.)
    std::fs::write(
        dir.path().join("huge_nan.csv"),
        huge_file(ROWS, "m,1,ss,20,89,0,nan\n"),
    )
    .expect("write");
    let line = ROWS as u64 + 2;
    let t = Instant::now();
    let o = rrfit_in(
        dir.path(),
        &["fit", "--backend", "cpu", "--quiet", "huge_nan.csv"],
    );
    let s = t.elapsed().as_secs_f64();
    assert_input_error(&o, "fit on 10^6 rows", "huge_nan.csv", line);
    assert!(s < HUGE_FILE_SECONDS, "fit: {s:.1} s");
    eprintln!("fit rejects line {line} of a 10^6-row file: {s:.2} s");
}

#[test]
fn an_interrupted_run_leaves_the_old_output_whole() {
    let dir = TempDir::new().expect("temp dir");
    good_report(dir.path());
    let before = std::fs::read(dir.path().join("report.json")).unwrap();
    // A fit that runs for many seconds, killed while it works: its output is written only at
    // the end, by a rename, so report.json is the old one, whole, and nothing else is left.
    let mut child = Command::new(env!("CARGO_BIN_EXE_rrfit"))
        .args([
            "fit",
            "good.csv",
            "--polarization",
            "ss",
            "--backend",
            "cpu",
            "--candidates",
            "1073741824",
            "--quiet",
            "--json",
            "report.json",
            "--out",
            "out",
        ])
        .current_dir(dir.path())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn rrfit");
    std::thread::sleep(Duration::from_millis(1500));
    assert!(
        child.try_wait().expect("child status").is_none(),
        "the fit ended too soon"
    );
    child.kill().expect("kill");
    let _ = child.wait();
    assert_eq!(
        std::fs::read(dir.path().join("report.json")).unwrap(),
        before
    );
    let names: Vec<PathBuf> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert!(
        names.iter().all(|p| {
            let n = p.file_name().unwrap().to_string_lossy();
            !n.starts_with(".rrfit-") && n != "out"
        }),
        "{names:?}"
    );
}

#[test]
fn gpu_failures_are_clear_errors_that_suggest_the_cpu_backend() {
    let errors = [
        GpuError::NoAdapter(String::new()),
        GpuError::Device {
            adapter: "llvmpipe".into(),
            message: "lost".into(),
        },
        GpuError::Validation {
            what: "pipeline".into(),
            message: "bad".into(),
        },
        GpuError::OutOfMemory {
            what: "buffer".into(),
        },
        GpuError::DeviceLost("timeout".into()),
        GpuError::Readback("map failed".into()),
    ];
    for e in errors {
        assert!(e.to_string().contains("--backend cpu"), "{e}");
    }
    // A real validation error, caught by the error scopes: a broken shader module.
    let Some(gpu) = common::gpu() else { return };
    let ctx = gpu.context();
    let r = ctx.scoped("shader module broken.wgsl", || {
        ctx.device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some("broken.wgsl"),
                source: wgpu::ShaderSource::Wgsl("fn f() -> f32 { return 1u; }".into()),
            })
    });
    match r {
        Err(e @ GpuError::Validation { .. }) => {
            let msg = e.to_string();
            assert!(
                msg.contains("broken.wgsl") && msg.contains("--backend cpu"),
                "{msg}"
            );
        }
        Err(e) => panic!("expected a validation error, got {e}"),
        Ok(_) => panic!("a broken shader was accepted"),
    }
    // The context is still usable afterwards.
    assert!(Evaluator::new(ctx).is_ok());
}
