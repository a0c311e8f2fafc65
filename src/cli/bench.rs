//! `rrfit bench`: candidate-point evaluations per second of the GPU and the CPU path on the
//! same scene and the same candidates, in one run. A candidate's evaluation at a point is its
//! share of the scale solve (`search::cpu::solve_scale`): SCALE_PASSES + 2 evaluations of the
//! model there (the linear start's, then SCALE_PASSES + 1 with the scale derivatives), after
//! one pass for the envelopes; both figures are printed.

use std::path::PathBuf;

use clap::Args;
use serde_json::json;

use super::args::{ModelArgs, SceneArgs};
use crate::io::write_atomic;
use crate::search::GpuSearcher;
use crate::search::{self, Backend, SearchOptions, SearchProblem};

const DEFAULT_FILE: &str = "examples/data/glossy_paint_rr_abc.csv";

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Data file (default: the bundled glossy paint, channel ss, all incident angles)
    pub file: Option<PathBuf>,
    #[command(flatten)]
    pub scene: SceneArgs,
    #[command(flatten)]
    pub model: ModelArgs,
    /// Candidates per timed run (rounded up to a power of two)
    #[arg(long, default_value_t = 1 << 16)]
    pub candidates: u64,
    /// Timed repetitions of the GPU run (the best is reported)
    #[arg(long, default_value_t = 3)]
    pub repeat: u32,
    /// Skip the CPU path (for very large candidate counts)
    #[arg(long)]
    pub gpu_only: bool,
    /// Write the figures as JSON (atomically)
    #[arg(long)]
    pub json: Option<PathBuf>,
}

pub fn run(mut a: BenchArgs) -> anyhow::Result<()> {
    super::check_outputs(&[a.json.as_deref()], &[])?;
    let file = a
        .file
        .clone()
        .unwrap_or_else(|| PathBuf::from(DEFAULT_FILE));
    if a.file.is_none() && a.scene.polarization.is_none() {
        a.scene.polarization = Some(crate::model::Channel::Ss);
    }
    let ds = a.scene.load(&file)?;
    let scene = ds.select(&a.scene.selector()?)?;
    let problem = SearchProblem::new(a.model.spec(), scene.eval_points(), a.model.space()?);
    let np = problem.points.len() as f64;
    let opts = SearchOptions {
        candidates: a.candidates,
        top_k: 1,
        seed: 1,
        all: false,
    };
    let gpu = GpuSearcher::new()?;
    // A first run builds the pipelines; the timed runs measure evaluation only.
    let warm = search::run(&Backend::Gpu(&gpu), &problem, &opts)?;
    let candidates = warm.plan.candidates() as f64;
    let mut gpu_s = f64::INFINITY;
    for _ in 0..a.repeat.max(1) {
        let out = search::run(&Backend::Gpu(&gpu), &problem, &opts)?;
        gpu_s = gpu_s.min(out.times.dispatch + out.times.readback);
    }
    let gpu_rate = candidates * np / gpu_s;
    let adapter = gpu.context().adapter_name();
    println!(
        "scene {}: {} points, {} candidates",
        scene.label(),
        np,
        candidates
    );
    println!(
        "gpu  {adapter}: {gpu_rate:.3e} candidate-point evaluations/s ({:.3e} model evaluations/s, {gpu_s:.3} s)",
        gpu_rate * MODEL_EVALS_PER_SOLVE
    );
    let threads = rayon::current_num_threads();
    let (lanes, build_note) = (
        crate::search::lanes::instructions(),
        crate::search::lanes::build_note(),
    );
    let (cpu_rate, ratio) = if a.gpu_only {
        (None, None)
    } else {
        let out = search::run(&Backend::Cpu, &problem, &opts)?;
        let cpu_rate = candidates * np / out.times.dispatch;
        println!(
            "cpu  f64, {threads} threads, {lanes} lanes: {cpu_rate:.3e} candidate-point evaluations/s ({:.3e} model evaluations/s, {:.3} s)",
            cpu_rate * MODEL_EVALS_PER_SOLVE,
            out.times.dispatch
        );
        if out.top.first().map(|c| c.index) != warm.top.first().map(|c| c.index) {
            eprintln!("rrfit: warning: the GPU and CPU paths found different best candidates");
        }
        println!("ratio gpu/cpu: {:.1}", gpu_rate / cpu_rate);
        if let Some(note) = &build_note {
            println!("note: {note}");
        }
        (Some(cpu_rate), Some(gpu_rate / cpu_rate))
    };
    // For scale: the f64 model evaluated directly (Q and D formed anew for every candidate and
    // point, no tables), on the first DIRECT_CANDIDATES candidates of the same sequence.
    let direct_rate = (!a.gpu_only).then(|| direct_rate(&problem, &warm.plan));
    if let Some(r) = direct_rate {
        println!(
            "cpu  f64 direct model (no tables, no scale solve), {threads} threads: {r:.3e} model evaluations/s"
        );
    }
    // The refinement's model (a residual and its Jacobian row per point), the solver's four
    // points at a time against the reference's one at a time, at the same candidates.
    let refinement = (!a.gpu_only).then(|| refinement_rates(&problem, &warm.plan));
    if let Some((solver, reference)) = refinement {
        println!(
            "cpu  f64 refinement model (residual and Jacobian row), {threads} threads: {solver:.3e} points/s four at a time, {reference:.3e} points/s one at a time (ratio {:.2})",
            solver / reference
        );
    }
    if let Some(path) = &a.json {
        let doc = json!({
            "scene": scene.label(),
            "candidates": candidates,
            "n_points": np,
            "model_evals_per_candidate_point": MODEL_EVALS_PER_SOLVE,
            "gpu": {"adapter": adapter, "evals_per_s": gpu_rate,
                    "model_evals_per_s": gpu_rate * MODEL_EVALS_PER_SOLVE},
            "cpu": {"threads": threads, "lanes": lanes,
                    "build_note": build_note, "evals_per_s": cpu_rate,
                    "model_evals_per_s": cpu_rate.map(|r| r * MODEL_EVALS_PER_SOLVE)},
            "cpu_direct": {"threads": threads, "model_evals_per_s": direct_rate},
            "cpu_refinement": {"threads": threads,
                               "points_per_s": refinement.map(|r| r.0),
                               "reference_points_per_s": refinement.map(|r| r.1)},
            "ratio": ratio,
        });
        write_atomic(path, serde_json::to_string_pretty(&doc)?.as_bytes())?;
    }
    Ok(())
}

/// Model evaluations per candidate and point in the scale solve: the linear start's, then the
/// Gauss-Newton passes (with the scale derivatives).
const MODEL_EVALS_PER_SOLVE: f64 = (crate::search::cpu::SCALE_PASSES + 2) as f64;

/// Candidates of the direct f64 measurement: enough for a stable rate, few enough to be quick.
const DIRECT_CANDIDATES: u64 = 1 << 14;

/// Evaluations per second of `model::log_error` itself over the plan's first candidates.
fn direct_rate(problem: &SearchProblem, plan: &crate::search::SearchPlan) -> f64 {
    use rayon::prelude::*;
    let n = DIRECT_CANDIDATES.min(plan.candidates());
    let t = std::time::Instant::now();
    let best = (0..n)
        .into_par_iter()
        .map(|c| crate::model::log_error(problem.spec, &plan.candidate(c).params, &problem.points))
        .reduce(|| f64::INFINITY, f64::min);
    std::hint::black_box(best);
    n as f64 * problem.points.len() as f64 / t.elapsed().as_secs_f64()
}

/// Candidates of the refinement model's measurement.
const REFINEMENT_CANDIDATES: u64 = 1 << 10;

/// Points per second of the refinement's model, each a residual and a Jacobian row: as the
/// solver forms them (`FitProblem`'s residuals, then the Jacobian from the parts they kept), and
/// as the reference does (`DerivativesAt::at`, one point at a time), over the plan's first
/// candidates.
fn refinement_rates(problem: &SearchProblem, plan: &crate::search::SearchPlan) -> (f64, f64) {
    use crate::refine::{DerivativesAt, FitProblem};
    use argmin::core::{Jacobian, Operator};
    use rayon::prelude::*;
    let n = REFINEMENT_CANDIDATES.min(plan.candidates());
    let fp = FitProblem::new(problem.spec, problem.points.clone(), problem.space.clone());
    let rate =
        |t: std::time::Instant| n as f64 * fp.points.len() as f64 / t.elapsed().as_secs_f64();
    let t = std::time::Instant::now();
    let solver = (0..n)
        .into_par_iter()
        .map(|c| {
            let view = crate::refine::problem::Remembering::new(&fp);
            let u = fp.to_internal(&fp.clamp(&plan.candidate(c).params));
            let r = view.apply(&u).map_or(0.0, |r| r.sum());
            r + view.jacobian(&u).map_or(0.0, |j| j.sum())
        })
        .sum::<f64>();
    let solver_rate = rate(t);
    let t = std::time::Instant::now();
    let reference = (0..n)
        .into_par_iter()
        .map(|c| {
            let p = fp.clamp(&plan.candidate(c).params);
            let mut at = DerivativesAt::new(fp.spec, &p);
            fp.points
                .iter()
                .map(|pt| {
                    let d = at.at(pt.channel, &pt.terms);
                    d.ln_f + d.grad.iter().sum::<f64>()
                })
                .sum::<f64>()
        })
        .sum::<f64>();
    std::hint::black_box((solver, reference));
    (solver_rate, rate(t))
}
