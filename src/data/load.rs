//! Reading and validating data files and geometry files.
//!
//! The csv crate splits records; line numbers are computed here from each record's byte offset
//! (the crate's own line count includes skipped blank lines and miscounts CRLF). Quotes are
//! checked line by line, since the csv crate swallows the rest of the file into one field after
//! an unterminated quote.

use std::collections::HashSet;
use std::path::Path;
use std::sync::Arc;

use hashbrown::HashTable;

use super::chunks::{Chunks, Input};
use super::mueller::{self, MUELLER_COLUMNS, is_mueller_header};
use super::{COLUMNS, DataError, Dataset, GeometryRow, HEADER, Layout, LoadOptions, Loaded, Row};
use crate::model::Channel;

/// Reads and validates a data file in our layout or NIST's Mueller layout (detected by the
/// header; the material of a Mueller file is its name). `Dataset::source` is the path as given.
pub fn load_file(path: &Path) -> Result<Dataset, DataError> {
    load_file_with(path, &LoadOptions::default()).map(|l| l.dataset)
}

/// [`load_file`] with options for Mueller files (material label, skipping rows that are not
/// physical).
pub fn load_file_with(path: &Path, opts: &LoadOptions) -> Result<Loaded, DataError> {
    let source = path.display().to_string();
    let file = std::fs::File::open(path).map_err(|e| DataError::Io {
        path: source.clone(),
        source: e,
    })?;
    parse_records(Records::new(Input::Reader(Box::new(file)), &source), opts)
}

/// Validates a data file held in memory; `source` names it in messages.
pub fn parse_bytes(bytes: &[u8], source: &str) -> Result<Dataset, DataError> {
    parse_bytes_with(bytes, source, &LoadOptions::default()).map(|l| l.dataset)
}

/// [`parse_bytes`] with options for Mueller files.
pub fn parse_bytes_with(
    bytes: &[u8],
    source: &str,
    opts: &LoadOptions,
) -> Result<Loaded, DataError> {
    parse_records(Records::new(Input::Slice(bytes), source), opts)
}

/// Validates the records of a data file in either layout.
fn parse_records(mut reader: Records<'_>, opts: &LoadOptions) -> Result<Loaded, DataError> {
    let source = reader.source;
    let header = reader.header()?;
    if is_mueller_header(&header.names()) {
        return mueller::parse_rows(&mut reader, header.line, source, opts);
    }
    check_header(&header, source)?;
    reader.names = COLUMNS.iter().map(|c| c.to_string()).collect();

    let mut rows: Vec<Row> = Vec::new();
    let mut duplicates = Duplicates::default();
    let mut labels = Labels::default();
    while let Some(rec) = reader.next_record()? {
        let row = parse_row(&rec, source, &mut labels)?;
        duplicates.check(&rows, &row, source)?;
        rows.push(row);
    }
    if rows.is_empty() {
        return Err(no_data_rows(source, header.line));
    }
    Ok(Loaded {
        dataset: Dataset {
            source: source.to_string(),
            rows,
        },
        layout: Layout::Rows,
        skipped: Vec::new(),
    })
}

/// The measurements seen so far, for the duplicate check: each row's index in a table hashed by
/// the row's key (4 bytes a row; on a hash match the key is read back from the row).
pub(super) struct Duplicates {
    seen: HashTable<u32>,
    hash: fn(&RowKey) -> u64,
}

impl Default for Duplicates {
    fn default() -> Self {
        Duplicates {
            seen: HashTable::new(),
            hash: RowKey::hash64,
        }
    }
}

impl Duplicates {
    /// An error when `row` repeats a measurement of `rows` (the rows checked before it, `row`
    /// to be pushed next).
    pub(super) fn check(&mut self, rows: &[Row], row: &Row, source: &str) -> Result<(), DataError> {
        let key = RowKey::of(row);
        let hash = (self.hash)(&key);
        let at = |i: &u32| &rows[*i as usize];
        if let Some(first) = self.seen.find(hash, |i| RowKey::of(at(i)) == key) {
            let first = at(first).line;
            return Err(DataError::Invalid {
                file: source.to_string(),
                line: row.line,
                column: None,
                message: format!(
                    "duplicate row: line {first} and line {} have the same material, \
                     wavelength_um, polarization, theta_i_deg, theta_s_deg and phi_s_deg; \
                     each measurement must appear once (remove one of lines {first} and {})",
                    row.line, row.line
                ),
            });
        }
        let Ok(index) = u32::try_from(rows.len()) else {
            return Err(DataError::Invalid {
                file: source.to_string(),
                line: row.line,
                column: None,
                message: format!(
                    "more than {} rows; split the file (by material or wavelength)",
                    u32::MAX
                ),
            });
        };
        let hash_of = self.hash;
        self.seen
            .insert_unique(hash, index, |i| hash_of(&RowKey::of(at(i))));
        Ok(())
    }
}

/// Reads the three angle columns of a geometry file (a data file works too).
pub fn load_geometry_file(path: &Path) -> Result<Vec<GeometryRow>, DataError> {
    let source = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| DataError::Io {
        path: source.clone(),
        source: e,
    })?;
    parse_geometry_bytes(&bytes, &source)
}

/// Reads the columns `theta_i_deg`, `theta_s_deg` and `phi_s_deg` (by header name, in any
/// position; other columns are ignored), validated like data rows.
pub fn parse_geometry_bytes(bytes: &[u8], source: &str) -> Result<Vec<GeometryRow>, DataError> {
    const NEEDED: [&str; 3] = ["theta_i_deg", "theta_s_deg", "phi_s_deg"];
    let mut reader = Records::new(Input::Slice(bytes), source);
    let header = reader.header()?;
    let names = header.names();
    if is_mueller_header(&names) {
        let rows = mueller::parse_geometry(&mut reader, source)?;
        if rows.is_empty() {
            return Err(no_data_rows(source, header.line));
        }
        return Ok(rows);
    }
    reader.names.clone_from(&names);
    let mut idx = [0usize; 3];
    let mut missing: Vec<&str> = Vec::new();
    for (slot, want) in idx.iter_mut().zip(NEEDED) {
        let hits: Vec<usize> = names
            .iter()
            .enumerate()
            .filter(|(_, n)| n.as_str() == want)
            .map(|(i, _)| i)
            .collect();
        match hits.as_slice() {
            [i] => *slot = *i,
            [] => missing.push(want),
            [a, b, ..] => {
                return Err(DataError::Invalid {
                    file: source.to_string(),
                    line: header.line,
                    column: Some(want.to_string()),
                    message: format!(
                        "the header names column '{want}' twice (columns {} and {}); \
                         each column name must appear once",
                        a + 1,
                        b + 1
                    ),
                });
            }
        }
    }
    if !missing.is_empty() {
        return Err(DataError::Invalid {
            file: source.to_string(),
            line: header.line,
            column: None,
            message: format!(
                "the header lacks column{} {}; a geometry file needs a header naming \
                 theta_i_deg, theta_s_deg and phi_s_deg (in any order; other columns are \
                 ignored), found header: {}",
                if missing.len() == 1 { "" } else { "s" },
                missing
                    .iter()
                    .map(|m| format!("'{m}'"))
                    .collect::<Vec<_>>()
                    .join(", "),
                names.join(",")
            ),
        });
    }

    let mut out = Vec::new();
    while let Some(rec) = reader.next_record()? {
        if rec.fields.len() != names.len() {
            return Err(DataError::Invalid {
                file: source.to_string(),
                line: rec.line,
                column: None,
                message: format!(
                    "found {} column{}, expected {} as in the header ({})",
                    rec.fields.len(),
                    if rec.fields.len() == 1 { "" } else { "s" },
                    names.len(),
                    names.join(",")
                ),
            });
        }
        // Check the three columns in file order, so the first problem on the line is reported.
        let mut order: Vec<(usize, usize)> = idx.iter().copied().enumerate().collect();
        order.sort_by_key(|&(_, col)| col);
        let mut vals = [0.0f64; 3];
        for (which, col) in order {
            let text = field_str(&rec, col, NEEDED[which], source)?;
            let v = parse_number(text, NEEDED[which], rec.line, source)?;
            check_angle(NEEDED[which], text, v, rec.line, source)?;
            vals[which] = v;
        }
        let [theta_i_deg, theta_s_deg, phi_s_deg] = vals;
        out.push(GeometryRow {
            theta_i_deg,
            theta_s_deg,
            phi_s_deg,
            line: rec.line,
        });
    }
    if out.is_empty() {
        return Err(no_data_rows(source, header.line));
    }
    Ok(out)
}

/// The material labels seen so far: the rows of one material share one label.
#[derive(Default)]
struct Labels(HashSet<Arc<str>>);

impl Labels {
    fn get(&mut self, text: &str) -> Arc<str> {
        if let Some(label) = self.0.get(text) {
            return label.clone();
        }
        let label: Arc<str> = text.into();
        self.0.insert(label.clone());
        label
    }
}

/// Identity of a measurement, for the duplicate check (`-0` is folded into `0`).
#[derive(PartialEq, Eq, Hash)]
struct RowKey {
    material: Arc<str>,
    wavelength: u64,
    channel: Channel,
    theta_i: u64,
    theta_s: u64,
    phi_s: u64,
}

impl RowKey {
    /// The key's 64-bit hash (SipHash with fixed keys: the same in every run).
    fn hash64(&self) -> u64 {
        let mut h = std::collections::hash_map::DefaultHasher::new();
        std::hash::Hash::hash(self, &mut h);
        std::hash::Hasher::finish(&h)
    }

    fn of(r: &Row) -> Self {
        let bits = |x: f64| (x + 0.0).to_bits();
        RowKey {
            material: r.material.clone(),
            wavelength: bits(r.wavelength_um),
            channel: r.channel,
            theta_i: bits(r.theta_i_deg),
            theta_s: bits(r.theta_s_deg),
            phi_s: bits(r.phi_s_deg),
        }
    }
}

fn no_data_rows(source: &str, header_line: u64) -> DataError {
    DataError::Invalid {
        file: source.to_string(),
        line: header_line.saturating_add(1),
        column: None,
        message: "the file has a header but no data rows; add at least one measurement row \
                  after the header"
            .to_string(),
    }
}

fn check_header(header: &Rec, source: &str) -> Result<(), DataError> {
    let names = header.names();
    let found = names.join(",");
    let invalid = |column: Option<String>, message: String| DataError::Invalid {
        file: source.to_string(),
        line: header.line,
        column,
        message,
    };
    if names.first().is_some_and(|n| n == MUELLER_COLUMNS[0]) {
        let mismatch = match names
            .iter()
            .zip(MUELLER_COLUMNS)
            .position(|(got, want)| got != want)
        {
            Some(i) => format!(
                "column {} is '{}', expected '{}'",
                i + 1,
                names.get(i).map_or("", String::as_str),
                MUELLER_COLUMNS.get(i).unwrap_or(&"")
            ),
            None => format!(
                "it has {} columns, expected {}",
                names.len(),
                MUELLER_COLUMNS.len()
            ),
        };
        return Err(invalid(
            None,
            format!(
                "the header starts like NIST's Mueller layout but {mismatch}: expected \
                 '{}' (or our layout '{HEADER}'), found '{found}'",
                mueller::mueller_header()
            ),
        ));
    }
    if names.len() != COLUMNS.len() {
        let hint = if names
            .first()
            .is_some_and(|n| !COLUMNS.contains(&n.as_str()))
        {
            " (the first line must be the header)"
        } else {
            ""
        };
        return Err(invalid(
            None,
            format!(
                "the header has {} column{}, expected {}{hint}: expected header '{HEADER}', \
                 found '{found}'",
                names.len(),
                if names.len() == 1 { "" } else { "s" },
                COLUMNS.len()
            ),
        ));
    }
    let hint = if names.iter().all(|n| !COLUMNS.contains(&n.as_str())) {
        " (the first line must be the header)"
    } else {
        ""
    };
    for (i, (got, want)) in names.iter().zip(COLUMNS).enumerate() {
        if got != want {
            return Err(invalid(
                Some(want.to_string()),
                format!(
                    "header column {} is '{got}', expected '{want}'{hint}: the header must \
                     be exactly '{HEADER}' (found '{found}')",
                    i + 1
                ),
            ));
        }
    }
    Ok(())
}

fn parse_row(rec: &Rec, source: &str, labels: &mut Labels) -> Result<Row, DataError> {
    let line = rec.line;
    if rec.fields.len() != COLUMNS.len() {
        let n = rec.fields.len();
        let detail = if n < COLUMNS.len() {
            let missing = COLUMNS.get(n..).unwrap_or_default().join(", ");
            format!("missing {missing}")
        } else {
            format!("{} extra after brdf", n - COLUMNS.len())
        };
        return Err(DataError::Invalid {
            file: source.to_string(),
            line,
            column: None,
            message: format!(
                "found {n} column{}, expected {} ({detail}); each row must have the columns \
                 {HEADER}",
                if n == 1 { "" } else { "s" },
                COLUMNS.len()
            ),
        });
    }
    let invalid = |column: &str, message: String| DataError::Invalid {
        file: source.to_string(),
        line,
        column: Some(column.to_string()),
        message,
    };

    let material = field_str(rec, 0, "material", source)?;
    if material.is_empty() {
        return Err(invalid(
            "material",
            "material is empty; expected a non-empty label such as 'NIST PTFE'".to_string(),
        ));
    }

    let wl_text = field_str(rec, 1, "wavelength_um", source)?;
    let wavelength_um = parse_number(wl_text, "wavelength_um", line, source)?;
    if wavelength_um <= 0.0 {
        return Err(invalid(
            "wavelength_um",
            format!(
                "wavelength_um = {wl_text} is not positive; expected a wavelength > 0 in \
                 micrometres (e.g. 0.6328)"
            ),
        ));
    }

    let pol_text = field_str(rec, 2, "polarization", source)?;
    let channel: Channel =
        pol_text
            .parse()
            .map_err(|e: crate::model::channel::UnknownChannel| {
                invalid("polarization", e.to_string())
            })?;

    let mut angles = [0.0f64; 3];
    for (k, slot) in angles.iter_mut().enumerate() {
        let col = 3 + k;
        let name = COLUMNS.get(col).copied().unwrap_or("?");
        let text = field_str(rec, col, name, source)?;
        let v = parse_number(text, name, line, source)?;
        check_angle(name, text, v, line, source)?;
        *slot = v;
    }
    let [theta_i_deg, theta_s_deg, phi_s_deg] = angles;

    let brdf_text = field_str(rec, 6, "brdf", source)?;
    let brdf = parse_number(brdf_text, "brdf", line, source)?;
    if brdf <= 0.0 {
        return Err(invalid(
            "brdf",
            format!("brdf = {brdf_text} is not positive; expected a BRDF > 0 in sr^-1"),
        ));
    }

    Ok(Row {
        material: labels.get(material),
        wavelength_um,
        channel,
        theta_i_deg,
        theta_s_deg,
        phi_s_deg,
        brdf,
        line,
    })
}

/// Range checks shared by data rows and geometry rows (the value is already finite).
fn check_angle(name: &str, text: &str, v: f64, line: u64, source: &str) -> Result<(), DataError> {
    let message = match name {
        "theta_i_deg" if !(0.0..90.0).contains(&v) => Some(format!(
            "theta_i_deg = {text} is outside [0, 90); expected an incident polar angle with \
             0 <= theta_i_deg < 90"
        )),
        "theta_s_deg" if v.abs() >= 90.0 => Some(format!(
            "theta_s_deg = {text} is outside (-90, 90); expected a signed scatter polar angle \
             with |theta_s_deg| < 90 (> 0 on the specular side)"
        )),
        _ => None,
    };
    match message {
        Some(message) => Err(DataError::Invalid {
            file: source.to_string(),
            line,
            column: Some(name.to_string()),
            message,
        }),
        None => Ok(()),
    }
}

/// Parses a finite number from a (trimmed) field.
pub(super) fn parse_number(
    text: &str,
    column: &str,
    line: u64,
    source: &str,
) -> Result<f64, DataError> {
    let invalid = |message: String| DataError::Invalid {
        file: source.to_string(),
        line,
        column: Some(column.to_string()),
        message,
    };
    if text.is_empty() {
        return Err(invalid(format!(
            "{column} is empty; expected a finite number"
        )));
    }
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(invalid(format!(
            "'{text}' is not a finite number; expected a finite number (NaN and infinity are \
             not allowed)"
        ))),
        Err(_) => Err(invalid(format!(
            "'{text}' is not a number; expected a finite decimal number such as 12.5 or 1e-3"
        ))),
    }
}

/// Field `col` of a record as trimmed UTF-8 text.
pub(super) fn field_str<'a>(
    rec: &'a Rec,
    col: usize,
    name: &str,
    source: &str,
) -> Result<&'a str, DataError> {
    let raw = rec.fields.get(col).map(Vec::as_slice).unwrap_or_default();
    match std::str::from_utf8(raw) {
        Ok(s) => Ok(s.trim()),
        Err(e) => Err(DataError::Invalid {
            file: source.to_string(),
            line: rec.line,
            column: Some(name.to_string()),
            message: format!(
                "the field is not valid UTF-8 (invalid byte at offset {} of the field); the file \
                 must be UTF-8 text",
                e.valid_up_to()
            ),
        }),
    }
}

/// One non-blank record: its fields (raw bytes) and the 1-based line it starts on.
pub(super) struct Rec {
    pub(super) fields: Vec<Vec<u8>>,
    pub(super) line: u64,
}

impl Rec {
    /// The fields as trimmed text (for headers).
    fn names(&self) -> Vec<String> {
        self.fields
            .iter()
            .map(|f| String::from_utf8_lossy(f.trim_ascii()).into_owned())
            .collect()
    }
}

/// Record reader over a file's chunks (BOM stripped), with true line numbers and quote checks.
pub(super) struct Records<'a> {
    pub(super) source: &'a str,
    chunks: Chunks<'a>,
    chunk: Chunk,
    record: csv::ByteRecord,
    done: bool,
    /// Column names for messages, once the header is known.
    pub(super) names: Vec<String>,
}

/// The chunk being read: its csv reader (which owns the bytes), the offsets where its lines
/// start (the first is 0), and the number of lines before it.
struct Chunk {
    reader: csv::Reader<std::io::Cursor<Vec<u8>>>,
    line_starts: Vec<usize>,
    lines_before: u64,
}

impl Chunk {
    fn new(data: Vec<u8>, lines_before: u64) -> Self {
        let mut line_starts = vec![0usize];
        for (i, &b) in data.iter().enumerate() {
            match b {
                b'\n' => line_starts.push(i + 1),
                b'\r' if data.get(i + 1) != Some(&b'\n') => line_starts.push(i + 1),
                _ => {}
            }
        }
        let reader = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .from_reader(std::io::Cursor::new(data));
        Chunk {
            reader,
            line_starts,
            lines_before,
        }
    }

    fn data(&self) -> &[u8] {
        self.reader.get_ref().get_ref()
    }

    /// The number of lines before the next chunk (a start at the very end is the next's).
    fn lines_through(&self) -> u64 {
        let len = self.data().len();
        self.lines_before + self.line_starts.partition_point(|&s| s < len) as u64
    }
}

impl<'a> Records<'a> {
    fn new(input: Input<'a>, source: &'a str) -> Self {
        Records {
            source,
            chunks: Chunks::new(input),
            chunk: Chunk::new(Vec::new(), 0),
            record: csv::ByteRecord::new(),
            done: false,
            names: Vec::new(),
        }
    }

    /// Moves on to the next chunk; false at the end of the input.
    fn next_chunk(&mut self) -> Result<bool, DataError> {
        let data = self.chunks.next_chunk().map_err(|e| DataError::Io {
            path: self.source.to_string(),
            source: e,
        })?;
        let Some(data) = data else {
            return Ok(false);
        };
        self.chunk = Chunk::new(data, self.chunk.lines_through());
        Ok(true)
    }

    /// 1-based line holding byte offset `pos`.
    fn line_of(&self, pos: usize) -> u64 {
        self.chunk.lines_before + self.chunk.line_starts.partition_point(|&s| s <= pos) as u64
    }

    /// The header: the first non-blank record.
    fn header(&mut self) -> Result<Rec, DataError> {
        match self.next_record()? {
            Some(rec) => Ok(rec),
            None => Err(DataError::Invalid {
                file: self.source.to_string(),
                line: 1,
                column: None,
                message: format!(
                    "the file is empty; expected the header line '{HEADER}' followed by data rows"
                ),
            }),
        }
    }

    /// The next non-blank record, or `None` at the end of the file.
    pub(super) fn next_record(&mut self) -> Result<Option<Rec>, DataError> {
        loop {
            if self.done {
                return Ok(None);
            }
            let more = match self.chunk.reader.read_byte_record(&mut self.record) {
                Ok(more) => more,
                Err(e) => {
                    let pos = e
                        .position()
                        .map(|p| usize::try_from(p.byte()).unwrap_or(usize::MAX))
                        .unwrap_or(self.chunk.data().len());
                    self.done = true;
                    return Err(DataError::Invalid {
                        file: self.source.to_string(),
                        line: self.line_of(self.skip_breaks(pos)),
                        column: None,
                        message: format!("cannot parse the CSV record: {e}"),
                    });
                }
            };
            if !more {
                if !self.next_chunk()? {
                    self.done = true;
                    return Ok(None);
                }
                continue;
            }
            let pos = self
                .record
                .position()
                .map(|p| usize::try_from(p.byte()).unwrap_or(usize::MAX))
                .unwrap_or(0);
            let start = self.skip_breaks(pos);
            let line = self.line_of(start);

            // A whitespace-only line is blank.
            let blank =
                self.record.len() <= 1 && self.record.iter().all(|f| f.trim_ascii().is_empty());
            if blank {
                continue;
            }
            self.check_quotes(start, line)?;
            let fields: Vec<Vec<u8>> = self.record.iter().map(|f| f.to_vec()).collect();
            // Fallback: a field spanning lines (the line scan should already have caught it).
            if let Some(col) = fields
                .iter()
                .position(|f| f.contains(&b'\n') || f.contains(&b'\r'))
            {
                return Err(DataError::Invalid {
                    file: self.source.to_string(),
                    line,
                    column: self.names.get(col).cloned(),
                    message: "a quoted field runs past the end of the line (unterminated \
                              quote?); fields may not span lines: close the quote with \" on \
                              the same line"
                        .to_string(),
                });
            }
            return Ok(Some(Rec { fields, line }));
        }
    }

    /// First offset at or after `pos` that is not a line break (csv skips empty lines).
    fn skip_breaks(&self, mut pos: usize) -> usize {
        while let Some(b'\r' | b'\n') = self.chunk.data().get(pos) {
            pos += 1;
        }
        pos
    }

    /// Scans the line starting at `start` like the csv parser does; a quote still open at the
    /// end of the line is an error (fields may not span lines).
    fn check_quotes(&self, start: usize, line: u64) -> Result<(), DataError> {
        #[derive(Clone, Copy)]
        enum S {
            FieldStart,
            Unquoted,
            Quoted,
            QuoteInQuoted,
        }
        let mut state = S::FieldStart;
        let mut col = 0usize;
        let mut open_col = 0usize;
        let mut i = start;
        loop {
            let b = self.chunk.data().get(i).copied();
            let eol = matches!(b, None | Some(b'\n' | b'\r'));
            match (state, b) {
                (S::Quoted, _) if eol => {
                    let at_eof = b.is_none();
                    return Err(DataError::Invalid {
                        file: self.source.to_string(),
                        line,
                        column: self.names.get(open_col).cloned(),
                        message: format!(
                            "unterminated quote: the quoted field (column {}) opened on this \
                             line is not closed before the end of the {}; close it with a \
                             matching \" on the same line",
                            open_col + 1,
                            if at_eof { "file" } else { "line" }
                        ),
                    });
                }
                _ if eol => return Ok(()),
                (S::FieldStart, Some(b'"')) => {
                    open_col = col;
                    state = S::Quoted;
                }
                (S::FieldStart | S::Unquoted | S::QuoteInQuoted, Some(b',')) => {
                    col += 1;
                    state = S::FieldStart;
                }
                (S::FieldStart, _) | (S::Unquoted, _) => state = S::Unquoted,
                (S::Quoted, Some(b'"')) => state = S::QuoteInQuoted,
                (S::Quoted, _) => {}
                (S::QuoteInQuoted, Some(b'"')) => state = S::Quoted,
                (S::QuoteInQuoted, _) => state = S::Unquoted,
            }
            i += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(theta_s_deg: f64, line: u64) -> Row {
        Row {
            material: "paint".into(),
            wavelength_um: 0.633,
            channel: Channel::Pp,
            theta_i_deg: 30.0,
            theta_s_deg,
            phi_s_deg: 0.0,
            brdf: 0.1,
            line,
        }
    }

    /// Runs `check` over `rows` in order, as the loaders do; the first error's message.
    fn first_error(dups: &mut Duplicates, rows: &[Row]) -> Option<String> {
        for (i, r) in rows.iter().enumerate() {
            if let Err(e) = dups.check(&rows[..i], r, "t.csv") {
                return Some(e.to_string());
            }
        }
        None
    }

    #[test]
    fn rows_of_one_material_share_one_label() {
        let text = format!(
            "{HEADER}\nm,0.633,pp,30,10,0,0.1\nn,0.633,pp,30,10,0,0.1\nm,0.633,pp,30,20,0,0.1\n"
        );
        let ds = parse_bytes(text.as_bytes(), "t.csv").expect("valid");
        assert!(Arc::ptr_eq(&ds.rows[0].material, &ds.rows[2].material));
        assert!(!Arc::ptr_eq(&ds.rows[0].material, &ds.rows[1].material));
    }

    /// A CRLF file of several chunks whose first read ends between a '\r' and its '\n', with
    /// a bad BRDF on its last line: the error names that line.
    #[test]
    fn line_numbers_hold_across_chunks() {
        use super::super::chunks::CHUNK_BYTES;
        let header = format!("{HEADER}\r\n");
        let row = |k: usize| format!("m,0.633,pp,30,{:.5},0,0.1\r\n", 10.0 + k as f64 * 1e-5);
        let width = row(0).len();
        // Pads the first row's material so that a row's '\r' is the last byte of the first read.
        let pad = (CHUNK_BYTES + 1 - header.len()) % width;
        let n = 3 * CHUNK_BYTES / width;
        let mut text = header;
        text.push_str(&"m".repeat(pad));
        for k in 0..n {
            text.push_str(&row(k));
        }
        assert_eq!(text.as_bytes()[CHUNK_BYTES - 1], b'\r');
        text.push_str("m,0.633,pp,30,85,0,-1\r\n");
        match parse_bytes(text.as_bytes(), "t.csv") {
            Err(DataError::Invalid { line, .. }) => assert_eq!(line, n as u64 + 2),
            other => panic!("expected the bad BRDF's line, got {other:?}"),
        }
    }

    #[test]
    fn a_repeated_measurement_is_reported_with_both_lines() {
        let rows = [row(10.0, 2), row(20.0, 3), row(-0.0, 4), row(0.0, 5)];
        let e = first_error(&mut Duplicates::default(), &rows).expect("a duplicate");
        assert!(e.contains("line 4 and line 5"), "{e}");
        let distinct = [row(10.0, 2), row(20.0, 3)];
        assert_eq!(first_error(&mut Duplicates::default(), &distinct), None);
    }

    #[test]
    fn rows_whose_hashes_collide_are_told_apart_by_their_keys() {
        // Every key hashes alike: rows are told apart by their keys alone.
        let collide = |dups: Duplicates| Duplicates {
            hash: |_| 7,
            ..dups
        };
        let rows = [row(10.0, 2), row(20.0, 3), row(30.0, 4), row(20.0, 5)];
        let e = first_error(&mut collide(Duplicates::default()), &rows).expect("the repeat");
        assert!(e.contains("line 3 and line 5"), "{e}");
        let distinct = &rows[..3];
        assert_eq!(
            first_error(&mut collide(Duplicates::default()), distinct),
            None
        );
    }
}
