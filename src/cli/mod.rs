//! The command-line interface (clap). Each subcommand lives in its own file; `main` turns errors
//! into one readable message and an exit code: 2 for bad input, 1 for anything else.

mod args;
mod bench;
mod compare;
mod cross;
mod eval;
mod fit;
mod import;
mod interrupt;
mod scenes;
mod search;
mod stability;
mod study;
mod synth;
mod view;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// The backend choice of `--backend`, also the library's ([`crate::Fit::backend`]).
pub use args::{BackendChoice, OpenedBackend};
pub use args::{ModelArgs, SceneArgs, SearchSettings, parse_angle_list};
pub use cross::{CrossSources, NamedReport};
pub use eval::{EvalTable, evaluate, factor_names};

/// A run stopped by SIGINT or SIGTERM after writing what it had: exit code 130.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Interrupted(pub String);

/// An error in what the user gave (arguments, files): exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);

/// The parsed command line: one subcommand.
#[derive(Parser, Debug)]
#[command(
    name = "rrfit",
    version,
    about = "Fits polarimetric microfacet BRDF models with the Rayleigh-Rice polarization factor",
    long_about = None
)]
pub struct Cli {
    /// The subcommand to run, with its arguments.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands of `rrfit`.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// List the materials, wavelengths, channels and incident angles in a data file (validates it)
    Scenes(scenes::ScenesArgs),
    /// Rewrite a file of another layout (NIST's Mueller matrices) in rrfit's own
    Import(import::ImportArgs),
    /// Evaluate Q_ab, D and f of the model at the geometries of a CSV file
    Eval(eval::EvalArgs),
    /// Write a synthetic data set from the model with seeded log-normal noise
    Synth(synth::SynthArgs),
    /// Search many candidate parameter sets on the GPU and print the best of each basin
    Search(search::SearchArgs),
    /// Fit a scene: GPU search, Levenberg-Marquardt refinement, tables and report
    Fit(fit::FitArgs),
    /// Apply the parameters of fit reports to the data of other channels (cross terms)
    Cross(cross::CrossArgs),
    /// Fit every material, wavelength and channel of the files, with cross terms, comparisons and a report
    Study(study::StudyArgs),
    /// Measure candidate-point evaluations per second of the GPU and CPU paths
    Bench(bench::BenchArgs),
    /// Compare the f32 GPU model with the f64 reference on a grid of extreme parameters and geometries
    Stability(stability::StabilityArgs),
    /// Open the interactive fit viewer: data, live model curves, fits, residuals, cross terms
    View(view::ViewArgs),
}

/// The binary's entry point: parses the arguments, runs the command, and prints an error as one
/// `rrfit: error: ...` line with exit code 2 for bad input, 130 when interrupted, else 1.
pub fn main() -> ExitCode {
    // Output piped into `head` and the like ends quietly, as for other command-line tools,
    // instead of a panic in println!.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let _runtime_dir = private_runtime_dir();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("rrfit: error: {}", format_chain(&e));
            ExitCode::from(exit_code(&e))
        }
    }
}

/// Runs the parsed command; its errors are left to the caller (`main` prints and maps them).
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Scenes(a) => scenes::run(a),
        Command::Import(a) => import::run(a),
        Command::Eval(a) => eval::run(a),
        Command::Synth(a) => synth::run(a),
        Command::Search(a) => search::run(a),
        Command::Fit(a) => fit::run(a),
        Command::Cross(a) => cross::run(a),
        Command::Study(a) => study::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Stability(a) => stability::run(a),
        Command::View(a) => view::run(a),
    }
}

/// Mesa's Vulkan drivers print "error: XDG_RUNTIME_DIR is invalid or not set" on stderr when
/// the variable is missing (ssh, docker, cron): give the process a private one, removed at exit.
fn private_runtime_dir() -> Option<tempfile::TempDir> {
    let valid = std::env::var_os("XDG_RUNTIME_DIR")
        .is_some_and(|d| !d.is_empty() && std::path::Path::new(&d).is_dir());
    if valid {
        return None;
    }
    // tempfile creates the directory with mode 0700, as the XDG spec asks.
    let dir = tempfile::Builder::new()
        .prefix("rrfit-xdg-")
        .tempdir()
        .ok()?;
    // SAFETY: called first thing in main, before any thread is started.
    unsafe { std::env::set_var("XDG_RUNTIME_DIR", dir.path()) };
    Some(dir)
}

/// An error and its causes in one line, each cause once.
pub fn format_chain(e: &anyhow::Error) -> String {
    let mut s = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !s.contains(&c) {
            s.push_str(": ");
            s.push_str(&c);
        }
    }
    s
}

/// Tries every output of a command before its work starts: files (`--json`, `synth --out`)
/// and folders (`--out DIR`, created later), so that a target that cannot be written fails at
/// once, with nothing written.
fn check_outputs(
    files: &[Option<&std::path::Path>],
    folders: &[Option<&std::path::Path>],
) -> Result<(), crate::io::WriteError> {
    for f in files.iter().flatten() {
        crate::io::check_file_target(f)?;
    }
    for d in folders.iter().flatten() {
        crate::io::check_folder_target(d)?;
    }
    Ok(())
}

/// 130 for an interrupted run; 2 when the root of the error is the user's input; 1 otherwise
/// (an output that cannot be written, the GPU).
pub fn exit_code(e: &anyhow::Error) -> u8 {
    if e.chain().any(|c| c.is::<Interrupted>()) {
        return interrupt::EXIT_CODE;
    }
    let input = e.chain().any(|c| {
        c.is::<InputError>()
            || c.is::<crate::data::DataError>()
            || c.is::<crate::model::params::ParamError>()
            || matches!(
                c.downcast_ref::<crate::fit::FitError>(),
                Some(
                    crate::fit::FitError::NoFiniteStart { .. }
                        | crate::fit::FitError::CrossInPlane { .. }
                )
            )
    });
    if input { 2 } else { 1 }
}
