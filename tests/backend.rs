//! Which evaluator `--backend auto` picks, that the report says which ran and why, and that GPU
//! commands leave stderr to rrfit when XDG_RUNTIME_DIR is unset.

mod common;

use std::path::Path;
use std::process::{Command, Output};

use rrfit::gpu::context::is_software;

/// A 14-point in-plane scene: one wavelength, channel and incident angle of the NIST file.
const SCENE: [&str; 7] = [
    "--wavelength",
    "0.633",
    "--polarization",
    "ss",
    "--theta-i",
    "30",
    "--quiet",
];

fn rrfit(dir: &Path, args: &[&str], no_xdg: bool) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_rrfit"));
    cmd.args(args).current_dir(dir);
    if no_xdg {
        cmd.env_remove("XDG_RUNTIME_DIR");
    }
    cmd.output().expect("the rrfit binary runs")
}

/// The report's `backend` object of one `rrfit fit` with the given backend choice.
fn fit_backend(dir: &Path, choice: &str) -> serde_json::Value {
    let data = common::data_path("nist_ptfe_inplane.csv");
    let json = dir.join(format!("{choice}.json"));
    let mut args = vec!["fit", data.to_str().unwrap()];
    args.extend(SCENE);
    args.extend([
        "--mode",
        "all",
        "--candidates",
        "256",
        "--backend",
        choice,
        "--json",
        json.to_str().unwrap(),
    ]);
    let o = rrfit(dir, &args, false);
    assert!(
        o.status.success(),
        "rrfit fit --backend {choice}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let doc: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&json).expect("report written")).expect("JSON");
    doc["backend"].clone()
}

#[test]
fn auto_passes_over_a_software_adapter_and_the_report_says_why() {
    let Some(gpu) = common::gpu() else { return };
    let software = is_software(&gpu.context().adapter_info);
    let dir = tempfile::tempdir().unwrap();

    let auto = fit_backend(dir.path(), "auto");
    let why = auto["why"].as_str().expect("a reason");
    if software {
        assert_eq!(auto["search"], "cpu", "{auto}");
        assert!(why.contains("software renderer"), "{why}");
    } else {
        assert_eq!(auto["search"], "gpu", "{auto}");
    }
    let forced = fit_backend(dir.path(), "gpu");
    assert_eq!(forced["search"], "gpu", "{forced}");
    assert_eq!(forced["why"], "--backend gpu");
    let cpu = fit_backend(dir.path(), "cpu");
    assert_eq!(cpu["search"], "cpu");
    assert_eq!(cpu["device"], "CPU");
}

#[test]
fn gpu_commands_print_no_driver_noise_without_xdg_runtime_dir() {
    if common::gpu().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let data = common::data_path("nist_ptfe_inplane.csv");
    let mut args = vec!["search", data.to_str().unwrap()];
    args.extend(&SCENE[..6]);
    args.extend(["--candidates", "64", "--backend", "gpu"]);
    let o = rrfit(dir.path(), &args, true);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.trim().is_empty(), "stderr is not rrfit's own:\n{err}");
}
