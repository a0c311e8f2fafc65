//! Choosing a fit scene (one material, one wavelength, one or more channels, some incident
//! angles) from a data set.

use super::groups::{GroupRule, IncidenceGroup, resolve_rule, selected_rows};
use super::{
    DataError, Dataset, Row, distinct_sorted, fmt_num, join_nums, plural, same_angle,
    same_wavelength,
};
use crate::model::{Channel, EvalPoint, Geometry, PointTerms};

/// What to take from a data set. An option may be left out when the file holds only one value
/// of it (after the earlier filters); `theta_i_deg: None` means every incident angle.
#[derive(Clone, Debug, Default)]
pub struct SceneSelector {
    /// The material label (trimmed, matched exactly); None = the only one in the file.
    pub material: Option<String>,
    /// Wavelength in micrometres (within [`super::WAVELENGTH_REL_TOL`]); None = the only one.
    pub wavelength_um: Option<f64>,
    /// Empty = "the only one in the file"; several = a joint scene holding all their points.
    pub channels: Vec<Channel>,
    /// An angle selects the incidence group that contains it (`IncidenceGroup::contains`).
    pub theta_i_deg: Option<Vec<f64>>,
    /// Drop the backscatter side (theta_s_deg <= 0).
    pub truncate_backscatter: bool,
    /// How the incident angles form groups (default: discrete angles, binned automatically
    /// when there are many).
    pub grouping: GroupRule,
}

/// A direction is out of the plane of incidence when |sin phi_s| exceeds this.
pub const OUT_OF_PLANE_SIN: f64 = 1e-9;

/// One measurement of a scene.
#[derive(Clone, Debug)]
pub struct Point {
    /// Incident polar angle in degrees, 0 <= theta_i < 90.
    pub theta_i_deg: f64,
    /// Scatter polar angle in degrees, |theta_s| < 90; signed in-plane (> 0 on the specular side).
    pub theta_s_deg: f64,
    /// Scatter azimuth in degrees from the forward in-plane direction; 0 for in-plane rows.
    pub phi_s_deg: f64,
    /// Measured BRDF in sr^-1, > 0.
    pub brdf: f64,
    /// The polarization channel this measurement belongs to.
    pub channel: Channel,
    /// 1-based line number in the file.
    pub line: u64,
}

impl Point {
    /// The geometry in radians.
    pub fn geometry(&self) -> Geometry {
        Geometry::from_degrees(self.theta_i_deg, self.theta_s_deg, self.phi_s_deg)
    }

    /// Whether the scattered direction leaves the plane of incidence (sin phi_s != 0 and
    /// theta_s != 0), where the rr model's Q_sp and Q_ps are not zero.
    pub fn out_of_plane(&self) -> bool {
        self.theta_s_deg.abs() > 0.0 && self.phi_s_deg.to_radians().sin().abs() > OUT_OF_PLANE_SIN
    }

    fn from_row(r: &Row) -> Self {
        Point {
            theta_i_deg: r.theta_i_deg,
            theta_s_deg: r.theta_s_deg,
            phi_s_deg: r.phi_s_deg,
            brdf: r.brdf,
            channel: r.channel,
            line: r.line,
        }
    }
}

/// The points to fit: one material at one wavelength, in file order.
#[derive(Clone, Debug)]
pub struct Scene {
    /// The data set's source: the file path as given, or the label it was parsed under.
    pub source: String,
    /// The material label of every point.
    pub material: String,
    /// Wavelength in micrometres (the value as in the file).
    pub wavelength_um: f64,
    /// The selected channels, in the order asked for; several make a joint scene.
    pub channels: Vec<Channel>,
    /// Distinct incident angles of the points, ascending.
    pub theta_i_deg: Vec<f64>,
    /// Whether the backscatter side (theta_s_deg <= 0) was dropped.
    pub truncate_backscatter: bool,
    /// How the incident angles form groups, as resolved for the whole selection (automatic
    /// bins already chosen), so that every subset groups alike.
    pub grouping: GroupRule,
    /// Why the grouping is not the one asked for (the many-incidences rule), in one line.
    pub grouping_note: Option<String>,
    /// File order.
    pub points: Vec<Point>,
}

impl Scene {
    /// The points ready for evaluation: geometry terms formed once in f64, ln of the data.
    pub fn eval_points(&self) -> Vec<EvalPoint> {
        self.points
            .iter()
            .map(|p| EvalPoint {
                terms: PointTerms::new(p.geometry()),
                channel: p.channel,
                ln_x: p.brdf.ln(),
            })
            .collect()
    }

    /// The subset at one incident angle (within 1e-6 deg); `theta_i_deg` becomes `[that]`.
    pub fn at_incidence(&self, theta_i_deg: f64) -> Scene {
        let angle = self
            .theta_i_deg
            .iter()
            .copied()
            .find(|&t| same_angle(t, theta_i_deg))
            .unwrap_or(theta_i_deg);
        Scene {
            theta_i_deg: vec![angle],
            points: self
                .points
                .iter()
                .filter(|p| same_angle(p.theta_i_deg, theta_i_deg))
                .cloned()
                .collect(),
            ..self.clone_meta()
        }
    }

    /// The incidence groups of the scene, ascending (`data::groups`).
    pub fn groups(&self) -> Vec<IncidenceGroup> {
        super::groups::groups_of(&self.grouping, &self.points, &self.theta_i_deg)
    }

    /// The subset of one incidence group; `theta_i_deg` becomes the group's angles.
    pub fn group_scene(&self, g: &IncidenceGroup) -> Scene {
        Scene {
            theta_i_deg: g.theta_i_deg.clone(),
            points: g.points.iter().map(|&k| self.points[k].clone()).collect(),
            ..self.clone_meta()
        }
    }

    /// The points of one channel, or `None` when the scene holds none of it.
    pub fn channel_subset(&self, channel: Channel) -> Option<Scene> {
        if !self.channels.contains(&channel) {
            return None;
        }
        let points: Vec<Point> = self
            .points
            .iter()
            .filter(|p| p.channel == channel)
            .cloned()
            .collect();
        if points.is_empty() {
            return None;
        }
        Some(Scene {
            channels: vec![channel],
            theta_i_deg: incident_angles(&points),
            points,
            ..self.clone_meta()
        })
    }

    /// e.g. `NIST PTFE 0.532 um pp theta_i 0.001,15,30` (channels joined by `+`; a truncated
    /// scene ends in `theta_s>0`); a binned scene lists its bins (`theta_i 0-10,10-20`).
    pub fn label(&self) -> String {
        let channels = self
            .channels
            .iter()
            .map(|c| c.name())
            .collect::<Vec<_>>()
            .join("+");
        let angles = match self.grouping {
            GroupRule::Discrete => self
                .theta_i_deg
                .iter()
                .map(|&t| fmt_num(t))
                .collect::<Vec<_>>()
                .join(","),
            GroupRule::Bins(_) => self
                .groups()
                .iter()
                .map(|g| g.label.clone())
                .collect::<Vec<_>>()
                .join(","),
        };
        let mut s = format!(
            "{} {} um {} theta_i {}",
            self.material,
            fmt_num(self.wavelength_um),
            channels,
            angles
        );
        if self.truncate_backscatter {
            s.push_str(" theta_s>0");
        }
        s
    }

    /// Whether any point lies out of the plane of incidence (`Point::out_of_plane`).
    pub fn has_out_of_plane(&self) -> bool {
        self.points.iter().any(Point::out_of_plane)
    }

    /// The distinct channels actually present among the points, in `self.channels` order.
    pub fn present_channels(&self) -> Vec<Channel> {
        self.channels
            .iter()
            .copied()
            .filter(|c| self.points.iter().any(|p| p.channel == *c))
            .collect()
    }

    fn clone_meta(&self) -> Scene {
        Scene {
            source: self.source.clone(),
            material: self.material.clone(),
            wavelength_um: self.wavelength_um,
            channels: self.channels.clone(),
            theta_i_deg: self.theta_i_deg.clone(),
            truncate_backscatter: self.truncate_backscatter,
            grouping: self.grouping.clone(),
            grouping_note: self.grouping_note.clone(),
            points: Vec::new(),
        }
    }
}

fn incident_angles(points: &[Point]) -> Vec<f64> {
    distinct_sorted(points.iter().map(|p| p.theta_i_deg), same_angle)
}

fn quoted_list(items: &[String]) -> String {
    items
        .iter()
        .map(|m| format!("'{m}'"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn channel_list(chs: &[Channel]) -> String {
    chs.iter().map(|c| c.name()).collect::<Vec<_>>().join(", ")
}

impl Dataset {
    /// Picks a scene; see [`SceneSelector`]. Errors are [`DataError::Selection`] and list the
    /// available choices.
    pub fn select(&self, sel: &SceneSelector) -> Result<Scene, DataError> {
        self.scene_for(sel).map_err(|message| DataError::Selection {
            file: self.source.clone(),
            message,
        })
    }

    /// The steps of [`Dataset::select`] in order: material, wavelength, channels, incident
    /// angles, backscatter; each narrows the rows of the one before.
    fn scene_for(&self, sel: &SceneSelector) -> Result<Scene, String> {
        if self.rows.is_empty() {
            return Err(
                "the data set holds no rows; load a file with at least one measurement".into(),
            );
        }
        let all_materials = self.materials();
        let material = choose_material(&all_materials, sel.material.as_deref())?;
        let left = Narrowed::of_material(self, &material, all_materials.len() > 1);
        let wavelength_um = left.choose_wavelength(sel.wavelength_um)?;
        let left = left.at_wavelength(wavelength_um);
        let channels = left.choose_channels(&sel.channels)?;
        let left = left.in_channels(&channels);
        let incidence = left.at_incidences(&sel.grouping, sel.theta_i_deg.as_deref(), &channels)?;
        let points = incidence.left.points(sel.truncate_backscatter, &channels)?;
        Ok(Scene {
            source: self.source.clone(),
            material,
            wavelength_um,
            channels,
            theta_i_deg: incident_angles(&points),
            truncate_backscatter: sel.truncate_backscatter,
            grouping: incidence.grouping,
            grouping_note: incidence.grouping_note,
            points,
        })
    }
}

/// The material asked for (trimmed, matched exactly), or the file's only one; the message
/// lists the file's materials otherwise.
fn choose_material(all: &[String], wanted: Option<&str>) -> Result<String, String> {
    let holds = || {
        format!(
            "the file holds {} ({}): choose one with --material",
            plural(all.len(), "material", "materials"),
            quoted_list(all)
        )
    };
    match wanted {
        Some(m) => {
            let m = m.trim();
            match all.iter().find(|x| x.as_str() == m) {
                Some(x) => Ok(x.clone()),
                None => Err(format!("no rows for material '{m}'; {}", holds())),
            }
        }
        None => match all {
            [only] => Ok(only.clone()),
            _ => Err(holds()),
        },
    }
}

/// The rows left by the selection steps so far, and the phrase that names those steps in
/// messages (" for material 'a'" when the file holds several, then " at 0.5 um").
struct Narrowed<'a> {
    rows: Vec<&'a Row>,
    context: String,
}

/// The rows at the incident angles asked for, with the grouping resolved on every incidence
/// of the selection (before the angles narrow it), so that every subset groups alike.
struct Incidences<'a> {
    left: Narrowed<'a>,
    grouping: GroupRule,
    grouping_note: Option<String>,
}

impl<'a> Narrowed<'a> {
    /// The rows of one material; messages name it only when the file holds several.
    fn of_material(ds: &'a Dataset, material: &str, several_materials: bool) -> Self {
        Narrowed {
            rows: ds
                .rows
                .iter()
                .filter(|r| *r.material == *material)
                .collect(),
            context: if several_materials {
                format!(" for material '{material}'")
            } else {
                String::new()
            },
        }
    }

    /// The wavelength asked for (within the tolerance; the file's value is kept), or the only
    /// one; the message lists the wavelengths otherwise.
    fn choose_wavelength(&self, wanted: Option<f64>) -> Result<f64, String> {
        let for_material = &self.context;
        let wavelengths =
            distinct_sorted(self.rows.iter().map(|r| r.wavelength_um), same_wavelength);
        match wanted {
            Some(w) => match wavelengths.iter().copied().find(|&x| same_wavelength(x, w)) {
                Some(x) => Ok(x),
                None => Err(format!(
                    "no rows at wavelength {} um{for_material}; the file holds {} ({} um): \
                     choose one with --wavelength",
                    fmt_num(w),
                    plural(wavelengths.len(), "wavelength", "wavelengths"),
                    join_nums(&wavelengths)
                )),
            },
            None => match wavelengths.as_slice() {
                [only] => Ok(*only),
                _ => Err(format!(
                    "the file holds {} ({} um){for_material}: choose one with --wavelength",
                    plural(wavelengths.len(), "wavelength", "wavelengths"),
                    join_nums(&wavelengths)
                )),
            },
        }
    }

    /// The rows at the chosen wavelength; messages from here on say " at {wavelength} um".
    fn at_wavelength(self, wavelength_um: f64) -> Self {
        Narrowed {
            rows: self
                .rows
                .into_iter()
                .filter(|r| same_wavelength(r.wavelength_um, wavelength_um))
                .collect(),
            context: format!("{} at {} um", self.context, fmt_num(wavelength_um)),
        }
    }

    /// The channels asked for, in that order without repeats, or the only one present; the
    /// message lists the channels present otherwise.
    fn choose_channels(&self, wanted: &[Channel]) -> Result<Vec<Channel>, String> {
        let at = &self.context;
        let mut available: Vec<Channel> = self.rows.iter().map(|r| r.channel).collect();
        available.sort();
        available.dedup();
        let count = plural(available.len(), "polarization", "polarizations");
        if wanted.is_empty() {
            return match available.as_slice() {
                [only] => Ok(vec![*only]),
                _ => Err(format!(
                    "the file holds {count} ({}){at}: choose one or more with --polarization",
                    channel_list(&available)
                )),
            };
        }
        let mut chosen: Vec<Channel> = Vec::new();
        for &c in wanted {
            if !available.contains(&c) {
                return Err(format!(
                    "no rows with polarization {c}{at}; the file holds {count} ({}): choose \
                     from these with --polarization",
                    channel_list(&available)
                ));
            }
            if !chosen.contains(&c) {
                chosen.push(c);
            }
        }
        Ok(chosen)
    }

    /// The rows of the chosen channels.
    fn in_channels(self, channels: &[Channel]) -> Self {
        Narrowed {
            rows: self
                .rows
                .into_iter()
                .filter(|r| channels.contains(&r.channel))
                .collect(),
            context: self.context,
        }
    }

    /// The rows of the incidence groups holding the angles asked for (`None` or empty: all),
    /// the groups formed by `rule` on every incident angle of these rows.
    fn at_incidences(
        self,
        rule: &GroupRule,
        wanted: Option<&[f64]>,
        channels: &[Channel],
    ) -> Result<Incidences<'a>, String> {
        let angles = distinct_sorted(self.rows.iter().map(|r| r.theta_i_deg), same_angle);
        let (grouping, grouping_note) = resolve_rule(rule, &angles);
        let rows = match wanted {
            Some(wanted) if !wanted.is_empty() => {
                selected_rows(&grouping, self.rows, &angles, wanted)
                    .map_err(|t| no_group_message(&grouping, t, channels, &self.context, &angles))?
            }
            _ => self.rows,
        };
        Ok(Incidences {
            left: Narrowed {
                rows,
                context: self.context,
            },
            grouping,
            grouping_note,
        })
    }

    /// The points of the rows, the backscatter side (theta_s_deg <= 0) dropped when asked;
    /// an error when that leaves none, since a fit needs points.
    fn points(
        self,
        truncate_backscatter: bool,
        channels: &[Channel],
    ) -> Result<Vec<Point>, String> {
        let before = self.rows.len();
        let points: Vec<Point> = self
            .rows
            .into_iter()
            .filter(|r| !truncate_backscatter || r.theta_s_deg > 0.0)
            .map(Point::from_row)
            .collect();
        if points.is_empty() {
            return Err(format!(
                "the selection ({}{}) holds no points: dropping the backscatter side \
                 (theta_s_deg <= 0) removed all {before}; select without truncation or choose \
                 other incident angles",
                channel_list(channels),
                self.context
            ));
        }
        Ok(points)
    }
}

/// Why no incidence group holds the angle `t` asked for: the file's angles (discrete
/// grouping) or the bin edges, with the channels and `at` naming the selection.
fn no_group_message(
    grouping: &GroupRule,
    t: f64,
    channels: &[Channel],
    at: &str,
    angles: &[f64],
) -> String {
    match grouping {
        GroupRule::Discrete => format!(
            "no rows at incident angle theta_i = {} deg ({}{at}); the file holds theta_i = {} \
             deg: choose from these",
            fmt_num(t),
            channel_list(channels),
            join_nums(angles)
        ),
        GroupRule::Bins(b) => format!(
            "no incidence group holds theta_i = {} deg ({}{at}); the groups are bins between \
             theta_i = {} deg: choose an angle inside them",
            fmt_num(t),
            channel_list(channels),
            join_nums(b.edges())
        ),
    }
}
