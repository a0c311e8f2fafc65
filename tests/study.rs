//! `rrfit study`: a file with several materials, a file the loader rejects and fits that cannot
//! start, checked against single `rrfit fit` / cross-term runs with the same seed and options.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use rrfit::data::{self, SceneSelector, parse_bytes};
use rrfit::fit::{FitMode, FitOptions, fit_scene};
use rrfit::model::{Channel, ModelSpec, ParamSpace};
use rrfit::report::cross::cross_table;
use rrfit::report::json::Report;
use rrfit::search::Backend;
use rrfit::study::tables::{COMPARISON_ANGLE_DEG, cross_terms_table};
use rrfit::study::{
    Inputs, Progress, StudyError, StudyOptions, Truncation, load_inputs, plan_study, run_study,
};
use serde_json::Value;

/// Small fits keep the test quick; the fits are deterministic for a seed, backend and options,
/// so the study and the single runs must agree exactly whatever the size.
const CANDIDATES: &str = "4096";
const TOP_K: &str = "8";

fn rrfit(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rrfit"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("rrfit runs")
}

fn path_str(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// The data rows of a bundled file at the given incident angles, optionally renamed and without
/// some channels.
fn rows(file: &str, theta_i: &[&str], rename: Option<&str>, drop: &[&str]) -> Vec<String> {
    let text = std::fs::read_to_string(common::data_path(file)).expect("bundled data");
    text.lines()
        .skip(1)
        .filter(|l| {
            let f: Vec<&str> = l.split(',').collect();
            theta_i.contains(&f[3]) && !drop.contains(&f[2])
        })
        .map(|l| match rename {
            Some(m) => {
                let (_, rest) = l.split_once(',').expect("row");
                format!("{m},{rest}")
            }
            None => l.to_string(),
        })
        .collect()
}

fn write_csv(dir: &Path, name: &str, rows: &[String]) -> PathBuf {
    let mut text = format!("{}\n", data::HEADER);
    for r in rows {
        text.push_str(r);
        text.push('\n');
    }
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write csv");
    p
}

/// Three materials in one file: glossy paint (ss, pp, unpolarized), the rough dielectric, and
/// the glossy paint again without unpolarized data; incident angles 20 and 60.
fn several_materials(dir: &Path) -> PathBuf {
    let mut all = rows("glossy_paint_rr_abc.csv", &["20", "60"], None, &[]);
    all.extend(rows(
        "rough_dielectric_facet_cauchy.csv",
        &["20", "60"],
        None,
        &[],
    ));
    all.extend(rows(
        "glossy_paint_rr_abc.csv",
        &["20", "60"],
        Some("glossy without unp"),
        &["unpolarized"],
    ));
    write_csv(dir, "several.csv", &all)
}

fn scene_json<'a>(report: &'a Value, material: &str) -> &'a Value {
    report["scenes"]
        .as_array()
        .expect("scenes")
        .iter()
        .find(|s| s["material"] == material)
        .unwrap_or_else(|| panic!("no scene {material}"))
}

/// The fields of a fit that a run determines (the times differ between runs).
fn determined(fit: &Value) -> Value {
    let mut out = serde_json::Map::new();
    for key in [
        "label",
        "theta_i_deg",
        "channels",
        "n_points",
        "params",
        "log_error",
        "at_bounds",
        "stderr",
        "correlations",
        "warnings",
        "basin_count",
        "refinements",
        "candidates",
        "top_k",
        "stop_reason",
        "iterations",
        "search_log_error",
        "log_error_by_angle",
    ] {
        out.insert(key.to_string(), fit[key].clone());
    }
    Value::Object(out)
}

#[test]
fn study_of_several_materials_matches_single_fits_and_reports_a_bad_file() {
    let dir = tempfile::tempdir().expect("temp dir");
    let data = several_materials(dir.path());
    let mut bad_rows = rows("polished_metal_rr_gauss.csv", &["20"], None, &[]);
    bad_rows[3] = bad_rows[3].replace(",0,", ",0,-");
    let bad = write_csv(dir.path(), "bad.csv", &bad_rows);
    let out = dir.path().join("study");
    let common_opts = [
        "--candidates",
        CANDIDATES,
        "--top-k",
        TOP_K,
        "--seed",
        "7",
        "--backend",
        "cpu",
    ];
    let mut args = vec![
        "study",
        path_str(&data),
        path_str(&bad),
        "--out",
        path_str(&out),
        "--quiet",
    ];
    args.extend(common_opts);
    let o = rrfit(&args);
    let stderr = String::from_utf8_lossy(&o.stderr);
    let stdout = String::from_utf8_lossy(&o.stdout);
    // The bad file is the input's fault: exit 2, after the rest was fitted and reported.
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(stderr.contains("bad.csv:5"), "{stderr}");
    assert!(stdout.contains("has lower error than"), "{stdout}");
    // A scene is a material at one wavelength; the fit count is the report's.
    assert!(
        stdout.starts_with("rrfit study: 3 scenes (3 materials, 2 wavelengths), 27 fits in "),
        "{stdout}"
    );

    let md = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).expect("json"))
            .expect("report.json parses");
    assert!(md.contains("## Failures (1)"), "{md}");
    assert!(md.contains("bad.csv:5: column 'brdf'"), "{md}");
    assert_eq!(report["failures"].as_array().map(Vec::len), Some(1));
    assert_eq!(report["scenes"].as_array().map(Vec::len), Some(3));
    // 3 materials x (ss, pp and joint: 2 angles + 'all').
    assert_eq!(report["time"]["n_fits"], 27);
    for needle in [
        "Run time:",
        "s per fit on average",
        "'All' parameters of the ss fits across materials",
        "'All' parameters of the pp fits across materials",
        "Cross terms at the incident angle closest to 60°",
        "Cross terms of the 'all' parameters at the incident angle closest to 60°",
        "Joint ss+pp fits",
        "### Joint fit ss+pp",
        "| 60 (All) |",
    ] {
        assert!(md.contains(needle), "report.md lacks {needle}");
    }

    // Every single-channel table equals a single `rrfit fit` of that scene with the same seed
    // and options, in report.json and in report.md.
    let ds = data::load_file(&data).expect("data");
    for material in ["glossy_paint_rr_abc", "glossy without unp"] {
        let scene = scene_json(&report, material);
        let wl = scene["wavelength_um"].to_string();
        let mut reports = Vec::new();
        for channels in [
            &["--polarization", "ss"],
            &["--polarization", "pp"],
            &["--channels", "ss,pp"],
        ] {
            let json = dir.path().join(format!("{material}_{}.json", channels[1]));
            let fit_out = dir.path().join(format!("{material}_{}", channels[1]));
            let mut args = vec![
                "fit",
                path_str(&data),
                "--material",
                material,
                "--wavelength",
                &wl,
                "--quiet",
                "--json",
                path_str(&json),
                "--out",
                path_str(&fit_out),
            ];
            args.extend(channels);
            args.extend(common_opts);
            let o = rrfit(&args);
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            let single: Value =
                serde_json::from_str(&std::fs::read_to_string(&json).expect("fit json"))
                    .expect("fit json parses");
            let in_study = match channels[1] {
                "ss,pp" => &scene["joint"],
                ch => &scene["channels"][ch],
            };
            assert_eq!(
                in_study["scene"], single["scene"],
                "{material} {channels:?}"
            );
            assert_eq!(in_study["data_file"], single["data_file"]);
            let a: Vec<Value> = in_study["fits"]
                .as_array()
                .expect("fits")
                .iter()
                .map(determined)
                .collect();
            let b: Vec<Value> = single["fits"]
                .as_array()
                .expect("fits")
                .iter()
                .map(determined)
                .collect();
            assert_eq!(a, b, "{material} {channels:?}: study and single fit differ");
            // The parameter table of `rrfit fit --out` appears in the study's report verbatim.
            let fit_md = std::fs::read_to_string(fit_out.join("report.md")).expect("fit md");
            let table = fit_md
                .split("## Parameters\n\n")
                .nth(1)
                .and_then(|t| t.split("\n## ").next())
                .expect("parameter table");
            assert!(md.contains(table), "{material} {channels:?}: table differs");
            if channels[0] == "--polarization" {
                reports.push(json);
            }
        }
        // The cross terms equal `rrfit cross` on the two single reports (cross_table), on the
        // material's own rows (the file-wide channel list of cross_table would ask the
        // material without unpolarized data for unpolarized rows).
        let sources: Vec<_> = reports
            .iter()
            .map(|r| {
                let rep: Report =
                    serde_json::from_str(&std::fs::read_to_string(r).unwrap()).expect("report in");
                rep.source().expect("single channel")
            })
            .collect();
        let own = rrfit::data::Dataset {
            source: ds.source.clone(),
            rows: ds
                .rows
                .iter()
                .filter(|r| *r.material == *material)
                .cloned()
                .collect(),
        };
        let wl: f64 = scene["wavelength_um"].as_f64().expect("wavelength");
        let want = cross_table(&own, material, wl, false, ModelSpec::default(), &sources)
            .expect("cross table");
        assert!(
            md.contains(&want.markdown()),
            "{material}: cross terms differ from cross_table:\n{}",
            want.markdown()
        );
        let columns = scene["cross_terms"]["columns"].as_array().expect("columns");
        let want_cols = if material == "glossy_paint_rr_abc" {
            6
        } else {
            4
        };
        assert_eq!(columns.len(), want_cols, "{material}");
        // The diagonal is the fits' own error.
        let ss_ss = &columns[0];
        assert_eq!(ss_ss["source"], "ss");
        assert_eq!(ss_ss["target"], "ss");
        let (a, b) = (
            ss_ss["all"].as_f64().expect("ss-ss all"),
            scene["channels"]["ss"]["fits"][2]["log_error"]
                .as_f64()
                .expect("delta"),
        );
        assert!(
            (a - b).abs() <= 1e-12 * b,
            "ss-ss {a} vs the 'all' fit's {b}"
        );
    }

    // The automatic summaries count what the cross terms say.
    let near = |scene: &Value| -> Option<usize> {
        let angles = scene["cross_terms"]["theta_i_deg"].as_array()?;
        (0..angles.len()).min_by(|&a, &b| {
            let d =
                |i: usize| (angles[i].as_f64().unwrap_or(f64::NAN) - COMPARISON_ANGLE_DEG).abs();
            d(a).total_cmp(&d(b))
        })
    };
    let value = |scene: &Value, label: &str, i: usize| -> Option<f64> {
        scene["cross_terms"]["columns"]
            .as_array()?
            .iter()
            .find(|c| format!("{}-{}", c["source"], c["target"]).replace('"', "") == label)?
            ["per_angle"][i]
            .as_f64()
    };
    let (mut k, mut n) = (0, 0);
    for s in report["scenes"].as_array().expect("scenes") {
        let i = near(s).expect("angles");
        if let (Some(a), Some(b)) = (value(s, "pp-ss", i), value(s, "ss-pp", i)) {
            n += 1;
            k += usize::from(a < b);
        }
    }
    assert_eq!(n, 3);
    let summary = report["comparisons"]
        .as_array()
        .expect("comparisons")
        .iter()
        .find(|c| {
            c["title"]
                .as_str()
                .is_some_and(|t| t.contains("(per-angle parameters)"))
        })
        .and_then(|c| c["summary"].as_str())
        .expect("Table 47 summary")
        .to_string();
    let want = if 2 * k >= n {
        format!("pp-ss has lower error than ss-pp for {k} of 3 materials")
    } else {
        format!(
            "ss-pp has lower error than pp-ss for {} of 3 materials",
            n - k
        )
    };
    assert!(summary.contains(&want), "{summary} lacks {want}");
    // Only two materials have unpolarized data.
    assert!(summary.contains("of 2 materials"), "{summary}");
    assert!(md.contains(&summary), "{summary}");

    // Figures: per material and channel, the joint fit, and the cross-term plots.
    let figs: Vec<String> = std::fs::read_dir(out.join("figures"))
        .expect("figures")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    for f in [
        "glossy_paint_rr_abc_0.6328um_ss_ss_fit.png",
        "glossy_paint_rr_abc_0.6328um_pp_pp_fit.png",
        "glossy_paint_rr_abc_0.6328um_ss_trace.png",
        "glossy_paint_rr_abc_0.6328um_ss+pp_ss_fit.png",
        "glossy_paint_rr_abc_0.6328um_ss_on_pp.png",
        "glossy_paint_rr_abc_0.6328um_pp_on_ss.png",
        "glossy_paint_rr_abc_0.6328um_pp_on_unp.png",
        "glossy_paint_rr_abc_0.6328um_ss_on_unp.png",
        "glossy_without_unp_0.6328um_pp_on_ss.png",
    ] {
        assert!(figs.contains(&f.to_string()), "no {f} in {figs:?}");
    }
    assert!(
        !figs
            .iter()
            .any(|f| f.starts_with("glossy_without_unp") && f.ends_with("_on_unp.png"))
    );
    // 3 x (ss 3 + pp 3 + joint 5) + 4 + 4 + 2 cross-term plots.
    assert_eq!(
        figs.iter().filter(|f| f.ends_with(".png")).count(),
        43,
        "{figs:?}"
    );
    assert!(!figs.iter().any(|f| f.ends_with(".tmp")));
    for s in report["scenes"].as_array().expect("scenes") {
        for f in s["figures"].as_array().expect("figures") {
            let f = f.as_str().expect("path");
            assert!(md.contains(f) && out.join(f).is_file(), "{f}");
        }
    }
}

fn glossy_two_materials() -> rrfit::data::Dataset {
    let mut all = rows("glossy_paint_rr_abc.csv", &["20"], None, &[]);
    all.extend(rows("glossy_paint_rr_abc.csv", &["20"], Some("copy"), &[]));
    let mut text = format!("{}\n", data::HEADER);
    for r in &all {
        text.push_str(r);
        text.push('\n');
    }
    parse_bytes(text.as_bytes(), "two.csv").expect("parses")
}

fn quick_options(channels: Vec<Channel>) -> StudyOptions {
    StudyOptions {
        channels,
        spec: ModelSpec::default(),
        space: ParamSpace::default(),
        fit: FitOptions {
            candidates: 1 << 12,
            top_k: 8,
            ..Default::default()
        },
        truncate: Vec::new(),
        cross_out_of_plane: false,
    }
}

#[test]
fn a_fit_that_cannot_start_is_reported_and_the_others_go_on() {
    // rho_d = 0 with in-plane sp data: Q_sp = 0, so no candidate gives a finite model.
    let inputs = Inputs {
        files: vec!["two.csv".into()],
        datasets: vec![glossy_two_materials()],
        failures: Vec::new(),
        notes: Vec::new(),
    };
    let mut opts = quick_options(vec![Channel::Ss, Channel::Sp]);
    opts.space = ParamSpace::default().with_fixed("rho_d=0").expect("fix");
    let plan = plan_study(&inputs, &opts).expect("plan");
    assert_eq!(plan.scenes.len(), 2);
    let planned = plan.n_fits();
    assert_eq!(planned, 2 * 3 * 2);
    let mut counted = 0;
    let study = run_study(&Backend::Cpu, plan, &opts, &mut |p| match p {
        Progress::Fit { .. } => counted += 1,
        Progress::Skipped { fits, .. } => counted += fits,
    });
    assert_eq!(counted, planned, "the progress bar reaches its end");
    // Per material: sp alone and the joint ss+sp fail; ss succeeds.
    assert_eq!(study.failures.len(), 4, "{:?}", study.failures);
    assert!(study.failures.iter().all(|f| f.input));
    assert!(
        study.failures[0]
            .message
            .contains("no candidate gives a finite, positive model"),
        "{:?}",
        study.failures[0]
    );
    for s in &study.scenes {
        assert_eq!(s.fits.len(), 1);
        assert!(s.channel_fits(Channel::Ss).is_some());
        assert!(s.joint.is_none());
        // Cross terms from ss only: ss-ss, ss-pp, ss-unp.
        let labels: Vec<String> = s.cross.columns.iter().map(|c| c.label()).collect();
        assert_eq!(labels, ["ss-ss", "ss-pp", "ss-unp"]);
    }
    assert_eq!(study.n_fits, 2 * 2);
    // The report still has every table of what worked.
    let dir = tempfile::tempdir().expect("temp dir");
    let w = rrfit::study::report::write_study(
        dir.path(),
        &study,
        &rrfit::study::report::Timing {
            started: std::time::Instant::now(),
            steps: Vec::new(),
        },
    )
    .expect("written");
    let md = std::fs::read_to_string(&w.report_md).expect("md");
    assert!(md.contains("## Failures (4)"));
    assert!(md.contains("| sp |") && md.contains("| ss+sp |"), "{md}");
    assert!(md.contains("### ss parameters"));
    assert!(md.contains(&cross_terms_table(&study.scenes[0].cross).markdown()));
}

#[test]
fn truncations_parse_and_apply_per_material_and_channel() {
    let t = Truncation::parse_list("glossy_paint_rr_abc:ss, copy ,a:b:unp").expect("parses");
    assert_eq!(
        t,
        [
            Truncation {
                material: "glossy_paint_rr_abc".into(),
                channel: Some(Channel::Ss)
            },
            Truncation {
                material: "copy".into(),
                channel: None
            },
            Truncation {
                material: "a:b".into(),
                channel: Some(Channel::Unpolarized)
            },
        ]
    );
    // A suffix that names no channel is part of the material name.
    let t2 = Truncation::parse_list("PNT 65:x").expect("parses");
    assert_eq!(t2[0].material, "PNT 65:x");
    assert!(matches!(
        Truncation::parse_list(":ss"),
        Err(StudyError::Truncation(_))
    ));

    let inputs = Inputs {
        files: vec!["two.csv".into()],
        datasets: vec![glossy_two_materials()],
        failures: Vec::new(),
        notes: Vec::new(),
    };
    let mut opts = quick_options(vec![Channel::Ss, Channel::Pp]);
    opts.truncate = Truncation::parse_list("glossy_paint_rr_abc:ss,copy").expect("parses");
    let plan = plan_study(&inputs, &opts).expect("plan");
    let glossy = &plan.scenes[0];
    assert_eq!(glossy.material, "glossy_paint_rr_abc");
    assert!(glossy.data[&Channel::Ss].truncate_backscatter);
    assert!(
        glossy.data[&Channel::Ss]
            .points
            .iter()
            .all(|p| p.theta_s_deg > 0.0)
    );
    assert!(!glossy.data[&Channel::Pp].truncate_backscatter);
    assert!(!glossy.data[&Channel::Unpolarized].truncate_backscatter);
    let joint = glossy.joint.as_ref().expect("joint");
    assert!(joint.truncate_backscatter);
    assert!(glossy.notes.iter().any(|n| n.contains("joint fit drops")));
    let copy = &plan.scenes[1];
    assert!(copy.data.values().all(|s| s.truncate_backscatter));

    // A material no file holds is a typo while every file loaded, a note when one failed.
    opts.truncate = Truncation::parse_list("glosy:ss").expect("parses");
    let e = plan_study(&inputs, &opts).expect_err("unknown material");
    assert!(e.to_string().contains("'glosy'"), "{e}");
    let mut with_failure = inputs.clone();
    with_failure.failures = load_inputs(&[PathBuf::from("/nonexistent/file.csv")]).failures;
    let plan = plan_study(&with_failure, &opts).expect("plan with a note");
    assert!(
        plan.notes.iter().any(|n| n.contains("glosy")),
        "{:?}",
        plan.notes
    );
    assert_eq!(plan.failures.len(), 1);
}

#[test]
fn a_study_on_one_gpu_context_equals_single_gpu_fits() {
    let Some(gpu) = common::gpu() else { return };
    let ds = glossy_two_materials();
    let inputs = Inputs {
        files: vec!["two.csv".into()],
        datasets: vec![ds.clone()],
        failures: Vec::new(),
        notes: Vec::new(),
    };
    // The study's fits side by side on the one device, the single fits one at a time.
    let mut opts = quick_options(vec![Channel::Pp]);
    opts.fit.side_by_side = true;
    let plan = plan_study(&inputs, &opts).expect("plan");
    let backend = Backend::Gpu(&gpu);
    let study = run_study(&backend, plan, &opts, &mut |_| {});
    assert!(study.failures.is_empty(), "{:?}", study.failures);
    assert_eq!(study.search_on, gpu.context().adapter_name());
    let mut by_material = BTreeMap::new();
    for s in &study.scenes {
        let pp = s.channel_fits(Channel::Pp).expect("pp");
        assert!(
            by_material.insert(s.material.clone(), pp).is_none(),
            "{}",
            s.material
        );
    }
    assert_eq!(
        by_material.len(),
        2,
        "a scene per material: {:?}",
        ds.materials()
    );
    for (material, in_study) in by_material {
        let scene = ds
            .select(&SceneSelector {
                material: Some(material.clone()),
                channels: vec![Channel::Pp],
                ..Default::default()
            })
            .expect("scene");
        let single = fit_scene(
            &backend,
            &scene,
            opts.spec,
            &opts.space,
            FitMode::Both,
            &FitOptions {
                side_by_side: false,
                ..opts.fit
            },
            &mut |_| {},
        )
        .expect("fit");
        assert_eq!(
            in_study.fits.len(),
            single.fits.len(),
            "{material}: the study has {} fits, the single fit {}",
            in_study.fits.len(),
            single.fits.len()
        );
        for (a, b) in in_study.fits.iter().zip(&single.fits) {
            assert_eq!(a.label, b.label, "{material}");
            assert_eq!(a.params, b.params, "{material} {}", a.label);
            assert_eq!(a.log_error, b.log_error, "{material} {}", a.label);
        }
    }
}

#[test]
fn study_rejects_bad_options_and_unreadable_input_with_exit_code_2() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("out");
    let glossy = common::data_path("glossy_paint_rr_abc.csv");
    let glossy = path_str(&glossy);
    let out = path_str(&out);
    // The library's own message for the bad --fix ("parameter n = 200 is outside [1, 100]").
    let fix_error = ParamSpace::default()
        .with_fixed("n=200")
        .expect_err("n = 200 is out of bounds")
        .to_string();
    for (args, needle) in [
        (
            vec!["study", "/nonexistent.csv", "--out", out],
            "no data file",
        ),
        (
            vec!["study", glossy, "--channels", "ss,xx", "--out", out],
            "unknown polarization",
        ),
        (
            vec![
                "study",
                glossy,
                "--truncate-backscatter",
                "glosy:ss",
                "--out",
                out,
            ],
            "'glosy'",
        ),
        (
            vec!["study", glossy, "--top-k", "0", "--out", out],
            "--top-k must be at least 1",
        ),
        (
            vec!["study", glossy, "--fix", "n=200", "--out", out],
            fix_error.as_str(),
        ),
    ] {
        let o = rrfit(&args);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
    // Nothing was fitted, so nothing was written.
    assert!(!dir.path().join("out").exists());
}
