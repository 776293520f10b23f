//! A calibrated board: what `urdraw calibrate board` prints with `--json FILE` and writes
//! with `--out board.toml`, which every draw and `paths` command takes as `--board
//! board.toml` (the touched surface: its plane and, from nine touches, its height map).

use std::path::Path;

use serde::{Deserialize, Serialize};
use urdraw_control::calibrate::Calibration;
use urdraw_control::plan::HeightMap;
use urdraw_kin::{Pose, Vec3};
use urdraw_robot::Board;

use crate::RecordError;

/// The largest board file read, bytes (a 400-point calibration is about 60 kB).
pub const MAX_BOARD_FILE_BYTES: u64 = 1 << 20;

/// A calibration as recorded. Vectors are in `base`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationRecord {
    /// The fitted plane's unit normal, toward the pen.
    pub normal: [f64; 3],
    /// Where the nominal board's normal through its implied surface's origin meets the
    /// plane, m.
    pub origin_m: [f64; 3],
    /// The plane's x axis (the nominal board's x, projected into it).
    pub x_axis: [f64; 3],
    /// The normal's angle from the nominal board's, degrees.
    pub tilt_deg: f64,
    /// The plane's distance from the nominal board's implied surface at its origin, along its
    /// normal, mm (positive toward the pen).
    pub offset_mm: f64,
    /// The largest distance of a touch from the plane, mm.
    pub flatness_mm: f64,
    /// The surface's height over the plane (nine touches or more).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height_map: Option<HeightMapRecord>,
    /// Every touch.
    pub points: Vec<TouchRecord>,
}

/// `height = c0 + c1 x + c2 y + c3 x² + c4 x y + c5 y²` over the plane's (x, y), m.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeightMapRecord {
    /// c0..c5.
    pub coefficients: [f64; 6],
}

/// One touch.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TouchRecord {
    /// The probe point on the nominal board, mm.
    pub board_xy_mm: [f64; 2],
    /// The surface point touched, m.
    pub xyz_m: [f64; 3],
}

fn array(v: &Vec3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

impl CalibrationRecord {
    /// The record of `c`.
    pub fn new(c: &Calibration) -> Self {
        let r = c.base_from_surface.rotation_matrix();
        Self {
            normal: array(&r.column(2).into_owned()),
            origin_m: array(&c.base_from_surface.translation()),
            x_axis: array(&r.column(0).into_owned()),
            tilt_deg: c.tilt_deg,
            offset_mm: c.offset_mm,
            flatness_mm: c.flatness_mm,
            height_map: c.height_map.map(|m| HeightMapRecord {
                coefficients: m.coefficients,
            }),
            points: c
                .touches
                .iter()
                .map(|t| TouchRecord {
                    board_xy_mm: [t.board_xy_m[0] * 1e3, t.board_xy_m[1] * 1e3],
                    xyz_m: array(&t.xyz_m),
                })
                .collect(),
        }
    }

    /// The record as `--json` writes it (pretty, without the final newline).
    pub fn to_json(&self) -> String {
        // A struct of plain fields always serializes.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// `board.toml`'s text.
    pub fn to_toml(&self) -> String {
        let body = toml::to_string(self).unwrap_or_default();
        format!(
            "# A board touched off by `urdraw calibrate board`: take it with `--board FILE.toml`.\n# Vectors in base, m; the height map over the plane's (x, y).\n{body}"
        )
    }

    /// A board file's text (`--board FILE.toml`), checked; errors name `path`.
    pub fn from_toml(text: &str, path: &Path) -> Result<Self, RecordError> {
        let error = |message: String| RecordError::Format {
            path: path.to_path_buf(),
            line: None,
            message,
        };
        if text.len() as u64 > MAX_BOARD_FILE_BYTES {
            return Err(error(format!(
                "{} bytes is over the limit of {MAX_BOARD_FILE_BYTES} for a board file",
                text.len()
            )));
        }
        let record: Self = toml::from_str(text).map_err(|e| error(e.message().to_string()))?;
        record.check().map_err(error)?;
        Ok(record)
    }

    fn check(&self) -> Result<(), String> {
        let finite = |name: &str, v: &[f64]| {
            v.iter()
                .all(|x| x.is_finite() && x.abs() < 1e3)
                .then_some(())
                .ok_or_else(|| {
                    format!("{name} holds a value that is not a finite number under 1000")
                })
        };
        finite("normal", &self.normal)?;
        finite("origin_m", &self.origin_m)?;
        finite("x_axis", &self.x_axis)?;
        if let Some(m) = &self.height_map {
            finite("height_map", &m.coefficients)?;
        }
        let (n, x) = (Vec3::from(self.normal), Vec3::from(self.x_axis));
        for (name, v) in [("normal", n), ("x_axis", x)] {
            if (v.norm() - 1.0).abs() > 1e-6 {
                return Err(format!("{name} is not a unit vector (length {})", v.norm()));
            }
        }
        if n.dot(&x).abs() > 1e-6 {
            return Err(format!(
                "x_axis is not perpendicular to normal (cosine {:.2e})",
                n.dot(&x)
            ));
        }
        Ok(())
    }

    /// The board a drawing on this surface uses, its pen pressed `press_m` into it: the
    /// plane moved `press_m` against its normal, and the height map over it.
    pub fn board(&self, press_m: f64) -> (Board, Option<HeightMap>) {
        let n = Vec3::from(self.normal).normalize();
        let x = Vec3::from(self.x_axis).normalize();
        let rotation =
            nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[
                x,
                n.cross(&x),
                n,
            ]));
        let board = Board {
            base_from_board: Pose::from_parts(Vec3::from(self.origin_m) - n * press_m, rotation),
        };
        let map = self.height_map.map(|m| HeightMap {
            coefficients: m.coefficients,
        });
        (board, map)
    }
}
