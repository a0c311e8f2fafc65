//! Incidence groups: the rows of a scene grouped by incident angle. Rows whose theta_i agree
//! within [`GROUP_TOL_DEG`] form one group (a discrete angle of a goniometer), or the rows of
//! scattered incidences fall into bins (`--theta-i-bins WIDTH|EDGES`). A scene with more than
//! [`MAX_DISCRETE_GROUPS`] discrete groups and no bins asked for is binned in
//! [`AUTO_BIN_WIDTH_DEG`] bins, with a note saying so. Per-angle fits are per-group fits.

use serde::{Deserialize, Serialize};

use super::{ANGLE_TOL_DEG, Point, Row};

/// Incident angles within this many degrees of a group's smallest angle join that group.
pub const GROUP_TOL_DEG: f64 = 0.01;
/// A scene with more discrete groups than this is binned automatically (never a thousand tiny
/// fits).
pub const MAX_DISCRETE_GROUPS: usize = 30;
/// The width of the automatic bins, degrees.
pub const AUTO_BIN_WIDTH_DEG: f64 = 10.0;
/// Incident angles lie in [0, MAX_THETA_I_DEG).
const MAX_THETA_I_DEG: f64 = 90.0;

/// Formats an angle as the thesis' tables do ("30", "0.001", "22.5").
pub fn angle_label(deg: f64) -> String {
    let s = format!("{deg:.6}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// Bins of incident angle between ascending edges: [e_k, e_k+1), the last bin closed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Vec<f64>", into = "Vec<f64>")]
pub struct ThetaBins {
    edges: Vec<f64>,
}

/// Why a bin specification is not usable.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error(
    "--theta-i-bins: '{text}' {why} (expected a bin width in degrees such as 10, or ascending \
     edges within [0, 90] such as 0,15,30,45,60,75,90)"
)]
pub struct BinsError {
    /// The specification as given (edges given as numbers are joined with commas).
    pub text: String,
    /// What is wrong with it, worded to follow the text ("is not strictly ascending").
    pub why: String,
}

impl ThetaBins {
    /// Bins of `width` degrees from 0 to 90 (the last one ends at 90).
    pub fn width(width: f64) -> Result<Self, BinsError> {
        if !(width > 0.0 && width <= MAX_THETA_I_DEG) {
            return Err(BinsError {
                text: width.to_string(),
                why: "is not a width in (0, 90]".into(),
            });
        }
        let n = (MAX_THETA_I_DEG / width - 1e-9).ceil() as usize;
        let edges = (0..=n)
            .map(|k| (k as f64 * width).min(MAX_THETA_I_DEG))
            .collect();
        Ok(Self { edges })
    }

    /// Bins between these edges (at least two, strictly ascending, within [0, 90]).
    pub fn from_edges(edges: Vec<f64>) -> Result<Self, BinsError> {
        let text = edges
            .iter()
            .map(|e| e.to_string())
            .collect::<Vec<_>>()
            .join(",");
        let bad = |why: &str| BinsError {
            text: text.clone(),
            why: why.into(),
        };
        if edges.len() < 2 {
            return Err(bad("has fewer than two edges"));
        }
        if edges.iter().any(|e| !(0.0..=MAX_THETA_I_DEG).contains(e)) {
            return Err(bad("has an edge outside [0, 90]"));
        }
        if edges.windows(2).any(|w| w[1] <= w[0]) {
            return Err(bad("is not strictly ascending"));
        }
        Ok(Self { edges })
    }

    /// `10` (a width) or `0,15,30,45` (edges).
    pub fn parse(text: &str) -> Result<Self, BinsError> {
        let mut values = Vec::new();
        for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            match part.parse::<f64>() {
                Ok(v) if v.is_finite() => values.push(v),
                _ => {
                    return Err(BinsError {
                        text: text.to_string(),
                        why: format!("holds '{part}', which is not a number"),
                    });
                }
            }
        }
        match values.as_slice() {
            [] => Err(BinsError {
                text: text.to_string(),
                why: "gives no number".into(),
            }),
            [w] => Self::width(*w),
            _ => Self::from_edges(values),
        }
    }

    /// The bin edges in degrees: at least two, strictly ascending, within [0, 90].
    pub fn edges(&self) -> &[f64] {
        &self.edges
    }

    /// The bin holding `deg`, if any.
    pub fn bin_of(&self, deg: f64) -> Option<usize> {
        let last = self.edges.len() - 2;
        let k = self.edges.partition_point(|&e| e <= deg);
        match k {
            0 => None,
            k if k <= last + 1 => Some(k - 1),
            // At or beyond the last edge: only the edge itself is inside (closed last bin).
            _ => (deg == self.edges[last + 1]).then_some(last),
        }
    }

    /// The range of bin k.
    pub fn range(&self, k: usize) -> IncidenceRange {
        IncidenceRange {
            lo_deg: self.edges[k],
            hi_deg: self.edges[k + 1],
            kind: if k + 2 == self.edges.len() {
                RangeKind::LastBin
            } else {
                RangeKind::Bin
            },
        }
    }
}

impl TryFrom<Vec<f64>> for ThetaBins {
    type Error = BinsError;
    fn try_from(edges: Vec<f64>) -> Result<Self, BinsError> {
        Self::from_edges(edges)
    }
}

impl From<ThetaBins> for Vec<f64> {
    fn from(b: ThetaBins) -> Vec<f64> {
        b.edges
    }
}

/// How a scene's incident angles form groups.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GroupRule {
    /// Angles within GROUP_TOL_DEG of a group's smallest angle form one group (binned
    /// automatically when there are more than MAX_DISCRETE_GROUPS).
    #[default]
    Discrete,
    /// Bins of incident angle.
    Bins(ThetaBins),
}

/// What kind of range a group covers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RangeKind {
    /// The measured angles from lo to hi (within ANGLE_TOL_DEG).
    Angles,
    /// A bin [lo, hi).
    Bin,
    /// The last bin, [lo, hi].
    LastBin,
}

/// The incident angles a group covers.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct IncidenceRange {
    /// Lower end in degrees: the smallest measured angle, or the bin's lower edge.
    pub lo_deg: f64,
    /// Upper end in degrees: the largest measured angle, or the bin's upper edge.
    pub hi_deg: f64,
    /// Measured angles or a bin, which decides whether `hi_deg` itself belongs to the range.
    pub kind: RangeKind,
}

impl IncidenceRange {
    /// The range of one discrete angle.
    pub fn angle(deg: f64) -> Self {
        Self {
            lo_deg: deg,
            hi_deg: deg,
            kind: RangeKind::Angles,
        }
    }

    /// Whether an incident angle (degrees) belongs to the range.
    pub fn contains(&self, deg: f64) -> bool {
        match self.kind {
            RangeKind::Angles => {
                deg >= self.lo_deg - ANGLE_TOL_DEG && deg <= self.hi_deg + ANGLE_TOL_DEG
            }
            RangeKind::Bin => deg >= self.lo_deg && deg < self.hi_deg,
            RangeKind::LastBin => deg >= self.lo_deg && deg <= self.hi_deg,
        }
    }

    /// The angle that stands for the range: its smallest angle, or a bin's centre.
    pub fn angle_deg(&self) -> f64 {
        match self.kind {
            RangeKind::Angles => self.lo_deg,
            RangeKind::Bin | RangeKind::LastBin => 0.5 * (self.lo_deg + self.hi_deg),
        }
    }

    /// "30" for one angle, "10-20" for a bin or a spread of angles.
    pub fn label(&self) -> String {
        if self.kind == RangeKind::Angles && self.hi_deg - self.lo_deg <= ANGLE_TOL_DEG {
            angle_label(self.lo_deg)
        } else {
            format!("{}-{}", angle_label(self.lo_deg), angle_label(self.hi_deg))
        }
    }
}

/// One incidence group of a scene.
#[derive(Clone, Debug, PartialEq)]
pub struct IncidenceGroup {
    /// "30" (a discrete angle, as the thesis' tables) or "10-20" (a bin).
    pub label: String,
    /// The incident angles the group covers.
    pub range: IncidenceRange,
    /// The distinct incident angles of its points, ascending.
    pub theta_i_deg: Vec<f64>,
    /// Indices into the scene's points, file order.
    pub points: Vec<usize>,
}

impl IncidenceGroup {
    /// The angle that stands for the group: its (first) angle, or a bin's centre. Selecting
    /// this angle (`SceneSelector::theta_i_deg`) selects the group.
    pub fn angle_deg(&self) -> f64 {
        self.range.angle_deg()
    }
}

/// The discrete groups of ascending distinct angles: (angles, range) each.
fn discrete_ranges(angles: &[f64]) -> Vec<(Vec<f64>, IncidenceRange)> {
    let mut out: Vec<(Vec<f64>, IncidenceRange)> = Vec::new();
    for &a in angles {
        match out.last_mut() {
            Some((members, r)) if a <= r.lo_deg + GROUP_TOL_DEG => {
                members.push(a);
                r.hi_deg = a;
            }
            _ => out.push((vec![a], IncidenceRange::angle(a))),
        }
    }
    out
}

/// The (angles, range) of every group the rule forms from ascending distinct angles; bins
/// without an angle are left out.
fn ranges(rule: &GroupRule, angles: &[f64]) -> Vec<(Vec<f64>, IncidenceRange)> {
    match rule {
        GroupRule::Discrete => discrete_ranges(angles),
        GroupRule::Bins(b) => {
            let mut out: Vec<(usize, Vec<f64>)> = Vec::new();
            for &a in angles {
                let Some(k) = b.bin_of(a) else { continue };
                match out.last_mut() {
                    Some((j, members)) if *j == k => members.push(a),
                    _ => out.push((k, vec![a])),
                }
            }
            out.into_iter().map(|(k, m)| (m, b.range(k))).collect()
        }
    }
}

/// The rule a selection uses, from the rule asked for and the selection's distinct incident
/// angles (ascending), with a one-line note where it differs from what was asked or leaves
/// rows out of every group.
pub fn resolve_rule(rule: &GroupRule, angles: &[f64]) -> (GroupRule, Option<String>) {
    match rule {
        GroupRule::Discrete => {
            let n = discrete_ranges(angles).len();
            if n <= MAX_DISCRETE_GROUPS {
                return (GroupRule::Discrete, None);
            }
            let bins = ThetaBins::width(AUTO_BIN_WIDTH_DEG).expect("the automatic width is valid");
            let note = format!(
                "{n} distinct incident angles (more than {MAX_DISCRETE_GROUPS}): grouped into \
                 {}-degree bins of theta_i (choose others with --theta-i-bins WIDTH|EDGES)",
                angle_label(AUTO_BIN_WIDTH_DEG)
            );
            (GroupRule::Bins(bins), Some(note))
        }
        GroupRule::Bins(b) => {
            let outside = angles.iter().filter(|&&a| b.bin_of(a).is_none()).count();
            let note = (outside > 0).then(|| {
                format!(
                    "{outside} incident angles lie outside the bins ({} to {} deg): their rows \
                     are in the 'all' fit only",
                    angle_label(b.edges[0]),
                    angle_label(b.edges[b.edges.len() - 1])
                )
            });
            (rule.clone(), note)
        }
    }
}

/// The rows of the groups that hold the wanted angles; `Err(angle)` for the first wanted
/// angle that no group holds.
pub(crate) fn selected_rows<'a>(
    rule: &GroupRule,
    rows: Vec<&'a Row>,
    angles: &[f64],
    wanted: &[f64],
) -> Result<Vec<&'a Row>, f64> {
    let groups: Vec<IncidenceRange> = ranges(rule, angles).into_iter().map(|g| g.1).collect();
    let mut chosen: Vec<IncidenceRange> = Vec::new();
    for &t in wanted {
        let g = groups.iter().find(|g| g.contains(t)).ok_or(t)?;
        if !chosen.contains(g) {
            chosen.push(*g);
        }
    }
    Ok(rows
        .into_iter()
        .filter(|r| chosen.iter().any(|g| g.contains(r.theta_i_deg)))
        .collect())
}

/// The groups of `points` (whose distinct incident angles, ascending, are `angles`).
pub(crate) fn groups_of(rule: &GroupRule, points: &[Point], angles: &[f64]) -> Vec<IncidenceGroup> {
    let ranges = ranges(rule, angles);
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); ranges.len()];
    for (k, p) in points.iter().enumerate() {
        let t = p.theta_i_deg;
        // The first group that holds t or ends above it; it holds t or none does.
        let j = ranges.partition_point(|(_, r)| !r.contains(t) && r.hi_deg <= t);
        if let Some((_, r)) = ranges.get(j)
            && r.contains(t)
        {
            members[j].push(k);
        }
    }
    ranges
        .into_iter()
        .zip(members)
        .filter(|(_, m)| !m.is_empty())
        .map(|((theta_i_deg, range), points)| IncidenceGroup {
            label: range.label(),
            range,
            theta_i_deg,
            points,
        })
        .collect()
}
