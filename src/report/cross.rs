//! Cross terms (thesis Tables 5-48): parameters fitted on channel X applied to the data of
//! channel Y, per incident angle and for the 'all' parameters.

use crate::data::{DataError, Dataset, SceneSelector};
use crate::fit::angle_label;
use crate::model::{Channel, ModelSpec, Params, log_error};

use super::tables::{Table, cross_label};

/// The fits of one source channel, as read from a report.
#[derive(Clone, Debug, PartialEq)]
pub struct SourceFits {
    pub channel: Channel,
    /// (theta_i, parameters) of each per-angle fit.
    pub per_angle: Vec<(f64, Params)>,
    pub all: Option<Params>,
}

/// The target channels of a source, in the thesis' column order: itself, the other of ss/pp,
/// then unpolarized.
pub fn targets(source: Channel) -> Vec<Channel> {
    let mut t = vec![source];
    for c in [Channel::Ss, Channel::Pp, Channel::Unpolarized] {
        if !t.contains(&c) {
            t.push(c);
        }
    }
    t
}

fn short(c: Channel) -> &'static str {
    match c {
        Channel::Unpolarized => "unp",
        other => other.name(),
    }
}

/// The cross-term table. Columns whose target channel the file lacks are left out.
#[allow(clippy::too_many_arguments)]
pub fn cross_table(
    ds: &Dataset,
    material: &str,
    wavelength_um: f64,
    truncate_backscatter: bool,
    spec: ModelSpec,
    sources: &[SourceFits],
) -> Result<Table, DataError> {
    // The channels this material and wavelength were measured in (a file may hold materials
    // measured in different channels).
    let present: Vec<Channel> = ds
        .summary()
        .into_iter()
        .filter(|s| {
            s.material == material && crate::data::same_wavelength(s.wavelength_um, wavelength_um)
        })
        .map(|s| s.channel)
        .collect();
    let mut columns: Vec<(usize, Channel)> = Vec::new();
    for (si, s) in sources.iter().enumerate() {
        for t in targets(s.channel) {
            if present.contains(&t) {
                columns.push((si, t));
            }
        }
    }
    let mut header = vec!["theta".to_string()];
    header.extend(
        columns
            .iter()
            .map(|(si, t)| format!("{}-{}", short(sources[*si].channel), short(*t))),
    );
    let target_scene = |t: Channel| {
        ds.select(&SceneSelector {
            material: Some(material.to_string()),
            wavelength_um: Some(wavelength_um),
            channels: vec![t],
            theta_i_deg: None,
            truncate_backscatter,
        })
    };
    let mut scenes = Vec::new();
    for (_, t) in &columns {
        scenes.push(target_scene(*t)?);
    }
    let mut angles: Vec<f64> = sources
        .iter()
        .flat_map(|s| s.per_angle.iter().map(|(t, _)| *t))
        .collect();
    angles.sort_by(f64::total_cmp);
    angles.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    if angles.is_empty() {
        angles = scenes
            .first()
            .map(|s| s.theta_i_deg.clone())
            .unwrap_or_default();
    }
    let cell = |p: Option<&Params>, scene: &crate::data::Scene, ti: Option<f64>| {
        let Some(p) = p else { return "-".to_string() };
        let pts = match ti {
            Some(t) if scene.theta_i_deg.iter().any(|x| (x - t).abs() < 1e-6) => {
                scene.at_incidence(t).eval_points()
            }
            Some(_) => return "-".to_string(),
            None => scene.eval_points(),
        };
        format!("{:.4}", log_error(spec, p, &pts))
    };
    let mut rows = Vec::new();
    for &ti in &angles {
        let mut row = vec![cross_label(ti, false)];
        for ((si, _), scene) in columns.iter().zip(&scenes) {
            let p = sources[*si]
                .per_angle
                .iter()
                .find(|(t, _)| (t - ti).abs() < 1e-9)
                .map(|(_, p)| p);
            row.push(cell(p, scene, Some(ti)));
        }
        rows.push(row);
        if sources.iter().any(|s| s.all.is_some()) {
            let mut row = vec![cross_label(ti, true)];
            for ((si, _), scene) in columns.iter().zip(&scenes) {
                row.push(cell(sources[*si].all.as_ref(), scene, Some(ti)));
            }
            rows.push(row);
        }
    }
    if sources.iter().any(|s| s.all.is_some()) {
        let mut row = vec!["all".to_string()];
        for ((si, _), scene) in columns.iter().zip(&scenes) {
            row.push(cell(sources[*si].all.as_ref(), scene, None));
        }
        rows.push(row);
    }
    let notes = vec![format!(
        "X-Y: parameters fitted on X applied to Y data (log error delta); convention {}; \
         angles {}",
        spec.convention,
        angles
            .iter()
            .map(|a| angle_label(*a))
            .collect::<Vec<_>>()
            .join(", ")
    )];
    Ok(Table {
        header,
        rows,
        notes,
    })
}
