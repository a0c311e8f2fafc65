//! Property tests (proptest) of the f64 model and a fuzz test of the CSV loader:
//! positivity of f, continuity across theta_s = 0, D even in th, reciprocity where it holds,
//! and loaders that never panic on any bytes.

use proptest::prelude::*;
use proptest::test_runner::{FileFailurePersistence, RngAlgorithm, RngSeed};
use rrfit::data::{parse_bytes, parse_geometry_bytes};
use rrfit::model::brdf::{ModelKind, ln_diffuse_level, ln_diffuse_scale};
use rrfit::model::distribution::ln_d;
use rrfit::model::q::{eps_minus_one, ln_q_all};
use rrfit::model::{Channel, Convention, Geometry, ModelSpec, Params, PointTerms, ln_f};

/// Two f64 evaluations of the same closed form at mirrored or swapped arguments differ only by
/// rounding of the inputs (sin and cos of the angles): a few 1e-16 relative, amplified by
/// sums of ~10 logarithms and by the cancellation near zeros of Q_pp. In ln, relative to
/// max(|ln|, 1).
const MIRROR_LN_TOL: f64 = 1e-9;
/// theta_s = +-1e-7 deg moves ln f by at most |d ln f / d theta_s| * 1.7e-9 rad; the slope is
/// below ~1e3 per radian on the whole parameter space away from narrow lobes, which the
/// strategy below keeps out (s >= 1e-3 near theta_s = 0).
const CONTINUITY_LN_TOL: f64 = 1e-5;
const EPS_DEG: f64 = 1e-7;

/// The seed of every run unless PROPTEST_RNG_SEED says otherwise: the same cases on every
/// machine, so a CI run cannot fail at random (docs/TESTING.md: a longer random run).
const PROPTEST_SEED: u64 = 0x7272_6669_7420_3138;
/// Failures found are written here (and replayed first on every later run); the file is
/// committed. Absolute, as `cargo test` may run from anywhere.
const REGRESSIONS: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/proptest-regressions/properties.txt"
);

/// `n` cases from the fixed seed, failures persisted in `REGRESSIONS`. proptest applies
/// PROPTEST_CASES and PROPTEST_RNG_SEED from the environment on top of this.
fn cases(n: u32) -> ProptestConfig {
    ProptestConfig {
        cases: n,
        rng_algorithm: RngAlgorithm::ChaCha,
        rng_seed: RngSeed::Fixed(PROPTEST_SEED),
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct(REGRESSIONS))),
        ..ProptestConfig::default()
    }
}

/// Parameters within the thesis bounds, log-uniform where the bounds span decades.
fn params(rho_d_min: f64) -> impl Strategy<Value = Params> {
    (
        prop_oneof![Just(rho_d_min), rho_d_min.max(1e-6)..1.0],
        prop_oneof![Just(1000.0), 1e-3..1000.0f64],
        -6.0..1.0f64,
        1.5..10.0f64,
        prop_oneof![Just(-20.0), -7.0..2.0f64],
        prop_oneof![Just(0.0), -7.0..2.0f64],
    )
        .prop_map(|(rho_d, rho_s, ls, q, lnm1, lk)| Params {
            rho_d,
            rho_s,
            s: 10f64.powf(ls),
            q,
            n: (1.0 + 10f64.powf(lnm1)).min(100.0),
            kappa: if lk == 0.0 { 0.0 } else { 10f64.powf(lk) },
        })
}

fn channel() -> impl Strategy<Value = Channel> {
    prop::sample::select(Channel::ALL.to_vec())
}

fn spec() -> impl Strategy<Value = ModelSpec> {
    (
        prop::sample::select(ModelKind::ALL.to_vec()),
        prop::sample::select(vec![Convention::Thesis, Convention::Mueller]),
    )
        .prop_map(|(kind, convention)| ModelSpec { kind, convention })
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    a == b || (a - b).abs() <= tol * a.abs().max(b.abs()).max(1.0)
}

proptest! {
    #![proptest_config(cases(512))]

    /// With rho_d > 0, f is finite and at least the diffuse term; Q is never negative or NaN.
    #[test]
    fn f_is_positive_and_at_least_the_diffuse_term(
        p in params(1e-6),
        spec in spec(),
        channel in channel(),
        ti in 0.0..89.9f64,
        ts in -89.9..89.9f64,
        ps in prop_oneof![Just(0.0), 0.0..180.0f64],
    ) {
        let t = PointTerms::new(Geometry::from_degrees(ti, ts, ps));
        let lf = ln_f(spec, &p, channel, &t);
        let diffuse = ln_diffuse_level(p.rho_d) + ln_diffuse_scale(spec.convention, channel);
        prop_assert!(lf.is_finite(), "ln f = {lf} at {p}");
        prop_assert!(lf >= diffuse - 1e-12, "ln f = {lf} below the diffuse {diffuse}");
        for lq in ln_q_all(eps_minus_one(p.n - 1.0, p.kappa), &t) {
            prop_assert!(!lq.is_nan() && lq < f64::INFINITY, "ln Q = {lq}");
        }
    }

    /// Without a diffuse term, the co-polarized specular term alone is positive in plane.
    #[test]
    fn the_specular_term_is_positive_in_plane(
        p in params(0.0),
        ti in 0.0..89.9f64,
        ts in -89.9..89.9f64,
        channel in prop::sample::select(vec![Channel::Ss, Channel::Pp, Channel::Unpolarized]),
    ) {
        let p = Params { rho_d: 0.0, ..p };
        prop_assume!(p.n > 1.0 || p.kappa > 0.0);
        let t = PointTerms::new(Geometry::from_degrees(ti, ts, 0.0));
        let lf = ln_f(ModelSpec::default(), &p, channel, &t);
        // Q_pp has isolated zeros (Brewster-type): -inf is allowed there only for pp.
        prop_assert!(lf.is_finite() || channel == Channel::Pp, "ln f = {lf} at {p}");
        prop_assert!(!lf.is_nan());
    }

    /// f is continuous across theta_s = 0 (the sign convention of in-plane rows), and a signed
    /// theta_s < 0 is the direction (|theta_s|, phi_s = 180 deg).
    #[test]
    fn f_is_continuous_across_normal_scatter(
        p in params(0.0),
        spec in spec(),
        channel in prop::sample::select(vec![Channel::Ss, Channel::Pp, Channel::Unpolarized]),
        ti in 0.0..89.0f64,
        ts in 0.5..89.9f64,
    ) {
        // Keep narrow lobes away from theta_s = 0 (their slope there is ~1/s).
        let p = Params { s: p.s.max(1e-3 * (1.0 + ti)), rho_d: p.rho_d.max(1e-6), ..p };
        let at = |ts: f64, ps: f64| {
            ln_f(spec, &p, channel, &PointTerms::new(Geometry::from_degrees(ti, ts, ps)))
        };
        let (minus, zero, plus) = (at(-EPS_DEG, 0.0), at(0.0, 0.0), at(EPS_DEG, 0.0));
        prop_assert!(close(minus, zero, CONTINUITY_LN_TOL), "{minus} {zero}");
        prop_assert!(close(plus, zero, CONTINUITY_LN_TOL), "{plus} {zero}");
        let (signed, azimuth) = (at(-ts, 0.0), at(ts, 180.0));
        prop_assert!(close(signed, azimuth, MIRROR_LN_TOL), "{signed} vs {azimuth}");
    }

    /// D depends on th only through tan^2 th: in plane, th and -th (theta_s = theta_i +- 2 th)
    /// give the same ln D.
    #[test]
    fn d_is_even_in_th(
        s in -6.0..1.0f64,
        q in 1.5..10.0f64,
        ti in 0.0..89.0f64,
        th in 0.0..44.9f64,
    ) {
        let (up, down) = (ti + 2.0 * th, ti - 2.0 * th);
        prop_assume!(up < 89.9 && down > -89.9);
        let s = 10f64.powf(s);
        let a = PointTerms::new(Geometry::from_degrees(ti, up, 0.0));
        let b = PointTerms::new(Geometry::from_degrees(ti, down, 0.0));
        let (da, db) = (ln_d(s, q, a.tan2_th), ln_d(s, q, b.tan2_th));
        prop_assert!(close(da, db, MIRROR_LN_TOL), "ln D {da} vs {db}");
    }

    /// Reciprocity where it holds: swapping the incident and scattered polar angles (same
    /// azimuth) leaves Q_ss, Q_pp, D and f of ss, pp and unpolarized light unchanged and swaps
    /// Q_sp with Q_ps. In plane with a signed theta_s this is (ti, ts) <-> (|ts|, sign(ts) ti).
    #[test]
    fn reciprocity_where_it_holds(
        p in params(0.0),
        ti in 0.0..89.9f64,
        ts in -89.9..89.9f64,
        ps in prop_oneof![Just(0.0), 0.0..180.0f64],
    ) {
        let (ti2, ts2) = (ts.abs(), ti * ts.signum());
        let a = PointTerms::new(Geometry::from_degrees(ti, ts, ps));
        let b = PointTerms::new(Geometry::from_degrees(ti2, ts2, ps));
        let em1 = eps_minus_one(p.n - 1.0, p.kappa);
        let (qa, qb) = (ln_q_all(em1, &a), ln_q_all(em1, &b));
        for (x, y, what) in [
            (qa[0], qb[0], "Q_ss"),
            (qa[3], qb[3], "Q_pp"),
            (qa[1], qb[2], "Q_sp vs Q_ps"),
            (qa[2], qb[1], "Q_ps vs Q_sp"),
        ] {
            prop_assert!(close(x, y, MIRROR_LN_TOL), "{what}: {x} vs {y}");
        }
        let spec = ModelSpec::default();
        for channel in [Channel::Ss, Channel::Pp, Channel::Unpolarized] {
            let (fa, fb) = (ln_f(spec, &p, channel, &a), ln_f(spec, &p, channel, &b));
            prop_assert!(close(fa, fb, MIRROR_LN_TOL), "{channel}: {fa} vs {fb}");
        }
    }
}

const HEADER: &str = "material,wavelength_um,polarization,theta_i_deg,theta_s_deg,phi_s_deg,brdf";

/// Checks a loader result: no panic got here; an error names a line inside the file (or just
/// past its end) and the file.
fn check_result<T>(
    bytes: &[u8],
    r: Result<T, rrfit::data::DataError>,
) -> Result<(), TestCaseError> {
    if let Err(e) = r {
        // Lines end at \n, \r\n or a lone \r (old Mac files; the csv crate and editors agree).
        let breaks = bytes
            .iter()
            .enumerate()
            .filter(|&(i, &b)| b == b'\n' || (b == b'\r' && bytes.get(i + 1) != Some(&b'\n')))
            .count();
        let lines = breaks as u64 + 1;
        if let Some(line) = e.line() {
            prop_assert!(
                line >= 1 && line <= lines + 1,
                "line {line} of {lines}: {e}"
            );
        }
        prop_assert!(e.to_string().contains("fuzz.csv"), "{e}");
    }
    Ok(())
}

/// A valid data file of a few rows.
fn valid_file(rows: &[(u8, i16, u32)]) -> Vec<u8> {
    let mut s = format!("{HEADER}\n");
    for (i, (ch, ts, brdf)) in rows.iter().enumerate() {
        let ch = ["ss", "sp", "ps", "pp", "unp"][*ch as usize % 5];
        s.push_str(&format!(
            "\"m,{}\",0.5,{ch},{},{},0,{}e-3\n",
            i % 2,
            i % 89,
            (*ts % 89) as f64 + 0.25,
            brdf % 10_000 + 1
        ));
    }
    s.into_bytes()
}

/// One edit of a byte string: replace, insert or delete at a position.
#[derive(Clone, Debug)]
enum Edit {
    Replace(usize, u8),
    Insert(usize, u8),
    Delete(usize),
}

fn apply(mut bytes: Vec<u8>, edits: &[Edit]) -> Vec<u8> {
    for e in edits {
        if bytes.is_empty() {
            break;
        }
        match *e {
            Edit::Replace(i, b) => {
                let i = i % bytes.len();
                bytes[i] = b;
            }
            Edit::Insert(i, b) => {
                let i = i % (bytes.len() + 1);
                bytes.insert(i, b);
            }
            Edit::Delete(i) => {
                let i = i % bytes.len();
                bytes.remove(i);
            }
        }
    }
    bytes
}

/// Bytes that matter to a CSV parser, more often than chance would pick them.
fn interesting_byte() -> impl Strategy<Value = u8> {
    prop_oneof![
        prop::sample::select(b",\"\n\r \t0123456789.-+eEnNaIiF\xef\xbb\xbf\xff\x00".to_vec()),
        any::<u8>(),
    ]
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<usize>(), interesting_byte()).prop_map(|(i, b)| Edit::Replace(i, b)),
        (any::<usize>(), interesting_byte()).prop_map(|(i, b)| Edit::Insert(i, b)),
        any::<usize>().prop_map(Edit::Delete),
    ]
}

proptest! {
    #![proptest_config(cases(2000))]

    /// Arbitrary bytes: the loaders return a value or an error, never panic.
    #[test]
    fn loaders_never_panic_on_arbitrary_bytes(bytes in prop::collection::vec(any::<u8>(), 0..600)) {
        check_result(&bytes, parse_bytes(&bytes, "fuzz.csv"))?;
        check_result(&bytes, parse_geometry_bytes(&bytes, "fuzz.csv"))?;
    }

    /// Arbitrary bytes after a valid header reach the row parser.
    #[test]
    fn loaders_never_panic_on_arbitrary_rows(tail in prop::collection::vec(interesting_byte(), 0..400)) {
        let bytes = [format!("{HEADER}\n").into_bytes(), tail].concat();
        check_result(&bytes, parse_bytes(&bytes, "fuzz.csv"))?;
        check_result(&bytes, parse_geometry_bytes(&bytes, "fuzz.csv"))?;
    }

    /// A valid file with a few random edits: a value or an error with its line, never a
    /// panic; what loads is finite and within the documented ranges.
    #[test]
    fn loaders_never_panic_on_edited_files(
        rows in prop::collection::vec((any::<u8>(), any::<i16>(), any::<u32>()), 1..12),
        edits in prop::collection::vec(edit(), 0..6),
    ) {
        let original = valid_file(&rows);
        prop_assert!(parse_bytes(&original, "fuzz.csv").is_ok());
        let bytes = apply(original, &edits);
        let r = parse_bytes(&bytes, "fuzz.csv");
        if let Ok(ds) = &r {
            for row in &ds.rows {
                prop_assert!(row.brdf > 0.0 && row.brdf.is_finite());
                prop_assert!(row.wavelength_um > 0.0 && row.wavelength_um.is_finite());
                prop_assert!((0.0..90.0).contains(&row.theta_i_deg));
                prop_assert!(row.theta_s_deg.abs() < 90.0 && row.phi_s_deg.is_finite());
            }
        }
        check_result(&bytes, r)?;
        check_result(&bytes, parse_geometry_bytes(&bytes, "fuzz.csv"))?;
    }
}
