//! The viewer (`rrfit view`) driven through its widgets with egui_kittest: widgets are found by
//! role and label, and the tests assert on the state (the UI only reads it). Three small image
//! snapshots (tests/snapshots/viewer_*.png) are rendered with wgpu, on lavapipe in CI; they and
//! the fit on the window's device need a GPU adapter and are skipped without one unless
//! RRFIT_REQUIRE_GPU=1.

mod common;

use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::{Duration, Instant};

use egui::accesskit::Role;
use egui_kittest::kittest::Queryable;
use egui_kittest::{Harness, SnapshotOptions, SnapshotResults};
use rrfit::BackendChoice;
use rrfit::fit::{FitMode, FitResult, SceneFits, fit_scene};
use rrfit::gpu::{GpuContext, GpuError};
use rrfit::model::{Channel, Convention, ModelKind, ModelSpec, Params};
use rrfit::refine::StopReason;
use rrfit::report::figures::model_curve;
use rrfit::search::Backend;
use rrfit::viewer::state::{FitRun, Tab};
use rrfit::viewer::{ViewerApp, ViewerOptions, gpu as viewer_gpu};

/// The longest a small fit may take here (CPU, 2^10 candidates, two refinements per fit).
const FIT_TIMEOUT: Duration = Duration::from_secs(60);

/// Per-pixel colour tolerance of the snapshots: anti-aliasing differs between lavapipe and
/// hardware rasterizers; text is rasterized on the CPU and does not.
const SNAPSHOT_THRESHOLD: f32 = 2.0;
/// Pixels that may exceed it (about 0.1 % of an 860x560 snapshot).
const SNAPSHOT_MAX_FAILED_PIXELS: usize = 500;

const SNAPSHOT_SIZE: [f32; 2] = [860.0, 560.0];

fn example_app() -> ViewerApp {
    ViewerApp::open(&ViewerOptions::default())
}

/// A harness without a renderer (no GPU needed).
fn harness(app: ViewerApp, size: [f32; 2]) -> Harness<'static, ViewerApp> {
    let mut h = Harness::builder()
        .with_size(size)
        .build_ui_state(|ui, app: &mut ViewerApp| app.show(ui), app);
    h.run_steps(2);
    h
}

/// Quick fits: 2^10 candidates, two refinements each, on the CPU.
fn quick_settings(app: &mut ViewerApp, mode: FitMode) {
    let s = &mut app.state.settings;
    s.candidates_log2 = 10;
    s.top_k = 2;
    s.mode = mode;
    s.backend = BackendChoice::Cpu;
}

/// Steps the harness until the run has ended, within FIT_TIMEOUT.
fn step_until_fitted(h: &mut Harness<'_, ViewerApp>) {
    let t0 = Instant::now();
    h.step();
    while h.state().is_fitting() {
        assert!(
            t0.elapsed() < FIT_TIMEOUT,
            "the fit did not end within {FIT_TIMEOUT:?}"
        );
        std::thread::sleep(Duration::from_millis(20));
        h.step();
    }
    h.run_steps(2);
}

/// Whether a GPU adapter is there: false skips the test, unless RRFIT_REQUIRE_GPU=1.
fn have_gpu() -> bool {
    match GpuContext::new() {
        Ok(ctx) => {
            eprintln!("GPU adapter: {}", ctx.adapter_name());
            true
        }
        Err(e @ GpuError::NoAdapter(_)) => {
            assert!(
                std::env::var("RRFIT_REQUIRE_GPU").as_deref() != Ok("1"),
                "RRFIT_REQUIRE_GPU=1 but no GPU adapter: {e}"
            );
            common::record_gpu_skip(&e.to_string());
            false
        }
        Err(e) => panic!("GPU initialisation failed: {e}"),
    }
}

/// The window's render state, opened as eframe opens it (with the search's limits).
fn render_state() -> eframe::egui_wgpu::RenderState {
    let mut setup = egui_kittest::wgpu::default_wgpu_setup();
    viewer_gpu::with_search_limits(&mut setup);
    egui_kittest::wgpu::create_render_state(setup, eframe::egui_wgpu::RendererOptions::PREDICTABLE)
}

fn snapshot_harness(app: ViewerApp) -> Harness<'static, ViewerApp> {
    let renderer = egui_kittest::wgpu::WgpuTestRenderer::from_render_state(render_state());
    let mut h = Harness::builder()
        .with_size(SNAPSHOT_SIZE)
        .with_theme(egui::Theme::Light)
        .renderer(renderer)
        .build_ui_state(|ui, app: &mut ViewerApp| app.show(ui), app);
    h.run_steps(3);
    h
}

fn snapshot_options() -> SnapshotOptions {
    SnapshotOptions::new()
        .threshold(SNAPSHOT_THRESHOLD)
        .max_failed_pixels(SNAPSHOT_MAX_FAILED_PIXELS)
}

/// A fit result with fixed numbers (no timings from a real run), for the snapshot.
fn fixed_fit(label: &str, theta_i: Vec<f64>, params: Params, delta: f64) -> FitResult {
    let names = ["rho_d", "rho_s", "s", "q", "n", "kappa"];
    let stderr: BTreeMap<String, Option<f64>> = names
        .iter()
        .zip([1e-4, 2e-2, 3e-3, 4e-2, 5e-3, 1e-3])
        .map(|(n, v)| (n.to_string(), Some(v)))
        .collect();
    FitResult {
        label: label.into(),
        theta_i_deg: theta_i.clone(),
        theta_i_range: None,
        channels: vec![Channel::Pp],
        n_points: 171 * theta_i.len(),
        params,
        log_error: delta,
        weighted_log_error: None,
        at_bounds: if label == "all" {
            vec!["q=lo".into()]
        } else {
            Vec::new()
        },
        stderr,
        stderr_method: Default::default(),
        correlations: Vec::new(),
        warnings: Vec::new(),
        condition_jtj: 1.5e6,
        basin_count: 3,
        refinements: 4,
        candidates: 1024,
        top_k: 4,
        stop_reason: StopReason::Converged,
        iterations: 12,
        search_log_error: delta * 3.0,
        time_s: 0.5,
        phase_s: Default::default(),
        trace: [(0.1, delta * 3.0), (0.3, delta * 1.5), (0.5, delta)]
            .map(|(t_s, delta)| rrfit::TracePoint { t_s, delta })
            .to_vec(),
        log_error_by_angle: theta_i.iter().map(|&t| (t, delta)).collect(),
    }
}

fn fixed_run() -> FitRun {
    let p = |rho_s: f64, s: f64| Params {
        rho_d: 0.024,
        rho_s,
        s,
        q: 1.6,
        n: 1.45,
        kappa: 0.02,
    };
    let mut fits: Vec<FitResult> = [20.0, 40.0, 60.0, 80.0]
        .iter()
        .enumerate()
        .map(|(i, &t)| {
            fixed_fit(
                &format!("{t}"),
                vec![t],
                p(0.5 + 0.1 * i as f64, 0.05),
                0.02,
            )
        })
        .collect();
    fits.push(fixed_fit(
        "all",
        vec![20.0, 40.0, 60.0, 80.0],
        p(0.6, 0.06),
        0.05,
    ));
    FitRun {
        fits: SceneFits {
            material: "glossy_paint_rr_abc".into(),
            wavelength_um: 0.6328,
            channels: vec![Channel::Pp],
            convention: Convention::Thesis,
            truncate_backscatter: false,
            setup_s: 0.0,
            fits,
            skipped: Vec::new(),
            notes: Vec::new(),
        },
        spec: ModelSpec::default(),
        data_file: "examples/data/glossy_paint_rr_abc.csv".into(),
        origin: "fixed results of the test".into(),
        note: None,
    }
}

#[test]
fn opens_the_bundled_example_with_channel_pp() {
    let h = harness(example_app(), [1200.0, 800.0]);
    let st = &h.state().state;
    let scene = st.scene.as_ref().expect("the example gives a scene");
    assert_eq!(scene.channels, vec![Channel::Pp]);
    assert_eq!(scene.theta_i_deg, vec![20.0, 40.0, 60.0, 80.0]);
    assert_eq!(scene.points.len(), 684);
    assert!(st.delta().is_finite());
    assert!(st.error.is_none());
}

#[test]
fn moving_a_parameter_changes_the_curve_and_delta() {
    let mut h = harness(example_app(), [1200.0, 800.0]);
    let d0 = h.state().state.delta();
    let curve0 = h.state().state.views.angles[0].current.points.clone();
    h.get_by_role_and_label(Role::Slider, "rho_s")
        .set_value_accesskit(40.0);
    h.run();
    let st = &h.state().state;
    assert_eq!(st.params.rho_s, 40.0);
    assert!(
        (st.delta() - d0).abs() > 1e-3,
        "delta {d0} -> {}",
        st.delta()
    );
    assert_ne!(st.views.angles[0].current.points, curve0);

    // A value beyond the bounds is kept within them.
    h.get_by_role_and_label(Role::Slider, "q")
        .set_value_accesskit(50.0);
    h.run();
    assert_eq!(h.state().state.params.q, 10.0);
}

#[test]
fn a_lock_fixes_the_parameter_in_the_next_fit() {
    let mut h = harness(example_app(), [1200.0, 800.0]);
    h.get_by_role_and_label(Role::CheckBox, "lock kappa")
        .click();
    h.run();
    let st = &h.state().state;
    assert!(st.locked[5]);
    assert_eq!(st.fit_space().fixed[5], Some(st.params.kappa));
    assert_eq!(st.fit_space().fixed[0], None);
}

#[test]
fn the_scene_picker_changes_the_scene() {
    let mut h = harness(example_app(), [1200.0, 800.0]);
    h.get_by_role_and_label(Role::CheckBox, "40°").click();
    h.run();
    assert_eq!(
        h.state()
            .state
            .scene
            .as_ref()
            .map(|s| s.theta_i_deg.clone()),
        Some(vec![20.0, 60.0, 80.0])
    );
    h.get_by_role_and_label(Role::CheckBox, "Drop the backscatter side (theta_s <= 0)")
        .click();
    h.run();
    let scene = h.state().state.scene.clone().expect("a scene");
    assert!(scene.truncate_backscatter);
    assert!(scene.points.iter().all(|p| p.theta_s_deg > 0.0));

    // Another bundled data set from the Examples menu: its first wavelength, channel pp.
    h.get_by_role_and_label(Role::Button, "Examples").click();
    h.run();
    h.get_by_role_and_label(Role::Button, "NIST PTFE (measured)")
        .click();
    h.run();
    let scene = h.state().state.scene.clone().expect("a scene");
    assert_eq!(scene.material, "NIST PTFE");
    assert_eq!(scene.wavelength_um, 0.351);
    assert_eq!(scene.channels, vec![Channel::Pp]);
    assert!(!scene.truncate_backscatter);
}

#[test]
fn the_fit_button_produces_results_and_cancel_stops_between_fits() {
    let mut app = example_app();
    quick_settings(&mut app, FitMode::Both);
    let mut h = harness(app, [1200.0, 800.0]);
    h.get_by_role_and_label(Role::Button, "Fit").click();
    h.step();
    assert!(h.state().is_fitting(), "the Fit button started a run");
    step_until_fitted(&mut h);
    let st = &h.state().state;
    assert!(st.error.is_none(), "{:?}", st.error);
    let run = st.results.as_ref().expect("results after the fit");
    let labels: Vec<&str> = run.fits.fits.iter().map(|f| f.label.as_str()).collect();
    assert_eq!(labels, ["20", "40", "60", "80", "all"]);
    assert!(run.fits.fits.iter().all(|f| f.log_error.is_finite()));
    // The controls took the 'all' parameters; the results table offers each fit's.
    assert_eq!(st.params, run.fits.fits[4].params);
    assert!(st.results_match_scene());
    assert!(
        st.views
            .angles
            .iter()
            .all(|a| a.per_angle.is_some() && a.all.is_some())
    );
    assert_eq!(st.views.traces.len(), 5);
    h.get_by_role_and_label(Role::Button, "use fit 20").click();
    h.run();
    assert_eq!(
        h.state().state.params,
        h.state()
            .state
            .results
            .as_ref()
            .map(|r| r.fits.fits[0].params)
            .unwrap()
    );

    // Cancel right after starting (with fits long enough not to end first): the run stops
    // between fits, before its last.
    h.state_mut().state.settings.candidates_log2 = 16;
    h.get_by_role_and_label(Role::Button, "Fit").click();
    h.run_steps(2);
    assert!(h.state().is_fitting());
    h.get_by_role_and_label(Role::Button, "Cancel").click();
    step_until_fitted(&mut h);
    let st = &h.state().state;
    assert!(st.error.is_none(), "{:?}", st.error);
    if let Some(run) = &st.results
        && run.note.is_some()
    {
        assert!(run.fits.fits.len() < 5);
        assert!(run.note.as_deref().unwrap_or("").contains("cancelled"));
    } else {
        assert!(st.notice.as_deref().unwrap_or("").contains("cancelled"));
    }
}

#[test]
fn a_bad_file_gives_an_error_panel_and_the_window_keeps_working() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.csv");
    std::fs::write(
        &bad,
        "material,wavelength_um,polarization,theta_i_deg,theta_s_deg,phi_s_deg,brdf\n\
         paint,0.6,pp,20,10,0,0.1\n\
         paint,0.6,pp,20,11,0,-1\n",
    )
    .unwrap();
    let mut h = harness(example_app(), [1200.0, 800.0]);
    h.state_mut().state.paths.data = bad.display().to_string();
    h.get_by_role_and_label(Role::Button, "Open").click();
    h.run();
    let st = &h.state().state;
    let err = st.error.as_ref().expect("an error panel");
    assert!(err.message.contains("bad.csv:3"), "{}", err.message);
    assert!(err.message.contains("brdf"), "{}", err.message);
    // The example stays on show and the controls still work.
    assert_eq!(st.scene.as_ref().map(|s| s.points.len()), Some(684));
    h.get_by_role_and_label(Role::Slider, "s")
        .set_value_accesskit(0.05);
    h.run();
    assert_eq!(h.state().state.params.s, 0.05);

    // A missing file and a file that is no report are errors too.
    h.state_mut().state.paths.data = dir.path().join("missing.csv").display().to_string();
    h.get_by_role_and_label(Role::Button, "Open").click();
    h.run();
    assert!(
        h.state()
            .state
            .error
            .as_ref()
            .unwrap()
            .message
            .contains("missing.csv")
    );
    h.state_mut().state.paths.report = bad.display().to_string();
    h.get_by_role_and_label(Role::Button, "Load report").click();
    h.run();
    assert!(h.state().state.error.is_some());
    h.get_by_role_and_label(Role::Button, "Dismiss").click();
    h.run();
    assert!(h.state().state.error.is_none());
}

#[test]
fn reports_parameter_sets_and_png_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let mut app = example_app();
    app.state.set_results(fixed_run());
    app.state.locked[2] = true;
    let mut h = harness(app, [1400.0, 800.0]);
    let path = |n: &str| dir.path().join(n).display().to_string();

    h.state_mut().state.paths.report = path("r.json");
    h.get_by_role_and_label(Role::Button, "Save report").click();
    h.state_mut().state.paths.params = path("p.json");
    h.get_by_role_and_label(Role::Button, "Save").click();
    h.state_mut().state.paths.png = path("plot.png");
    h.get_by_role_and_label(Role::Button, "Export PNG").click();
    h.run();
    assert!(
        h.state().state.error.is_none(),
        "{:?}",
        h.state().state.error
    );
    let png = std::fs::read(dir.path().join("plot.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG"));

    // The report reads back as the CLI writes it: rrfit cross accepts it.
    let text = std::fs::read_to_string(dir.path().join("r.json")).unwrap();
    let rep: rrfit::report::json::Report = serde_json::from_str(&text).unwrap();
    assert_eq!(rep.fits.len(), 5);

    let saved = h.state().state.results.clone().unwrap();
    h.state_mut().state.clear_results();
    h.state_mut()
        .state
        .set_params(rrfit::viewer::state::START_PARAMS);
    h.state_mut().state.locked = [false; 6];
    h.get_by_role_and_label(Role::Button, "Load report").click();
    h.run();
    let st = &h.state().state;
    assert!(st.error.is_none(), "{:?}", st.error);
    let loaded = st.results.as_ref().expect("the report loads");
    assert_eq!(loaded.fits.fits, saved.fits.fits);

    h.get_by_role_and_label(Role::Button, "Load").click();
    h.run();
    let st = &h.state().state;
    assert_eq!(st.params, saved.fits.fits[4].params);
    assert_eq!(st.locked, [false, false, true, false, false, false]);

    // The CLI's name=value text is a parameter set too.
    std::fs::write(
        dir.path().join("p.txt"),
        "rho_d=0.1,rho_s=2,s=0.3,q=3,n=1.6,kappa=0.05",
    )
    .unwrap();
    h.state_mut().state.paths.params = path("p.txt");
    h.get_by_role_and_label(Role::Button, "Load").click();
    h.run();
    assert_eq!(h.state().state.params.rho_s, 2.0);
}

#[test]
fn rrfit_view_report_opens_the_report_and_its_data_file() {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("r.json");
    let mut st = rrfit::viewer::ViewerState::new();
    st.set_results(fixed_run());
    st.save_report_file(&report.display().to_string());
    assert!(st.error.is_none(), "{:?}", st.error);

    // As `rrfit view --report r.json`: no FILE, the report names the bundled example.
    let app = ViewerApp::open(&ViewerOptions {
        report: Some(report),
        ..Default::default()
    });
    let st = &app.state;
    assert!(st.error.is_none(), "{:?}", st.error);
    assert_eq!(
        st.data.as_ref().map(|d| d.dataset.source.as_str()),
        Some("examples/data/glossy_paint_rr_abc.csv")
    );
    assert!(st.results_match_scene());
    assert_eq!(st.params, fixed_run().fits.fits[4].params);
    assert_eq!(st.tab, Tab::Results);
}

#[test]
fn the_cross_view_applies_the_parameters_to_another_channel() {
    let mut h = harness(example_app(), [1200.0, 800.0]);
    h.get_by_role_and_label(Role::Button, "Cross terms").click();
    h.run();
    let st = &h.state().state;
    assert_eq!(st.tab, Tab::Cross);
    let cross = st.views.cross.as_ref().expect("a cross view");
    assert_eq!(cross.channel, Channel::Ss);
    assert_eq!(cross.n_points, 684);
    let d0 = cross.delta;
    assert!(d0.is_finite());
    h.get_by_role_and_label(Role::Slider, "n")
        .set_value_accesskit(3.0);
    h.run();
    let d1 = h.state().state.views.cross.as_ref().unwrap().delta;
    assert!((d1 - d0).abs() > 1e-4, "{d0} -> {d1}");
}

#[test]
fn a_fit_on_the_window_device() {
    if !have_gpu() {
        return;
    }
    let rs = render_state();
    let mut app = example_app();
    app.set_gpu(Arc::new(
        viewer_gpu::shared_searcher(&rs).expect("the search builds on the window's device"),
    ));
    quick_settings(&mut app, FitMode::All);
    app.state.settings.backend = BackendChoice::Gpu;
    let renderer = egui_kittest::wgpu::WgpuTestRenderer::from_render_state(rs);
    let mut h = Harness::builder()
        .with_size([900.0, 600.0])
        .renderer(renderer)
        .build_ui_state(|ui, app: &mut ViewerApp| app.show(ui), app);
    h.run_steps(2);
    // The Fit button is below the fold of this small window: click it through AccessKit.
    h.get_by_role_and_label(Role::Button, "Fit")
        .click_accesskit();
    h.step();
    assert!(h.state().is_fitting(), "the Fit button started a run");
    step_until_fitted(&mut h);
    h.render()
        .expect("the window renders on the device the search used");
    let st = &h.state().state;
    assert!(st.error.is_none(), "{:?}", st.error);
    let run = st.results.as_ref().expect("results");
    assert_eq!(run.fits.fits.len(), 1);
    // The fit `rrfit fit` makes of the same scene with the same options and seed
    // (`fit_scene`, on a searcher of its own on the default adapter): the window's device
    // runs the same shader on the same inputs, so the answer is the same bit for bit.
    let own = rrfit::search::GpuSearcher::new().expect("the default adapter");
    let scene = st.scene.as_ref().expect("the fitted scene");
    let library = fit_scene(
        &Backend::Gpu(&own),
        scene,
        st.settings.spec,
        &st.fit_space(),
        FitMode::All,
        &st.settings.options(),
        &mut |_| {},
    )
    .expect("library fit");
    let (viewer_fit, library_fit) = (&run.fits.fits[0], &library.fits[0]);
    assert_eq!(viewer_fit.label, library_fit.label);
    assert_eq!(viewer_fit.params, library_fit.params);
    assert_eq!(viewer_fit.log_error, library_fit.log_error);
    assert!(h.state().gpu_note().contains("window's device"));
}

#[test]
fn snapshots_of_the_main_views() {
    if !have_gpu() {
        return;
    }
    let opts = snapshot_options();
    // One result set for the three harnesses, so that UPDATE_SNAPSHOTS=1 updates all three.
    let mut results = SnapshotResults::new();

    let mut h = snapshot_harness(example_app());
    h.snapshot_options("viewer_main", &opts);
    results.extend_harness(&mut h);

    let mut app = example_app();
    app.state.set_results(fixed_run());
    let mut h = snapshot_harness(app);
    h.snapshot_options("viewer_results", &opts);
    results.extend_harness(&mut h);

    let mut h = snapshot_harness(example_app());
    h.state_mut().state.paths.data = "no/such/file.csv".into();
    h.get_by_role_and_label(Role::Button, "Open").click();
    h.run();
    h.get_by_role_and_label(Role::Button, "Cross terms").click();
    h.run();
    h.snapshot_options("viewer_error_cross", &opts);
    results.extend_harness(&mut h);
    results.unwrap();
}

// ---------------------------------------------------------------------------------------------
// The hemisphere view of out-of-plane data.

use rrfit::model::{Geometry, PointTerms, ln_f};
use rrfit::synth::{
    IncidenceRange, SynthGeometry, SynthSpec, generate_with, ring_angles, ring_azimuths, to_csv,
};
use rrfit::viewer::hemi_view::PlotKind;

/// The view's model against the model at the same direction written as (|theta_s|, 180):
/// sin and cos of pi round.
const MODEL_REL_TOL: f64 = 1e-12;

/// A synthetic out-of-plane file (channel pp) in `dir`.
fn out_of_plane_file(dir: &std::path::Path, geometry: &SynthGeometry) -> std::path::PathBuf {
    let spec = SynthSpec {
        material: "synthetic".into(),
        wavelength_um: 1.0,
        params: Params {
            rho_d: 0.02,
            rho_s: 1.0,
            s: 0.15,
            q: 2.0,
            n: 1.5,
            kappa: 0.01,
        },
        model: ModelSpec::default(),
        theta_i_deg: vec![0.0, 30.0, 60.0],
        theta_s_deg: Vec::new(),
        channels: vec![Channel::Pp],
        noise: 0.02,
        floor: 0.0,
        seed: 1,
    };
    let rows = generate_with(&spec, geometry).expect("rows");
    let path = dir.join("hemisphere.csv");
    std::fs::write(&path, to_csv(&spec, &rows)).unwrap();
    path
}

fn open_file(path: std::path::PathBuf) -> ViewerApp {
    ViewerApp::open(&ViewerOptions {
        file: Some(path),
        ..Default::default()
    })
}

#[test]
fn the_hemisphere_view_is_offered_and_drawn_for_an_out_of_plane_file() {
    let dir = tempfile::tempdir().unwrap();
    let step = 10.0;
    let path = out_of_plane_file(dir.path(), &SynthGeometry::Hemisphere { step_deg: step });
    let mut h = harness(open_file(path), [1400.0, 900.0]);
    let per_angle: usize = ring_angles(step)
        .iter()
        .map(|&t| ring_azimuths(t, step))
        .sum();
    {
        let st = &h.state().state;
        assert!(st.error.is_none(), "{:?}", st.error);
        assert!(st.views.out_of_plane);
        assert_eq!(st.views.plot_kind(st.plot), PlotKind::Hemisphere);
        let hemi = &st.views.hemi;
        assert_eq!(hemi.groups.len(), 3);
        assert_eq!(hemi.samples.len(), per_angle);
        for (k, layer) in hemi.layers.iter().enumerate() {
            let n: usize = layer.iter().map(|l| l.points.len()).sum();
            assert_eq!(n, per_angle, "panel {k} draws every direction");
        }
    }
    // The view draws its panels and colour bars.
    h.get_by_label("residual ln x - ln f");
    h.get_by_label("BRDF (1/sr)");

    // The third span is theta_i = 60: the model panel holds the current parameters' model
    // there (evaluated here at the polar direction, backscatter as phi_s = 180).
    h.state_mut().state.plot.span = 2;
    h.run();
    let st = &h.state().state;
    let hemi = &st.views.hemi;
    assert_eq!(hemi.samples.len(), per_angle);
    for s in &hemi.samples {
        let t = PointTerms::new(Geometry::from_degrees(60.0, s.theta_s_deg, s.phi_s_deg));
        let f = ln_f(st.settings.spec, &st.params, Channel::Pp, &t).exp();
        assert!(((s.model - f) / f).abs() < MODEL_REL_TOL, "{s:?}: {f}");
    }

    // The in-plane curves are offered too, with the in-plane rows only: 0 and +-10 .. +-80.
    h.get_by_label("in-plane curves").click();
    h.run();
    let st = &h.state().state;
    assert_eq!(st.views.plot_kind(st.plot), PlotKind::Curves);
    assert_eq!(st.views.angles[0].data.points.len(), 17);
    h.get_by_label("hemisphere").click();
    h.run();
    let st = &h.state().state;
    assert_eq!(st.views.plot_kind(st.plot), PlotKind::Hemisphere);
}

#[test]
fn the_hemisphere_view_of_ten_thousand_rows_is_built_once_per_change() {
    let dir = tempfile::tempdir().unwrap();
    let geometry = SynthGeometry::Random {
        count: 10_000,
        theta_i: IncidenceRange { lo: 0.0, hi: 70.0 },
    };
    let path = out_of_plane_file(dir.path(), &geometry);
    let mut h = harness(open_file(path), [1400.0, 900.0]);
    let rebuilds = |h: &Harness<'_, ViewerApp>| h.state().state.views.hemi.rebuilds;
    let (groups, first) = {
        let hemi = &h.state().state.views.hemi;
        (hemi.groups.len(), hemi.samples.len())
    };
    // Scattered incidence is grouped automatically into 10-degree bins.
    assert_eq!(groups, 7);
    assert!(first > 0 && first < 10_000, "{first}");
    let r0 = rebuilds(&h);
    h.run_steps(5);
    assert_eq!(rebuilds(&h), r0, "frames without a change rebuild nothing");
    let model_before = h.state().state.views.hemi.layers[1].clone();
    h.get_by_role_and_label(Role::Slider, "n")
        .set_value_accesskit(3.0);
    h.run();
    let after = rebuilds(&h);
    assert!(after > r0, "a parameter change rebuilds the view");
    assert_ne!(h.state().state.views.hemi.layers[1], model_before);
    h.run_steps(5);
    assert_eq!(rebuilds(&h), after);
}

/// A scattered file: every row its own incident angle (uniform in [0, 80) degrees) and an
/// out-of-plane direction, pp, from the model.
fn scattered_file(dir: &std::path::Path, rows: usize) -> std::path::PathBuf {
    use rand::{Rng, SeedableRng};
    use rrfit::model::{Geometry, PointTerms, ln_f};
    let p = Params {
        rho_d: 0.05,
        rho_s: 2.0,
        s: 0.2,
        q: 2.5,
        n: 1.5,
        kappa: 0.05,
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let mut csv = String::from(
        "material,wavelength_um,polarization,theta_i_deg,theta_s_deg,phi_s_deg,brdf\n",
    );
    for _ in 0..rows {
        let ti: f64 = rng.random_range(0.0..80.0);
        let ts: f64 = rng.random_range(5.0..80.0);
        let ps: f64 = rng.random_range(0.0..360.0);
        let terms = PointTerms::new(Geometry::from_degrees(ti, ts, ps));
        let f = ln_f(ModelSpec::default(), &p, Channel::Pp, &terms).exp();
        csv.push_str(&format!("scattered,0.5,pp,{ti},{ts},{ps},{f}\n"));
    }
    let path = dir.join("scattered.csv");
    std::fs::write(&path, csv).unwrap();
    path
}

#[test]
fn a_scattered_file_lists_incidence_groups_not_every_angle() {
    let dir = tempfile::tempdir().unwrap();
    let file = scattered_file(dir.path(), 10_000);
    let app = ViewerApp::open(&ViewerOptions {
        file: Some(file),
        ..Default::default()
    });
    let mut h = harness(app, [1200.0, 800.0]);
    let st = &h.state().state;
    let scene = st.scene.as_ref().expect("the scattered scene");
    assert_eq!(scene.theta_i_deg.len(), 10_000, "every row its own angle");
    let note = scene
        .grouping_note
        .as_deref()
        .expect("the many-incidences note");
    assert!(note.contains("10-degree bins"), "{note}");
    let labels: Vec<&str> = st.groups.iter().map(|g| g.label.as_str()).collect();
    assert_eq!(
        labels,
        [
            "0-10", "10-20", "20-30", "30-40", "40-50", "50-60", "60-70", "70-80"
        ]
    );
    assert_eq!(st.groups.iter().map(|g| g.n_points).sum::<usize>(), 10_000);
    // One plot series per group, not per angle.
    assert_eq!(st.views.angles.len(), 8);
    // A group's checkbox takes its rows out of the scene.
    let n30 = st.groups[3].n_points;
    h.get_by_role_and_label(Role::CheckBox, "30-40°").click();
    h.run();
    let st = &h.state().state;
    assert_eq!(
        st.scene.as_ref().map(|s| s.points.len()),
        Some(10_000 - n30)
    );
    assert_eq!(st.views.angles.len(), 7);
    assert!(
        st.scene
            .as_ref()
            .unwrap()
            .points
            .iter()
            .all(|p| !(30.0..40.0).contains(&p.theta_i_deg))
    );
}

#[test]
fn a_second_model_is_fitted_on_the_worker_and_its_curves_overlay_the_first() {
    let mut app = example_app();
    quick_settings(&mut app, FitMode::Both);
    let mut h = harness(app, [1200.0, 900.0]);
    h.get_by_role_and_label(Role::Button, "Fit").click();
    step_until_fitted(&mut h);
    // Pick the second model and fit it (on the worker thread, as the Fit button).
    h.get_by_role_and_label(Role::Button, "classic")
        .click_accesskit();
    h.run_steps(2);
    assert_eq!(h.state().state.overlay.model, Some(ModelKind::Classic));
    h.get_by_role_and_label(Role::Button, "Fit second model")
        .click_accesskit();
    h.step();
    assert!(h.state().is_fitting(), "the button started a run");
    step_until_fitted(&mut h);
    let st = &h.state().state;
    assert!(st.error.is_none(), "{:?}", st.error);
    // The first model's results stay; the overlay holds the second model's fits.
    let first = st.results.as_ref().expect("first results");
    assert_eq!(first.spec.kind, ModelKind::Rr);
    let run = st.overlay.run.as_ref().expect("the second model's fits");
    assert_eq!(run.spec.kind, ModelKind::Classic);
    let labels: Vec<&str> = run.fits.fits.iter().map(|f| f.label.as_str()).collect();
    assert_eq!(labels, ["20", "40", "60", "80", "all"]);
    // Its curves over the scene: per angle the classic model at that angle's fit and 'all'.
    let scene = st.scene.as_ref().expect("scene");
    assert_eq!(st.overlay.curves.len(), scene.theta_i_deg.len());
    let all = run.all().expect("'all' fit");
    for (c, f) in st.overlay.curves.iter().zip(&run.fits.fits) {
        let ch = scene.channels[0];
        let want = model_curve(run.spec, &f.params, ch, c.theta_i_deg, String::new());
        assert_eq!(c.per_angle.as_ref().map(|s| &s.points), Some(&want.points));
        let want = model_curve(run.spec, &all.params, ch, c.theta_i_deg, String::new());
        assert_eq!(c.all.as_ref().map(|s| &s.points), Some(&want.points));
        // Not the first model's curve.
        let rr = first.per_angle(c.theta_i_deg).unwrap();
        let rr_curve = model_curve(first.spec, &rr.params, ch, c.theta_i_deg, String::new());
        assert_ne!(
            c.per_angle.as_ref().map(|s| &s.points),
            Some(&rr_curve.points)
        );
    }
    // Fewer angles of the same scene: the overlay follows them.
    h.get_by_role_and_label(Role::CheckBox, "40°").click();
    h.run();
    let angles: Vec<f64> = h
        .state()
        .state
        .overlay
        .curves
        .iter()
        .map(|c| c.theta_i_deg)
        .collect();
    assert_eq!(angles, [20.0, 60.0, 80.0]);
    // "none" drops the second model.
    h.get_by_role_and_label(Role::Button, "none")
        .click_accesskit();
    h.run();
    assert!(h.state().state.overlay.run.is_none());
}

#[test]
fn a_mueller_file_opens_with_its_material_label_and_skipped_rows_noted() {
    let header = "lambda,thetai,phi,thetar,phir,f_r11,f_r12/f_r11,f_r13/f_r11,f_r14/f_r11,\
                  f_r21/f_r11,f_r22/f_r11,f_r23/f_r11,f_r24/f_r11,f_r31/f_r11,f_r32/f_r11,\
                  f_r33/f_r11,f_r34/f_r11,f_r41/f_r11,f_r42/f_r11,f_r43/f_r11,f_r44/f_r11";
    let zeros = ",0".repeat(15);
    // The third row's m44 = 1.5 is not physical.
    let bad = format!("0.5,-10,0,7,0,0.3{}", ",0".repeat(14) + ",1.5");
    let text = format!("{header}\n0.5,-10,0,5,0,0.3{zeros}\n0.5,-10,0,6,0,0.3{zeros}\n{bad}\n");
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("sample.csv");
    std::fs::write(&file, text).unwrap();
    let open = |load: rrfit::data::LoadOptions| {
        ViewerApp::open(&ViewerOptions {
            file: Some(file.clone()),
            load,
            ..Default::default()
        })
    };
    let strict = open(Default::default());
    let err = strict
        .state
        .error
        .as_ref()
        .expect("the bad row is an error");
    assert!(err.message.contains("sample.csv:4"), "{}", err.message);
    let app = open(rrfit::data::LoadOptions {
        material: Some("PTFE sample".into()),
        skip_bad: true,
    });
    let st = &app.state;
    assert!(st.error.is_none(), "{:?}", st.error);
    let ds = &st.data.as_ref().expect("loaded").dataset;
    assert_eq!(ds.materials(), ["PTFE sample"]);
    // Two rows of five channels each.
    assert_eq!(ds.rows.len(), 10);
    let notice = st.notice.as_deref().unwrap_or("");
    assert!(notice.contains("skipped 1 Mueller row"), "{notice}");
}
