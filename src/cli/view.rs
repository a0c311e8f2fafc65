//! `rrfit view`: the interactive fit viewer (see `crate::viewer`).

use std::path::PathBuf;

use clap::Args;

use super::args::BackendChoice;

#[derive(Args, Debug)]
pub struct ViewArgs {
    /// Data file (default: the bundled glossy paint example)
    pub file: Option<PathBuf>,
    /// A fit report (rrfit fit --json) to show; its data file is opened when FILE is left out
    #[arg(long, value_name = "REPORT.json")]
    pub report: Option<PathBuf>,
    /// Where the Fit button searches: gpu, cpu, or auto (the window's GPU when it can)
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,
    /// For a file in NIST's Mueller layout: the material label of its rows (default: the
    /// file's name)
    #[arg(long)]
    pub material: Option<String>,
    /// Skip (and count) rows of a Mueller file whose matrix is not physical, instead of failing
    #[arg(long)]
    pub skip_bad: bool,
}

#[cfg(feature = "viewer")]
pub fn run(a: ViewArgs) -> anyhow::Result<()> {
    use crate::viewer::{ViewerOptions, run as run_viewer};
    use anyhow::Context as _;

    let backend = a.backend;
    run_viewer(ViewerOptions {
        file: a.file,
        report: a.report,
        backend,
        load: crate::data::LoadOptions {
            material: a.material,
            skip_bad: a.skip_bad,
        },
    })
    .map_err(|e| anyhow::anyhow!("{e}"))
    .context(
        "cannot open the viewer window (a desktop session is needed: DISPLAY for X11 or \
         WAYLAND_DISPLAY for Wayland, and a Vulkan or GL driver; see the README)",
    )
}

/// A build without the `viewer` feature (`--no-default-features`) has no window to open.
#[cfg(not(feature = "viewer"))]
pub fn run(_: ViewArgs) -> anyhow::Result<()> {
    anyhow::bail!(
        "this rrfit was built without the viewer (cargo feature `viewer`); build it with the \
         default features (cargo build --release) to use `rrfit view`"
    )
}
