//! Fit every material, wavelength and channel of several files ('all' fits, one parameter set
//! over every incident angle) on one backend, and write their parameters as CSV to stdout.
//!
//! cargo run --release --example batch_fit -- FILE [FILE...] > params.csv

use rrfit::fit::FitError;
use rrfit::{BackendChoice, Fit, FitMode, SceneSelector};

const HEADER: &str =
    "file,material,wavelength_um,channel,rho_d,rho_s,s,q,n,kappa,log_error,points,at_bound";

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let files: Vec<String> = std::env::args().skip(1).collect();
    if files.is_empty() {
        return Err("usage: batch_fit FILE [FILE...]".into());
    }
    let opened = BackendChoice::Auto.open()?;
    eprintln!("search on {} ({})", opened.device(), opened.why);
    println!("{HEADER}");
    for file in &files {
        let data = rrfit::load(file)?;
        for s in data.summary() {
            let scene = data.select(&SceneSelector {
                material: Some(s.material.clone()),
                wavelength_um: Some(s.wavelength_um),
                channels: vec![s.channel],
                ..Default::default()
            })?;
            let fit = Fit::new(&scene).mode(FitMode::All);
            let fits = match fit.run_on(&opened.backend(), &mut |_| {}) {
                Ok(f) => f,
                // In-plane sp and ps rows hold nothing to fit (Q_sp = Q_ps = 0).
                Err(FitError::CrossInPlane { .. }) => {
                    eprintln!(
                        "{file}: {}: skipped (in plane: nothing to fit)",
                        scene.label()
                    );
                    continue;
                }
                Err(e) => return Err(e.into()),
            };
            for f in &fits.fits {
                let p = f.params;
                let at_bound: Vec<&str> = f.at_bounds.iter().map(String::as_str).collect();
                println!(
                    "{},{},{},{},{},{},{},{},{},{},{},{},{}",
                    csv_field(file),
                    csv_field(&s.material),
                    s.wavelength_um,
                    s.channel,
                    p.rho_d,
                    p.rho_s,
                    p.s,
                    p.q,
                    p.n,
                    p.kappa,
                    f.log_error,
                    f.n_points,
                    at_bound.join(" ")
                );
            }
        }
    }
    Ok(())
}

/// A CSV field, quoted where it holds a comma or a quote.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}
