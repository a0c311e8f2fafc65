//! The WGSL shaders and the f64 reference mirror each other: every WGSL function that names
//! a Rust twin ("// Rust: name") has it, in the same order as in the Rust file, and every Rust
//! function that names a WGSL twin ("WGSL: `name`") has it in the shaders.

use std::path::Path;

fn read(rel: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)).expect(rel)
}

/// Names of the functions defined in a source text, in order (`fn name(`).
fn fn_names(src: &str) -> Vec<String> {
    let mut out = Vec::new();
    for line in src.lines() {
        let t = line.trim_start();
        let t = t.strip_prefix("pub ").unwrap_or(t);
        if let Some(rest) = t.strip_prefix("fn ") {
            let name: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            out.push(name);
        }
    }
    out
}

/// The twin names a file announces: `marker` followed by a name.
fn announced(src: &str, marker: &str) -> Vec<String> {
    src.lines()
        .filter_map(|l| l.split_once(marker))
        .map(|(_, rest)| {
            rest.trim_start_matches('`')
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect::<String>()
        })
        .filter(|n| !n.is_empty())
        .collect()
}

const PAIRS: [(&str, &[&str]); 5] = [
    ("shaders/shared/complex.wgsl", &["src/model/complex.rs"]),
    ("shaders/shared/facet.wgsl", &["src/model/facet.rs"]),
    (
        "shaders/shared/model.wgsl",
        &[
            "src/model/q.rs",
            "src/model/distribution.rs",
            "src/model/brdf.rs",
        ],
    ),
    ("shaders/shared/sequence.wgsl", &["src/search/sequence.rs"]),
    ("shaders/search.wgsl", &["src/search/cpu.rs"]),
];

#[test]
fn wgsl_functions_have_rust_twins_in_the_same_order() {
    for (wgsl, rust_files) in PAIRS {
        let w = read(wgsl);
        let rust_fns: Vec<String> = rust_files.iter().flat_map(|f| fn_names(&read(f))).collect();
        let twins = announced(&w, "// Rust: ");
        assert!(!twins.is_empty(), "{wgsl} names no Rust twins");
        let mut last = 0;
        for t in twins.iter().filter(|t| *t != "PointTerms") {
            let pos = rust_fns
                .iter()
                .position(|f| f == t)
                .unwrap_or_else(|| panic!("{wgsl}: Rust twin {t} not found in {rust_files:?}"));
            assert!(
                pos >= last,
                "{wgsl}: {t} is out of order relative to the Rust files"
            );
            last = pos;
        }
    }
}

#[test]
fn rust_functions_that_name_a_wgsl_twin_have_it() {
    let all_wgsl: String = [
        "shaders/shared/complex.wgsl",
        "shaders/shared/facet.wgsl",
        "shaders/shared/model.wgsl",
        "shaders/shared/sequence.wgsl",
        "shaders/search.wgsl",
    ]
    .iter()
    .map(|f| read(f))
    .collect();
    let wgsl_fns = fn_names(&all_wgsl);
    for (_, rust_files) in PAIRS {
        for f in rust_files.iter() {
            for t in announced(&read(f), "WGSL: ") {
                assert!(wgsl_fns.contains(&t), "{f}: WGSL twin {t} not found");
            }
        }
    }
}
