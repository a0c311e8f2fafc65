//! NIST's Mueller-matrix layout: conversion to our channels and geometry (against rows worked
//! out by hand and against the shared whole-hemisphere conversion), detection by header, rows
//! that are not physical, the material rule, `rrfit import mueller`, and the size of the
//! `rrfit scenes` summary on scattered files, and studies of Mueller and out-of-plane files.

use std::collections::HashMap;
use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use rrfit::data::mueller::MUELLER_ELEMENT_TOL;
use rrfit::data::{
    Dataset, Layout, LoadOptions, MAX_SUMMARY_WIDTH, load_file, load_file_with, parse_bytes,
    parse_bytes_with,
};
use rrfit::fit::FitOptions;
use rrfit::model::{Channel, ModelKind, ModelSpec, ParamSpace};
use rrfit::search::Backend;
use rrfit::study::compare::{fit_other_models, planned_fits};
use rrfit::study::tables::comparisons;
use rrfit::study::{
    Inputs, Progress, StudyOptions, load_inputs, load_inputs_with, plan_study, run_study,
};
use rrfit::synth::{SynthGeometry, SynthSpec, generate_with, to_csv};

const MUELLER_HEADER: &str = "lambda,thetai,phi,thetar,phir,f_r11,f_r12/f_r11,f_r13/f_r11,\
f_r14/f_r11,f_r21/f_r11,f_r22/f_r11,f_r23/f_r11,f_r24/f_r11,f_r31/f_r11,f_r32/f_r11,\
f_r33/f_r11,f_r34/f_r11,f_r41/f_r11,f_r42/f_r11,f_r43/f_r11,f_r44/f_r11";

/// The conversion is a few products and sums of decimal inputs: f64 rounding only.
const CONVERSION_REL_TOL: f64 = 1e-12;

/// The shared hemisphere file prints the BRDF to 6 significant digits: a relative rounding
/// error of at most 5e-6.
const SIX_DIGITS_REL_TOL: f64 = 5e-6;

/// `scenes` fits one screen: under 60 lines.
const SCREEN_LINES: usize = 60;

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples/data")
        .join(name)
}

fn raw_ptfe() -> PathBuf {
    example("raw/PTFE.data.csv")
}

fn rrfit(args: &[&OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rrfit"))
        .args(args)
        .output()
        .expect("the rrfit binary runs")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// A Mueller row: geometry, f11 and the named normalized elements (others 0).
fn mueller_line(geom: [f64; 5], f11: f64, elements: &[(&str, f64)]) -> String {
    const NAMES: [&str; 15] = [
        "m12", "m13", "m14", "m21", "m22", "m23", "m24", "m31", "m32", "m33", "m34", "m41", "m42",
        "m43", "m44",
    ];
    let mut cells: Vec<String> = geom.iter().map(|g| g.to_string()).collect();
    cells.push(f11.to_string());
    for n in NAMES {
        let v = elements.iter().find(|(k, _)| *k == n).map_or(0.0, |e| e.1);
        cells.push(v.to_string());
    }
    cells.join(",")
}

fn mueller_file(lines: &[String]) -> Vec<u8> {
    let mut s = format!("{MUELLER_HEADER}\n");
    for l in lines {
        s.push_str(l);
        s.push('\n');
    }
    s.into_bytes()
}

fn rel(got: f64, want: f64) -> f64 {
    (got - want).abs() / want.abs()
}

/// The five rows (in channel order) converted from the Mueller row on `line`.
fn rows_of(ds: &Dataset, line: u64) -> Vec<&rrfit::data::Row> {
    ds.rows.iter().filter(|r| r.line == line).collect()
}

// ----- conversion -------------------------------------------------------------------------------

#[test]
fn conversion_matches_rows_worked_out_by_hand() {
    let bytes = mueller_file(&[
        // The first row of NIST's PTFE file (normal incidence, out of plane).
        "0.351,-0.001,0,80.0258,-156.038,2.62E-01,0.0127079,-0.0221374,0.00796103,0.0179478,\
         -0.00716277,0.00680497,-0.00929149,0.0035212,0.0153311,0.0141456,0.0126069,0.0404297,\
         -0.0321454,-0.132097,-0.0418099"
            .to_string(),
        // Backscatter side in plane (phir = 180), forward side in plane (phir = 0, and a
        // rounding-noise azimuth), and out of plane.
        mueller_line(
            [0.633, -30.0, 0.0, 45.0, 180.0],
            0.2,
            &[("m12", 0.1), ("m21", -0.05), ("m22", 0.3)],
        ),
        mueller_line([0.633, -30.0, 0.0, 20.0, 0.0], 0.2, &[]),
        mueller_line([0.633, -30.0, 0.0, 25.0, 3.18e-14], 0.2, &[]),
        mueller_line([0.633, -30.0, 0.0, 50.0, -120.0], 0.2, &[("m22", 0.3)]),
    ]);
    let loaded = parse_bytes_with(&bytes, "hand.csv", &LoadOptions::default()).expect("loads");
    assert_eq!(loaded.layout, Layout::Mueller);
    let ds = &loaded.dataset;
    assert_eq!(ds.rows.len(), 25);

    // Line 2, by hand: f11 = 0.262, m12 = 0.0127079, m21 = 0.0179478, m22 = -0.00716277;
    // f11/2 = 0.131 and ss = 0.131 * 1.02349293, sp = 0.131 * 1.00192287,
    // ps = 0.131 * 1.01240267, pp = 0.131 * 0.96218153.
    let want = [
        (Channel::Ss, 0.13407757383),
        (Channel::Sp, 0.13125189597),
        (Channel::Ps, 0.13262474977),
        (Channel::Pp, 0.12604578043),
        (Channel::Unpolarized, 0.262),
    ];
    let got = rows_of(ds, 2);
    assert_eq!(got.len(), 5);
    for (r, (c, v)) in got.iter().zip(want) {
        assert_eq!(r.channel, c);
        assert!(
            rel(r.brdf, v) < CONVERSION_REL_TOL,
            "{c}: {} vs {v}",
            r.brdf
        );
        // Source at azimuth 180 with thetai < 0: theta_i = |thetai|, phi_s = phir.
        assert_eq!(
            (r.theta_i_deg, r.theta_s_deg, r.phi_s_deg),
            (0.001, 80.0258, -156.038)
        );
        assert_eq!(r.wavelength_um, 0.351);
    }

    // Line 3, by hand: f11 = 0.2, m12 = 0.1, m21 = -0.05, m22 = 0.3: ss = 0.1 * 1.35,
    // sp = 0.1 * 0.85, ps = 0.1 * 0.55, pp = 0.1 * 1.25; phir = 180 is the backscatter side.
    let want = [0.135, 0.085, 0.055, 0.125, 0.2];
    for (r, v) in rows_of(ds, 3).iter().zip(want) {
        assert!(
            rel(r.brdf, v) < CONVERSION_REL_TOL,
            "{}: {} vs {v}",
            r.channel,
            r.brdf
        );
        assert_eq!(
            (r.theta_i_deg, r.theta_s_deg, r.phi_s_deg),
            (30.0, -45.0, 0.0)
        );
    }
    // Line 4: forward side, a non-polarizing matrix: every polarized channel is f11 / 2.
    for r in rows_of(ds, 4) {
        let v = if r.channel == Channel::Unpolarized {
            0.2
        } else {
            0.1
        };
        assert!(rel(r.brdf, v) < CONVERSION_REL_TOL);
        assert_eq!((r.theta_s_deg, r.phi_s_deg), (20.0, 0.0));
    }
    // Line 5: an azimuth of 3e-14 degrees is in plane.
    for r in rows_of(ds, 5) {
        assert_eq!((r.theta_s_deg, r.phi_s_deg), (25.0, 0.0));
    }
    // Line 6: out of plane, m22 = 0.3: ss = pp = 0.1 * 1.3, sp = ps = 0.1 * 0.7.
    let want = [0.13, 0.07, 0.07, 0.13, 0.2];
    for (r, v) in rows_of(ds, 6).iter().zip(want) {
        assert!(
            rel(r.brdf, v) < CONVERSION_REL_TOL,
            "{}: {} vs {v}",
            r.channel,
            r.brdf
        );
        assert_eq!(
            (r.theta_i_deg, r.theta_s_deg, r.phi_s_deg),
            (30.0, 50.0, -120.0)
        );
    }
}

#[test]
fn positive_thetai_puts_the_source_at_phi() {
    // thetai > 0 at phi = 0: the source is at azimuth 0, so phir = 180 is the forward side.
    let bytes = mueller_file(&[
        mueller_line([0.5, 30.0, 0.0, 40.0, 180.0], 0.2, &[]),
        mueller_line([0.5, 30.0, 0.0, 40.0, 0.0], 0.2, &[]),
        mueller_line([0.5, 30.0, 0.0, 40.0, 90.0], 0.2, &[]),
    ]);
    let ds = parse_bytes(&bytes, "pos.csv").expect("loads");
    let geo: Vec<(f64, f64, f64)> = ds
        .rows
        .iter()
        .step_by(5)
        .map(|r| (r.theta_i_deg, r.theta_s_deg, r.phi_s_deg))
        .collect();
    assert_eq!(
        geo,
        vec![(30.0, 40.0, 0.0), (30.0, -40.0, 0.0), (30.0, 40.0, -90.0)]
    );
}

#[test]
fn raw_ptfe_reproduces_the_hemisphere_file() {
    let opts = LoadOptions {
        material: Some("NIST PTFE".into()),
        skip_bad: false,
    };
    let mine = load_file_with(&raw_ptfe(), &opts).expect("raw loads");
    assert_eq!(mine.layout, Layout::Mueller);
    assert!(mine.skipped.is_empty());
    let theirs = load_file(&example("nist_ptfe_hemisphere.csv")).expect("hemisphere loads");
    assert_eq!(mine.dataset.rows.len(), 7296 * 5);
    assert_eq!(mine.dataset.rows.len(), theirs.rows.len());

    // The hemisphere file keeps in-plane backscatter rows as (theta_s, 180) and rounding-noise
    // azimuths (3e-14) as they are; ours signs them: compare the directions.
    type Key = (String, u64, Channel, u64, u64, u64);
    let key = |r: &rrfit::data::Row| -> Key {
        let (ts, ps) = if r.theta_s_deg < 0.0 {
            (-r.theta_s_deg, 180.0)
        } else if r.phi_s_deg.abs() < 1e-9 {
            (r.theta_s_deg, 0.0)
        } else {
            (r.theta_s_deg, r.phi_s_deg)
        };
        (
            r.material.to_string(),
            r.wavelength_um.to_bits(),
            r.channel,
            r.theta_i_deg.to_bits(),
            ts.to_bits(),
            ps.to_bits(),
        )
    };
    let want: HashMap<Key, f64> = theirs.rows.iter().map(|r| (key(r), r.brdf)).collect();
    assert_eq!(
        want.len(),
        theirs.rows.len(),
        "hemisphere keys are distinct"
    );
    let mut worst = 0.0f64;
    for r in &mine.dataset.rows {
        let w = want
            .get(&key(r))
            .unwrap_or_else(|| panic!("line {}: {r:?} is not in the hemisphere file", r.line));
        worst = worst.max(rel(r.brdf, *w));
    }
    assert!(
        worst <= SIX_DIGITS_REL_TOL,
        "worst relative difference {worst}"
    );
    // In-plane rows: the 432 of NIST's file (phir = 0 or 180), 18 per wavelength and theta_i.
    let signed = mine
        .dataset
        .rows
        .iter()
        .filter(|r| r.phi_s_deg == 0.0)
        .count();
    assert_eq!(signed, 432 * 5);
}

// ----- detection, material, bad rows ------------------------------------------------------------

#[test]
fn layout_is_detected_by_the_header() {
    let ours = load_file_with(&example("nist_ptfe_inplane.csv"), &LoadOptions::default())
        .expect("ours loads");
    assert_eq!(ours.layout, Layout::Rows);
    // A BOM and CRLF line ends, as NIST's own file has.
    let mut bytes = b"\xEF\xBB\xBF".to_vec();
    bytes.extend(
        format!(
            "{MUELLER_HEADER}\r\n{}\r\n",
            mueller_line([0.5, -10.0, 0.0, 5.0, 0.0], 0.3, &[])
        )
        .bytes(),
    );
    let m = parse_bytes_with(&bytes, "crlf.csv", &LoadOptions::default()).expect("loads");
    assert_eq!(m.layout, Layout::Mueller);
    assert_eq!(m.dataset.rows.len(), 5);
    // A header that starts like the Mueller one but is not it names the column at fault.
    let bad = MUELLER_HEADER.replace("f_r22/f_r11", "f_r22");
    let err = parse_bytes(format!("{bad}\n").as_bytes(), "bad.csv").unwrap_err();
    assert_eq!(err.line(), Some(1));
    let msg = err.to_string();
    assert!(
        msg.contains("column 11 is 'f_r22', expected 'f_r22/f_r11'"),
        "{msg}"
    );
    assert!(msg.contains("f_r44/f_r11"), "{msg}");
}

#[test]
fn material_is_the_option_or_the_file_name() {
    let bytes = mueller_file(&[mueller_line([0.5, -10.0, 0.0, 5.0, 0.0], 0.3, &[])]);
    let of = |source: &str, material: Option<&str>| {
        let opts = LoadOptions {
            material: material.map(str::to_string),
            skip_bad: false,
        };
        let ds = parse_bytes_with(&bytes, source, &opts)
            .expect("loads")
            .dataset;
        ds.materials()
    };
    assert_eq!(of("dir/PTFE.data.csv", None), ["PTFE"]);
    assert_eq!(of("dir/white paint.csv", None), ["white paint"]);
    assert_eq!(of("dir/PTFE.data.csv", Some("NIST PTFE")), ["NIST PTFE"]);
}

#[test]
fn rows_that_are_not_physical_are_errors_with_their_line() {
    let good = mueller_line([0.5, -10.0, 0.0, 5.0, 0.0], 0.3, &[("m33", 0.9)]);
    // |m33| = 1 + TOL / 2 passes (noise); 1 + 2 TOL does not.
    let noisy = mueller_line(
        [0.5, -10.0, 0.0, 6.0, 0.0],
        0.3,
        &[("m33", 1.0 + MUELLER_ELEMENT_TOL / 2.0)],
    );
    let element = mueller_line(
        [0.5, -10.0, 0.0, 7.0, 0.0],
        0.3,
        &[("m33", -(1.0 + 2.0 * MUELLER_ELEMENT_TOL))],
    );
    // pp = f11 (1 - 0.6 - 0.6 + 0) / 2 < 0 although every |m_ij| <= 1.
    let channel = mueller_line(
        [0.5, -10.0, 0.0, 8.0, 0.0],
        0.3,
        &[("m12", 0.6), ("m21", 0.6)],
    );
    let zero_f11 = mueller_line([0.5, -10.0, 0.0, 9.0, 0.0], 0.0, &[]);

    // A blank line after the header: line numbers are the file's.
    let file = |bad: &str| {
        format!(
            "{MUELLER_HEADER}\n\n{good}\n{noisy}\n{bad}\n{good2}\n",
            good2 = good.replace(",5,", ",4,")
        )
        .into_bytes()
    };
    let err = parse_bytes(&file(&element), "m.csv").unwrap_err();
    assert_eq!(err.line(), Some(5));
    assert_eq!(err.column(), Some("f_r33/f_r11"));
    let msg = err.to_string();
    assert!(msg.starts_with("m.csv:5: "), "{msg}");
    assert!(
        msg.contains("m33 = -1.1 is not physical") && msg.contains("[-1, 1]"),
        "{msg}"
    );
    assert!(msg.contains("--skip-bad"), "{msg}");

    let msg = parse_bytes(&file(&channel), "m.csv")
        .unwrap_err()
        .to_string();
    assert!(msg.starts_with("m.csv:5: "), "{msg}");
    assert!(
        msg.contains("the pp channel") && msg.contains("not positive"),
        "{msg}"
    );
    let msg = parse_bytes(&file(&zero_f11), "m.csv")
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("column 'f_r11'") && msg.contains("unpolarized"),
        "{msg}"
    );

    // --skip-bad: the bad row is counted and left out, the others kept.
    let opts = LoadOptions {
        material: None,
        skip_bad: true,
    };
    let two_bad = format!("{MUELLER_HEADER}\n\n{good}\n{element}\n{noisy}\n{channel}\n");
    let l = parse_bytes_with(two_bad.as_bytes(), "m.csv", &opts).expect("loads");
    assert_eq!(l.skipped.iter().map(|s| s.line).collect::<Vec<_>>(), [4, 6]);
    assert_eq!(l.dataset.rows.len(), 10);
    let note = l.skipped_note().expect("a note");
    assert!(
        note.contains("skipped 2 Mueller rows") && note.contains("line 4"),
        "{note}"
    );
    assert!(!note.contains('\n'));
    // Nothing left is still an error.
    let none = format!("{MUELLER_HEADER}\n{element}\n");
    assert!(parse_bytes_with(none.as_bytes(), "m.csv", &opts).is_err());
}

#[test]
fn malformed_mueller_rows_are_errors_even_with_skip_bad() {
    let opts = LoadOptions {
        material: None,
        skip_bad: true,
    };
    let good = mueller_line([0.5, -10.0, 0.0, 5.0, 0.0], 0.3, &[]);
    for (bad, column, what) in [
        (good.replacen("0.5", "x", 1), Some("lambda"), "not a number"),
        (
            good.replacen("-10", "-95", 1),
            Some("thetai"),
            "outside (-90, 90)",
        ),
        (
            good.replacen(",5,", ",90,", 1),
            Some("thetar"),
            "outside (-90, 90)",
        ),
        (
            good.rsplit_once(',').unwrap().0.to_string(),
            None,
            "found 20 columns",
        ),
    ] {
        let text = format!("{MUELLER_HEADER}\n{good}\n{bad}\n");
        let err = parse_bytes_with(text.as_bytes(), "m.csv", &opts).unwrap_err();
        assert_eq!(err.line(), Some(3), "{bad}");
        assert_eq!(err.column(), column, "{bad}");
        assert!(err.to_string().contains(what), "{err}");
    }
    // The same geometry twice is a duplicate naming both lines.
    let text = format!("{MUELLER_HEADER}\n{good}\n{good}\n");
    let msg = parse_bytes(text.as_bytes(), "m.csv")
        .unwrap_err()
        .to_string();
    assert!(msg.contains("line 2 and line 3"), "{msg}");
}

// ----- rrfit import mueller ----------------------------------------------------------------------

#[test]
fn import_writes_our_layout_and_leaves_the_input_alone() {
    let dir = tempfile::tempdir().expect("temp dir");
    let input = dir.path().join("PTFE.data.csv");
    std::fs::copy(raw_ptfe(), &input).expect("copy");
    let before = std::fs::read(&input).expect("read");
    let out = dir.path().join("ptfe.csv");
    let o = rrfit(&[
        OsStr::new("import"),
        OsStr::new("mueller"),
        input.as_os_str(),
        OsStr::new("--out"),
        out.as_os_str(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(text(&o.stdout).contains("7296 Mueller rows -> 36480 rows (PTFE)"));
    assert_eq!(
        std::fs::read(&input).expect("read"),
        before,
        "input unchanged"
    );

    // The written file loads as our layout and holds exactly the converted rows.
    let written = load_file_with(&out, &LoadOptions::default()).expect("output loads");
    assert_eq!(written.layout, Layout::Rows);
    let direct = load_file(&input).expect("input loads");
    assert_eq!(written.dataset.rows.len(), direct.rows.len());
    for (a, b) in written.dataset.rows.iter().zip(&direct.rows) {
        assert_eq!(
            (
                &a.material,
                a.wavelength_um,
                a.channel,
                a.theta_i_deg,
                a.theta_s_deg,
                a.phi_s_deg,
                a.brdf
            ),
            (
                &b.material,
                b.wavelength_um,
                b.channel,
                b.theta_i_deg,
                b.theta_s_deg,
                b.phi_s_deg,
                b.brdf
            )
        );
    }

    // --material, and the input as output refused.
    let o = rrfit(&[
        OsStr::new("import"),
        OsStr::new("mueller"),
        input.as_os_str(),
        OsStr::new("--out"),
        out.as_os_str(),
        OsStr::new("--material"),
        OsStr::new("NIST PTFE"),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(load_file(&out).expect("loads").materials(), ["NIST PTFE"]);
    let o = rrfit(&[
        OsStr::new("import"),
        OsStr::new("mueller"),
        input.as_os_str(),
        OsStr::new("--out"),
        input.as_os_str(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(
        std::fs::read(&input).expect("read"),
        before,
        "input unchanged"
    );
    // A file already in our layout is not imported.
    let o = rrfit(&[
        OsStr::new("import"),
        OsStr::new("mueller"),
        out.as_os_str(),
        OsStr::new("--out"),
        dir.path().join("again.csv").as_os_str(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("not in NIST's Mueller layout"));
    assert!(!dir.path().join("again.csv").exists());
}

#[test]
fn import_reports_a_bad_row_or_skips_it_with_a_note() {
    let dir = tempfile::tempdir().expect("temp dir");
    let input = dir.path().join("s.csv");
    let good = mueller_line([0.5, -10.0, 0.0, 5.0, 0.0], 0.3, &[]);
    let bad = mueller_line([0.5, -10.0, 0.0, 6.0, 0.0], 0.3, &[("m44", 1.5)]);
    std::fs::write(&input, mueller_file(&[good, bad])).expect("write");
    let out = dir.path().join("o.csv");
    let args = |extra: &[&str]| {
        let mut v: Vec<std::ffi::OsString> = vec![
            "import".into(),
            "mueller".into(),
            input.clone().into(),
            "--out".into(),
            out.clone().into(),
        ];
        v.extend(extra.iter().map(|e| std::ffi::OsString::from(*e)));
        v
    };
    let a = args(&[]);
    let o = rrfit(&a.iter().map(|s| s.as_os_str()).collect::<Vec<_>>());
    assert_eq!(o.status.code(), Some(2));
    let err = text(&o.stderr);
    assert!(
        err.contains("s.csv:3: column 'f_r44/f_r11': m44 = 1.5"),
        "{err}"
    );
    assert!(!out.exists());
    let a = args(&["--skip-bad"]);
    let o = rrfit(&a.iter().map(|s| s.as_os_str()).collect::<Vec<_>>());
    assert!(o.status.success(), "{}", text(&o.stderr));
    let err = text(&o.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("skipped 1 Mueller row that is not physical"),
        "{err}"
    );
    assert_eq!(load_file(&out).expect("loads").rows.len(), 5);
}

// ----- rrfit scenes on scattered files -----------------------------------------------------------

fn scenes(path: &Path, extra: &[&str]) -> String {
    let mut args: Vec<&OsStr> = vec![OsStr::new("scenes"), path.as_os_str()];
    args.extend(extra.iter().map(|e| OsStr::new(*e)));
    let o = rrfit(&args);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let out = text(&o.stdout);
    assert!(
        out.lines().count() < SCREEN_LINES,
        "{} lines:\n{out}",
        out.lines().count()
    );
    for l in out.lines() {
        assert!(
            l.chars().count() <= MAX_SUMMARY_WIDTH,
            "{} chars: {l}",
            l.len()
        );
    }
    out
}

#[test]
fn scenes_summarises_the_hemisphere_file_on_one_screen() {
    let out = scenes(&example("nist_ptfe_hemisphere.csv"), &[]);
    // Per wavelength: 1824 geometries x 5 channels, of which NIST's 432 / 4 = 108 in-plane
    // geometries (the rows of nist_ptfe_inplane.csv: 540 per wavelength).
    for wl in ["0.351", "0.532", "0.633", "1.064"] {
        let title = format!(
            "NIST PTFE, {wl} um: 9120 rows, 6 incident angles (in-plane 540, out-of-plane 8580)"
        );
        assert!(out.contains(&title), "{title}\n{out}");
    }
    let ss: Vec<&str> = out
        .lines()
        .filter(|l| l.trim_start().starts_with("ss "))
        .collect();
    assert_eq!(ss.len(), 4, "{out}");
    let cells: Vec<&str> = ss[0].split_whitespace().collect();
    assert_eq!(cells.get(1..3), Some(&["1824", "0.001..75"][..]), "{out}");
    assert_eq!(cells.get(5..7), Some(&["108", "1716"][..]), "{out}");
    assert!(
        out.contains("theta_i_deg (rows): 0.001 (1520), 15 (1515), 30 (1520), 45 (1520), 60 (1520), 75 (1525)"),
        "{out}"
    );
    // The raw Mueller file: the same summary (material from the file name) and its layout.
    let raw = scenes(&raw_ptfe(), &["--material", "NIST PTFE"]);
    let first = raw.lines().next().unwrap_or_default();
    assert!(first.ends_with("36480 rows, 1 material, 4 wavelengths, 5 polarizations (NIST Mueller layout: 7296 rows, 5 channels each)"), "{first}");
    // Titles and incidences as for the hemisphere file; the in-plane backscatter rows signed
    // (the hemisphere file keeps them as theta_s > 0, phi_s = 180).
    let titles = |t: &str| -> Vec<String> {
        t.lines()
            .filter(|l| l.contains(" um: ") || l.contains("theta_i_deg (rows)"))
            .map(str::to_string)
            .collect()
    };
    assert_eq!(titles(&raw), titles(&out));
    assert_eq!(titles(&raw).len(), 8);
    let ss = raw
        .lines()
        .find(|l| l.trim_start().starts_with("ss "))
        .unwrap_or_default();
    let cells: Vec<&str> = ss.split_whitespace().collect();
    assert_eq!(
        cells.get(1..7),
        Some(
            &[
                "1824",
                "0.001..75",
                "-64.1581..81.8699",
                "-173.66..173.66",
                "108",
                "1716"
            ][..]
        ),
        "{raw}"
    );
}

/// A seeded pseudo-random number in [0, 1) (SplitMix64).
fn uniform(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

/// Rows with scattered incidences: `materials` x `wavelengths` x `per` rows, each its own
/// theta_i in [0, 89), out of plane.
fn scattered_file(
    dir: &Path,
    name: &str,
    materials: usize,
    wavelengths: usize,
    per: usize,
) -> PathBuf {
    let mut s = String::from(
        "material,wavelength_um,polarization,theta_i_deg,theta_s_deg,phi_s_deg,brdf\n",
    );
    let mut state = 7u64;
    for m in 0..materials {
        for w in 0..wavelengths {
            for k in 0..per {
                // Distinct (0.0178 deg apart at least), scattered within their slots.
                let ti = (k as f64 + 0.5 * uniform(&mut state)) * 89.0 / per as f64;
                let ts = 85.0 * uniform(&mut state);
                let ps = 170.0 * uniform(&mut state) + 5.0;
                let ch = ["ss", "sp", "ps", "pp", "unpolarized"][k % 5];
                s.push_str(&format!(
                    "material number {m} with a long descriptive label,{},{ch},{ti},{ts},{ps},0.1\n",
                    0.4 + 0.1 * w as f64
                ));
            }
        }
    }
    let path = dir.join(name);
    std::fs::write(&path, s).expect("write");
    path
}

#[test]
fn scenes_of_thousands_of_scattered_incidences_fits_one_screen() {
    let dir = tempfile::tempdir().expect("temp dir");
    // One material, one wavelength, 5000 distinct incidences: a 10-degree histogram.
    let one = scattered_file(dir.path(), "one.csv", 1, 1, 5000);
    let out = scenes(&one, &[]);
    let hist = out
        .lines()
        .find(|l| l.contains("theta_i_deg rows per 10 deg: "))
        .unwrap_or_else(|| panic!("no histogram:\n{out}"));
    let counts: usize = hist
        .split(": ")
        .nth(1)
        .unwrap_or_default()
        .split(", ")
        .map(|bin| {
            bin.split(' ')
                .nth(1)
                .and_then(|n| n.parse::<usize>().ok())
                .expect("count")
        })
        .sum();
    assert_eq!(counts, 5000, "{hist}");
    assert!(hist.contains("0-10 ") && hist.contains("80-90 "), "{hist}");
    assert!(
        out.contains("5000 incident angles (in-plane 0, out-of-plane 5000)"),
        "{out}"
    );

    // 10 materials x 3 wavelengths: too many blocks for the detailed layout, one line each.
    let many = scattered_file(dir.path(), "many.csv", 10, 3, 200);
    let out = scenes(&many, &[]);
    assert_eq!(
        out.lines()
            .filter(|l| l.contains(" um: 200 rows, "))
            .count(),
        30,
        "{out}"
    );
    // 80 materials: one line per material, the rest counted.
    let more = scattered_file(dir.path(), "more.csv", 80, 2, 30);
    let out = scenes(&more, &[]);
    assert!(out.contains("... and 24 more materials"), "{out}");
    assert!(
        out.contains(
            "material number 0 with a long descriptive label: 60 rows, 2 wavelengths (0.4..0.5 um)"
        ),
        "{out}"
    );
}

#[test]
fn eval_reads_the_geometry_of_a_mueller_file() {
    let dir = tempfile::tempdir().expect("temp dir");
    let input = dir.path().join("g.csv");
    std::fs::write(
        &input,
        mueller_file(&[
            mueller_line([0.5, -20.0, 0.0, 30.0, 180.0], 0.3, &[]),
            mueller_line([0.5, -20.0, 0.0, 30.0, 45.0], 0.3, &[]),
        ]),
    )
    .expect("write");
    let o = rrfit(&[
        OsStr::new("eval"),
        OsStr::new("--params"),
        OsStr::new("rho_d=0.1,rho_s=1,s=0.2,q=2,n=1.5,kappa=0"),
        OsStr::new("--polarization"),
        OsStr::new("ss"),
        input.as_os_str(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let out = text(&o.stdout);
    let geo: Vec<Vec<f64>> = out
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .take(3)
                .map(|v| v.parse().expect("number"))
                .collect()
        })
        .collect();
    assert_eq!(geo, [[20.0, -30.0, 0.0], [20.0, 30.0, 45.0]], "{out}");
}

// ----- rrfit study on Mueller and out-of-plane files ---------------------------------------------

#[test]
fn a_study_reads_mueller_files_with_the_material_label_and_skip_bad() {
    let dir = tempfile::tempdir().expect("temp dir");
    let input = dir.path().join("s.csv");
    let good = mueller_line([0.5, -10.0, 0.0, 5.0, 0.0], 0.3, &[]);
    let bad = mueller_line([0.5, -10.0, 0.0, 6.0, 0.0], 0.3, &[("m44", 1.5)]);
    std::fs::write(&input, mueller_file(&[good, bad])).expect("write");
    let strict = load_inputs(std::slice::from_ref(&input));
    assert_eq!(strict.failures.len(), 1);
    assert!(
        strict.failures[0].message.contains("s.csv:3"),
        "{}",
        strict.failures[0].message
    );
    let opts = LoadOptions {
        material: Some("PTFE sample".into()),
        skip_bad: true,
    };
    let inputs = load_inputs_with(std::slice::from_ref(&input), &opts);
    assert!(inputs.failures.is_empty());
    assert_eq!(inputs.datasets[0].materials(), ["PTFE sample"]);
    assert_eq!(inputs.notes.len(), 1);
    assert!(
        inputs.notes[0].contains("skipped 1 Mueller row"),
        "{}",
        inputs.notes[0]
    );
}

#[test]
fn a_study_by_default_fits_sp_and_ps_alone_where_they_are_out_of_plane() {
    let inputs = load_inputs(&[example("nist_ptfe_hemisphere.csv")]);
    let options = |cross_out_of_plane| StudyOptions {
        channels: vec![Channel::Ss, Channel::Pp],
        spec: ModelSpec::default(),
        space: ParamSpace::default(),
        fit: FitOptions::default(),
        truncate: Vec::new(),
        cross_out_of_plane,
    };
    let plan = plan_study(&inputs, &options(true)).expect("plan");
    assert_eq!(plan.scenes.len(), 4, "four wavelengths");
    for s in &plan.scenes {
        assert_eq!(
            s.fitted,
            [Channel::Ss, Channel::Pp, Channel::Sp, Channel::Ps]
        );
        let joint = s.joint.as_ref().expect("the joint fit");
        assert_eq!(joint.channels, [Channel::Ss, Channel::Pp]);
    }
    let asked = plan_study(&inputs, &options(false)).expect("plan");
    assert!(
        asked
            .scenes
            .iter()
            .all(|s| s.fitted == [Channel::Ss, Channel::Pp])
    );
    // In-plane files have no sp or ps to add.
    let glossy = load_inputs(&[example("glossy_paint_rr_abc.csv")]);
    let plan = plan_study(&glossy, &options(true)).expect("plan");
    assert!(plan.scenes.iter().all(|s| !s.fitted.contains(&Channel::Sp)));
}

#[test]
fn a_study_of_out_of_plane_data_compares_sp_and_ps_across_materials_and_models() {
    let spec = SynthSpec {
        material: "synthetic".into(),
        wavelength_um: 1.0,
        params: rrfit::model::Params {
            rho_d: 0.05,
            rho_s: 1.3,
            s: 0.2,
            q: 2.0,
            n: 1.5,
            kappa: 0.01,
        },
        model: ModelSpec::default(),
        theta_i_deg: vec![20.0, 50.0],
        theta_s_deg: Vec::new(),
        channels: vec![Channel::Ss, Channel::Sp, Channel::Ps, Channel::Pp],
        noise: 0.0,
        floor: 0.0,
        seed: 1,
    };
    let rows = generate_with(&spec, &SynthGeometry::Hemisphere { step_deg: 15.0 }).expect("rows");
    let ds = parse_bytes(to_csv(&spec, &rows).as_bytes(), "synthetic.csv").expect("loads");
    let inputs = Inputs {
        files: vec!["synthetic.csv".into()],
        datasets: vec![ds],
        ..Default::default()
    };
    let opts = StudyOptions {
        channels: vec![Channel::Ss, Channel::Pp],
        spec: ModelSpec::default(),
        space: ParamSpace::default(),
        fit: FitOptions {
            candidates: 1 << 10,
            top_k: 4,
            ..Default::default()
        },
        truncate: Vec::new(),
        cross_out_of_plane: true,
    };
    let plan = plan_study(&inputs, &opts).expect("plan");
    let models = [ModelKind::Rr, ModelKind::Classic];
    let planned_other = planned_fits(&plan, ModelKind::Rr, &models);
    let mut study = run_study(&Backend::Cpu, plan, &opts, &mut |_| {});
    assert_eq!(
        study.fitted_channels(),
        [Channel::Ss, Channel::Pp, Channel::Sp, Channel::Ps]
    );
    let mut other_fits = 0;
    fit_other_models(&Backend::Cpu, &mut study, &models, &mut |p| {
        if let Progress::Fit { .. } = p {
            other_fits += 1;
        }
    });
    // The other model fits every channel the study fitted alone, as planned.
    assert_eq!(other_fits, planned_other);
    let titles: Vec<String> = comparisons(&study).into_iter().map(|c| c.title).collect();
    for c in ["ss", "pp", "sp", "ps"] {
        let t = format!("'All' parameters of the {c} fits across materials");
        assert!(titles.contains(&t), "{t} missing from {titles:?}");
    }
    for c in ["sp", "ps"] {
        let t = format!("Models on {c}: 'all' error per material");
        assert!(titles.contains(&t), "{t} missing from {titles:?}");
    }
}
