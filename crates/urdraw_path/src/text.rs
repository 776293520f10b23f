//! Single-stroke text from a Hershey font (`.jhf`, as Debian's `hershey-fonts-data` installs
//! under `/usr/share/hershey-fonts/`). One, `futural.jhf`, is built in ([`Font::builtin`]),
//! so text works on any machine; its licence and acknowledgements are in
//! `fonts/HERSHEY-NOTICE` beside this crate, as the licence asks.
//!
//! The format: one glyph per line, ASCII 32 upwards in line order; columns 0–4 a glyph
//! number (often a placeholder), 5–7 the count of coordinate pairs, then pairs of characters,
//! each coordinate `c − 'R'`. The first pair is the glyph's left and right extent (the
//! advance is `right − left`); `" R"` lifts the pen; y points down. Data: Dr. A. V. Hershey,
//! U.S. National Bureau of Standards; format: James Hurt, Cognition, Inc.

use crate::drawing::Point2;

/// The built-in font's name in messages.
pub const BUILTIN_FONT: &str = "built-in futural";

/// The built-in font's data: Hershey's Futura Light (`futural.jhf`, 3,498 bytes).
const FUTURAL: &str = include_str!("../fonts/futural.jhf");

/// One glyph.
#[derive(Clone, Debug, PartialEq)]
pub struct Glyph {
    /// Left extent (font units).
    pub left: i32,
    /// Right extent (font units).
    pub right: i32,
    /// Strokes in font units, y down, relative to the glyph's centre line.
    pub strokes: Vec<Vec<[i32; 2]>>,
}

/// A parsed Hershey font: glyphs for ASCII 32 upwards.
#[derive(Clone, Debug, PartialEq)]
pub struct Font {
    glyphs: Vec<Glyph>,
}

/// Why a font or a text cannot be used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TextError {
    /// The font file could not be read.
    #[error("cannot read Hershey font {path}: {source} (leave out --font for the built-in one)")]
    Io {
        /// The file.
        path: String,
        /// The error.
        source: std::io::Error,
    },
    /// A line of the font file is malformed.
    #[error("Hershey font {path}, line {line}: {message}")]
    Format {
        /// The file.
        path: String,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A character the font does not have.
    #[error("the font has no glyph for {ch:?} (it covers ASCII 32..{last})")]
    NoGlyph {
        /// The character.
        ch: char,
        /// The last code it covers.
        last: u32,
    },
}

/// The most characters a text may have by default.
pub const MAX_GLYPHS: usize = 5_000;

impl Font {
    /// Reads a `.jhf` file (`-`: standard input, at most 16 MB).
    pub fn load(path: &std::path::Path) -> Result<Font, TextError> {
        let io = |source| TextError::Io {
            path: path.display().to_string(),
            source,
        };
        let text = if crate::input::is_stdin(path) {
            let bytes = crate::input::read_stdin(16 << 20).map_err(io)?;
            String::from_utf8(bytes).map_err(|e| io(std::io::Error::other(e)))?
        } else {
            std::fs::read_to_string(path).map_err(io)?
        };
        Font::parse(&text, &path.display().to_string())
    }

    /// The built-in font (Hershey's `futural`, as Debian ships it).
    pub fn builtin() -> Font {
        // The built-in data parses (a unit test checks it); an empty font is never reached.
        Font::parse(FUTURAL, BUILTIN_FONT).unwrap_or(Font { glyphs: Vec::new() })
    }

    /// How many glyphs the font has.
    pub fn len(&self) -> usize {
        self.glyphs.len()
    }

    /// Whether the font has no glyph.
    pub fn is_empty(&self) -> bool {
        self.glyphs.is_empty()
    }

    /// Parses `.jhf` text; `name` is used in errors.
    pub fn parse(text: &str, name: &str) -> Result<Font, TextError> {
        let mut glyphs = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let err = |message: String| TextError::Format {
                path: name.to_string(),
                line: i + 1,
                message,
            };
            if line.trim().is_empty() {
                continue;
            }
            let bytes = line.as_bytes();
            if bytes.len() < 10 || !bytes.is_ascii() {
                return Err(err(format!(
                    "too short or not ASCII ({} bytes)",
                    bytes.len()
                )));
            }
            let count: usize = line[5..8]
                .trim()
                .parse()
                .map_err(|_| err(format!("vertex count `{}` is not a number", &line[5..8])))?;
            let pairs = &bytes[8..];
            if pairs.len() != 2 * count {
                return Err(err(format!(
                    "{count} pairs declared, {} characters follow",
                    pairs.len()
                )));
            }
            let value = |b: u8| i32::from(b) - i32::from(b'R');
            let (left, right) = (value(pairs[0]), value(pairs[1]));
            let mut strokes: Vec<Vec<[i32; 2]>> = vec![Vec::new()];
            for pair in pairs[2..].chunks(2) {
                if pair == b" R" {
                    strokes.push(Vec::new());
                } else if let Some(s) = strokes.last_mut() {
                    s.push([value(pair[0]), value(pair[1])]);
                }
            }
            strokes.retain(|s| !s.is_empty());
            glyphs.push(Glyph {
                left,
                right,
                strokes,
            });
        }
        if glyphs.is_empty() {
            return Err(TextError::Format {
                path: name.to_string(),
                line: 0,
                message: "no glyphs".into(),
            });
        }
        Ok(Font { glyphs })
    }

    /// The glyph of `ch`.
    pub fn glyph(&self, ch: char) -> Result<&Glyph, TextError> {
        let code = ch as u32;
        let last = 31 + self.glyphs.len() as u32;
        if code < 32 {
            return Err(TextError::NoGlyph { ch, last });
        }
        self.glyphs
            .get((code - 32) as usize)
            .ok_or(TextError::NoGlyph { ch, last })
    }

    /// The height of a capital letter (`H`), font units: what a text height means.
    pub fn cap_height(&self) -> Result<f64, TextError> {
        let ys = self
            .glyph('H')?
            .strokes
            .iter()
            .flatten()
            .map(|p| f64::from(p[1]));
        let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), y| {
            (lo.min(y), hi.max(y))
        });
        Ok(if hi > lo { hi - lo } else { 1.0 })
    }

    /// The strokes of `text` in font units (y down), lines separated by `\n` 32 units apart.
    pub fn layout(&self, text: &str) -> Result<Vec<Vec<Point2>>, TextError> {
        let mut out = Vec::new();
        for (row, line) in text.split('\n').enumerate() {
            let mut x = 0.0;
            let y0 = 32.0 * row as f64;
            for ch in line.chars() {
                let g = self.glyph(ch)?;
                for s in &g.strokes {
                    out.push(
                        s.iter()
                            .map(|p| [x + f64::from(p[0] - g.left), y0 + f64::from(p[1])])
                            .collect(),
                    );
                }
                x += f64::from(g.right - g.left);
            }
        }
        Ok(out)
    }
}
