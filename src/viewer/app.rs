//! The eframe app: the state, the run on the worker thread and the GPU searcher, laid out in
//! panels (files on top, scene, parameters and fit on the left, results below, the plot in the
//! middle), and `run`, which opens the window.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use crate::search::GpuSearcher;

use super::files::DEFAULT_EXAMPLE;
use super::overlay::FitTarget;
use super::panels;
use super::state::{FitRun, Tab, ViewerState};
use super::worker::{FitJob, FitOutcome, FitProgress, FitRequest};
use crate::cli::BackendChoice;

/// How often the window redraws while a fit runs (progress, elapsed time).
const PROGRESS_REPAINT: Duration = Duration::from_millis(100);

/// What `rrfit view` was asked to open.
#[derive(Clone, Debug, Default)]
pub struct ViewerOptions {
    /// A data file; without it (and without a report) the bundled example.
    pub file: Option<PathBuf>,
    /// A fit report to show; its data file is opened where FILE is left out.
    pub report: Option<PathBuf>,
    /// The backend the fit settings start with (`--backend`).
    pub backend: BackendChoice,
    /// How a data file in NIST's Mueller layout is read.
    pub load: crate::data::LoadOptions,
}

/// What the panels ask the app to do.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Action {
    /// Fit the scene.
    Start,
    /// Fit the second model picked for the overlay.
    StartOverlay,
    /// Cancel the fit under way.
    Cancel,
}

/// A run under way, as the fit panel shows it.
#[derive(Clone, Debug)]
pub struct FitStatus {
    pub progress: FitProgress,
    pub elapsed: f64,
    pub cancelling: bool,
}

/// The viewer: its state, the fit run under way and the GPU searcher.
pub struct ViewerApp {
    /// Everything the panels show and edit: data, scene, parameters, results.
    pub state: ViewerState,
    job: Option<FitJob>,
    /// What the run under way fills.
    job_target: FitTarget,
    gpu: Option<Arc<GpuSearcher>>,
    gpu_note: String,
    title: String,
}

impl ViewerApp {
    /// A viewer of `state`, with no run under way and no GPU searcher yet.
    pub fn new(state: ViewerState) -> Self {
        Self {
            state,
            job: None,
            job_target: FitTarget::Results,
            gpu: None,
            gpu_note: String::new(),
            title: String::new(),
        }
    }

    /// The state `rrfit view` starts with: the file (or the bundled example) and the report,
    /// where given. What fails to load is in the error panel.
    pub fn open(opts: &ViewerOptions) -> Self {
        let mut st = ViewerState::new();
        st.settings.backend = opts.backend;
        st.load = opts.load.clone();
        match (&opts.file, &opts.report) {
            (Some(f), _) => {
                st.open_data(&f.display().to_string());
            }
            (None, None) => {
                st.open_data(DEFAULT_EXAMPLE);
            }
            (None, Some(_)) => {}
        }
        if let Some(r) = &opts.report {
            st.open_report(&r.display().to_string());
        }
        Self::new(st)
    }

    /// Searches on this searcher (the window's device) when the backend allows the GPU.
    pub fn set_gpu(&mut self, searcher: Arc<GpuSearcher>) {
        self.gpu_note = format!(
            "GPU search on the window's device: {}",
            searcher.context().adapter_name()
        );
        self.gpu = Some(searcher);
    }

    /// Notes why the window's device is not used for the search.
    pub fn set_gpu_note(&mut self, note: impl Into<String>) {
        self.gpu_note = note.into();
    }

    /// Which device the GPU search runs on, or why the window's device is not used (empty until
    /// either is known).
    pub fn gpu_note(&self) -> &str {
        &self.gpu_note
    }

    /// Whether a run is under way on the worker thread.
    pub fn is_fitting(&self) -> bool {
        self.job.is_some()
    }

    /// The run under way (progress, elapsed seconds, whether cancelling), or None when idle.
    pub fn fit_status(&self) -> Option<FitStatus> {
        self.job.as_ref().map(|j| FitStatus {
            progress: j.progress(),
            elapsed: j.elapsed(),
            cancelling: j.is_cancelling(),
        })
    }

    /// Starts a fit of the selected scene with the settings, bounds and locks on show.
    pub fn start_fit(&mut self, ctx: &egui::Context) {
        self.start_run(ctx, FitTarget::Results);
    }

    /// Starts a fit of the selected scene with the second model picked for the overlay (the
    /// settings, bounds and locks of the Fit button).
    pub fn start_overlay_fit(&mut self, ctx: &egui::Context) {
        self.start_run(ctx, FitTarget::Overlay);
    }

    fn start_run(&mut self, ctx: &egui::Context, target: FitTarget) {
        if self.job.is_some() {
            return;
        }
        let Some(scene) = self.state.scene.clone() else {
            self.state
                .fail("Nothing to fit", "select a scene with data first");
            return;
        };
        let s = &self.state.settings;
        let mut spec = s.spec;
        if target == FitTarget::Overlay {
            let Some(kind) = self.state.overlay.model else {
                self.state
                    .fail("No second model", "pick the model to overlay first");
                return;
            };
            spec.kind = kind;
        }
        let req = FitRequest {
            scene,
            spec,
            space: self.state.fit_space(),
            mode: s.mode,
            options: s.options(),
            backend: s.backend,
            gpu: self.gpu.clone(),
        };
        let ctx = ctx.clone();
        self.job = Some(FitJob::start(req, move || ctx.request_repaint()));
        self.job_target = target;
        self.state.error = None;
        self.state.note("fitting ...");
    }

    /// Asks the run under way to stop after its current fit.
    pub fn cancel_fit(&self) {
        if let Some(j) = &self.job {
            j.cancel();
        }
    }

    /// Takes the outcome of a finished run into the state.
    fn poll_job(&mut self) {
        let Some(job) = &mut self.job else {
            return;
        };
        let Some(ret) = job.poll() else {
            return;
        };
        let total = job.progress().total;
        self.job = None;
        if let Some(g) = ret.opened_gpu {
            self.gpu_note = format!("GPU search on {}", g.context().adapter_name());
            self.gpu = Some(g);
        }
        match ret.outcome {
            FitOutcome::Done {
                fits,
                cancelled,
                backend,
                seconds,
            } => {
                let n = fits.fits.len();
                let note = cancelled.then(|| format!("cancelled after {n} of {total} fits"));
                if n == 0 {
                    self.state.note("fit cancelled before the first fit ended");
                    return;
                }
                let data_file = self
                    .state
                    .data
                    .as_ref()
                    .map(|d| d.dataset.source.clone())
                    .unwrap_or_default();
                let mut spec = self.state.settings.spec;
                if self.job_target == FitTarget::Overlay
                    && let Some(kind) = self.state.overlay.model
                {
                    spec.kind = kind;
                }
                let run = FitRun {
                    fits,
                    spec,
                    data_file,
                    origin: format!("{n} fits on {backend} in {seconds:.1} s"),
                    note,
                };
                match self.job_target {
                    FitTarget::Results => self.state.set_results(run),
                    FitTarget::Overlay => self.state.overlay.set_run(Some(run)),
                }
                self.state.note(format!("fit done in {seconds:.1} s"));
            }
            FitOutcome::Failed { message } => self.state.fail("The fit failed", message),
        }
    }

    /// One frame of the whole window.
    pub fn show(&mut self, ui: &mut egui::Ui) {
        self.poll_job();
        let ctx = ui.ctx().clone();
        let status = self.fit_status();
        if status.is_some() {
            ctx.request_repaint_after(PROGRESS_REPAINT);
        }
        let mut action = None;
        egui::Panel::top("toolbar").show(ui, |ui| {
            ui.add_space(2.0);
            panels::toolbar::show(ui, &mut self.state);
            ui.add_space(2.0);
        });
        egui::Panel::left("controls")
            .resizable(true)
            .default_size(340.0)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| {
                    panels::scene::show(ui, &mut self.state);
                    ui.separator();
                    panels::params::show(ui, &mut self.state);
                    ui.separator();
                    action =
                        panels::fit::show(ui, &mut self.state, status.as_ref(), &self.gpu_note);
                });
            });
        // The controls above may have changed the scene or the parameters: the panels below
        // show this frame's values.
        self.state.refresh_views();
        // A third of the height to start with, so that a small window keeps room for the plot.
        let details = (ui.available_height() * 0.33).clamp(140.0, 300.0);
        egui::Panel::bottom("details")
            .resizable(true)
            .default_size(details)
            .min_size(120.0)
            .show(ui, |ui| {
                ui.horizontal(|ui| {
                    for t in Tab::ALL {
                        ui.selectable_value(&mut self.state.tab, t, t.title());
                    }
                });
                ui.separator();
                match self.state.tab {
                    Tab::Results => panels::results::show(ui, &mut self.state),
                    Tab::Residuals => panels::plots::residual_plot(ui, &mut self.state),
                    Tab::Trace => panels::plots::trace_plot(ui, &self.state),
                    Tab::Cross => panels::cross::show(ui, &mut self.state),
                }
                // Keep the panel at its size whatever the tab holds.
                ui.take_available_space();
            });
        self.state.refresh_views();
        egui::CentralPanel::default_margins().show(ui, |ui| {
            panels::error::show(ui, &mut self.state);
            panels::plots::main_plot(ui, &mut self.state);
        });
        match action {
            Some(Action::Start) => self.start_fit(&ctx),
            Some(Action::StartOverlay) => self.start_overlay_fit(&ctx),
            Some(Action::Cancel) => self.cancel_fit(),
            None => {}
        }
        self.update_title(&ctx);
    }

    fn update_title(&mut self, ctx: &egui::Context) {
        let title = match &self.state.data {
            Some(d) => format!("rrfit viewer - {}", d.dataset.source),
            None => "rrfit viewer".to_string(),
        };
        if title != self.title {
            ctx.send_viewport_cmd(egui::ViewportCommand::Title(title.clone()));
            self.title = title;
        }
    }
}

impl eframe::App for ViewerApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.show(ui);
    }

    fn on_exit(&mut self) {
        // A fit under way stops after its current fit; the process exits without waiting.
        self.cancel_fit();
    }
}

/// Opens the window (eframe, wgpu renderer) and runs it until it is closed. The search shares
/// the window's wgpu device where it can.
pub fn run(opts: ViewerOptions) -> Result<(), eframe::Error> {
    let mut native = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("rrfit viewer")
            .with_app_id("rrfit")
            .with_inner_size([1280.0, 820.0])
            .with_min_inner_size([720.0, 480.0]),
        renderer: eframe::Renderer::Wgpu,
        ..Default::default()
    };
    super::gpu::with_search_limits(&mut native.wgpu_options.wgpu_setup);
    eframe::run_native(
        "rrfit viewer",
        native,
        Box::new(move |cc| {
            let mut app = ViewerApp::open(&opts);
            match &cc.wgpu_render_state {
                Some(rs) => match super::gpu::shared_searcher(rs) {
                    Ok(g) => app.set_gpu(Arc::new(g)),
                    Err(e) => app.set_gpu_note(format!(
                        "the window's device cannot run the search ({e}); a fit opens its own"
                    )),
                },
                None => app.set_gpu_note("no wgpu device from the window; a fit opens its own"),
            }
            Ok(Box::new(app))
        }),
    )
}
