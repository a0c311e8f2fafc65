//! The model comparison: `rrfit fit --model rr,classic` against single-model runs of the same
//! scene and seed, the winner column, the model in every fit record, and the study's summary
//! line across materials (`rrfit study --models`).

mod common;

use std::path::Path;
use std::process::{Command, Output};

use rrfit::data::{self, SceneSelector};
use rrfit::fit::{FitMode, FitOptions, SceneFits, fit_scene};
use rrfit::model::{Channel, ModelKind, ModelSpec, ParamSpace};
use rrfit::report::compare::{Comparison, ModelList, ModelRun, all_models};
use rrfit::search::Backend;
use rrfit::study::compare::{fit_other_models, model_comparison, planned_fits};
use rrfit::study::tables::comparisons;
use rrfit::study::{Inputs, StudyOptions, load_inputs, plan_study, run_study};
use serde_json::Value;

/// Small fits keep the tests quick; fits are deterministic for a seed, backend and options,
/// so the comparison and the single runs must agree exactly whatever the size.
const CANDIDATES: &str = "1024";
const TOP_K: &str = "4";

fn rrfit(dir: &Path, args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_rrfit"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("rrfit runs");
    assert!(
        out.status.success(),
        "rrfit {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn read_json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).expect("report written")).expect("json")
}

/// The fits of a report that carry `model`.
fn fits_of<'a>(report: &'a Value, model: &str) -> Vec<&'a Value> {
    report["fits"]
        .as_array()
        .expect("fits")
        .iter()
        .filter(|f| f["model"] == model)
        .collect()
}

#[test]
fn model_lists_parse_each_item_as_a_model() {
    let l: ModelList = "rr, classic".parse().expect("parses");
    assert_eq!(l.0, [ModelKind::Rr, ModelKind::Classic]);
    assert!(l.is_comparison());
    assert!(!"classic".parse::<ModelList>().unwrap().is_comparison());
    assert!("rr,rr".parse::<ModelList>().is_err());
    assert!(",".parse::<ModelList>().is_err());
    let e = "rr,blinn".parse::<ModelList>().unwrap_err().to_string();
    assert!(e.contains("unknown model 'blinn'"), "{e}");
    // Every model the CLI lists parses by its name.
    for m in all_models() {
        assert_eq!(m.name().parse::<ModelKind>(), Ok(m));
    }
}

#[test]
fn the_comparison_equals_single_model_runs_and_names_the_least_delta() {
    let dir = tempfile::tempdir().expect("temp dir");
    let data = common::data_path("glossy_paint_rr_abc.csv");
    let data = data.to_str().expect("utf-8 path");
    let common_args = [
        data,
        "--polarization",
        "pp",
        "--theta-i",
        "20,60",
        "--candidates",
        CANDIDATES,
        "--top-k",
        TOP_K,
        "--seed",
        "5",
        "--backend",
        "cpu",
        "--quiet",
    ];
    let run = |model: &str, json: &str| {
        let mut args = vec!["fit", "--model", model, "--json", json];
        args.extend(common_args);
        rrfit(dir.path(), &args)
    };
    let both = run("rr,classic", "both.json");
    run("rr", "rr.json");
    run("classic", "classic.json");
    let both_json = read_json(&dir.path().join("both.json"));
    let stdout = String::from_utf8_lossy(&both.stdout).to_string();
    let rows = both_json["comparison"]["rows"].as_array().expect("rows");
    assert_eq!(rows.len(), 3, "20, 60 and all");
    for (k, model) in ["rr", "classic"].iter().enumerate() {
        let single = read_json(&dir.path().join(format!("{model}.json")));
        // A single-model report carries its model on every fit.
        let single_fits = single["fits"].as_array().expect("fits");
        assert!(single_fits.iter().all(|f| f["model"] == *model));
        assert_eq!(single["scene"]["model"], *model);
        let compared = fits_of(&both_json, model);
        assert_eq!(compared.len(), single_fits.len());
        for (c, s) in compared.iter().zip(single_fits) {
            assert_eq!(c["label"], s["label"]);
            // The same numbers, bit for bit (JSON prints f64 exactly).
            assert_eq!(c["log_error"], s["log_error"], "{model} {}", s["label"]);
            assert_eq!(c["params"], s["params"]);
            assert_eq!(c["at_bounds"], s["at_bounds"]);
            let row = rows
                .iter()
                .find(|r| r["label"] == s["label"])
                .expect("a row per fit");
            assert_eq!(row["log_error"][k], s["log_error"]);
            assert_eq!(row["at_bounds"][k], s["at_bounds"]);
        }
    }
    // The winner is the model of the least delta; the table prints it.
    for r in rows {
        let d: Vec<f64> = r["log_error"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().expect("finite delta"))
            .collect();
        let best = if d[0] <= d[1] { "rr" } else { "classic" };
        assert_eq!(r["best"], serde_json::json!([best]), "{r}");
        let label = r["label"].as_str().unwrap();
        let line = format!("{label}  {:.4}  {:.4}  {best}", d[0], d[1]);
        let squeezed: Vec<String> = stdout
            .lines()
            .map(|l| l.split_whitespace().collect::<Vec<_>>().join("  "))
            .collect();
        assert!(
            squeezed.iter().any(|l| l.starts_with(&line)),
            "no row '{line}' in:\n{stdout}"
        );
    }
    assert!(stdout.contains("Model comparison"), "{stdout}");
    assert_eq!(both_json["models"], serde_json::json!(["rr", "classic"]));
    // The report reads back as the first model's (rrfit cross and the viewer).
    let rep: rrfit::report::json::Report = serde_json::from_value(both_json).expect("reads");
    assert_eq!(rep.own_fits().count(), 3);
    assert!(rep.own_fits().all(|f| f.model == Some(ModelKind::Rr)));
}

fn scene_fits(kind: ModelKind, opts: &FitOptions) -> ModelRun {
    let ds = data::load_file(&common::data_path("polished_metal_rr_gauss.csv")).expect("loads");
    let scene = ds
        .select(&SceneSelector {
            channels: vec![Channel::Ss],
            theta_i_deg: Some(vec![20.0, 60.0]),
            ..Default::default()
        })
        .expect("scene");
    let spec = ModelSpec {
        kind,
        ..Default::default()
    };
    let fits = fit_scene(
        &Backend::Cpu,
        &scene,
        spec,
        &ParamSpace::default(),
        FitMode::Both,
        opts,
        &mut |_| {},
    )
    .expect("fits");
    ModelRun { spec, fits }
}

#[test]
fn the_library_comparison_holds_each_runs_deltas_and_the_minimum() {
    let opts = FitOptions {
        candidates: 1 << 10,
        top_k: 4,
        seed: 2,
        ..Default::default()
    };
    let runs: Vec<ModelRun> = [ModelKind::Classic, ModelKind::Rr]
        .into_iter()
        .map(|k| scene_fits(k, &opts))
        .collect();
    let c = Comparison::new(&runs);
    assert_eq!(c.models, [ModelKind::Classic, ModelKind::Rr]);
    let labels: Vec<&str> = c.rows.iter().map(|r| r.label.as_str()).collect();
    assert_eq!(labels, ["20", "60", "all"]);
    let mut wins = [0, 0];
    for r in &c.rows {
        for (k, run) in runs.iter().enumerate() {
            let f = run.fits.fits.iter().find(|f| f.label == r.label).unwrap();
            assert_eq!(
                r.log_error[k].map(f64::to_bits),
                Some(f.log_error.to_bits())
            );
            assert_eq!(r.at_bounds[k], f.at_bounds);
        }
        let (a, b) = (r.log_error[0].unwrap(), r.log_error[1].unwrap());
        let expect = if a < b {
            vec![ModelKind::Classic]
        } else if b < a {
            vec![ModelKind::Rr]
        } else {
            vec![ModelKind::Classic, ModelKind::Rr]
        };
        assert_eq!(r.best, expect, "row {}", r.label);
        for (k, m) in c.models.iter().enumerate() {
            wins[k] += usize::from(r.best.contains(m));
        }
    }
    assert_eq!([c.wins(ModelKind::Classic), c.wins(ModelKind::Rr)], wins);
    // The data are rr data: rr wins the 'all' row.
    let all = c.rows.iter().find(|r| r.label == "all").unwrap();
    assert_eq!(all.best, [ModelKind::Rr], "{all:?}");
    let t = c.table();
    assert_eq!(
        t.header,
        [
            "fit",
            "delta classic",
            "delta rr",
            "best",
            "at bounds classic",
            "at bounds rr"
        ]
    );
}

/// Two materials from the bundled files (20 and 60 degrees, ss and pp).
fn two_material_inputs(dir: &Path) -> Inputs {
    let mut text = format!("{}\n", data::HEADER);
    for f in [
        "glossy_paint_rr_abc.csv",
        "rough_dielectric_facet_cauchy.csv",
    ] {
        let body = std::fs::read_to_string(common::data_path(f)).expect("bundled");
        for l in body.lines().skip(1) {
            let cols: Vec<&str> = l.split(',').collect();
            if ["20", "60"].contains(&cols[3]) && ["ss", "pp"].contains(&cols[2]) {
                text.push_str(l);
                text.push('\n');
            }
        }
    }
    let p = dir.join("two.csv");
    std::fs::write(&p, text).expect("write");
    load_inputs(&[p])
}

fn all_delta(sf: &SceneFits) -> f64 {
    sf.fits.iter().find(|f| f.label == "all").unwrap().log_error
}

#[test]
fn the_study_summary_counts_the_materials_where_a_model_has_lower_error() {
    let dir = tempfile::tempdir().expect("temp dir");
    let inputs = two_material_inputs(dir.path());
    let opts = StudyOptions {
        channels: vec![Channel::Ss, Channel::Pp],
        spec: ModelSpec::default(),
        space: ParamSpace::default(),
        fit: FitOptions {
            candidates: 1 << 10,
            top_k: 4,
            seed: 3,
            ..Default::default()
        },
        truncate: Vec::new(),
        cross_out_of_plane: false,
    };
    let models = [ModelKind::Rr, ModelKind::Classic];
    let plan = plan_study(&inputs, &opts).expect("plan");
    assert_eq!(plan.scenes.len(), 2);
    let extra = planned_fits(&plan, opts.spec.kind, &models);
    assert_eq!(
        extra,
        2 * 2 * 3,
        "two materials, two channels, 20/60/all, one other model"
    );
    let scenes: Vec<_> = plan.scenes.iter().map(|p| p.data.clone()).collect();
    let mut study = run_study(&Backend::Cpu, plan, &opts, &mut |_| {});
    let mut counted = 0;
    fit_other_models(&Backend::Cpu, &mut study, &models, &mut |_| counted += 1);
    assert_eq!(counted, extra);
    assert!(study.failures.is_empty(), "{:?}", study.failures);
    for c in [Channel::Ss, Channel::Pp] {
        // Independent of the study: each model's 'all' fit of each material's channel alone.
        let mut lower = 0;
        for data in &scenes {
            let fit = |kind| {
                let spec = ModelSpec {
                    kind,
                    convention: opts.spec.convention,
                };
                let sf = fit_scene(
                    &Backend::Cpu,
                    &data[&c],
                    spec,
                    &opts.space,
                    FitMode::Both,
                    &opts.fit,
                    &mut |_| {},
                )
                .expect("fits");
                all_delta(&sf)
            };
            lower += usize::from(fit(ModelKind::Classic) < fit(ModelKind::Rr));
        }
        let cmp = model_comparison(&study, c).expect("a model comparison");
        let line =
            format!("classic has lower 'all' error than rr for {lower} of 2 materials on {c}");
        assert_eq!(cmp.summary, line);
        assert_eq!(cmp.table.rows.len(), 2);
        assert!(
            comparisons(&study).iter().any(|x| x.summary == line),
            "the study's comparisons carry it"
        );
    }
    // The report has the tables and the other model's fits.
    let out = dir.path().join("out");
    let w = rrfit::study::report::write_study(
        &out,
        &study,
        &rrfit::study::report::Timing {
            started: std::time::Instant::now(),
            steps: Vec::new(),
        },
    )
    .expect("written");
    let md = std::fs::read_to_string(&w.report_md).expect("md");
    assert!(
        md.contains("### Models on pp: 'all' error per material"),
        "{md}"
    );
    assert!(md.contains("### ss parameters, model classic"));
    let js = read_json(&w.report_json);
    assert_eq!(js["models"], serde_json::json!(["rr", "classic"]));
    let classic_pp = &js["scenes"][0]["models"]["classic"]["pp"];
    assert!(fits_of(classic_pp, "classic").len() == 3, "{classic_pp}");
}

#[test]
fn study_models_on_the_command_line_print_the_comparison() {
    let dir = tempfile::tempdir().expect("temp dir");
    let inputs = two_material_inputs(dir.path());
    let file = &inputs.files[0];
    let out = rrfit(
        dir.path(),
        &[
            "study",
            file,
            "--channels",
            "pp",
            "--models",
            "rr,classic",
            "--candidates",
            CANDIDATES,
            "--top-k",
            TOP_K,
            "--backend",
            "cpu",
            "--quiet",
            "--out",
            "s",
        ],
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("classic has lower 'all' error than rr for"),
        "{stdout}"
    );
    let bad = Command::new(env!("CARGO_BIN_EXE_rrfit"))
        .args(["study", file, "--models", "rr,nope"])
        .current_dir(dir.path())
        .output()
        .expect("runs");
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("unknown model 'nope'"));
}
