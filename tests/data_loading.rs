//! Loading, validating, selecting and summarising measurement files (`rrfit::data`).

use std::path::{Path, PathBuf};

use rrfit::data::*;
use rrfit::model::Channel;

const HEADER: &str = "material,wavelength_um,polarization,theta_i_deg,theta_s_deg,phi_s_deg,brdf";

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples/data")
        .join(name)
}

fn glossy() -> Dataset {
    load_file(&example("glossy_paint_rr_abc.csv")).expect("glossy loads")
}

fn nist() -> Dataset {
    load_file(&example("nist_ptfe_inplane.csv")).expect("nist loads")
}

/// A header plus the given data lines, LF-terminated.
fn file(lines: &[&str]) -> Vec<u8> {
    let mut s = String::from(HEADER);
    s.push('\n');
    for l in lines {
        s.push_str(l);
        s.push('\n');
    }
    s.into_bytes()
}

const GOOD: &str = "m,0.5,ss,20,10,0,0.1";

/// Parses, expects an `Invalid` error, checks its line and column, and returns the message.
fn invalid(bytes: &[u8], line: u64, column: Option<&str>) -> String {
    let err = parse_bytes(bytes, "t.csv").expect_err("input must be rejected");
    let msg = err.to_string();
    match &err {
        DataError::Invalid {
            file,
            line: l,
            column: c,
            ..
        } => {
            assert_eq!(file, "t.csv", "{msg}");
            assert_eq!(*l, line, "{msg}");
            assert_eq!(c.as_deref(), column, "{msg}");
        }
        other => panic!("expected Invalid, got {other:?}"),
    }
    assert!(msg.starts_with(&format!("t.csv:{line}: ")), "{msg}");
    if let Some(c) = column {
        assert!(msg.contains(&format!("column '{c}'")), "{msg}");
    }
    msg
}

// ----- the example files --------------------------------------------------------------------

#[test]
fn example_files_load_with_expected_row_counts() {
    for (name, rows) in [
        ("glossy_paint_rr_abc.csv", 3420),
        ("nist_ptfe_inplane.csv", 2160),
        ("polished_metal_rr_gauss.csv", 3420),
        ("rough_dielectric_facet_cauchy.csv", 3420),
    ] {
        let path = example(name);
        let ds = load_file(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(ds.rows.len(), rows, "{name}");
        assert_eq!(ds.source, path.display().to_string());
        assert_eq!(ds.rows[0].line, 2);
        assert_eq!(ds.rows.last().map(|r| r.line), Some(rows as u64 + 1));
    }
}

#[test]
fn nist_has_four_wavelengths_and_five_channels() {
    let ds = nist();
    assert_eq!(ds.materials(), vec!["NIST PTFE".to_string()]);
    assert_eq!(ds.wavelengths(), vec![0.351, 0.532, 0.633, 1.064]);
    assert_eq!(ds.channels(), Channel::ALL.to_vec());
    let first = &ds.rows[0];
    assert_eq!(&*first.material, "NIST PTFE");
    assert_eq!(first.wavelength_um, 0.351);
    assert_eq!(first.channel, Channel::Pp);
    assert_eq!(first.theta_i_deg, 0.001);
    assert_eq!(first.theta_s_deg, -64.1581);
    assert_eq!(first.phi_s_deg, 0.0);
    assert_eq!(first.brdf, 0.150489);
}

#[test]
fn missing_file_is_an_io_error() {
    let err = load_file(Path::new("no/such/file.csv")).unwrap_err();
    assert!(matches!(err, DataError::Io { .. }));
    assert!(
        err.to_string()
            .starts_with("cannot read no/such/file.csv: "),
        "{err}"
    );
}

#[test]
fn load_file_from_temp_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("x.csv");
    std::fs::write(&path, file(&[GOOD, "m,0.5,ss,20,11,0,0.2"])).unwrap();
    let ds = load_file(&path).unwrap();
    assert_eq!(ds.rows.len(), 2);
    std::fs::write(&path, file(&[GOOD, "m,0.5,ss,20,11,0,-1"])).unwrap();
    let msg = load_file(&path).unwrap_err().to_string();
    assert!(
        msg.starts_with(&format!("{}:3: column 'brdf'", path.display())),
        "{msg}"
    );
}

// ----- tolerated input ----------------------------------------------------------------------

#[test]
fn tolerates_crlf_bom_whitespace_and_blank_lines() {
    let text = format!(
        "\u{feff}{HEADER}\r\n m , 0.5 ,  ss ,20, 10 ,0, 0.1 \r\n\r\nm,0.5,pp,20,10,0,\"0.2\"\r\n\r\n  \r\n\n"
    );
    let ds = parse_bytes(text.as_bytes(), "t.csv").unwrap();
    assert_eq!(ds.rows.len(), 2);
    let r = &ds.rows[0];
    assert_eq!(&*r.material, "m");
    assert_eq!(r.channel, Channel::Ss);
    assert_eq!(r.line, 2);
    assert_eq!(ds.rows[1].line, 4);
    assert_eq!(ds.rows[1].brdf, 0.2);
}

#[test]
fn line_numbers_count_blank_lines_with_crlf() {
    let text = format!("{HEADER}\r\n{GOOD}\r\n\r\n\r\nm,0.5,ss,20,11,0,0\r\n");
    invalid(text.as_bytes(), 5, Some("brdf"));
    let text = format!("{HEADER}\n{GOOD}\n\n\nm,0.5,ss,20,11,0,0\n");
    invalid(text.as_bytes(), 5, Some("brdf"));
}

#[test]
fn quoted_material_with_comma_is_fine() {
    let ds = parse_bytes(&file(&["\"paint, white\",0.5,ss,20,10,0,0.1"]), "t.csv").unwrap();
    assert_eq!(&*ds.rows[0].material, "paint, white");
}

#[test]
fn unp_alias_is_accepted() {
    let ds = parse_bytes(&file(&["m,0.5,unp,20,10,0,0.1"]), "t.csv").unwrap();
    assert_eq!(ds.rows[0].channel, Channel::Unpolarized);
}

// ----- rejected input -----------------------------------------------------------------------

#[test]
fn empty_file() {
    for bytes in [&b""[..], b"\xEF\xBB\xBF", b"\n\n", b"\r\n  \r\n"] {
        let msg = invalid(bytes, 1, None);
        assert!(msg.contains("empty"), "{msg}");
        assert!(msg.contains(HEADER), "{msg}");
    }
}

#[test]
fn header_without_data_rows() {
    let msg = invalid(format!("{HEADER}\n").as_bytes(), 2, None);
    assert!(msg.contains("no data rows"), "{msg}");
    let msg = invalid(format!("{HEADER}\r\n\r\n\r\n").as_bytes(), 2, None);
    assert!(msg.contains("no data rows"), "{msg}");
}

#[test]
fn wrong_header_name_shows_expected_header() {
    let text = "material,wavelength,polarization,theta_i_deg,theta_s_deg,phi_s_deg,brdf\nm,0.5,ss,20,10,0,0.1\n";
    let msg = invalid(text.as_bytes(), 1, Some("wavelength_um"));
    assert!(msg.contains("'wavelength'"), "{msg}");
    assert!(msg.contains(HEADER), "{msg}");
}

#[test]
fn wrong_header_count_or_missing_header() {
    let msg = invalid(b"material,wavelength_um\nm,0.5\n", 1, None);
    assert!(msg.contains("2 columns, expected 7"), "{msg}");
    assert!(msg.contains(HEADER), "{msg}");
    // Data where the header should be.
    let msg = invalid(format!("{GOOD}\n").as_bytes(), 1, Some("material"));
    assert!(msg.contains(HEADER), "{msg}");
    assert!(msg.contains("the first line must be the header"), "{msg}");
}

#[test]
fn header_columns_in_wrong_order() {
    let text = "material,wavelength_um,polarization,theta_s_deg,theta_i_deg,phi_s_deg,brdf\nm,0.5,ss,20,10,0,0.1\n";
    let msg = invalid(text.as_bytes(), 1, Some("theta_i_deg"));
    assert!(msg.contains(HEADER), "{msg}");
}

#[test]
fn missing_column() {
    let msg = invalid(&file(&[GOOD, "m,0.5,ss,20,10,0"]), 3, None);
    assert!(msg.contains("found 6 columns, expected 7"), "{msg}");
    assert!(msg.contains("brdf"), "{msg}");
}

#[test]
fn extra_column() {
    let msg = invalid(
        &file(&[GOOD, "m,0.5,pp,20,10,0,0.1", "m,0.5,ss,20,11,0,0.1,9"]),
        4,
        None,
    );
    assert!(msg.contains("found 8 columns, expected 7"), "{msg}");
    // A trailing comma is an extra (empty) column too.
    let msg = invalid(&file(&["m,0.5,ss,20,11,0,0.1,"]), 2, None);
    assert!(msg.contains("found 8 columns, expected 7"), "{msg}");
}

#[test]
fn non_number_is_quoted() {
    let msg = invalid(
        &file(&[GOOD, "m,0.5,ss,abc,10,0,0.1"]),
        3,
        Some("theta_i_deg"),
    );
    assert!(msg.contains("'abc' is not a number"), "{msg}");
    let msg = invalid(&file(&["m,0.5,ss,20,10,0,"]), 2, Some("brdf"));
    assert!(msg.contains("empty"), "{msg}");
    let msg = invalid(&file(&["m,0.5um,ss,20,10,0,0.1"]), 2, Some("wavelength_um"));
    assert!(msg.contains("'0.5um'"), "{msg}");
}

#[test]
fn nan_and_infinity_are_rejected() {
    for (line, col) in [
        ("m,NaN,ss,20,10,0,0.1", "wavelength_um"),
        ("m,0.5,ss,inf,10,0,0.1", "theta_i_deg"),
        ("m,0.5,ss,20,-infinity,0,0.1", "theta_s_deg"),
        ("m,0.5,ss,20,10,nan,0.1", "phi_s_deg"),
        ("m,0.5,ss,20,10,0,inf", "brdf"),
        ("m,0.5,ss,20,10,0,1e999", "brdf"),
    ] {
        let msg = invalid(&file(&[GOOD, line]), 3, Some(col));
        assert!(msg.contains("not a finite number"), "{msg}");
    }
}

#[test]
fn non_positive_brdf() {
    let msg = invalid(&file(&[GOOD, "m,0.5,ss,20,11,0,0"]), 3, Some("brdf"));
    assert!(msg.contains("brdf = 0") && msg.contains("> 0"), "{msg}");
    let msg = invalid(&file(&["m,0.5,ss,20,11,0,-1e-3"]), 2, Some("brdf"));
    assert!(msg.contains("brdf = -1e-3"), "{msg}");
}

#[test]
fn non_positive_wavelength() {
    let msg = invalid(
        &file(&[GOOD, "m,0,ss,20,11,0,0.1"]),
        3,
        Some("wavelength_um"),
    );
    assert!(
        msg.contains("wavelength_um = 0") && msg.contains("> 0"),
        "{msg}"
    );
    invalid(&file(&["m,-0.5,ss,20,11,0,0.1"]), 2, Some("wavelength_um"));
}

#[test]
fn theta_i_out_of_range() {
    let msg = invalid(
        &file(&[GOOD, "m,0.5,ss,95,11,0,0.1"]),
        3,
        Some("theta_i_deg"),
    );
    assert!(msg.contains("theta_i_deg = 95 is outside [0, 90)"), "{msg}");
    invalid(&file(&["m,0.5,ss,90,11,0,0.1"]), 2, Some("theta_i_deg"));
    invalid(&file(&["m,0.5,ss,-1,11,0,0.1"]), 2, Some("theta_i_deg"));
    // The lower end is closed.
    assert!(parse_bytes(&file(&["m,0.5,ss,0,11,0,0.1"]), "t.csv").is_ok());
}

#[test]
fn theta_s_out_of_range() {
    let msg = invalid(
        &file(&[GOOD, "m,0.5,ss,20,-90,0,0.1"]),
        3,
        Some("theta_s_deg"),
    );
    assert!(
        msg.contains("theta_s_deg = -90 is outside (-90, 90)"),
        "{msg}"
    );
    invalid(&file(&["m,0.5,ss,20,91,0,0.1"]), 2, Some("theta_s_deg"));
    assert!(parse_bytes(&file(&["m,0.5,ss,20,-89.9,0,0.1"]), "t.csv").is_ok());
}

#[test]
fn phi_s_not_finite_or_not_a_number() {
    invalid(
        &file(&[GOOD, "m,0.5,ss,20,11,NaN,0.1"]),
        3,
        Some("phi_s_deg"),
    );
    invalid(&file(&[GOOD, "m,0.5,ss,20,11,x,0.1"]), 3, Some("phi_s_deg"));
    // Any finite azimuth is fine.
    assert!(parse_bytes(&file(&["m,0.5,ss,20,11,-270,0.1"]), "t.csv").is_ok());
}

#[test]
fn unknown_polarization_lists_valid_ones() {
    let msg = invalid(
        &file(&[GOOD, "m,0.5,xx,20,11,0,0.1"]),
        3,
        Some("polarization"),
    );
    assert!(msg.contains("'xx'"), "{msg}");
    for name in ["ss", "sp", "ps", "pp", "unpolarized"] {
        assert!(msg.contains(name), "{msg}");
    }
    invalid(&file(&["m,0.5,,20,11,0,0.1"]), 2, Some("polarization"));
}

#[test]
fn empty_material() {
    let msg = invalid(&file(&[GOOD, " ,0.5,ss,20,11,0,0.1"]), 3, Some("material"));
    assert!(msg.contains("empty"), "{msg}");
    invalid(&file(&[",,,,,,"]), 2, Some("material"));
}

#[test]
fn unterminated_quote_reports_the_opening_line() {
    // The csv crate would swallow the rest of the file into one field.
    let text = file(&[
        GOOD,
        "m,0.5,\"ss,20,11,0,0.1",
        "m,0.5,ss,20,12,0,0.1",
        "m,0.5,ss,20,13,0,0.1",
    ]);
    let msg = invalid(&text, 3, Some("polarization"));
    assert!(msg.contains("unterminated quote"), "{msg}");
    // On the last line, without a final newline.
    let text = format!("{HEADER}\n{GOOD}\nm,0.5,ss,20,11,0,\"0.1");
    let msg = invalid(text.as_bytes(), 3, Some("brdf"));
    assert!(msg.contains("unterminated quote"), "{msg}");
    // In the header.
    let text = format!("\"material,wavelength_um\n{GOOD}\n");
    let msg = invalid(text.as_bytes(), 1, None);
    assert!(msg.contains("unterminated quote"), "{msg}");
    // A quoted field may not span lines even when it is closed later.
    let text = file(&[GOOD, "\"m", "x\",0.5,ss,20,11,0,0.1"]);
    let msg = invalid(&text, 3, Some("material"));
    assert!(msg.contains("unterminated quote"), "{msg}");
}

#[test]
fn non_utf8_bytes_report_the_line() {
    let mut text = file(&[GOOD, "m,0.5,pp,20,10,0,0.1"]);
    text.extend_from_slice(b"caf\xE9,0.5,ss,20,11,0,0.1\n");
    let msg = invalid(&text, 4, Some("material"));
    assert!(msg.contains("UTF-8"), "{msg}");
    let mut text = file(&[GOOD]);
    text.extend_from_slice(b"m,0.5,ss,20,11,0,0.1\xFF\n");
    invalid(&text, 3, Some("brdf"));
}

#[test]
fn non_utf8_header() {
    let text = b"material,wavelength_um,polarization,theta_i_deg,theta_s_deg,phi_s_deg,br\xFFdf\nm,0.5,ss,20,10,0,0.1\n";
    let msg = invalid(text, 1, Some("brdf"));
    assert!(msg.contains(HEADER), "{msg}");
}

#[test]
fn duplicate_rows_name_both_lines() {
    let text = file(&[GOOD, "m,0.5,ss,20,11,0,0.2", "m,0.5,ss,20,10,0,0.3"]);
    let msg = invalid(&text, 4, None);
    assert!(msg.contains("duplicate"), "{msg}");
    assert!(msg.contains("line 2") && msg.contains("line 4"), "{msg}");
    // Same geometry in another channel, material or wavelength is not a duplicate.
    let ok = file(&[
        GOOD,
        "m,0.5,pp,20,10,0,0.1",
        "n,0.5,ss,20,10,0,0.1",
        "m,0.6,ss,20,10,0,0.1",
        "m,0.5,ss,20,10,1,0.1",
    ]);
    assert!(parse_bytes(&ok, "t.csv").is_ok());
    // -0 and 0 are the same angle; numbers compare by value, not text.
    invalid(
        &file(&["m,0.5,ss,20,10,0,0.1", "m,0.50,ss,20.0,1e1,-0,0.2"]),
        3,
        None,
    );
}

#[test]
fn first_problem_is_reported() {
    let text = file(&[GOOD, "m,0.5,ss,95,11,0,-1", "m,0.5,xx,20,11,0,0.1"]);
    invalid(&text, 3, Some("theta_i_deg"));
}

#[test]
fn arbitrary_bytes_do_not_panic() {
    let samples: Vec<Vec<u8>> = vec![
        b"\"".to_vec(),
        b"\"\"\"".to_vec(),
        b",".to_vec(),
        b"\r".to_vec(),
        b"\r\r\n\n\r".to_vec(),
        vec![0xFF; 50],
        vec![0u8; 50],
        format!("{HEADER}\n\"").into_bytes(),
        format!("{HEADER}\n\r\"\r").into_bytes(),
        format!("{HEADER}\n{GOOD}\r{GOOD}").into_bytes(),
        format!("{HEADER}\nm,0.5,ss,20,10,0,0.1\"\"\n").into_bytes(),
    ];
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut random = Vec::new();
    for n in 0..300 {
        let base = file(&[GOOD, "m,0.5,pp,20,11,0,0.2", "x,1,sp,0,-5,3,1"]);
        let mut v = base.clone();
        for _ in 0..(n % 7 + 1) {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let pos = (state as usize) % v.len();
            let alphabet = b"\",\r\n \xFF0e-.9";
            let byte = alphabet[(state >> 32) as usize % alphabet.len()];
            v[pos] = byte;
        }
        random.push(v);
    }
    for s in samples.iter().chain(random.iter()) {
        let _ = parse_bytes(s, "fuzz.csv");
        let _ = parse_geometry_bytes(s, "fuzz.csv");
    }
}

// ----- geometry files -----------------------------------------------------------------------

#[test]
fn load_geometry_reads_a_data_file() {
    let rows = load_geometry_file(&example("glossy_paint_rr_abc.csv")).unwrap();
    assert_eq!(rows.len(), 3420);
    assert_eq!(rows[0].theta_i_deg, 20.0);
    assert_eq!(rows[0].theta_s_deg, -85.0);
    assert_eq!(rows[0].phi_s_deg, 0.0);
    assert_eq!(rows[0].line, 2);
}

#[test]
fn geometry_columns_in_any_order() {
    let text = b"phi_s_deg, note ,theta_s_deg,theta_i_deg\n0,hello,10,20\r\n5,,-30,0\n";
    let rows = parse_geometry_bytes(text, "g.csv").unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(
        (
            rows[1].theta_i_deg,
            rows[1].theta_s_deg,
            rows[1].phi_s_deg,
            rows[1].line
        ),
        (0.0, -30.0, 5.0, 3)
    );
    let g = rows[0].geometry();
    assert!((g.theta_i - 20f64.to_radians()).abs() < 1e-15);
}

#[test]
fn geometry_errors() {
    let err = |t: &[u8]| parse_geometry_bytes(t, "g.csv").unwrap_err().to_string();
    let msg = err(b"theta_i_deg,theta_s_deg\n20,10\n");
    assert!(
        msg.starts_with("g.csv:1: ") && msg.contains("'phi_s_deg'"),
        "{msg}"
    );
    let msg = err(b"theta_i_deg,theta_s_deg,phi_s_deg\n20,10,0\n95,10,0\n");
    assert!(msg.starts_with("g.csv:3: column 'theta_i_deg': "), "{msg}");
    let msg = err(b"theta_i_deg,theta_s_deg,phi_s_deg\n20,90,0\n");
    assert!(msg.starts_with("g.csv:2: column 'theta_s_deg': "), "{msg}");
    let msg = err(b"x,theta_i_deg,theta_s_deg,phi_s_deg\nq,20,10,nan\n");
    assert!(msg.starts_with("g.csv:2: column 'phi_s_deg': "), "{msg}");
    let msg = err(b"theta_i_deg,theta_s_deg,phi_s_deg\n20,10\n");
    assert!(
        msg.starts_with("g.csv:2: ") && msg.contains("found 2 columns, expected 3"),
        "{msg}"
    );
    let msg = err(b"theta_i_deg,theta_s_deg,phi_s_deg\n");
    assert!(
        msg.starts_with("g.csv:2: ") && msg.contains("no data rows"),
        "{msg}"
    );
    let msg = err(b"");
    assert!(
        msg.starts_with("g.csv:1: ") && msg.contains("empty"),
        "{msg}"
    );
    let msg = err(b"theta_i_deg,theta_s_deg,phi_s_deg\n20,\"10,0\n30,10,0\n");
    assert!(
        msg.starts_with("g.csv:2: column 'theta_s_deg': unterminated"),
        "{msg}"
    );
}

// ----- selection ----------------------------------------------------------------------------

fn selection_error(ds: &Dataset, sel: &SceneSelector) -> String {
    match ds.select(sel) {
        Err(e @ DataError::Selection { .. }) => e.to_string(),
        Err(other) => panic!("expected a Selection error, got {other:?}"),
        Ok(s) => panic!("expected a Selection error, got scene {}", s.label()),
    }
}

#[test]
fn glossy_ss_at_20_has_171_points() {
    let ds = glossy();
    let sel = SceneSelector {
        channels: vec![Channel::Ss],
        theta_i_deg: Some(vec![20.0]),
        ..Default::default()
    };
    let scene = ds.select(&sel).unwrap();
    assert_eq!(scene.points.len(), 171);
    assert_eq!(scene.material, "glossy_paint_rr_abc");
    assert_eq!(scene.wavelength_um, 0.6328);
    assert_eq!(scene.theta_i_deg, vec![20.0]);
    assert!(
        scene
            .points
            .iter()
            .all(|p| p.channel == Channel::Ss && p.theta_i_deg == 20.0)
    );
    // File order.
    assert!(scene.points.windows(2).all(|w| w[0].line < w[1].line));
    assert_eq!(scene.label(), "glossy_paint_rr_abc 0.6328 um ss theta_i 20");

    let truncated = ds
        .select(&SceneSelector {
            truncate_backscatter: true,
            ..sel
        })
        .unwrap();
    // theta_s from -85 to 85 step 1: 85 points have theta_s > 0.
    assert_eq!(truncated.points.len(), 85);
    assert!(truncated.points.iter().all(|p| p.theta_s_deg > 0.0));
    assert!(truncated.label().ends_with("theta_s>0"));
}

#[test]
fn selection_of_all_angles_and_subsets() {
    let ds = glossy();
    let scene = ds
        .select(&SceneSelector {
            channels: vec![Channel::Pp, Channel::Ss, Channel::Pp],
            ..Default::default()
        })
        .unwrap();
    assert_eq!(scene.channels, vec![Channel::Pp, Channel::Ss]);
    assert_eq!(scene.theta_i_deg, vec![20.0, 40.0, 60.0, 80.0]);
    assert_eq!(scene.points.len(), 2 * 4 * 171);
    assert_eq!(
        scene.label(),
        "glossy_paint_rr_abc 0.6328 um pp+ss theta_i 20,40,60,80"
    );

    let at40 = scene.at_incidence(40.0 + 1e-9);
    assert_eq!(at40.theta_i_deg, vec![40.0]);
    assert_eq!(at40.points.len(), 2 * 171);
    assert_eq!(at40.channels, scene.channels);

    let ss = scene.channel_subset(Channel::Ss).unwrap();
    assert_eq!(ss.channels, vec![Channel::Ss]);
    assert_eq!(ss.points.len(), 4 * 171);
    assert!(scene.channel_subset(Channel::Sp).is_none());

    let p = &ss.points[0];
    let g = p.geometry();
    assert!((g.theta_i - p.theta_i_deg.to_radians()).abs() < 1e-15);
    assert!((g.theta_s - p.theta_s_deg.to_radians()).abs() < 1e-15);
}

#[test]
fn nist_selection_needs_a_wavelength() {
    let ds = nist();
    let msg = selection_error(&ds, &SceneSelector::default());
    assert!(
        msg.contains("the file holds 4 wavelengths (0.351, 0.532, 0.633, 1.064 um): choose one with --wavelength"),
        "{msg}"
    );
    assert!(msg.starts_with(&ds.source), "{msg}");

    let msg = selection_error(
        &ds,
        &SceneSelector {
            wavelength_um: Some(0.5),
            ..Default::default()
        },
    );
    assert!(
        msg.contains("0.351, 0.532, 0.633, 1.064") && msg.contains("--wavelength"),
        "{msg}"
    );

    // Wavelength given: now the polarization is ambiguous.
    let msg = selection_error(
        &ds,
        &SceneSelector {
            wavelength_um: Some(0.532 * (1.0 + 1e-12)),
            ..Default::default()
        },
    );
    assert!(
        msg.contains("ss, sp, ps, pp, unpolarized") && msg.contains("--polarization"),
        "{msg}"
    );

    let scene = ds
        .select(&SceneSelector {
            wavelength_um: Some(0.532),
            channels: vec![Channel::Pp],
            ..Default::default()
        })
        .unwrap();
    assert_eq!(scene.theta_i_deg.len(), 6);
    assert_eq!(scene.points.len(), 6 * 18);
    assert_eq!(
        scene.label(),
        "NIST PTFE 0.532 um pp theta_i 0.001,15,30,45,60,75"
    );
}

#[test]
fn selection_lists_incident_angles() {
    let ds = glossy();
    let msg = selection_error(
        &ds,
        &SceneSelector {
            channels: vec![Channel::Ss],
            theta_i_deg: Some(vec![20.0, 25.0]),
            ..Default::default()
        },
    );
    assert!(
        msg.contains("25") && msg.contains("20, 40, 60, 80"),
        "{msg}"
    );
}

#[test]
fn selection_of_materials_and_missing_channels() {
    let text = file(&[
        "a,0.5,ss,20,10,0,0.1",
        "a,0.5,ss,20,-10,0,0.1",
        "b,0.5,pp,20,10,0,0.1",
        "b,0.5,sp,20,10,0,0.1",
    ]);
    let ds = parse_bytes(&text, "two.csv").unwrap();
    assert_eq!(ds.materials(), vec!["a".to_string(), "b".to_string()]);
    let msg = selection_error(&ds, &SceneSelector::default());
    assert!(msg.starts_with("two.csv: "), "{msg}");
    assert!(
        msg.contains("'a', 'b'") && msg.contains("--material"),
        "{msg}"
    );

    let msg = selection_error(
        &ds,
        &SceneSelector {
            material: Some("c".into()),
            ..Default::default()
        },
    );
    assert!(msg.contains("'c'") && msg.contains("'a', 'b'"), "{msg}");

    // Material a has only ss: the polarization may be left out.
    let a = ds
        .select(&SceneSelector {
            material: Some("a".into()),
            ..Default::default()
        })
        .unwrap();
    assert_eq!(a.channels, vec![Channel::Ss]);
    assert_eq!(a.points.len(), 2);

    let msg = selection_error(
        &ds,
        &SceneSelector {
            material: Some("b".into()),
            channels: vec![Channel::Ss],
            ..Default::default()
        },
    );
    assert!(
        msg.contains("sp, pp") && msg.contains("--polarization"),
        "{msg}"
    );

    // Truncation that leaves nothing.
    let text = file(&["a,0.5,ss,20,-10,0,0.1", "a,0.5,ss,20,0,0,0.1"]);
    let ds = parse_bytes(&text, "back.csv").unwrap();
    let msg = selection_error(
        &ds,
        &SceneSelector {
            truncate_backscatter: true,
            ..Default::default()
        },
    );
    assert!(
        msg.contains("no points") && msg.contains("theta_s_deg <= 0"),
        "{msg}"
    );
}

/// Every way a selection can fail, with its message word for word, and the results of the
/// paths beside them (trimmed material, an empty angle list, channel order, file order).
#[test]
fn selection_errors_word_for_word() {
    let text = file(&[
        "a,0.5,ss,20,10,0,0.1",
        "a,0.5,ss,20,-10,0,0.1",
        "a,0.5,pp,40,10,0,0.1",
        "a,0.7,ss,20,10,0,0.1",
        "b,0.5,sp,20,-10,0,0.1",
    ]);
    let ds = parse_bytes(&text, "two.csv").unwrap();
    let a = |wavelength_um: Option<f64>, channels: Vec<Channel>| SceneSelector {
        material: Some("a".into()),
        wavelength_um,
        channels,
        ..Default::default()
    };
    let cases: Vec<(SceneSelector, &str)> = vec![
        (
            SceneSelector::default(),
            "the file holds 2 materials ('a', 'b'): choose one with --material",
        ),
        (
            SceneSelector {
                material: Some("c".into()),
                ..Default::default()
            },
            "no rows for material 'c'; the file holds 2 materials ('a', 'b'): choose one with \
             --material",
        ),
        (
            a(None, vec![]),
            "the file holds 2 wavelengths (0.5, 0.7 um) for material 'a': choose one with \
             --wavelength",
        ),
        (
            a(Some(0.6), vec![]),
            "no rows at wavelength 0.6 um for material 'a'; the file holds 2 wavelengths \
             (0.5, 0.7 um): choose one with --wavelength",
        ),
        (
            a(Some(0.5), vec![]),
            "the file holds 2 polarizations (ss, pp) for material 'a' at 0.5 um: choose one or \
             more with --polarization",
        ),
        (
            a(Some(0.5), vec![Channel::Ss, Channel::Sp]),
            "no rows with polarization sp for material 'a' at 0.5 um; the file holds 2 \
             polarizations (ss, pp): choose from these with --polarization",
        ),
        (
            SceneSelector {
                theta_i_deg: Some(vec![20.0, 30.0]),
                ..a(Some(0.5), vec![Channel::Ss])
            },
            "no rows at incident angle theta_i = 30 deg (ss for material 'a' at 0.5 um); the \
             file holds theta_i = 20 deg: choose from these",
        ),
        (
            SceneSelector {
                theta_i_deg: Some(vec![50.0]),
                grouping: GroupRule::Bins(ThetaBins::parse("0,30").unwrap()),
                ..a(Some(0.5), vec![Channel::Ss, Channel::Pp])
            },
            "no incidence group holds theta_i = 50 deg (ss, pp for material 'a' at 0.5 um); the \
             groups are bins between theta_i = 0, 30 deg: choose an angle inside them",
        ),
        (
            SceneSelector {
                material: Some("b".into()),
                truncate_backscatter: true,
                ..Default::default()
            },
            "the selection (sp for material 'b' at 0.5 um) holds no points: dropping the \
             backscatter side (theta_s_deg <= 0) removed all 1; select without truncation or \
             choose other incident angles",
        ),
    ];
    for (sel, want) in &cases {
        assert_eq!(selection_error(&ds, sel), format!("two.csv: {want}"));
    }

    // One material: no material phrase, and the singular.
    let one = parse_bytes(
        &file(&["m,0.5,ss,20,10,0,0.1", "m,0.5,pp,20,10,0,0.1"]),
        "one.csv",
    );
    let one = one.unwrap();
    let msg = selection_error(
        &one,
        &SceneSelector {
            material: Some("z".into()),
            ..Default::default()
        },
    );
    assert_eq!(
        msg,
        "one.csv: no rows for material 'z'; the file holds 1 material ('m'): choose one with \
         --material"
    );
    let msg = selection_error(&one, &SceneSelector::default());
    assert_eq!(
        msg,
        "one.csv: the file holds 2 polarizations (ss, pp) at 0.5 um: choose one or more with \
         --polarization"
    );
    let empty = Dataset {
        source: "empty.csv".into(),
        rows: Vec::new(),
    };
    assert_eq!(
        selection_error(&empty, &SceneSelector::default()),
        "empty.csv: the data set holds no rows; load a file with at least one measurement"
    );

    // The paths that succeed: the label trimmed, no angles = every angle, channels in the
    // order asked for (repeats dropped), points in file order.
    let scene = ds
        .select(&SceneSelector {
            material: Some(" a ".into()),
            wavelength_um: Some(0.5),
            channels: vec![Channel::Pp, Channel::Ss, Channel::Pp],
            theta_i_deg: Some(Vec::new()),
            ..Default::default()
        })
        .unwrap();
    assert_eq!(scene.material, "a");
    assert_eq!(scene.channels, vec![Channel::Pp, Channel::Ss]);
    assert_eq!(scene.theta_i_deg, vec![20.0, 40.0]);
    let lines: Vec<u64> = scene.points.iter().map(|p| p.line).collect();
    assert_eq!(lines, vec![2, 3, 4]);
    assert!(matches!(scene.grouping, GroupRule::Discrete));
    assert!(scene.grouping_note.is_none());
    let b = ds
        .select(&SceneSelector {
            material: Some("b".into()),
            ..Default::default()
        })
        .unwrap();
    assert_eq!(b.label(), "b 0.5 um sp theta_i 20");
}

// ----- summary ------------------------------------------------------------------------------

#[test]
fn summary_counts_points_per_incident_angle() {
    let ds = glossy();
    let summary = ds.summary();
    assert_eq!(summary.len(), 5);
    for (entry, ch) in summary.iter().zip(Channel::ALL) {
        assert_eq!(entry.channel, ch);
        assert_eq!(entry.material, "glossy_paint_rr_abc");
        assert_eq!(entry.wavelength_um, 0.6328);
        assert_eq!(
            entry.theta_i_deg,
            vec![(20.0, 171), (40.0, 171), (60.0, 171), (80.0, 171)]
        );
    }
    assert_eq!(nist().summary().len(), 4 * 5);
}

#[test]
fn render_summary_mentions_every_material_and_channel() {
    for name in [
        "glossy_paint_rr_abc.csv",
        "nist_ptfe_inplane.csv",
        "polished_metal_rr_gauss.csv",
        "rough_dielectric_facet_cauchy.csv",
    ] {
        let ds = load_file(&example(name)).unwrap();
        let text = render_summary(&ds);
        assert!(text.contains(&format!("{} rows", ds.rows.len())), "{text}");
        for m in ds.materials() {
            assert!(text.contains(&m), "{text}");
        }
        assert_channel_rows(&ds, &text);
    }
    let text = render_summary(&nist());
    for wl in ["0.351", "0.532", "0.633", "1.064"] {
        assert!(text.contains(wl), "{text}");
    }

    let ds = parse_bytes(
        &file(&["a,0.5,ss,20,10,0,0.1", "b b,0.7,unpolarized,0,10,0,0.1"]),
        "two.csv",
    )
    .unwrap();
    let text = render_summary(&ds);
    assert!(
        text.contains("a, 0.5 um") && text.contains("b b, 0.7 um"),
        "{text}"
    );
    assert_channel_rows(&ds, &text);
}

/// The summary's tables have one row per (material, wavelength, channel) of the data: the
/// channel's name first, its total number of points last; no row for a channel not there.
fn assert_channel_rows(ds: &rrfit::data::Dataset, text: &str) {
    let summary = ds.summary();
    for c in Channel::ALL {
        let mut want: Vec<usize> = summary
            .iter()
            .filter(|e| e.channel == c)
            .map(|e| e.theta_i_deg.iter().map(|t| t.1).sum())
            .collect();
        let mut got: Vec<usize> = text
            .lines()
            .filter(|l| l.split_whitespace().next() == Some(c.name()))
            .map(|l| {
                let last = l.split_whitespace().next_back().expect("a total");
                last.parse().unwrap_or_else(|_| panic!("total of '{l}'"))
            })
            .collect();
        want.sort_unstable();
        got.sort_unstable();
        assert_eq!(got, want, "rows of {c} in:\n{text}");
    }
}
