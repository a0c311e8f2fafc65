//! Cross terms (thesis Tables 5-48): parameters fitted on channel X applied to the data of
//! channel Y, per incidence group and for the 'all' parameters.

use crate::data::{DataError, Dataset, GroupRule, IncidenceRange, Scene, SceneSelector};
use crate::model::{Channel, EvalPoint, ModelSpec, Params, log_error};

use super::tables::{Table, group_row_label};

/// The parameters of one incidence group's fit.
#[derive(Clone, Debug, PartialEq)]
pub struct GroupFit {
    /// The group's label ("30", "10-20").
    pub label: String,
    /// The incident angles the group covers, in degrees.
    pub range: IncidenceRange,
    /// The fitted parameters.
    pub params: Params,
}

impl GroupFit {
    /// A per-group fit from its report fields; a fit without a recorded range (reports from
    /// before incidence groups) is the group of its first angle.
    pub fn from_fit(
        label: &str,
        range: Option<IncidenceRange>,
        theta_i_deg: &[f64],
        params: Params,
    ) -> Option<GroupFit> {
        let range = range.or_else(|| theta_i_deg.first().map(|&t| IncidenceRange::angle(t)))?;
        Some(GroupFit {
            label: label.to_string(),
            range,
            params,
        })
    }
}

/// The fits of one source channel, as read from a report.
#[derive(Clone, Debug, PartialEq)]
pub struct SourceFits {
    /// The channel the fits were made on.
    pub channel: Channel,
    /// The per-group fits, ascending.
    pub per_group: Vec<GroupFit>,
    /// The parameters of the 'all' fit over every group (None when the report has none).
    pub all: Option<Params>,
}

/// The target channels of a source, in the thesis' column order: itself, the other of ss/pp,
/// the cross-polarized channels (where the data hold them out of plane), then unpolarized.
pub fn targets(source: Channel) -> Vec<Channel> {
    let mut t = vec![source];
    for c in [
        Channel::Ss,
        Channel::Pp,
        Channel::Sp,
        Channel::Ps,
        Channel::Unpolarized,
    ] {
        if !t.contains(&c) {
            t.push(c);
        }
    }
    t
}

/// Whether a target channel's data can take cross terms: sp and ps only out of plane (in the
/// plane of incidence the rr model's Q_sp = Q_ps = 0).
pub fn usable_target(channel: Channel, scene: &Scene) -> bool {
    !matches!(channel, Channel::Sp | Channel::Ps) || scene.has_out_of_plane()
}

/// The rows of a cross-term table: the incidence groups of the sources' per-group fits
/// (ascending, one per label), else those of the first target scene.
pub fn cross_groups(
    sources: &[SourceFits],
    first: Option<&Scene>,
) -> Vec<(String, IncidenceRange)> {
    let mut rows: Vec<(String, IncidenceRange)> = Vec::new();
    for g in sources.iter().flat_map(|s| &s.per_group) {
        if !rows.iter().any(|(l, _)| l == &g.label) {
            rows.push((g.label.clone(), g.range));
        }
    }
    rows.sort_by(|a, b| a.1.lo_deg.total_cmp(&b.1.lo_deg));
    if rows.is_empty()
        && let Some(s) = first
    {
        rows = s.groups().into_iter().map(|g| (g.label, g.range)).collect();
    }
    rows
}

/// delta of `p` on the target points inside `range` (None when there are none), or on all of
/// them.
pub fn cross_delta(
    spec: ModelSpec,
    p: &Params,
    scene: &Scene,
    range: Option<&IncidenceRange>,
) -> Option<f64> {
    let points: Vec<EvalPoint> = match range {
        Some(r) => {
            let pts: Vec<EvalPoint> = scene
                .points
                .iter()
                .zip(scene.eval_points())
                .filter(|(p, _)| r.contains(p.theta_i_deg))
                .map(|(_, e)| e)
                .collect();
            if pts.is_empty() {
                return None;
            }
            pts
        }
        None => scene.eval_points(),
    };
    Some(log_error(spec, p, &points))
}

fn short(c: Channel) -> &'static str {
    match c {
        Channel::Unpolarized => "unp",
        other => other.name(),
    }
}

/// The cross-term table, one row per incidence group (the default grouping: discrete angles,
/// automatic bins for many). Columns whose target channel the file lacks (sp, ps: out of
/// plane) are left out.
pub fn cross_table(
    ds: &Dataset,
    material: &str,
    wavelength_um: f64,
    truncate_backscatter: bool,
    spec: ModelSpec,
    sources: &[SourceFits],
) -> Result<Table, DataError> {
    let grouping = GroupRule::default();
    cross_table_grouped(
        ds,
        material,
        wavelength_um,
        truncate_backscatter,
        &grouping,
        spec,
        sources,
    )
}

/// `cross_table` with the data grouped by `grouping` (as the fits were: a report's
/// `scene.grouping`).
#[allow(clippy::too_many_arguments)]
pub fn cross_table_grouped(
    ds: &Dataset,
    material: &str,
    wavelength_um: f64,
    truncate_backscatter: bool,
    grouping: &GroupRule,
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
    let target_scene = |t: Channel| {
        ds.select(&SceneSelector {
            material: Some(material.to_string()),
            wavelength_um: Some(wavelength_um),
            channels: vec![t],
            theta_i_deg: None,
            truncate_backscatter,
            grouping: grouping.clone(),
        })
    };
    let mut columns: Vec<(usize, Channel, Scene)> = Vec::new();
    for (si, s) in sources.iter().enumerate() {
        for t in targets(s.channel) {
            if present.contains(&t) {
                let scene = target_scene(t)?;
                if usable_target(t, &scene) {
                    columns.push((si, t, scene));
                }
            }
        }
    }
    let mut header = vec!["theta".to_string()];
    header.extend(
        columns
            .iter()
            .map(|(si, t, _)| format!("{}-{}", short(sources[*si].channel), short(*t))),
    );
    let groups = cross_groups(sources, columns.first().map(|c| &c.2));
    let cell = |p: Option<&Params>, scene: &Scene, range: Option<&IncidenceRange>| match p {
        Some(p) => {
            cross_delta(spec, p, scene, range).map_or("-".to_string(), |d| format!("{d:.4}"))
        }
        None => "-".to_string(),
    };
    let any_all = sources.iter().any(|s| s.all.is_some());
    let mut rows = Vec::new();
    for (label, range) in &groups {
        let mut row = vec![group_row_label(label, false)];
        for (si, _, scene) in &columns {
            let p = sources[*si]
                .per_group
                .iter()
                .find(|g| &g.label == label)
                .map(|g| &g.params);
            row.push(cell(p, scene, Some(range)));
        }
        rows.push(row);
        if any_all {
            let mut row = vec![group_row_label(label, true)];
            for (si, _, scene) in &columns {
                row.push(cell(sources[*si].all.as_ref(), scene, Some(range)));
            }
            rows.push(row);
        }
    }
    if any_all {
        let mut row = vec!["all".to_string()];
        for (si, _, scene) in &columns {
            row.push(cell(sources[*si].all.as_ref(), scene, None));
        }
        rows.push(row);
    }
    let notes = vec![format!(
        "X-Y: parameters fitted on X applied to Y data (log error delta); convention {}; \
         angles {}",
        spec.convention,
        groups
            .iter()
            .map(|(l, _)| l.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    )];
    Ok(Table {
        header,
        rows,
        notes,
    })
}
