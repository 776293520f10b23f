//! Pictures to strokes: PNG or JPEG → grayscale → binary threshold (Otsu by default) → Canny
//! edges → thinned to one pixel → linked polylines ([`crate::trace`]), in pixel coordinates
//! (y down).

use image::GrayImage;

use crate::drawing::Point2;
use crate::trace::{EdgeMap, thin, trace};

/// How a picture becomes edges.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PictureOptions {
    /// The binary threshold (0–255); `None` chooses it by Otsu's method.
    pub threshold: Option<u8>,
    /// Canny's low hysteresis threshold on the gradient magnitude (default 50).
    pub canny_low: f32,
    /// Canny's high hysteresis threshold (default 100).
    pub canny_high: f32,
}

impl Default for PictureOptions {
    fn default() -> Self {
        Self {
            threshold: None,
            canny_low: 50.0,
            canny_high: 100.0,
        }
    }
}

/// Why a picture cannot be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PictureError {
    /// The file could not be opened or decoded.
    #[error("cannot read picture {path}: {source}")]
    Decode {
        /// The file.
        path: String,
        /// The decoder's error.
        source: image::ImageError,
    },
    /// Canny thresholds out of order, not positive or not finite.
    #[error("Canny thresholds must satisfy 0 < low <= high, got low {low}, high {high}")]
    Thresholds {
        /// Low.
        low: f32,
        /// High.
        high: f32,
    },
}

/// Reads a PNG or JPEG as 8-bit grayscale.
pub fn load_gray(path: &std::path::Path) -> Result<GrayImage, PictureError> {
    image::open(path)
        .map(|img| img.to_luma8())
        .map_err(|source| PictureError::Decode {
            path: path.display().to_string(),
            source,
        })
}

/// The binary image (0 or 255) and the threshold used.
pub fn binarize(gray: &GrayImage, threshold: Option<u8>) -> (GrayImage, u8) {
    let level = threshold.unwrap_or_else(|| imageproc::contrast::otsu_level(gray));
    let binary =
        imageproc::contrast::threshold(gray, level, imageproc::contrast::ThresholdType::Binary);
    (binary, level)
}

/// Strokes (pixel coordinates, y down) of a grayscale picture.
pub fn strokes(
    gray: &GrayImage,
    options: &PictureOptions,
) -> Result<Vec<Vec<Point2>>, PictureError> {
    let (low, high) = (options.canny_low, options.canny_high);
    // A low threshold of 0 marks every pixel as a weak edge, which imageproc 0.26's hysteresis
    // follows off the image border (a panic): it must be above 0.
    if !(low.is_finite() && high.is_finite() && 0.0 < low && low <= high) {
        return Err(PictureError::Thresholds { low, high });
    }
    let (binary, _) = binarize(gray, options.threshold);
    let edges = imageproc::edges::canny(&binary, low, high);
    let flags: Vec<bool> = edges.as_raw().iter().map(|&v| v > 0).collect();
    let (width, height) = (edges.width() as usize, edges.height() as usize);
    let thinned = thin(&EdgeMap {
        width,
        height,
        edges: &flags,
    });
    Ok(trace(&EdgeMap {
        width,
        height,
        edges: &thinned,
    }))
}
