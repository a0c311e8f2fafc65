//! The library entry point (`rrfit::Fit`, `rrfit::load`): the same fits as `rrfit fit`.

use std::path::PathBuf;
use std::process::Command;

use rrfit::{BackendChoice, Channel, Fit, FitMode, SceneSelector};
use serde_json::Value;

fn glossy() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/data/glossy_paint_rr_abc.csv")
}

#[test]
fn a_library_fit_is_the_cli_fit_bit_for_bit() {
    let data = rrfit::load(glossy()).expect("loads");
    let scene = data
        .select(&SceneSelector {
            channels: vec![Channel::Pp],
            ..Default::default()
        })
        .expect("pp scene");
    let fits = Fit::new(&scene)
        .seed(3)
        .candidates(1 << 10)
        .backend(BackendChoice::Cpu)
        .run()
        .expect("fits");
    let dir = tempfile::tempdir().expect("temp dir");
    let json = dir.path().join("fit.json");
    let o = Command::new(env!("CARGO_BIN_EXE_rrfit"))
        .args([
            "fit",
            "--polarization",
            "pp",
            "--seed",
            "3",
            "--candidates",
            "1024",
        ])
        .args(["--backend", "cpu", "--quiet", "--json"])
        .arg(&json)
        .arg(glossy())
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let cli = report["fits"].as_array().expect("fits");
    assert_eq!(cli.len(), fits.fits.len());
    for (c, f) in cli.iter().zip(&fits.fits) {
        assert_eq!(c["label"], f.label.as_str());
        assert_eq!(c["log_error"].as_f64(), Some(f.log_error), "{}", f.label);
        for (name, v) in rrfit::model::PARAM_NAMES.iter().zip(f.params.to_array()) {
            assert_eq!(c["params"][name].as_f64(), Some(v), "{} {name}", f.label);
        }
    }
}

#[test]
fn the_builder_options_reach_the_fit() {
    let data = rrfit::load(glossy()).expect("loads");
    let scene = data
        .select(&SceneSelector {
            channels: vec![Channel::Ss],
            ..Default::default()
        })
        .expect("ss scene");
    let space = rrfit::ParamSpace::default()
        .with_fixed("n=1.5")
        .expect("fix");
    let fits = Fit::new(&scene)
        .mode(FitMode::All)
        .space(space)
        .candidates(1 << 9)
        .top_k(4)
        .backend(BackendChoice::Cpu)
        .run()
        .expect("fits");
    let labels: Vec<&str> = fits.fits.iter().map(|f| f.label.as_str()).collect();
    assert_eq!(labels, ["all"]);
    assert_eq!(fits.fits[0].params.n, 1.5);
}

#[test]
fn load_reports_a_missing_file_with_its_path() {
    let err = rrfit::load("/nonexistent/data.csv").unwrap_err();
    assert!(err.to_string().contains("/nonexistent/data.csv"), "{err}");
}
