//! A data file's bytes in chunks that end at line breaks, so that a large file is parsed without
//! being held whole. A chunk boundary never cuts a record: fields may not span lines (a quote
//! left open at the end of a line is an error).

use std::io::Read;

/// Bytes read at a time; a chunk ends after the last line break within them, and a line longer
/// than this grows its chunk until it ends.
pub(super) const CHUNK_BYTES: usize = 1 << 22;

const BOM: &[u8] = b"\xEF\xBB\xBF";

/// Where the bytes come from.
pub(super) enum Input<'a> {
    /// Bytes in memory (what is left of them).
    Slice(&'a [u8]),
    /// A file or other reader.
    Reader(Box<dyn Read + 'a>),
}

/// Chunks of an input, each ending after a line break (the last one at the end of the input),
/// with a leading byte order mark removed.
pub(super) struct Chunks<'a> {
    input: Input<'a>,
    /// Bytes after the last line break of the previous chunk.
    pending: Vec<u8>,
    eof: bool,
    started: bool,
}

impl<'a> Chunks<'a> {
    pub(super) fn new(input: Input<'a>) -> Self {
        Chunks {
            input,
            pending: Vec::new(),
            eof: false,
            started: false,
        }
    }

    /// The next chunk, or `None` at the end of the input.
    pub(super) fn next_chunk(&mut self) -> std::io::Result<Option<Vec<u8>>> {
        let mut buf = std::mem::take(&mut self.pending);
        loop {
            if !self.eof {
                self.read_more(&mut buf)?;
            }
            if !self.started && (self.eof || buf.len() >= BOM.len()) {
                self.started = true;
                if buf.starts_with(BOM) {
                    buf.drain(..BOM.len());
                }
            }
            if self.eof {
                return Ok((!buf.is_empty()).then_some(buf));
            }
            if let Some(end) = split_point(&buf) {
                self.pending = buf.split_off(end);
                return Ok(Some(buf));
            }
        }
    }

    /// Appends up to CHUNK_BYTES more bytes to `buf`; sets `eof` when the input ends.
    fn read_more(&mut self, buf: &mut Vec<u8>) -> std::io::Result<()> {
        let want = buf.len() + CHUNK_BYTES;
        match &mut self.input {
            Input::Slice(rest) => {
                let n = CHUNK_BYTES.min(rest.len());
                buf.extend_from_slice(&rest[..n]);
                *rest = &rest[n..];
                self.eof = rest.is_empty();
            }
            Input::Reader(r) => {
                buf.reserve(CHUNK_BYTES);
                while buf.len() < want {
                    let n = r
                        .by_ref()
                        .take((want - buf.len()) as u64)
                        .read_to_end(buf)?;
                    if n == 0 {
                        self.eof = true;
                        break;
                    }
                }
            }
        }
        Ok(())
    }
}

/// Where a chunk of `buf` may end: after its last line break. A final '\r' may be the first half
/// of "\r\n", so it does not count until the next byte is known.
fn split_point(buf: &[u8]) -> Option<usize> {
    let scan = if buf.last() == Some(&b'\r') {
        buf.len() - 1
    } else {
        buf.len()
    };
    buf[..scan]
        .iter()
        .rposition(|&b| b == b'\n' || b == b'\r')
        .map(|p| p + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn all_chunks(input: Input<'_>) -> Vec<Vec<u8>> {
        let mut chunks = Chunks::new(input);
        let mut out = Vec::new();
        while let Some(c) = chunks.next_chunk().expect("in memory") {
            out.push(c);
        }
        out
    }

    /// CRLF lines after a BOM, the first read ending between the first line's '\r' and '\n',
    /// then lines of about a third of a chunk, and a last line without a break.
    fn text() -> Vec<u8> {
        let mut out = BOM.to_vec();
        out.extend(vec![b'a'; CHUNK_BYTES - 1 - BOM.len()]);
        out.extend_from_slice(b"\r\n");
        assert_eq!(out[CHUNK_BYTES - 1], b'\r');
        for k in 0..10u8 {
            out.extend(vec![b'b' + k; CHUNK_BYTES / 3 + usize::from(k)]);
            out.extend_from_slice(b"\r\n");
        }
        out.extend_from_slice(b"last line without a break");
        out
    }

    #[test]
    fn chunks_end_at_line_breaks_and_give_back_the_input() {
        let text = text();
        for input in [
            Input::Slice(&text),
            Input::Reader(Box::new(std::io::Cursor::new(text.clone()))),
        ] {
            let chunks = all_chunks(input);
            assert!(chunks.len() > 2, "{} chunks", chunks.len());
            for c in &chunks[..chunks.len() - 1] {
                assert!(c.ends_with(b"\r\n"), "a chunk cut a line or a CRLF");
            }
            assert_eq!(chunks.concat(), text[BOM.len()..].to_vec());
        }
    }

    #[test]
    fn a_line_longer_than_a_chunk_stays_whole() {
        let mut text = vec![b'x'; 2 * CHUNK_BYTES + 5];
        text.push(b'\n');
        text.extend(b"short\n".repeat(CHUNK_BYTES / 2));
        let chunks = all_chunks(Input::Slice(&text));
        assert!(chunks.len() > 1);
        assert!(chunks[0].len() > 2 * CHUNK_BYTES + 5 && chunks[0].ends_with(b"\n"));
        assert_eq!(chunks.concat(), text);
    }

    #[test]
    fn an_empty_input_has_no_chunks() {
        assert!(all_chunks(Input::Slice(b"")).is_empty());
        assert!(all_chunks(Input::Slice(BOM)).is_empty());
    }
}
