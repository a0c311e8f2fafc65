//! The `rrfit` binary end to end: `eval` against the SCATMECH reference vectors and the model's
//! channel-scale conventions, `scenes` on the bundled and on broken data files, `synth` round
//! trips and argument errors, and `--help` of every subcommand.
//!
//! Every test runs the built binary (`CARGO_BIN_EXE_rrfit`) in a fresh temporary folder and looks
//! only at its exit code, stdout, stderr and the files it writes.

use std::collections::BTreeSet;
use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod common;
use common::{Vector, load_vectors};
use tempfile::TempDir;

/// `eval` forms f as a log-sum-exp of ln(specular) and ln(diffuse); rebuilding f from its
/// printed q and d columns by products differs from it by a few ulps of ln f.
const RECOMPOSE_REL_TOL: f64 = 1e-12;

/// The header `rrfit eval` prints.
const EVAL_HEADER: &str = "theta_i_deg,theta_s_deg,phi_s_deg,q_ss,q_sp,q_ps,q_pp,d,f";
/// The header of a data file.
const DATA_HEADER: &str =
    "material,wavelength_um,polarization,theta_i_deg,theta_s_deg,phi_s_deg,brdf";
/// Parameters whose specular term the Q check isolates: rho_d = 0, rho_s = 1.
const Q_PARAMS: &str = "rho_d=0,rho_s=1,s=0.2,q=2";
/// A realistic parameter set within the thesis bounds.
const PARAMS: &str = "rho_d=0.05,rho_s=1.3,s=0.2,q=2,n=1.5,kappa=0.01";

/// The four bundled data sets: file, material label, wavelengths (as printed), rows.
const BUNDLED: [(&str, &str, &[&str], usize); 4] = [
    (
        "nist_ptfe_inplane.csv",
        "NIST PTFE",
        &["0.351", "0.532", "0.633", "1.064"],
        2160,
    ),
    (
        "glossy_paint_rr_abc.csv",
        "glossy_paint_rr_abc",
        &["0.6328"],
        3420,
    ),
    (
        "rough_dielectric_facet_cauchy.csv",
        "rough_dielectric_facet_cauchy",
        &["10.6"],
        3420,
    ),
    (
        "polished_metal_rr_gauss.csv",
        "polished_metal_rr_gauss",
        &["1.06"],
        3420,
    ),
];
const CHANNELS: [&str; 5] = ["ss", "sp", "ps", "pp", "unpolarized"];

// ----- helpers ------------------------------------------------------------------------------

/// Runs the binary with `args` in `dir`.
fn rrfit_in<I, S>(dir: &Path, args: I) -> Output
where
    I: IntoIterator<Item = S>,
    S: AsRef<OsStr>,
{
    Command::new(env!("CARGO_BIN_EXE_rrfit"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("the rrfit binary runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8(o.stdout.clone()).expect("stdout is UTF-8")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Asserts a zero exit status and returns stdout.
fn ok(o: &Output, what: &str) -> String {
    assert_eq!(
        o.status.code(),
        Some(0),
        "{what}: expected exit 0\nstderr:\n{}",
        stderr(o)
    );
    stdout(o)
}

/// Asserts exit code 2 (bad input), no panic and nothing on stdout; returns stderr.
fn input_error(o: &Output, what: &str) -> String {
    let err = stderr(o);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{what}: expected exit 2\nstdout:\n{}\nstderr:\n{err}",
        stdout(o)
    );
    assert!(!err.contains("panicked"), "{what}: panic text\n{err}");
    assert!(!err.contains("RUST_BACKTRACE"), "{what}: panic text\n{err}");
    assert!(
        o.stdout.is_empty(),
        "{what}: stdout not empty\n{}",
        stdout(o)
    );
    err
}

/// Asserts that stderr is exactly one `rrfit: error: ...` line and returns it.
fn one_message(err: &str, what: &str) -> String {
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{what}: expected one message line\n{err}");
    let line = lines[0];
    assert!(line.starts_with("rrfit: error: "), "{what}: {line}");
    line.to_string()
}

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples/data")
        .join(name)
}

fn temp() -> TempDir {
    tempfile::tempdir().expect("a temporary folder")
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, bytes).expect("write a test file");
    path
}

fn rel_err(got: f64, want: f64) -> f64 {
    if want == 0.0 {
        got.abs()
    } else {
        ((got - want) / want).abs()
    }
}

/// One row of `rrfit eval` output.
#[derive(Clone, Copy, Debug)]
struct EvalRow {
    theta_i: f64,
    theta_s: f64,
    phi_s: f64,
    /// [ss, sp, ps, pp]
    q: [f64; 4],
    d: f64,
    f: f64,
}

/// Whether `text` is a number printed with 17 significant digits: `-d.dddddddddddddddde-N`.
fn has_17_digits(text: &str) -> bool {
    let Some((mantissa, exponent)) = text.split_once('e') else {
        return false;
    };
    let mantissa = mantissa.strip_prefix('-').unwrap_or(mantissa);
    let exponent = exponent.strip_prefix('-').unwrap_or(exponent);
    let Some((int, frac)) = mantissa.split_once('.') else {
        return false;
    };
    int.len() == 1
        && frac.len() == 16
        && int.bytes().chain(frac.bytes()).all(|b| b.is_ascii_digit())
        && !exponent.is_empty()
        && exponent.bytes().all(|b| b.is_ascii_digit())
}

/// The eval header of a model (`--model` value): its polarization-factor columns.
fn eval_header(model: &str) -> String {
    let prefix = match model {
        "rr" => return EVAL_HEADER.to_string(),
        "classic" => "fresnel",
        "priest-germer" => "t2",
        other => panic!("no eval header for model {other}"),
    };
    EVAL_HEADER.replace("q_", &format!("{prefix}_"))
}

/// Parses `rrfit eval` stdout of `model`, checking the header and that every value has 17
/// digits.
fn parse_eval(out: &str, model: &str) -> Vec<EvalRow> {
    let mut lines = out.lines();
    assert_eq!(
        lines.next(),
        Some(eval_header(model).as_str()),
        "eval header"
    );
    lines
        .enumerate()
        .map(|(k, line)| {
            let fields: Vec<&str> = line.split(',').collect();
            assert_eq!(fields.len(), 9, "eval row {k}: {line}");
            let v: Vec<f64> = fields
                .iter()
                .map(|t| {
                    assert!(has_17_digits(t), "eval row {k}: '{t}' lacks 17 digits");
                    t.parse::<f64>()
                        .unwrap_or_else(|_| panic!("eval row {k}: '{t}'"))
                })
                .collect();
            EvalRow {
                theta_i: v[0],
                theta_s: v[1],
                phi_s: v[2],
                q: [v[3], v[4], v[5], v[6]],
                d: v[7],
                f: v[8],
            }
        })
        .collect()
}

/// Writes a geometry file with the given (theta_i, theta_s, phi_s) rows, in degrees.
fn geometry_file(dir: &Path, name: &str, rows: &[(f64, f64, f64)]) -> PathBuf {
    let mut s = String::from("theta_i_deg,theta_s_deg,phi_s_deg\n");
    for (ti, ts, ps) in rows {
        s.push_str(&format!("{ti},{ts},{ps}\n"));
    }
    write(dir, name, s.as_bytes())
}

/// Runs `rrfit eval` and parses its output.
fn eval(dir: &Path, params: &str, channel: &str, extra: &[&str], file: &Path) -> Vec<EvalRow> {
    let mut args: Vec<&OsStr> = vec![
        "eval".as_ref(),
        "--params".as_ref(),
        params.as_ref(),
        "--polarization".as_ref(),
        channel.as_ref(),
    ];
    args.extend(extra.iter().map(OsStr::new));
    args.push(file.as_os_str());
    let model = extra
        .iter()
        .position(|&a| a == "--model")
        .map_or("rr", |k| extra[k + 1]);
    let o = rrfit_in(dir, &args);
    parse_eval(
        &ok(&o, &format!("eval {params} {channel} {extra:?}")),
        model,
    )
}

/// Geometries covering both sides of the specular plane, grazing angles and out-of-plane
/// azimuths.
const GEOMETRIES: [(f64, f64, f64); 8] = [
    (0.0, 0.0, 0.0),
    (20.0, -85.0, 0.0),
    (30.0, 30.0, 0.0),
    (45.0, 10.0, 0.0),
    (60.0, -75.0, 0.0),
    (80.0, 85.0, 0.0),
    (30.0, 45.0, 90.0),
    (60.0, 30.0, 135.0),
];

// ----- eval: SCATMECH reference vectors -----------------------------------------------------

#[test]
fn eval_reproduces_the_scatmech_q_vectors() {
    let vectors = load_vectors();
    assert_eq!(vectors.len(), 184);
    // (n, kappa) groups in order of first appearance.
    let mut groups: Vec<(f64, f64)> = Vec::new();
    for v in &vectors {
        if !groups.contains(&(v.n, v.kappa)) {
            groups.push((v.n, v.kappa));
        }
    }
    assert_eq!(groups.len(), 4);
    let dir = temp();
    let mut checked = 0;
    for (g, &(n, kappa)) in groups.iter().enumerate() {
        let group: Vec<&Vector> = vectors
            .iter()
            .filter(|v| (v.n, v.kappa) == (n, kappa))
            .collect();
        let geometry: Vec<(f64, f64, f64)> = group
            .iter()
            .map(|v| (v.theta_i_deg, v.theta_s_deg, v.phi_s_deg))
            .collect();
        let file = geometry_file(dir.path(), &format!("group{g}.csv"), &geometry);
        let params = format!("{Q_PARAMS},n={n},kappa={kappa}");
        let rows = eval(dir.path(), &params, "ss", &[], &file);
        assert_eq!(
            rows.len(),
            group.len(),
            "n={n} k={kappa}: one row per input row"
        );
        for (row, v) in rows.iter().zip(&group) {
            // Input order, angles echoed exactly (17 digits round-trip).
            assert_eq!(
                (row.theta_i, row.theta_s, row.phi_s),
                (v.theta_i_deg, v.theta_s_deg, v.phi_s_deg),
                "n={n} k={kappa}: rows out of order"
            );
            for (name, got, want) in [
                ("ss", row.q[0], v.Q_ss),
                ("sp", row.q[1], v.Q_sp),
                ("ps", row.q[2], v.Q_ps),
                ("pp", row.q[3], v.Q_pp),
            ] {
                if let Err(msg) = common::check_scatmech(v, name, got, want) {
                    panic!("{msg}");
                }
            }
            checked += 1;
        }
    }
    assert_eq!(checked, vectors.len());
}

// ----- eval: the model and its conventions --------------------------------------------------

/// Q of a channel as the model uses it: the sum of the four for unpolarized (thesis Eq. 24).
fn q_of(row: &EvalRow, channel: &str) -> f64 {
    match channel {
        "ss" => row.q[0],
        "sp" => row.q[1],
        "ps" => row.q[2],
        "pp" => row.q[3],
        "unpolarized" => row.q.iter().sum(),
        other => panic!("no channel {other}"),
    }
}

fn cos_sum2(row: &EvalRow) -> f64 {
    let c = row.theta_i.to_radians().cos() + row.theta_s.to_radians().cos();
    c * c
}

#[test]
fn eval_f_is_eq27_with_the_channel_scale_of_each_convention() {
    let (rho_d, rho_s) = (0.05, 1.3);
    let dir = temp();
    let file = geometry_file(dir.path(), "g.csv", &GEOMETRIES);
    for channel in CHANNELS {
        let thesis = eval(dir.path(), PARAMS, channel, &[], &file);
        let explicit = eval(
            dir.path(),
            PARAMS,
            channel,
            &["--convention", "thesis"],
            &file,
        );
        let mueller = eval(
            dir.path(),
            PARAMS,
            channel,
            &["--convention", "mueller"],
            &file,
        );
        assert_eq!(thesis.len(), GEOMETRIES.len());
        for ((t, e), m) in thesis.iter().zip(&explicit).zip(&mueller) {
            assert_eq!(t.f, e.f, "thesis is the default convention");
            let spec = rho_s * t.d * q_of(t, channel) / cos_sum2(t);
            let diffuse = rho_d / std::f64::consts::PI;
            // Thesis Eq. 27 as written: Q_ab / 2 and rho_d / pi for every channel.
            let want_thesis = spec / 2.0 + diffuse;
            // Mueller-consistent: a polarized channel is |J_ab|^2 (Q_ab, rho_d / (2 pi));
            // unpolarized is (ss + sp + ps + pp) / 2, the same as the thesis.
            let want_mueller = if channel == "unpolarized" {
                want_thesis
            } else {
                spec + diffuse / 2.0
            };
            for (conv, got, want) in [("thesis", t.f, want_thesis), ("mueller", m.f, want_mueller)]
            {
                assert!(
                    rel_err(got, want) < RECOMPOSE_REL_TOL,
                    "{channel} {conv} at {t:?}: f = {got:e}, want {want:e}"
                );
            }
        }
    }
}

#[test]
fn conventions_differ_by_two_for_a_polarized_channel_and_agree_unpolarized() {
    let dir = temp();
    let file = geometry_file(dir.path(), "g.csv", &GEOMETRIES);
    let specular_only = "rho_d=0,rho_s=1,s=0.2,q=2,n=1.5,kappa=0.01";
    let diffuse_only = "rho_d=0.3,rho_s=0,s=0.2,q=2,n=1.5,kappa=0.01";
    for channel in ["ss", "pp"] {
        let t = eval(dir.path(), specular_only, channel, &[], &file);
        let m = eval(
            dir.path(),
            specular_only,
            channel,
            &["--convention", "mueller"],
            &file,
        );
        for (t, m) in t.iter().zip(&m) {
            // Q_ab / 2 (thesis) vs Q_ab (Mueller-consistent).
            assert!(
                rel_err(m.f, 2.0 * t.f) < RECOMPOSE_REL_TOL,
                "{channel} specular at {t:?}: mueller {:e} vs thesis {:e}",
                m.f,
                t.f
            );
        }
        let t = eval(dir.path(), diffuse_only, channel, &[], &file);
        let m = eval(
            dir.path(),
            diffuse_only,
            channel,
            &["--convention", "mueller"],
            &file,
        );
        for (t, m) in t.iter().zip(&m) {
            // rho_d / pi (thesis) vs rho_d / (2 pi) (Mueller-consistent).
            assert!(rel_err(t.f, 0.3 / std::f64::consts::PI) < RECOMPOSE_REL_TOL);
            assert!(rel_err(m.f, 0.15 / std::f64::consts::PI) < RECOMPOSE_REL_TOL);
        }
    }
    let t = eval(dir.path(), PARAMS, "unpolarized", &[], &file);
    let m = eval(
        dir.path(),
        PARAMS,
        "unpolarized",
        &["--convention", "mueller"],
        &file,
    );
    for (t, m) in t.iter().zip(&m) {
        assert_eq!(t.f, m.f, "unpolarized is the same in both conventions");
    }
}

#[test]
fn eval_factor_columns_follow_the_model() {
    // In plane both the classic F_ab(td) and the facet |T_ab|^2 are R_s and R_p at the local
    // incidence angle, and the facet's cross-polarized factors vanish; out of plane they do not.
    let dir = temp();
    let rows = [(20.0, -40.0, 0.0), (45.0, 30.0, 0.0), (60.0, 75.0, 0.0)];
    let file = geometry_file(dir.path(), "plane.csv", &rows);
    let params = "rho_d=0.01,rho_s=1,s=0.2,q=2,n=1.5,kappa=0.01";
    let classic = eval(dir.path(), params, "pp", &["--model", "classic"], &file);
    let facet = eval(
        dir.path(),
        params,
        "pp",
        &["--model", "priest-germer"],
        &file,
    );
    for (c, t) in classic.iter().zip(&facet) {
        for k in [0, 3] {
            assert!(
                rel_err(c.q[k], t.q[k]) < RECOMPOSE_REL_TOL,
                "factor {k} at {:?}: fresnel {:e}, t2 {:e}",
                (c.theta_i, c.theta_s),
                c.q[k],
                t.q[k]
            );
        }
        assert_eq!((t.q[1], t.q[2]), (0.0, 0.0), "in plane T_sp = T_ps = 0");
    }
    let out = geometry_file(dir.path(), "out.csv", &[(45.0, 30.0, 60.0)]);
    let facet = eval(
        dir.path(),
        params,
        "sp",
        &["--model", "priest-germer"],
        &out,
    );
    assert!(
        facet[0].q[1] > 0.0 && facet[0].q[2] > 0.0,
        "{:?}",
        facet[0].q
    );
}

#[test]
fn classic_model_uses_sigma_one_over_four_cos_cos() {
    // At the specular direction th = 0, so Blinn's G = 1 and F(td = ti) = R_s = Q_ss:
    // classic f = rho_s D R_s / (4 cos^2 ti), while Eq. 27 gives rho_s D (R_s / 2) / (2 cos ti)^2.
    let dir = temp();
    let angles = [0.0, 20.0, 45.0, 60.0, 80.0];
    let rows: Vec<(f64, f64, f64)> = angles.iter().map(|&t| (t, t, 0.0)).collect();
    let file = geometry_file(dir.path(), "specular.csv", &rows);
    let params = "rho_d=0,rho_s=1,s=0.2,q=2,n=1.5,kappa=0.01";
    let classic = eval(dir.path(), params, "ss", &["--model", "classic"], &file);
    let rr = eval(dir.path(), params, "ss", &["--model", "rr"], &file);
    for (c, r) in classic.iter().zip(&rr) {
        let cos_ti = c.theta_i.to_radians().cos();
        let want = c.d * c.q[0] / (4.0 * cos_ti * cos_ti);
        assert!(
            rel_err(c.f, want) < RECOMPOSE_REL_TOL,
            "classic at ti = {}: f = {:e}, want {want:e}",
            c.theta_i,
            c.f
        );
        assert!(rel_err(c.f, 2.0 * r.f) < RECOMPOSE_REL_TOL);
    }
}

#[test]
fn eval_accepts_a_data_file_as_the_geometry_file() {
    let dir = temp();
    let path = example("glossy_paint_rr_abc.csv");
    let rows = eval(dir.path(), PARAMS, "pp", &[], &path);
    let text = std::fs::read_to_string(&path).expect("bundled file");
    let want: Vec<(f64, f64, f64)> = text
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<f64> = l
                .split(',')
                .skip(3)
                .take(3)
                .map(|t| t.parse().expect("a number"))
                .collect();
            (f[0], f[1], f[2])
        })
        .collect();
    assert_eq!(rows.len(), 3420);
    assert_eq!(rows.len(), want.len());
    for (row, w) in rows.iter().zip(&want) {
        assert_eq!((row.theta_i, row.theta_s, row.phi_s), *w);
        // In-plane: the cross-polarized factors vanish exactly (MODEL.md).
        assert_eq!(row.q[1], 0.0);
        assert_eq!(row.q[2], 0.0);
        assert!(row.f.is_finite() && row.f > 0.0, "{row:?}");
    }
}

#[test]
fn eval_rejects_bad_input_with_exit_2() {
    let dir = temp();
    let good = geometry_file(dir.path(), "g.csv", &GEOMETRIES);
    let no_phi = write(
        dir.path(),
        "no_phi.csv",
        b"theta_i_deg,theta_s_deg\n20,10\n",
    );
    let cases: [(&str, &str, &Path, &str); 4] = [
        (PARAMS, "ss", &no_phi, "phi_s_deg"),
        ("rho_d=0.05,rho_s=1,s=0.2,q=2,n=1.5", "ss", &good, "kappa"),
        (
            "rho_d=0.05,rho_s=1,s=0.2,q=2,n=1.5,kappa=0,x=1",
            "ss",
            &good,
            "x",
        ),
        (PARAMS, "sx", &good, "sx"),
    ];
    for (params, channel, file, needle) in cases {
        let o = rrfit_in(
            dir.path(),
            [
                "eval".as_ref(),
                "--params".as_ref(),
                params.as_ref(),
                "--polarization".as_ref(),
                channel.as_ref(),
                file.as_os_str(),
            ],
        );
        let err = input_error(&o, &format!("eval {params} {channel}"));
        assert!(err.contains(needle), "{needle}: {err}");
    }
    let o = rrfit_in(
        dir.path(),
        [
            "eval",
            "--params",
            PARAMS,
            "--polarization",
            "ss",
            "absent.csv",
        ],
    );
    let err = input_error(&o, "eval on a missing file");
    assert!(
        one_message(&err, "missing file").contains("absent.csv"),
        "{err}"
    );
}

// ----- scenes -------------------------------------------------------------------------------

#[test]
fn scenes_lists_the_bundled_files() {
    let dir = temp();
    for (name, material, wavelengths, rows) in BUNDLED {
        let path = example(name);
        let o = rrfit_in(dir.path(), [OsStr::new("scenes"), path.as_os_str()]);
        let out = ok(&o, name);
        let first = out.lines().next().unwrap_or_default();
        assert_eq!(
            first,
            format!(
                "{}: {rows} rows, 1 material, {} wavelength{}, 5 polarizations",
                path.display(),
                wavelengths.len(),
                if wavelengths.len() == 1 { "" } else { "s" }
            ),
            "{name}"
        );
        for wl in wavelengths {
            assert!(
                out.contains(&format!("\n{material}, {wl} um: ")),
                "{name}: no block for {material} at {wl} um\n{out}"
            );
        }
        let listed: BTreeSet<&str> = out
            .lines()
            .filter_map(|l| l.split_whitespace().next())
            .filter(|w| CHANNELS.contains(w))
            .collect();
        assert_eq!(listed.len(), 5, "{name}: channels {listed:?}\n{out}");
        assert!(o.stderr.is_empty(), "{name}: {}", stderr(&o));
    }
}

#[test]
fn scenes_rejects_bad_files_with_one_message_naming_file_and_line() {
    let h = DATA_HEADER;
    let good = "m,0.5,ss,20,10,0,0.1";
    let cases: Vec<(&str, Vec<u8>, u64, &str)> = vec![
        (
            "missing_column",
            b"material,wavelength_um,polarization,theta_i_deg,theta_s_deg,brdf\nm,0.5,ss,20,10,0.1\n"
                .to_vec(),
            1,
            "expected 7",
        ),
        (
            "short_row",
            format!("{h}\n{good}\nm,0.5,ss,20,11,0\n").into_bytes(),
            3,
            "missing brdf",
        ),
        (
            "non_number",
            format!("{h}\n{good}\nm,0.5,ss,20,abc,0,0.1\n").into_bytes(),
            3,
            "'abc' is not a number",
        ),
        (
            "nan",
            format!("{h}\nm,0.5,ss,20,10,0,NaN\n").into_bytes(),
            2,
            "NaN",
        ),
        (
            "zero_brdf",
            format!("{h}\n{good}\nm,0.5,pp,20,10,0,0.2\nm,0.5,ss,20,12,0,0\n").into_bytes(),
            4,
            "not positive",
        ),
        (
            "negative_brdf",
            format!("{h}\nm,0.5,ss,20,10,0,-1e-3\n").into_bytes(),
            2,
            "not positive",
        ),
        (
            "unknown_polarization",
            format!("{h}\n{good}\nm,0.5,sq,20,11,0,0.1\n").into_bytes(),
            3,
            "unknown polarization 'sq'",
        ),
        (
            "non_utf8",
            [
                format!("{h}\n{good}\n").into_bytes(),
                b"m\xff\xfe,0.5,ss,20,11,0,0.1\n".to_vec(),
            ]
            .concat(),
            3,
            "UTF-8",
        ),
        ("empty", Vec::new(), 1, "empty"),
        (
            "header_only",
            format!("{h}\n").into_bytes(),
            2,
            "no data rows",
        ),
        (
            "duplicate_row",
            format!("{h}\n{good}\nm,0.5,pp,20,10,0,0.1\nm,0.5,ss,20,10,0,0.2\n").into_bytes(),
            4,
            "duplicate row: line 2 and line 4",
        ),
    ];
    let dir = temp();
    for (name, bytes, line, needle) in cases {
        let path = write(dir.path(), &format!("{name}.csv"), &bytes);
        let o = rrfit_in(dir.path(), [OsStr::new("scenes"), path.as_os_str()]);
        let err = input_error(&o, name);
        let msg = one_message(&err, name);
        let at = format!("{}:{line}: ", path.display());
        assert!(msg.contains(&at), "{name}: expected '{at}' in\n{msg}");
        assert!(
            msg.contains(needle),
            "{name}: expected '{needle}' in\n{msg}"
        );
    }
    // A file that does not exist is named too.
    let o = rrfit_in(dir.path(), ["scenes", "no_such_file.csv"]);
    let err = input_error(&o, "missing file");
    assert!(one_message(&err, "missing file").contains("no_such_file.csv"));
}

// ----- synth --------------------------------------------------------------------------------

/// Runs `rrfit synth` with `args` and `--out out`.
fn synth(dir: &Path, out: &Path, args: &[&str]) -> Output {
    let mut all: Vec<&OsStr> = vec!["synth".as_ref()];
    all.extend(args.iter().map(OsStr::new));
    all.push("--out".as_ref());
    all.push(out.as_os_str());
    rrfit_in(dir, &all)
}

#[test]
fn synth_writes_a_file_that_scenes_accepts() {
    let dir = temp();
    let out = dir.path().join("synth.csv");
    let args = [
        "--params",
        PARAMS,
        "--theta-i",
        "20,60,75",
        "--theta-s",
        "-80:80:2",
        "--channels",
        "ss,pp,unpolarized",
        "--material",
        "test paint",
        "--wavelength",
        "0.6328",
    ];
    let o = synth(dir.path(), &out, &args);
    ok(&o, "synth");
    // 3 incident angles x 81 scatter angles x 3 channels.
    let rows = 3 * 81 * 3;
    assert!(
        stderr(&o).contains(&format!("wrote {rows} rows")),
        "{}",
        stderr(&o)
    );
    let text = std::fs::read_to_string(&out).expect("synth output");
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(DATA_HEADER));
    assert_eq!(lines.count(), rows);

    let o = rrfit_in(dir.path(), [OsStr::new("scenes"), out.as_os_str()]);
    let summary = ok(&o, "scenes on synth output");
    assert!(
        summary.starts_with(&format!(
            "{}: {rows} rows, 1 material, 1 wavelength, 3 polarizations",
            out.display()
        )),
        "{summary}"
    );
    assert!(
        summary.contains("test paint, 0.6328 um: 729 rows"),
        "{summary}"
    );
    for channel in ["ss", "pp", "unpolarized"] {
        let line = summary
            .lines()
            .find(|l| l.split_whitespace().next() == Some(channel))
            .unwrap_or_else(|| panic!("no {channel} line\n{summary}"));
        let counts: Vec<&str> = line.split_whitespace().skip(1).collect();
        assert_eq!(counts, ["81", "81", "81", "243"], "{line}");
    }
}

#[test]
fn synth_default_grid_has_4_by_171_by_3_rows() {
    let dir = temp();
    let out = dir.path().join("default.csv");
    ok(&synth(dir.path(), &out, &["--params", PARAMS]), "synth");
    let text = std::fs::read_to_string(&out).expect("synth output");
    assert_eq!(text.lines().count(), 1 + 4 * 171 * 3);
}

#[test]
fn synth_is_reproducible_from_its_seed() {
    let dir = temp();
    let base = [
        "--params",
        PARAMS,
        "--theta-i",
        "20,60",
        "--theta-s",
        "-60:60:5",
    ];
    let run = |name: &str, seed: &str| {
        let out = dir.path().join(name);
        let mut args = base.to_vec();
        args.extend(["--seed", seed]);
        ok(&synth(dir.path(), &out, &args), name);
        std::fs::read(&out).expect("synth output")
    };
    let a = run("a.csv", "7");
    let b = run("b.csv", "7");
    let c = run("c.csv", "8");
    assert_eq!(a, b, "the same seed gives the same bytes");
    assert_ne!(a, c, "another seed gives other noise");
    assert_eq!(
        String::from_utf8_lossy(&a).lines().count(),
        String::from_utf8_lossy(&c).lines().count()
    );
}

#[test]
fn synth_without_noise_is_the_model_that_eval_prints() {
    let dir = temp();
    let out = dir.path().join("exact.csv");
    for channel in ["ss", "pp", "unpolarized"] {
        let args = [
            "--params",
            PARAMS,
            "--theta-i",
            "20,80",
            "--theta-s",
            "-85:85:17",
            "--channels",
            channel,
            "--noise",
            "0",
            "--floor",
            "0",
        ];
        ok(&synth(dir.path(), &out, &args), channel);
        let text = std::fs::read_to_string(&out).expect("synth output");
        let brdf: Vec<f64> = text
            .lines()
            .skip(1)
            .map(|l| {
                l.rsplit(',')
                    .next()
                    .and_then(|t| t.parse().ok())
                    .expect("brdf")
            })
            .collect();
        let rows = eval(dir.path(), PARAMS, channel, &[], &out);
        assert_eq!(rows.len(), brdf.len());
        assert_eq!(rows.len(), 2 * 11);
        for (row, x) in rows.iter().zip(&brdf) {
            assert_eq!(row.f, *x, "{channel} at {row:?}");
        }
    }
}

#[test]
fn synth_rejects_bad_arguments_and_writes_nothing() {
    let cases: [(&str, Vec<&str>, &str); 6] = [
        (
            "theta_i 95",
            vec!["--params", PARAMS, "--theta-i", "95"],
            "--theta-i: 95 is outside [0, 90)",
        ),
        (
            "theta_s 90",
            vec!["--params", PARAMS, "--theta-s", "-90:0:10"],
            "--theta-s",
        ),
        (
            "unknown channel",
            vec!["--params", PARAMS, "--channels", "ss,xp"],
            "unknown polarization 'xp'",
        ),
        (
            "rho_d out of bounds",
            vec!["--params", "rho_d=2,rho_s=1,s=0.2,q=2,n=1.5,kappa=0"],
            "rho_d = 2 is outside [0, 1]",
        ),
        (
            "q out of bounds",
            vec!["--params", "rho_d=0.1,rho_s=1,s=0.2,q=1.2,n=1.5,kappa=0"],
            "q = 1.2 is outside [1.5, 10]",
        ),
        (
            "missing kappa",
            vec!["--params", "rho_d=0.1,rho_s=1,s=0.2,q=2,n=1.5"],
            "kappa is missing",
        ),
    ];
    for (name, args, needle) in cases {
        let dir = temp();
        let out = dir.path().join("out.csv");
        let o = synth(dir.path(), &out, &args);
        let err = input_error(&o, name);
        assert!(
            err.contains(needle),
            "{name}: expected '{needle}' in\n{err}"
        );
        assert!(!out.exists(), "{name}: the output file was created");
        let left: Vec<_> = std::fs::read_dir(dir.path())
            .expect("temp folder")
            .map(|e| e.map(|e| e.file_name()))
            .collect();
        assert!(left.is_empty(), "{name}: files left behind: {left:?}");
    }
}

// ----- help ---------------------------------------------------------------------------------

/// The subcommands that `rrfit --help` lists (clap's own `help` left out).
fn listed_subcommands(top: &str) -> Vec<String> {
    top.lines()
        .skip_while(|l| l.trim() != "Commands:")
        .skip(1)
        .take_while(|l| !l.trim().is_empty())
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .map(str::to_string)
        .collect()
}

#[test]
fn help_of_every_subcommand_exits_0() {
    let dir = temp();
    let top = ok(&rrfit_in(dir.path(), ["--help"]), "rrfit --help");
    let listed = listed_subcommands(&top);
    // The options each documented command must show (docs/CLI.md).
    let expected: [(&str, &[&str]); 3] = [
        ("scenes", &["<FILE>"]),
        (
            "eval",
            &[
                "--params",
                "--polarization",
                "--convention",
                "--model",
                "<GEOMETRY>",
            ],
        ),
        (
            "synth",
            &[
                "--params",
                "--theta-i",
                "--theta-s",
                "--channels",
                "--noise",
                "--floor",
                "--seed",
                "--material",
                "--wavelength",
                "--convention",
                "--model",
                "--out",
            ],
        ),
    ];
    for (sub, _) in expected {
        assert!(
            listed.iter().any(|c| c == sub),
            "rrfit --help lacks {sub}\n{top}"
        );
    }
    // Every listed command, documented here or not, has a working --help.
    for sub in &listed {
        let options = expected
            .iter()
            .find(|(name, _)| name == sub)
            .map_or(&[][..], |(_, o)| *o);
        for args in [vec![sub.as_str(), "--help"], vec!["help", sub.as_str()]] {
            let out = ok(&rrfit_in(dir.path(), &args), &format!("{args:?}"));
            assert!(
                out.contains(&format!("Usage: rrfit {sub}")),
                "{args:?}\n{out}"
            );
            for opt in options {
                assert!(out.contains(opt), "{args:?} lacks {opt}\n{out}");
            }
        }
    }
    let o = rrfit_in(dir.path(), ["--version"]);
    assert!(ok(&o, "--version").starts_with("rrfit "));
}
