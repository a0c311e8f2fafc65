//! Arguments shared by several commands.

use clap::Args;

use super::InputError;
use crate::data::{GroupRule, SceneSelector, ThetaBins};
use crate::model::Channel;

/// The scene selector: which rows of a file a command works on.
#[derive(Args, Debug, Clone, Default)]
pub struct SceneArgs {
    /// Material label (may be left out when the file holds one); for a file in NIST's Mueller
    /// layout, the label its rows get (default: the file's name)
    #[arg(long)]
    pub material: Option<String>,
    /// Wavelength in micrometres (may be left out when the file holds one)
    #[arg(long)]
    pub wavelength: Option<f64>,
    /// Channel: ss, sp, ps, pp or unpolarized (may be left out when the file holds one)
    #[arg(long)]
    pub polarization: Option<Channel>,
    /// Incident angles in degrees, comma-separated: each selects the incidence group holding
    /// it (default: all in the file)
    #[arg(long = "theta-i", value_name = "DEG,...")]
    pub theta_i: Option<String>,
    /// Group scattered incidences in bins of theta_i: a width (10) or edges (0,15,30,45,60,75,90)
    #[arg(long = "theta-i-bins", value_name = "WIDTH|EDGES")]
    pub theta_i_bins: Option<String>,
    /// Drop rows with theta_s <= 0 (the backscatter side), as the thesis did for some materials
    #[arg(long)]
    pub truncate_backscatter: bool,
    /// Skip (and count) rows of a Mueller file whose matrix is not physical, instead of failing
    #[arg(long)]
    pub skip_bad: bool,
}

impl SceneArgs {
    /// Loads a data file (either layout) with this selector's material and `--skip-bad`.
    pub fn load(
        &self,
        path: &std::path::Path,
    ) -> Result<crate::data::Dataset, crate::data::DataError> {
        load_data(path, self.material.clone(), self.skip_bad).map(|l| l.dataset)
    }

    /// The scene selector these options describe; fails on a bad `--theta-i` or `--theta-i-bins`.
    pub fn selector(&self) -> Result<SceneSelector, InputError> {
        Ok(SceneSelector {
            material: self.material.clone(),
            wavelength_um: self.wavelength,
            channels: self.polarization.into_iter().collect(),
            theta_i_deg: self
                .theta_i
                .as_deref()
                .map(|t| parse_angle_list(t, "--theta-i"))
                .transpose()?,
            truncate_backscatter: self.truncate_backscatter,
            grouping: match &self.theta_i_bins {
                Some(t) => {
                    GroupRule::Bins(ThetaBins::parse(t).map_err(|e| InputError(e.to_string()))?)
                }
                None => GroupRule::Discrete,
            },
        })
    }
}

/// Loads a data file (our layout or NIST's Mueller layout); rows skipped by `skip_bad` get a
/// one-line note on stderr.
pub fn load_data(
    path: &std::path::Path,
    material: Option<String>,
    skip_bad: bool,
) -> Result<crate::data::Loaded, crate::data::DataError> {
    let opts = crate::data::LoadOptions { material, skip_bad };
    let loaded = crate::data::load_file_with(path, &opts)?;
    if let Some(note) = loaded.skipped_note() {
        eprintln!("rrfit: note: {note}");
    }
    Ok(loaded)
}

/// Parses "20,60,75" or "-80:85:1" (start:stop:step, stop included) or a mix of both.
pub fn parse_angle_list(text: &str, option: &str) -> Result<Vec<f64>, InputError> {
    let bad = |part: &str, why: &str| {
        InputError(format!(
            "{option}: '{part}' {why} (expected degrees like 20,60,75 or a range start:stop:step like -80:85:1)"
        ))
    };
    let num = |t: &str, part: &str| {
        t.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| bad(part, "is not a number"))
    };
    let mut out = Vec::new();
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let fields: Vec<&str> = part.split(':').collect();
        match fields.as_slice() {
            [v] => out.push(num(v, part)?),
            [a, b, step] => {
                let (a, b, step) = (num(a, part)?, num(b, part)?, num(step, part)?);
                if step <= 0.0 || b < a {
                    return Err(bad(part, "needs start <= stop and a positive step"));
                }
                let count = ((b - a) / step + 1e-9).floor() as usize + 1;
                if count > 1_000_000 {
                    return Err(bad(part, "has more than 10^6 values"));
                }
                out.extend((0..count).map(|k| a + k as f64 * step));
            }
            _ => return Err(bad(part, "is neither a number nor start:stop:step")),
        }
    }
    if out.is_empty() {
        return Err(InputError(format!("{option}: no angles given")));
    }
    Ok(out)
}

/// Parses a comma-separated channel list such as "ss,pp,unpolarized".
pub fn parse_channels(text: &str) -> Result<Vec<Channel>, InputError> {
    let mut out = Vec::new();
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let c: Channel = part
            .parse()
            .map_err(|e| InputError(format!("--channels: {e}")))?;
        if !out.contains(&c) {
            out.push(c);
        }
    }
    if out.is_empty() {
        return Err(InputError("--channels: no channel given".into()));
    }
    Ok(out)
}

/// The model, its convention and the parameter space.
#[derive(Args, Debug, Clone, Default)]
pub struct ModelArgs {
    /// Model: rr (thesis Eq. 27), classic (Blinn G, Fresnel F, sigma) or priest-germer (facet Jones matrix)
    #[arg(long, default_value = "rr")]
    pub model: crate::model::ModelKind,
    /// Channel scale convention: thesis or mueller (see README)
    #[arg(long, default_value = "thesis")]
    pub convention: crate::model::Convention,
    /// Bounds to change, e.g. n=1:3,kappa=0:1 (defaults: thesis Table 2, s >= 1e-6)
    #[arg(long, value_name = "NAME=LO:HI,...")]
    pub bounds: Option<String>,
    /// Parameters to fix, e.g. kappa=0,rho_d=0.05
    #[arg(long, value_name = "NAME=VALUE,...")]
    pub fix: Option<String>,
}

impl ModelArgs {
    /// The model and channel scale convention chosen.
    pub fn spec(&self) -> crate::model::ModelSpec {
        crate::model::ModelSpec {
            kind: self.model,
            convention: self.convention,
        }
    }

    /// The parameter space: thesis Table 2's bounds with `--bounds` and `--fix` applied.
    pub fn space(&self) -> Result<crate::model::ParamSpace, crate::model::params::ParamError> {
        let mut space = crate::model::ParamSpace::default();
        if let Some(b) = &self.bounds {
            space = space.with_bounds(b)?;
        }
        if let Some(f) = &self.fix {
            space = space.with_fixed(f)?;
        }
        Ok(space)
    }
}

/// Which evaluator runs the search.
#[derive(clap::ValueEnum, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum BackendChoice {
    /// A hardware GPU when one is found, else the CPU twin (a software renderer such as
    /// llvmpipe is slower than the CPU twin, so auto does not pick it)
    #[default]
    Auto,
    /// The GPU, software renderers included; an error when no adapter opens
    Gpu,
    /// The CPU twin (the search in f64), without opening a GPU
    Cpu,
}

impl BackendChoice {
    /// Every choice, in the order a menu lists them.
    pub const ALL: [BackendChoice; 3] =
        [BackendChoice::Auto, BackendChoice::Gpu, BackendChoice::Cpu];

    /// The name `--backend` takes.
    pub fn name(self) -> &'static str {
        match self {
            BackendChoice::Auto => "auto",
            BackendChoice::Gpu => "gpu",
            BackendChoice::Cpu => "cpu",
        }
    }
}

/// The evaluator a command runs its searches on, and why that one.
pub struct OpenedBackend {
    /// The opened GPU searcher; None means the searches run on the CPU twin.
    pub gpu: Option<crate::search::GpuSearcher>,
    /// One line for the terminal header and the report, e.g. "CPU (auto: ...)".
    pub why: String,
}

impl OpenedBackend {
    /// The search backend for a search or fit: the GPU when one was opened, else the CPU twin.
    pub fn backend(&self) -> crate::search::Backend<'_> {
        backend(&self.gpu)
    }

    /// "gpu" or "cpu".
    pub fn kind(&self) -> &'static str {
        if self.gpu.is_some() { "gpu" } else { "cpu" }
    }

    /// Where the search ran, e.g. "llvmpipe (...) (Vulkan)" or "CPU".
    pub fn device(&self) -> String {
        match &self.gpu {
            Some(g) => g.context().adapter_name(),
            None => "CPU".into(),
        }
    }

    /// The report's `backend` object.
    pub fn json(&self) -> serde_json::Value {
        serde_json::json!({ "search": self.kind(), "device": self.device(), "why": self.why })
    }
}

impl BackendChoice {
    /// Opens the GPU when asked for (or a hardware one is available, for `auto`).
    pub fn open(self) -> Result<OpenedBackend, crate::gpu::GpuError> {
        use crate::gpu::{AdapterPolicy, GpuError};
        use crate::search::GpuSearcher;
        let cpu = |why: String| OpenedBackend { gpu: None, why };
        match self {
            BackendChoice::Cpu => Ok(cpu("--backend cpu".into())),
            BackendChoice::Gpu => Ok(OpenedBackend {
                gpu: Some(GpuSearcher::new()?),
                why: "--backend gpu".into(),
            }),
            BackendChoice::Auto => match GpuSearcher::open(AdapterPolicy::Hardware) {
                Ok(g) => Ok(OpenedBackend {
                    gpu: Some(g),
                    why: "auto: hardware GPU found".into(),
                }),
                Err(GpuError::SoftwareAdapter(name)) => Ok(cpu(format!(
                    "auto: {name} is a software renderer, the CPU twin is faster (--backend gpu forces it)"
                ))),
                Err(e @ GpuError::NoAdapter(_)) => {
                    eprintln!("rrfit: warning: {e}; searching on the CPU");
                    Ok(cpu("auto: no GPU adapter found".into()))
                }
                Err(e) => Err(e),
            },
        }
    }
}

/// The search backend for an opened (or absent) GPU.
pub fn backend(gpu: &Option<crate::search::GpuSearcher>) -> crate::search::Backend<'_> {
    match gpu {
        Some(g) => crate::search::Backend::Gpu(g),
        None => crate::search::Backend::Cpu,
    }
}

/// How many candidates to search and refine, with which seed, on which backend: shared by
/// `search`, `fit` and `study`.
#[derive(Args, Debug, Clone)]
pub struct SearchSettings {
    /// Candidates of the search (rounded up to a power of two, at most 2^30; a joint fit over
    /// several channels searches twice as many)
    #[arg(long, default_value_t = crate::fit::FitOptions::default().candidates)]
    pub candidates: u64,
    /// How many of the best basins to keep (and, in a fit, to refine)
    #[arg(long, default_value_t = crate::fit::FitOptions::default().top_k)]
    pub top_k: usize,
    /// Seed of the scrambled Sobol sequence
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// gpu, cpu, or auto (a hardware GPU when available, else the CPU twin)
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,
}

impl SearchSettings {
    /// The fit options, after checking the counts.
    pub fn fit_options(&self) -> Result<crate::fit::FitOptions, InputError> {
        let max = 1u64 << crate::search::plan::MAX_CANDIDATE_BITS;
        if self.candidates == 0 || self.candidates > max {
            return Err(InputError(format!(
                "--candidates {} must be between 1 and 2^30",
                self.candidates
            )));
        }
        if self.top_k == 0 {
            return Err(InputError("--top-k must be at least 1".into()));
        }
        Ok(crate::fit::FitOptions {
            candidates: self.candidates,
            top_k: self.top_k,
            seed: self.seed,
            ..Default::default()
        })
    }
}
