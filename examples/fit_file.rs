//! Fit one channel of a data file with the library and print the thesis-layout tables.
//!
//! cargo run --release --example fit_file -- [FILE] [CHANNEL]
//! (default: the bundled glossy paint file, pp)

use rrfit::report::tables::{diagnostics_table, parameter_table};
use rrfit::{Channel, Fit, SceneSelector};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let file = args
        .next()
        .unwrap_or_else(|| "examples/data/glossy_paint_rr_abc.csv".into());
    let channel: Channel = args.next().as_deref().unwrap_or("pp").parse()?;
    let data = rrfit::load(&file)?;
    let scene = data.select(&SceneSelector {
        channels: vec![channel],
        ..Default::default()
    })?;
    println!("{} ({} points)", scene.label(), scene.points.len());
    let fits = Fit::new(&scene).run()?;
    print!("{}", parameter_table(&fits).terminal());
    print!("{}", diagnostics_table(&fits).terminal());
    Ok(())
}
