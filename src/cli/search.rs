//! `rrfit search`: the GPU candidate search alone, with its top-K table and time split.

use std::path::PathBuf;

use clap::Args;
use serde_json::json;

use super::args::{ModelArgs, SceneArgs, SearchSettings};
use crate::io::write_atomic;
use crate::model::PARAM_NAMES;
use crate::search::{self, SearchOptions, SearchOutput, SearchProblem};

#[derive(Args, Debug)]
pub struct SearchArgs {
    /// Data file
    pub file: PathBuf,
    #[command(flatten)]
    pub scene: SceneArgs,
    #[command(flatten)]
    pub model: ModelArgs,
    #[command(flatten)]
    pub search: SearchSettings,
    /// Write the result as JSON (atomically)
    #[arg(long)]
    pub json: Option<PathBuf>,
}

pub fn run(a: SearchArgs) -> anyhow::Result<()> {
    super::check_outputs(&[a.json.as_deref()], &[])?;
    let ds = a.scene.load(&a.file)?;
    let scene = ds.select(&a.scene.selector()?)?;
    let fo = a.search.fit_options()?;
    let problem = SearchProblem::new(a.model.spec(), scene.eval_points(), a.model.space()?);
    let opened = a.search.backend.open()?;
    let opts = SearchOptions {
        candidates: fo.candidates,
        top_k: fo.top_k,
        seed: fo.seed,
        all: false,
    };
    let out = search::run(&opened.backend(), &problem, &opts)?;
    println!(
        "{}: {} points, {} candidates on {} ({})",
        scene.label(),
        problem.points.len(),
        out.plan.candidates(),
        out.adapter,
        opened.why
    );
    print!("{}", top_table(&out));
    let t = out.times;
    println!(
        "time: total {:.3} s (device {:.3}, pipeline {:.3}, dispatch {:.3}, readback {:.3})",
        t.total, t.device, t.pipeline, t.dispatch, t.readback
    );
    if let Some(path) = &a.json {
        let mut doc = search_json(&out, problem.points.len(), fo.seed);
        doc["backend_why"] = opened.why.clone().into();
        let text = serde_json::to_string_pretty(&doc)?;
        write_atomic(path, text.as_bytes())?;
    }
    Ok(())
}

/// The top-K table: rank, the six parameters, the log error.
pub fn top_table(out: &SearchOutput) -> String {
    let mut s = format!("{:>4}", "#");
    for name in PARAM_NAMES {
        s.push_str(&format!(" {name:>11}"));
    }
    s.push_str(&format!(" {:>11}\n", "Log. Error"));
    for (i, c) in out.top.iter().enumerate() {
        s.push_str(&format!("{:>4}", i + 1));
        for v in c.params.to_array() {
            s.push_str(&format!(" {v:>11.5}"));
        }
        s.push_str(&format!(" {:>11.5}\n", c.log_error));
    }
    s
}

pub fn params_json(p: &crate::model::Params) -> serde_json::Value {
    let mut m = serde_json::Map::new();
    for (name, v) in PARAM_NAMES.iter().zip(p.to_array()) {
        m.insert(name.to_string(), json!(v));
    }
    serde_json::Value::Object(m)
}

pub fn search_json(out: &SearchOutput, n_points: usize, seed: u64) -> serde_json::Value {
    let top: Vec<serde_json::Value> = out
        .top
        .iter()
        .map(|c| json!({"params": params_json(&c.params), "log_error": c.log_error}))
        .collect();
    let t = out.times;
    json!({
        "backend": out.backend,
        "adapter": out.adapter,
        "candidates": out.plan.candidates(),
        "n_points": n_points,
        "seed": seed,
        "top": top,
        "time_s": {
            "total": t.total,
            "device": t.device,
            "pipeline": t.pipeline,
            "dispatch": t.dispatch,
            "readback": t.readback,
        },
    })
}
