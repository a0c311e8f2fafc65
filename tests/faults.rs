//! Fault cases of the binary: outputs that cannot be written (checked before the work, a full
//! disk included, no partial or temporary files), SIGINT during a study and `--resume`, two
//! runs writing the same `--out`, and the GPU device lost during a study.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

/// Small fits keep the tests quick; fits are deterministic for a seed, backend and options.
const SMALL: [&str; 4] = ["--candidates", "4096", "--top-k", "8"];

fn rrfit_cmd(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rrfit"));
    c.args(args).current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn rrfit(args: &[&str]) -> Output {
    rrfit_cmd(args).output().expect("rrfit runs")
}

fn text(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The names in a folder, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .expect("read dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Files left by a writer: temporary files of `io::write_atomic`, the probe, the plots.
fn temporaries(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).expect("read dir") {
        let p = e.expect("entry").path();
        if p.is_dir() {
            out.extend(temporaries(&p));
        } else if p
            .file_name()
            .is_some_and(|n| n.to_string_lossy().starts_with(".rrfit-"))
        {
            out.push(p);
        }
    }
    out
}

/// The one-line error of a command whose output cannot be written: exit 1 (docs/CLI.md: an output
/// that cannot be written is not bad input), one line, found before the work.
fn assert_refused_before_work(o: &Output, what: &str) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(1), "{what}: exit code; stderr: {err}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{what}: one message, got: {err}");
    assert!(
        lines[0].starts_with("rrfit: error: cannot write")
            && lines[0].contains("nothing was written"),
        "{what}: {err}"
    );
    assert!(
        o.stdout.is_empty(),
        "{what}: the work ran: {}",
        String::from_utf8_lossy(&o.stdout)
    );
}

/// A folder holding one regular file, FILE: paths under it cannot be written, even by root.
fn with_regular_file() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().expect("tempdir");
    let file = dir.path().join("FILE");
    std::fs::write(&file, "keep").expect("write FILE");
    (dir, file)
}

fn assert_untouched(dir: &Path, file: &Path) {
    assert_eq!(names(dir), ["FILE"], "nothing else written");
    assert_eq!(std::fs::read_to_string(file).expect("FILE"), "keep");
}

#[test]
fn fit_out_under_a_regular_file_fails_before_the_fits_with_exit_1() {
    let (dir, file) = with_regular_file();
    let sub = file.join("sub");
    let o = rrfit(&["fit", "--backend", "cpu", "--quiet", "--out", text(&sub)]);
    assert_refused_before_work(&o, "fit --out FILE/sub");
    assert!(
        stderr(&o).contains("is a file, not a folder"),
        "{}",
        stderr(&o)
    );
    assert_untouched(dir.path(), &file);
}

#[test]
fn json_into_a_full_disk_fails_before_the_fits_and_dev_full_stays_a_device() {
    let o = rrfit(&["fit", "--backend", "cpu", "--quiet", "--json", "/dev/full"]);
    assert_refused_before_work(&o, "fit --json /dev/full");
    assert!(stderr(&o).contains("no storage space"), "{}", stderr(&o));
    let meta = std::fs::metadata("/dev/full").expect("/dev/full");
    assert!(!meta.is_file(), "/dev/full was replaced by a regular file");
}

#[test]
fn every_command_with_an_output_checks_it_before_its_work() {
    let (dir, file) = with_regular_file();
    let sub = |name: &str| text(&file.join(name)).to_string();
    let data = common::data_path("glossy_paint_rr_abc.csv");
    let raw = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/data/raw/PTFE.data.csv");
    let (data, raw) = (text(&data).to_string(), text(&raw).to_string());
    let cases: Vec<(&str, Vec<String>)> = vec![
        (
            "fit --json",
            vec![
                "fit".into(),
                "--backend".into(),
                "cpu".into(),
                "--json".into(),
                sub("r.json"),
            ],
        ),
        (
            "fit --model rr,classic --out",
            vec![
                "fit".into(),
                "--backend".into(),
                "cpu".into(),
                "--model".into(),
                "rr,classic".into(),
                "--out".into(),
                sub("d"),
            ],
        ),
        (
            "synth --out",
            vec![
                "synth".into(),
                "--params".into(),
                "rho_d=0.05,rho_s=2,s=0.15,q=2.5,n=1.6,kappa=0.05".into(),
                "--theta-i".into(),
                "20".into(),
                "--out".into(),
                sub("s.csv"),
            ],
        ),
        (
            "import mueller --out",
            vec![
                "import".into(),
                "mueller".into(),
                raw,
                "--out".into(),
                sub("m.csv"),
            ],
        ),
        (
            "search --json",
            vec![
                "search".into(),
                data.clone(),
                "--polarization".into(),
                "pp".into(),
                "--backend".into(),
                "cpu".into(),
                "--json".into(),
                sub("s.json"),
            ],
        ),
        (
            "bench --json",
            vec!["bench".into(), "--json".into(), sub("b.json")],
        ),
        (
            "study --out",
            vec![
                "study".into(),
                data,
                "--backend".into(),
                "cpu".into(),
                "--out".into(),
                sub("st"),
            ],
        ),
        (
            "stability --out",
            vec!["stability".into(), "--out".into(), sub("st")],
        ),
        (
            "stability --json",
            vec!["stability".into(), "--json".into(), "/dev/full".into()],
        ),
    ];
    for (what, args) in &cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = rrfit(&args);
        assert_refused_before_work(&o, what);
        assert_untouched(dir.path(), &file);
    }
}

#[test]
fn a_write_that_fails_midway_leaves_no_temporary_file_and_the_old_file_whole() {
    // RLIMIT_FSIZE makes every write past the limit fail (EFBIG), for root too: the probe
    // (4 KiB) passes, the synthetic file (about 80 KB) does not. `ulimit -f` counts 512- or
    // 1024-byte blocks by shell: 16 or 32 KiB.
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("s.csv");
    std::fs::write(&out, "old version\n").expect("old file");
    let script = format!(
        "trap '' XFSZ; ulimit -f 32; exec '{}' synth --params \
         rho_d=0.05,rho_s=2,s=0.15,q=2.5,n=1.6,kappa=0.05 \
         --theta-i 20,40,60 --theta-s=-80:85:0.5 --out '{}'",
        env!("CARGO_BIN_EXE_rrfit"),
        text(&out)
    );
    let o = Command::new("sh")
        .arg("-c")
        .arg(&script)
        .output()
        .expect("sh runs");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("cannot write") && err.contains("file too large"),
        "{err}"
    );
    assert_eq!(names(dir.path()), ["s.csv"], "a temporary file was left");
    assert_eq!(
        std::fs::read_to_string(&out).expect("s.csv"),
        "old version\n"
    );
}

/// Three materials at two incident angles, channels ss and pp: 9 units (ss, pp, ss+pp per
/// material) of 3 fits each.
fn study_file(dir: &Path) -> PathBuf {
    let mut text = format!("{}\n", rrfit::data::HEADER);
    for (file, rename) in [
        ("glossy_paint_rr_abc.csv", None),
        ("rough_dielectric_facet_cauchy.csv", None),
        ("glossy_paint_rr_abc.csv", Some("glossy again")),
    ] {
        let all = std::fs::read_to_string(common::data_path(file)).expect("bundled data");
        for l in all.lines().skip(1) {
            let f: Vec<&str> = l.split(',').collect();
            if !["20", "60"].contains(&f[3]) || !["ss", "pp"].contains(&f[2]) {
                continue;
            }
            match rename {
                Some(m) => text.push_str(&format!("{m},{}\n", l.split_once(',').expect("row").1)),
                None => text.push_str(&format!("{l}\n")),
            }
        }
    }
    let p = dir.join("study.csv");
    std::fs::write(&p, text).expect("write study data");
    p
}

fn study_args<'a>(data: &'a str, dir_flag: &'a str, dir: &'a str) -> Vec<&'a str> {
    let mut a = vec!["study", data, "--backend", "cpu", "--quiet", dir_flag, dir];
    a.extend(SMALL);
    a
}

fn read_json(p: &Path) -> Value {
    let t = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&t).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// A report without what differs between runs of the same fits: times and traces.
fn without_times(v: &Value) -> Value {
    match v {
        Value::Object(m) => Value::Object(
            m.iter()
                .filter(|(k, _)| {
                    !["time_s", "phase_s", "trace", "setup_s", "time"].contains(&k.as_str())
                })
                .map(|(k, x)| (k.clone(), without_times(x)))
                .collect(),
        ),
        Value::Array(a) => Value::Array(a.iter().map(without_times).collect()),
        other => other.clone(),
    }
}

/// (material, unit name) -> the unit's report without times, for every unit of a study report.
fn units(report: &Value) -> Vec<(String, String, Value)> {
    let mut out = Vec::new();
    for s in report["scenes"].as_array().expect("scenes") {
        let m = s["material"].as_str().expect("material").to_string();
        for (c, r) in s["channels"].as_object().expect("channels") {
            out.push((m.clone(), c.clone(), without_times(r)));
        }
        if !s["joint"].is_null() {
            out.push((m.clone(), "joint".into(), without_times(&s["joint"])));
        }
    }
    out
}

/// Waits until the study in `dir` has saved at least one finished unit.
fn wait_for_first_unit(child: &mut Child, dir: &Path) {
    let state = dir.join("resume.json");
    let start = Instant::now();
    loop {
        if std::fs::read_to_string(&state)
            .ok()
            .and_then(|t| serde_json::from_str::<Value>(&t).ok())
            .is_some_and(|v| v["units"].as_array().is_some_and(|u| !u.is_empty()))
        {
            return;
        }
        if let Some(status) = child.try_wait().expect("try_wait") {
            panic!("the study ended ({status}) before its first unit was saved");
        }
        assert!(
            start.elapsed() < Duration::from_secs(300),
            "no unit saved in 300 s"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[cfg(unix)]
#[test]
fn sigint_during_a_study_keeps_its_finished_fits_and_resume_matches_a_straight_run() {
    let dir = tempfile::tempdir().expect("tempdir");
    let data = study_file(dir.path());
    let (straight, cut) = (dir.path().join("straight"), dir.path().join("cut"));
    let o = rrfit(&study_args(text(&data), "--out", text(&straight)));
    assert!(o.status.success(), "straight study: {}", stderr(&o));
    let full = read_json(&straight.join("report.json"));
    assert_eq!(full["complete"], true);
    let full_units = units(&full);
    assert_eq!(
        full_units.len(),
        9,
        "three materials, ss, pp and ss+pp each"
    );

    let mut child = rrfit_cmd(&study_args(text(&data), "--out", text(&cut)))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("study starts");
    wait_for_first_unit(&mut child, &cut);
    // SAFETY: kill(2) on our own child's pid.
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGINT) }, 0);
    let o = child.wait_with_output().expect("study ends");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(130), "interrupted study: {err}");
    assert!(
        err.contains("interrupted") && err.contains("--resume"),
        "{err}"
    );

    let part = read_json(&cut.join("report.json"));
    assert_eq!(part["complete"], false, "the report says it is incomplete");
    let part_units = units(&part);
    let missing = part["missing"].as_array().expect("missing");
    assert!(
        !part_units.is_empty() && !missing.is_empty(),
        "{part_units:?} {missing:?}"
    );
    assert_eq!(
        part_units.len() + missing.len(),
        9,
        "every unit is reported or listed as missing"
    );
    for (m, c, r) in &part_units {
        let same = full_units
            .iter()
            .find(|(fm, fc, _)| fm == m && fc == c)
            .expect("unit");
        assert_eq!(
            &same.2, r,
            "the kept fits of {m} {c} equal the straight run's"
        );
    }
    let md = std::fs::read_to_string(cut.join("report.md")).expect("report.md");
    assert!(
        md.contains("**Incomplete") && md.contains("## Missing fits"),
        "{md}"
    );
    for x in missing {
        let row = format!("| {} | {} |", x["what"].as_str().expect("what"), x["fits"]);
        assert!(md.contains(&row), "report.md lists {row}");
    }
    assert!(temporaries(&cut).is_empty(), "{:?}", temporaries(&cut));

    let o = rrfit(&study_args(text(&data), "--resume", text(&cut)));
    assert!(o.status.success(), "resumed study: {}", stderr(&o));
    let resumed = read_json(&cut.join("report.json"));
    assert_eq!(resumed["complete"], true);
    // Its speed counts only the fits it made, not those it took from the interrupted run.
    let (n_all, n_kept) = (&resumed["time"]["n_fits"], &part["time"]["n_fits"]);
    let made = n_all.as_u64().expect("n_fits") - n_kept.as_u64().expect("kept n_fits");
    assert_eq!(
        resumed["time"]["fits_made"], made,
        "{n_all} fits, {n_kept} kept"
    );
    assert_eq!(part["time"]["fits_made"], part["time"]["n_fits"]);
    assert_eq!(
        without_times(&resumed["scenes"]),
        without_times(&full["scenes"])
    );
    assert_eq!(
        without_times(&resumed["comparisons"]),
        without_times(&full["comparisons"])
    );
}

#[test]
fn resume_refuses_a_state_of_other_options_and_a_folder_without_one() {
    let dir = tempfile::tempdir().expect("tempdir");
    let data = study_file(dir.path());
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).expect("mkdir");
    let o = rrfit(&study_args(text(&data), "--resume", text(&empty)));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("no resume.json"), "{}", stderr(&o));
    std::fs::write(
        empty.join("resume.json"),
        r#"{"version":1,"fingerprint":"of another study","units":[]}"#,
    )
    .expect("write state");
    let o = rrfit(&study_args(text(&data), "--resume", text(&empty)));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("other files or options"),
        "{}",
        stderr(&o)
    );
    assert!(!empty.join("report.json").exists(), "nothing was fitted");
}

#[test]
fn resume_refuses_a_state_of_other_load_options() {
    let dir = tempfile::tempdir().expect("tempdir");
    let data = study_file(dir.path());
    let out = dir.path().join("out");
    let o = rrfit(&study_args(text(&data), "--out", text(&out)));
    assert!(o.status.success(), "study: {}", stderr(&o));
    assert!(
        out.join("resume.json").exists(),
        "the study keeps its state"
    );
    for extra in [
        ["--material", "other label"].as_slice(),
        ["--skip-bad"].as_slice(),
    ] {
        let mut args = study_args(text(&data), "--resume", text(&out));
        args.extend(extra);
        let o = rrfit(&args);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("other files or options"),
            "{extra:?}: {}",
            stderr(&o)
        );
    }
}

/// Whether a PNG decodes whole.
fn png_whole(p: &Path) -> bool {
    let Ok(f) = std::fs::File::open(p) else {
        return false;
    };
    let Ok(mut reader) = png::Decoder::new(std::io::BufReader::new(f)).read_info() else {
        return false;
    };
    let mut buf = vec![0; reader.output_buffer_size().unwrap_or(0)];
    reader.next_frame(&mut buf).is_ok()
}

#[test]
fn two_runs_writing_the_same_out_at_once_leave_whole_files() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("out");
    let jsons = [dir.path().join("a.json"), dir.path().join("b.json")];
    // Different seeds give different reports: each file must be one run's whole version.
    let spawn = |seed: &str, json: &Path| {
        rrfit_cmd(&[
            "fit",
            "--backend",
            "cpu",
            "--quiet",
            "--theta-i",
            "20,60",
            "--seed",
            seed,
            "--candidates",
            "4096",
            "--top-k",
            "8",
            "--json",
            text(json),
            "--out",
            text(&out),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("fit starts")
    };
    let runs = [spawn("1", &jsons[0]), spawn("2", &jsons[1])];
    for r in runs {
        let o = r.wait_with_output().expect("fit ends");
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let versions: Vec<String> = jsons
        .iter()
        .map(|j| std::fs::read_to_string(j).expect("own json"))
        .collect();
    assert_ne!(versions[0], versions[1], "the two runs' reports differ");
    let report = std::fs::read_to_string(out.join("report.json")).expect("report.json");
    assert!(
        versions.contains(&report),
        "report.json is neither run's whole report"
    );
    let md = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    assert!(
        md.starts_with("# rrfit report") && md.contains("Total fit time"),
        "{md}"
    );
    assert_eq!(
        md.matches("# rrfit report").count(),
        1,
        "one run's report.md"
    );
    let pngs: Vec<PathBuf> = std::fs::read_dir(&out)
        .expect("out")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "png"))
        .collect();
    assert!(!pngs.is_empty(), "figures written");
    for p in &pngs {
        assert!(png_whole(p), "{} does not decode whole", p.display());
    }
    assert!(temporaries(&out).is_empty(), "{:?}", temporaries(&out));
}

#[test]
fn device_lost_during_a_study_goes_on_on_the_cpu_twin() {
    let Some(gpu) = common::gpu() else {
        return;
    };
    let adapter = gpu.context().adapter_name();
    drop(gpu);
    let dir = tempfile::tempdir().expect("tempdir");
    let data = study_file(dir.path());
    let (lost, cpu) = (dir.path().join("lost"), dir.path().join("cpu"));
    // The device is destroyed after the first unit's three fits: that unit ran on the GPU, the
    // next fails on the lost device and it and the rest run on the CPU.
    let mut args = vec![
        "study",
        text(&data),
        "--backend",
        "gpu",
        "--quiet",
        "--out",
        text(&lost),
    ];
    args.extend(SMALL);
    let o = rrfit_cmd(&args)
        .env(rrfit::study::resume::LOSE_DEVICE_ENV, "3")
        .output()
        .expect("study runs");
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("rrfit: warning: the GPU device was lost") && err.contains("CPU twin"),
        "{err}"
    );
    let report = read_json(&lost.join("report.json"));
    assert!(
        report["search_on"]
            .as_str()
            .expect("search_on")
            .contains("CPU twin")
    );
    let mut on_gpu = Vec::new();
    let mut on_cpu = Vec::new();
    for s in report["scenes"].as_array().expect("scenes") {
        let joint = s["joint"].clone();
        for (c, r) in s["channels"]
            .as_object()
            .expect("channels")
            .iter()
            .chain([(&"joint".to_string(), &joint)])
        {
            let on = r["search_on"].as_str().expect("unit search_on").to_string();
            for f in r["fits"].as_array().expect("fits") {
                assert_eq!(f["search_on"], on.as_str(), "each fit says where it ran");
                assert!(f["log_error"].as_f64().is_some_and(f64::is_finite));
            }
            let name = format!("{} {c}", s["material"].as_str().expect("material"));
            if on == adapter {
                on_gpu.push(name)
            } else {
                on_cpu.push((name, r.clone()))
            }
        }
    }
    assert_eq!(on_gpu.len(), 1, "the first unit ran on the GPU: {on_gpu:?}");
    assert_eq!(on_cpu.len(), 8);
    assert!(on_cpu.iter().all(|(_, r)| r["search_on"] == "CPU"));

    // The fits after the loss are those of a CPU study.
    let o = rrfit(&study_args(text(&data), "--out", text(&cpu)));
    assert!(o.status.success(), "{}", stderr(&o));
    let straight = units(&read_json(&cpu.join("report.json")));
    for (name, r) in &on_cpu {
        let (m, c) = name.rsplit_once(' ').expect("name");
        let same = straight
            .iter()
            .find(|(sm, sc, _)| sm == m && sc == c)
            .expect("unit");
        let mut r = without_times(r);
        r.as_object_mut().expect("unit").remove("search_on");
        let mut s = same.2.clone();
        s.as_object_mut().expect("unit").remove("search_on");
        for f in r["fits"]
            .as_array_mut()
            .into_iter()
            .flatten()
            .chain(s["fits"].as_array_mut().into_iter().flatten())
        {
            f.as_object_mut().expect("fit").remove("search_on");
        }
        assert_eq!(r, s, "{name} after the loss equals the CPU study's");
    }
}
