//! What a data file holds: one entry per (material, wavelength, channel), and the text of
//! `rrfit scenes FILE`.
//!
//! Files with a few discrete incident angles and in-plane rows get a table of point counts
//! per material and wavelength (rows: channels, columns: incident angles). A file is
//! *scattered* when any row is out of plane or one material and wavelength holds more than
//! [`MAX_TABLE_INCIDENCES`] distinct incident angles; it gets one line per channel with the
//! angle ranges and in-plane/out-of-plane counts, and its incidences listed (a few) or as a
//! 10-degree histogram. Whatever the file, the text stays within [`MAX_SUMMARY_LINES`] lines
//! of at most [`MAX_SUMMARY_WIDTH`] characters: where a layout does not fit, a more compact
//! one is used (one line per material and wavelength, then one per material).

use std::collections::HashMap;
use std::fmt::Write as _;

use super::{
    Dataset, Layout, Loaded, distinct_sorted, fmt_num, is_in_plane, plural, same_angle,
    same_wavelength,
};
use crate::model::Channel;

/// `rrfit scenes` prints at most this many lines (under 60: one screen).
pub const MAX_SUMMARY_LINES: usize = 59;

/// `rrfit scenes` prints no line longer than this many characters.
pub const MAX_SUMMARY_WIDTH: usize = 200;

/// More distinct incident angles than this in one material and wavelength make a file
/// scattered (no table: it would have one column per angle).
pub const MAX_TABLE_INCIDENCES: usize = 12;

/// Up to this many distinct incident angles are listed; more get a 10-degree histogram.
pub const MAX_LISTED_INCIDENCES: usize = 8;

/// Labels (materials, file names) are cut to this many characters.
const MAX_LABEL: usize = 60;
/// The rows of one material, wavelength and channel.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneSummary {
    /// The material label.
    pub material: String,
    /// Wavelength in micrometres (the first of the rows within [`super::WAVELENGTH_REL_TOL`]).
    pub wavelength_um: f64,
    /// The polarization channel of these rows.
    pub channel: Channel,
    /// Incident angles (ascending) with the number of points at each.
    pub theta_i_deg: Vec<(f64, usize)>,
}

impl SceneSummary {
    /// Total points over all incident angles.
    pub fn points(&self) -> usize {
        self.theta_i_deg.iter().map(|&(_, n)| n).sum()
    }
}

impl Dataset {
    /// One entry per (material, wavelength, channel): materials in order of first appearance,
    /// wavelengths ascending, channels in [`Channel`] order.
    pub fn summary(&self) -> Vec<SceneSummary> {
        // Passes over the rows instead of lists of them: a large file's summary holds no
        // per-row memory.
        let mut out = Vec::new();
        for material in self.materials() {
            let of_material = || self.rows.iter().filter(|r| *r.material == *material);
            let wavelengths =
                distinct_sorted(of_material().map(|r| r.wavelength_um), same_wavelength);
            for wl in wavelengths {
                for channel in Channel::ALL {
                    let sub = || {
                        of_material().filter(|r| {
                            r.channel == channel && same_wavelength(r.wavelength_um, wl)
                        })
                    };
                    if sub().next().is_none() {
                        continue;
                    }
                    let angles = distinct_sorted(sub().map(|r| r.theta_i_deg), same_angle);
                    let theta_i_deg = angles
                        .into_iter()
                        .map(|t| (t, sub().filter(|r| same_angle(r.theta_i_deg, t)).count()))
                        .collect();
                    out.push(SceneSummary {
                        material: material.clone(),
                        wavelength_um: wl,
                        channel,
                        theta_i_deg,
                    });
                }
            }
        }
        out
    }
}

/// Human-readable text for `rrfit scenes FILE` (see the module documentation).
///
/// ```text
/// nist.csv: 2160 rows, 1 material, 4 wavelengths, 5 polarizations
///
/// NIST PTFE, 0.351 um: 540 rows
///   theta_i_deg  0.001  15  30  45  60  75  total
///   ss              18  18  18  18  18  18    108
/// ```
pub fn render_summary(ds: &Dataset) -> String {
    render(ds, "")
}

/// [`render_summary`] of a loaded file, its first line saying when it was in NIST's Mueller
/// layout.
pub fn render_loaded(loaded: &Loaded) -> String {
    let suffix = match loaded.layout {
        Layout::Rows => String::new(),
        Layout::Mueller => {
            let n = loaded.dataset.rows.len() / 5;
            format!(" (NIST Mueller layout: {n} rows, 5 channels each)")
        }
    };
    render(&loaded.dataset, &suffix)
}

fn render(ds: &Dataset, suffix: &str) -> String {
    let stats = Stats::of(ds);
    let rest = format!(
        ": {}, {}, {}, {}{suffix}",
        plural(ds.rows.len(), "row", "rows"),
        plural(stats.materials.len(), "material", "materials"),
        plural(stats.wavelengths.len(), "wavelength", "wavelengths"),
        plural(stats.channel_count(), "polarization", "polarizations"),
    );
    // The file name is cut only where the line would be too long.
    let room = MAX_SUMMARY_WIDTH
        .saturating_sub(rest.chars().count())
        .max(8);
    let first = format!("{}{rest}\n", cut(&ds.source, room));
    let table_lines: usize = stats.blocks.iter().map(|b| 3 + b.channels.len()).sum();
    if !stats.scattered() && table_lines < MAX_SUMMARY_LINES {
        let text = format!("{first}{}", render_tables(ds));
        if fits(&text) {
            return text;
        }
    }
    let detailed = format!("{first}{}", stats.render_blocks());
    if fits(&detailed) {
        return detailed;
    }
    let compact = format!("{first}{}", stats.render_block_lines());
    if fits(&compact) {
        return compact;
    }
    format!("{first}{}", stats.render_materials())
}

fn fits(text: &str) -> bool {
    text.lines().count() <= MAX_SUMMARY_LINES
        && text.lines().all(|l| l.chars().count() <= MAX_SUMMARY_WIDTH)
}

/// `text` cut to `max` characters (the end kept for long ones, after `...`).
fn cut(text: &str, max: usize) -> String {
    let n = text.chars().count();
    if n <= max {
        return text.to_string();
    }
    let tail: String = text.chars().skip(n - (max - 3)).collect();
    format!("...{tail}")
}

/// A number with at most four decimals (angles in ranges and lists).
fn short(x: f64) -> String {
    let s = format!("{x:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

/// Smallest and largest value seen.
#[derive(Clone, Copy, Debug)]
struct Span {
    lo: f64,
    hi: f64,
}

impl Span {
    fn new() -> Self {
        Span {
            lo: f64::INFINITY,
            hi: f64::NEG_INFINITY,
        }
    }

    fn add(&mut self, x: f64) {
        self.lo = self.lo.min(x);
        self.hi = self.hi.max(x);
    }

    fn text(&self) -> String {
        if self.lo == self.hi {
            short(self.lo)
        } else {
            format!("{}..{}", short(self.lo), short(self.hi))
        }
    }
}

/// The rows of one material, wavelength and channel, reduced to ranges and counts.
struct ChannelStats {
    channel: Channel,
    rows: usize,
    theta_i: Span,
    theta_s: Span,
    phi_s: Span,
    in_plane: usize,
}

/// One material and wavelength.
struct Block {
    material: usize,
    wavelength: usize,
    channels: Vec<ChannelStats>,
    /// Distinct incident angles (clusters within `ANGLE_TOL_DEG`), ascending, with row counts.
    incidences: Vec<(f64, usize)>,
}

impl Block {
    fn rows(&self) -> usize {
        self.channels.iter().map(|c| c.rows).sum()
    }

    fn out_of_plane(&self) -> usize {
        self.channels.iter().map(|c| c.rows - c.in_plane).sum()
    }

    fn theta_i(&self) -> Span {
        let mut s = Span::new();
        for c in &self.channels {
            s.add(c.theta_i.lo);
            s.add(c.theta_i.hi);
        }
        s
    }
}

/// Everything the summaries show, gathered in one pass over the rows (sorting, no quadratic
/// scans: a file may hold thousands of distinct angles).
struct Stats {
    materials: Vec<String>,
    wavelengths: Vec<f64>,
    blocks: Vec<Block>,
}

impl Stats {
    fn of(ds: &Dataset) -> Self {
        let materials = ds.materials();
        let index: HashMap<&str, usize> = materials
            .iter()
            .enumerate()
            .map(|(i, m)| (m.as_str(), i))
            .collect();
        let wavelengths = clusters(ds.rows.iter().map(|r| r.wavelength_um), same_wavelength);
        // Row indices grouped by (material, wavelength, channel); u32 suffices, as the loader
        // takes at most u32::MAX rows.
        let mut groups: HashMap<(usize, usize, Channel), Vec<u32>> = HashMap::new();
        for (k, r) in ds.rows.iter().enumerate() {
            let m = index.get(&*r.material).copied().unwrap_or(0);
            let w = cluster_of(&wavelengths, r.wavelength_um);
            let k = u32::try_from(k).unwrap_or(u32::MAX);
            groups.entry((m, w, r.channel)).or_default().push(k);
        }
        for group in groups.values_mut() {
            sort_by_incidence(ds, group);
        }
        let mut keys: Vec<(usize, usize)> = groups.keys().map(|&(m, w, _)| (m, w)).collect();
        keys.sort_unstable();
        keys.dedup();
        let blocks = keys
            .into_iter()
            .map(|(m, w)| {
                let channels: Vec<ChannelStats> = Channel::ALL
                    .into_iter()
                    .filter_map(|c| {
                        groups
                            .get(&(m, w, c))
                            .map(|rows| channel_stats(ds, c, rows))
                    })
                    .collect();
                let incidences = incidence_counts(
                    ds,
                    Channel::ALL.iter().filter_map(|&c| groups.get(&(m, w, c))),
                );
                Block {
                    material: m,
                    wavelength: w,
                    channels,
                    incidences,
                }
            })
            .collect();
        Stats {
            materials,
            wavelengths,
            blocks,
        }
    }

    fn channel_count(&self) -> usize {
        let mut all: Vec<Channel> = self
            .blocks
            .iter()
            .flat_map(|b| b.channels.iter().map(|c| c.channel))
            .collect();
        all.sort();
        all.dedup();
        all.len()
    }

    /// Any out-of-plane row, or too many incidences for a table.
    fn scattered(&self) -> bool {
        self.blocks
            .iter()
            .any(|b| b.out_of_plane() > 0 || b.incidences.len() > MAX_TABLE_INCIDENCES)
    }

    fn title(&self, b: &Block) -> String {
        format!(
            "{}, {} um",
            cut(
                self.materials.get(b.material).map_or("", String::as_str),
                MAX_LABEL
            ),
            fmt_num(
                self.wavelengths
                    .get(b.wavelength)
                    .copied()
                    .unwrap_or(f64::NAN)
            )
        )
    }

    /// Per material and wavelength: a line per channel and the incidences.
    fn render_blocks(&self) -> String {
        let mut s = String::new();
        for b in &self.blocks {
            let _ = writeln!(
                s,
                "\n{}: {}, {} incident angle{} (in-plane {}, out-of-plane {})",
                self.title(b),
                plural(b.rows(), "row", "rows"),
                b.incidences.len(),
                if b.incidences.len() == 1 { "" } else { "s" },
                b.rows() - b.out_of_plane(),
                b.out_of_plane()
            );
            let mut table = vec![
                [
                    "channel",
                    "rows",
                    "theta_i_deg",
                    "theta_s_deg",
                    "phi_s_deg",
                    "in-plane",
                    "out-of-plane",
                ]
                .map(str::to_string)
                .to_vec(),
            ];
            for c in &b.channels {
                table.push(vec![
                    c.channel.name().to_string(),
                    c.rows.to_string(),
                    c.theta_i.text(),
                    c.theta_s.text(),
                    c.phi_s.text(),
                    c.in_plane.to_string(),
                    (c.rows - c.in_plane).to_string(),
                ]);
            }
            s.push_str(&aligned(&table));
            let _ = writeln!(s, "  {}", incidence_line(&b.incidences));
        }
        s
    }

    /// One line per material and wavelength.
    fn render_block_lines(&self) -> String {
        let mut s = String::from("\n");
        for b in &self.blocks {
            let names: Vec<&str> = b.channels.iter().map(|c| c.channel.name()).collect();
            let _ = writeln!(
                s,
                "{}: {}, {}, theta_i_deg {} ({} distinct), out-of-plane {}",
                self.title(b),
                plural(b.rows(), "row", "rows"),
                names.join(","),
                b.theta_i().text(),
                b.incidences.len(),
                b.out_of_plane()
            );
        }
        s
    }

    /// One line per material, at most as many as fit on the screen.
    fn render_materials(&self) -> String {
        let mut s = String::from("\n");
        let room = MAX_SUMMARY_LINES - 3;
        for (m, name) in self.materials.iter().enumerate().take(room) {
            let blocks: Vec<&Block> = self.blocks.iter().filter(|b| b.material == m).collect();
            let mut wl = Span::new();
            let mut ti = Span::new();
            let mut channels: Vec<Channel> = Vec::new();
            for b in &blocks {
                wl.add(
                    self.wavelengths
                        .get(b.wavelength)
                        .copied()
                        .unwrap_or(f64::NAN),
                );
                ti.add(b.theta_i().lo);
                ti.add(b.theta_i().hi);
                channels.extend(b.channels.iter().map(|c| c.channel));
            }
            channels.sort();
            channels.dedup();
            let names: Vec<&str> = channels.iter().map(|c| c.name()).collect();
            let rows: usize = blocks.iter().map(|b| b.rows()).sum();
            let out: usize = blocks.iter().map(|b| b.out_of_plane()).sum();
            let _ = writeln!(
                s,
                "{}: {}, {} ({} um), {}, theta_i_deg {}, out-of-plane {out}",
                cut(name, MAX_LABEL),
                plural(rows, "row", "rows"),
                plural(blocks.len(), "wavelength", "wavelengths"),
                wl.text(),
                names.join(","),
                ti.text()
            );
        }
        if self.materials.len() > room {
            let _ = writeln!(s, "... and {} more materials", self.materials.len() - room);
        }
        s
    }
}

fn channel_stats(ds: &Dataset, channel: Channel, rows: &[u32]) -> ChannelStats {
    let mut c = ChannelStats {
        channel,
        rows: 0,
        theta_i: Span::new(),
        theta_s: Span::new(),
        phi_s: Span::new(),
        in_plane: 0,
    };
    for r in rows.iter().filter_map(|&k| ds.rows.get(k as usize)) {
        c.rows += 1;
        c.theta_i.add(r.theta_i_deg);
        c.theta_s.add(r.theta_s_deg);
        c.phi_s.add(r.phi_s_deg);
        if is_in_plane(r.theta_s_deg, r.phi_s_deg) {
            c.in_plane += 1;
        }
    }
    c
}

/// Distinct incident angles of some row groups with their row counts (angles that agree
/// within `ANGLE_TOL_DEG` with their sorted neighbour are one). Each group is sorted by
/// incident angle ([`sort_by_incidence`]); they are merged without a copy of their angles.
fn incidence_counts<'a>(
    ds: &Dataset,
    groups: impl Iterator<Item = &'a Vec<u32>>,
) -> Vec<(f64, usize)> {
    let mut heads: Vec<_> = groups
        .map(|g| {
            g.iter()
                .filter_map(|&k| ds.rows.get(k as usize).map(|r| r.theta_i_deg))
                .peekable()
        })
        .collect();
    let mut out: Vec<(f64, usize)> = Vec::new();
    let mut last = f64::NAN;
    loop {
        let smallest = heads
            .iter_mut()
            .enumerate()
            .filter_map(|(i, h)| h.peek().map(|&a| (i, a)))
            .min_by(|x, y| x.1.total_cmp(&y.1));
        let Some((i, a)) = smallest else {
            return out;
        };
        heads[i].next();
        match out.last_mut() {
            Some((_, n)) if same_angle(last, a) => *n += 1,
            _ => out.push((a, 1)),
        }
        last = a;
    }
}

/// Sorts a group's row indices by incident angle (for [`incidence_counts`]).
fn sort_by_incidence(ds: &Dataset, group: &mut [u32]) {
    let theta = |k: u32| ds.rows.get(k as usize).map_or(f64::NAN, |r| r.theta_i_deg);
    group.sort_unstable_by(|&a, &b| theta(a).total_cmp(&theta(b)));
}

/// Distinct values (chains of neighbours that are `same`), ascending, each cluster's
/// smallest value standing for it.
fn clusters(values: impl Iterator<Item = f64>, same: impl Fn(f64, f64) -> bool) -> Vec<f64> {
    // The distinct values only (chains do not depend on repeats): a large file's wavelengths
    // are few.
    let mut v: Vec<f64> = Vec::new();
    for x in values {
        if let Err(k) = v.binary_search_by(|o| o.total_cmp(&x)) {
            v.insert(k, x);
        }
    }
    let mut out: Vec<f64> = Vec::new();
    let mut last = f64::NAN;
    for x in v {
        if out.is_empty() || !same(last, x) {
            out.push(x);
        }
        last = x;
    }
    out
}

/// The index of the cluster of [`clusters`] that holds `x`.
fn cluster_of(reps: &[f64], x: f64) -> usize {
    reps.partition_point(|&r| r <= x).saturating_sub(1)
}

/// The incidences of a block: listed when few, else rows per 10-degree bin.
fn incidence_line(incidences: &[(f64, usize)]) -> String {
    if incidences.len() <= MAX_LISTED_INCIDENCES {
        let list: Vec<String> = incidences
            .iter()
            .map(|&(t, n)| format!("{} ({n})", short(t)))
            .collect();
        return format!("theta_i_deg (rows): {}", list.join(", "));
    }
    let mut bins = [0usize; 9];
    for &(t, n) in incidences {
        let k = ((t / 10.0).floor().max(0.0) as usize).min(8);
        if let Some(b) = bins.get_mut(k) {
            *b += n;
        }
    }
    let parts: Vec<String> = bins
        .iter()
        .enumerate()
        .filter(|&(_, &n)| n > 0)
        .map(|(k, n)| format!("{}-{} {n}", 10 * k, 10 * k + 10))
        .collect();
    format!("theta_i_deg rows per 10 deg: {}", parts.join(", "))
}

/// Cells laid out in columns: the first left-aligned, the others right-aligned; two spaces
/// of indent.
fn aligned(table: &[Vec<String>]) -> String {
    let ncols = table.iter().map(Vec::len).max().unwrap_or(0);
    let widths: Vec<usize> = (0..ncols)
        .map(|c| {
            table
                .iter()
                .filter_map(|r| r.get(c).map(|x| x.chars().count()))
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut s = String::new();
    for row in table {
        let mut line = String::from(" ");
        for (c, cell) in row.iter().enumerate() {
            let w = widths.get(c).copied().unwrap_or(0);
            if c == 0 {
                let _ = write!(line, " {cell:<w$}");
            } else {
                let _ = write!(line, "  {cell:>w$}");
            }
        }
        let _ = writeln!(s, "{}", line.trim_end());
    }
    s
}

/// Per material and wavelength a table of point counts (rows: channels; columns: incident
/// angles): the layout for files with a few discrete incidences.
fn render_tables(ds: &Dataset) -> String {
    let summary = ds.summary();
    let mut s = String::new();
    // Group consecutive entries of one (material, wavelength).
    let mut i = 0;
    while let Some(first) = summary.get(i) {
        let mut j = i;
        while summary
            .get(j)
            .is_some_and(|e| e.material == first.material && e.wavelength_um == first.wavelength_um)
        {
            j += 1;
        }
        let block = summary.get(i..j).unwrap_or_default();
        i = j;

        let total: usize = block.iter().map(SceneSummary::points).sum();
        let _ = writeln!(
            s,
            "\n{}, {} um: {}",
            first.material,
            fmt_num(first.wavelength_um),
            plural(total, "row", "rows")
        );
        let angles = distinct_sorted(
            block
                .iter()
                .flat_map(|e| e.theta_i_deg.iter().map(|&(t, _)| t)),
            same_angle,
        );
        // Cells: header row then one row per channel.
        let mut table: Vec<Vec<String>> = Vec::new();
        let mut head = vec!["theta_i_deg".to_string()];
        head.extend(angles.iter().map(|&t| fmt_num(t)));
        head.push("total".to_string());
        table.push(head);
        for e in block {
            let mut row = vec![e.channel.name().to_string()];
            for &t in &angles {
                let cell = e
                    .theta_i_deg
                    .iter()
                    .find(|&&(a, _)| same_angle(a, t))
                    .map_or("-".to_string(), |&(_, n)| n.to_string());
                row.push(cell);
            }
            row.push(e.points().to_string());
            table.push(row);
        }
        s.push_str(&aligned(&table));
    }
    s
}
