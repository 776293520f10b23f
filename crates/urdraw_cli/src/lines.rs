//! Reading input line by line without trusting its lines to end: a stream without newlines
//! (`cat /dev/zero | urdraw fk --batch`) must not grow memory without bound.

use std::io::BufRead;

/// The longest input line read whole, bytes (1 MiB: a batch query is well under 1 kB).
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// What [`read_line`] found.
#[derive(Debug, PartialEq, Eq)]
pub enum Line {
    /// The input ended.
    End,
    /// A line, in the buffer (with its newline, if it had one).
    Whole,
    /// A line over [`MAX_LINE_BYTES`]: its first bytes are in the buffer, the rest was skipped.
    TooLong,
}

/// Reads the next line into `buf` (cleared first), at most [`MAX_LINE_BYTES`] of it.
pub fn read_line(reader: &mut impl BufRead, buf: &mut Vec<u8>) -> std::io::Result<Line> {
    buf.clear();
    let mut too_long = false;
    loop {
        let available = match reader.fill_buf() {
            Ok(bytes) => bytes,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        if available.is_empty() {
            return Ok(match (buf.is_empty() && !too_long, too_long) {
                (true, _) => Line::End,
                (_, true) => Line::TooLong,
                _ => Line::Whole,
            });
        }
        let newline = available.iter().position(|&b| b == b'\n');
        let take = newline.map_or(available.len(), |i| i + 1);
        if !too_long {
            let room = MAX_LINE_BYTES - buf.len();
            buf.extend_from_slice(&available[..take.min(room)]);
            too_long = take > room;
        }
        reader.consume(take);
        if newline.is_some() {
            return Ok(if too_long { Line::TooLong } else { Line::Whole });
        }
    }
}
