//! Drawings for urdraw: strokes on a board from splines, pictures, SVG files and text.
//!
//! # Overview
//!
//! - [`drawing`]: [`drawing::Drawing`], a list of strokes (polylines), with the pen-plotter
//!   pipeline: fit into a rectangle keeping the aspect ratio, Ramer–Douglas–Peucker
//!   simplification, merging strokes whose ends meet, ordering to minimise pen-up travel
//!   (greedy nearest neighbour with reversal, 2-opt and Or-opt, then an iterated local search
//!   of kicks), decimation, vpype-style
//!   statistics; [`drawing::Pipeline`] runs them in order, and says why a drawing does not fit
//!   ([`drawing::FitError`]).
//! - [`spline`]: cubic B-splines (clamped, approximating) and interpolating splines in 3-D,
//!   sampled by arc length.
//! - [`trace`]: edge pixels linked into open polylines, each pixel in exactly one stroke.
//! - `svg` (feature `svg`): SVG files (paths, shapes, transforms) via usvg, curves flattened
//!   within a tolerance on the board (`svg::load_fitted`).
//! - [`text`]: single-stroke Hershey fonts (`.jhf`), laid out into strokes.
//! - `picture` (feature `image`): PNG/JPEG → grayscale → threshold (Otsu by default) →
//!   Canny → [`trace`].
//! - `tone` (feature `image`): a picture's darkness as hatching (bands of parallel lines,
//!   cross-hatched, joined into serpentines) or stippling (weighted Voronoi relaxation).
//!
//! # Example
//!
//! ```
//! use urdraw_path::drawing::Drawing;
//!
//! let square = vec![[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0], [0.0, 0.0]];
//! let line = vec![[20.0, 0.0], [30.0, 0.0]];
//! let drawing = Drawing::new(vec![line, square]).ordered([0.0, 0.0], 10);
//! assert_eq!(drawing.strokes[0][0], [0.0, 0.0]); // the square first: it starts at the origin
//! let fitted = drawing.fit_into(0.1, 0.1, 0.005, false).ok_or("empty")?;
//! assert!(fitted.stats(None).pen_down_length > 0.0);
//! # Ok::<(), &'static str>(())
//! ```
//!
//! ## Optional cargo features
//!
//! - `image`: pictures (PNG and JPEG decoding with `image`, Canny edges with `imageproc`).
//! - `svg`: SVG files with `usvg` (no fonts: `<text>` is skipped).
//!
//! ## Limitations
//!
//! - Ordering is heuristic (greedy, 2-opt, Or-opt, one kick a stroke); above 2,000 strokes
//!   2-opt only tries runs of up to 400 strokes.

pub mod drawing;
mod input;
mod order;
#[cfg(feature = "image")]
pub mod picture;
mod rings;
pub mod spline;
#[cfg(feature = "svg")]
pub mod svg;
pub mod text;
#[cfg(feature = "image")]
pub mod tone;
pub mod trace;
