//! Arguments shared by several commands.

use clap::Args;

use super::InputError;
use crate::data::SceneSelector;
use crate::model::Channel;

/// The scene selector: which rows of a file a command works on.
#[derive(Args, Debug, Clone, Default)]
pub struct SceneArgs {
    /// Material label (may be left out when the file holds one)
    #[arg(long)]
    pub material: Option<String>,
    /// Wavelength in micrometres (may be left out when the file holds one)
    #[arg(long)]
    pub wavelength: Option<f64>,
    /// Channel: ss, sp, ps, pp or unpolarized (may be left out when the file holds one)
    #[arg(long)]
    pub polarization: Option<Channel>,
    /// Incident angles in degrees, comma-separated (default: all in the file)
    #[arg(long = "theta-i", value_name = "DEG,...")]
    pub theta_i: Option<String>,
    /// Drop rows with theta_s <= 0 (the backscatter side), as the thesis did for some materials
    #[arg(long)]
    pub truncate_backscatter: bool,
}

impl SceneArgs {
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
        })
    }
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
