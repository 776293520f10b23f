//! Robot model files (TOML): a D-H table, optional TCP and limits (feature `toml`).

use serde::Deserialize;

use crate::KinError;
use crate::frame::{Pose, Tcp, Tool0};
use crate::math::Vec3;
use crate::model::{DhModel, JointLimits};

const PI: f64 = std::f64::consts::PI;

impl DhModel {
    /// Loads a model from TOML text:
    ///
    /// ```toml
    /// name = "my-ur5"            # optional
    /// [dh]
    /// a = [0, -0.425, -0.39225, 0, 0, 0]           # metres
    /// d = [0.089159, 0, 0, 0.10915, 0.09465, 0.0823]  # metres
    /// alpha = [1.570796326794897, 0, 0, 1.570796326794897, -1.570796326794897, 0]  # rad
    /// theta = [0, 0, 0, 0, 0, 0]  # optional joint offsets, rad
    /// [tcp]                       # optional: tool0 → TCP
    /// xyz = [0, -0.049, 0.12228]  # metres
    /// rpy = [0, 0, 0]             # rad, R = Rz(yaw)·Ry(pitch)·Rx(roll)
    /// [limits]                    # optional; default ±2π and π rad/s
    /// position_min = [-6.283185307179586, ...]   # rad
    /// position_max = [6.283185307179586, ...]    # rad
    /// speed_max = [3.14159, ...]                 # rad/s
    /// accel_max = [40, ...]                      # rad/s², the hardware's (default 40)
    /// ```
    ///
    /// Returns the model and the TCP if the file gives one. Errors name the key and line.
    pub fn from_toml_str(
        text: &str,
        source_name: &str,
    ) -> Result<(Self, Option<Pose<Tool0, Tcp>>), KinError> {
        let file: ModelFile = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| line_of(text, s.start));
            KinError::ModelFile {
                file: source_name.to_string(),
                line,
                message: e.message().trim().to_string(),
            }
        })?;
        let err_at = |span: std::ops::Range<usize>, message: String| KinError::ModelFile {
            file: source_name.to_string(),
            line: Some(line_of(text, span.start)),
            message,
        };
        let six = |key: &str, v: &toml::Spanned<Vec<f64>>| -> Result<[f64; 6], KinError> {
            let values = v.get_ref();
            let arr: [f64; 6] = values.as_slice().try_into().map_err(|_| {
                err_at(
                    v.span(),
                    format!("`{key}` needs 6 numbers, found {}", values.len()),
                )
            })?;
            if let Some(x) = arr.iter().find(|x| !x.is_finite()) {
                return Err(err_at(
                    v.span(),
                    format!("`{key}` has a non-finite value {x}"),
                ));
            }
            Ok(arr)
        };
        let three = |key: &str, v: &toml::Spanned<Vec<f64>>| -> Result<Vec3, KinError> {
            let values = v.get_ref();
            match values.as_slice() {
                [x, y, z] if values.iter().all(|x| x.is_finite()) => Ok(Vec3::new(*x, *y, *z)),
                [_, _, _] => Err(err_at(v.span(), format!("`{key}` has a non-finite value"))),
                _ => Err(err_at(
                    v.span(),
                    format!("`{key}` needs 3 numbers, found {}", values.len()),
                )),
            }
        };
        let a = six("dh.a", &file.dh.a)?;
        let d = six("dh.d", &file.dh.d)?;
        let alpha = six("dh.alpha", &file.dh.alpha)?;
        let theta = match &file.dh.theta {
            Some(t) => six("dh.theta", t)?,
            None => [0.0; 6],
        };
        let mut limits = JointLimits::ur([PI; 6]);
        if let Some(l) = &file.limits {
            if let Some(v) = &l.position_min {
                limits.position_min_rad = six("limits.position_min", v)?;
            }
            if let Some(v) = &l.position_max {
                limits.position_max_rad = six("limits.position_max", v)?;
            }
            if let Some(v) = &l.accel_max {
                limits.accel_max_rad_per_s2 = six("limits.accel_max", v)?;
            }
            if let Some(v) = &l.speed_max {
                limits.speed_max_rad_per_s = six("limits.speed_max", v)?;
            }
            if let Err(message) = limits.validate() {
                return Err(KinError::ModelFile {
                    file: source_name.to_string(),
                    line: None,
                    message: format!("[limits]: {message}"),
                });
            }
        }
        let tcp = match &file.tcp {
            None => None,
            Some(t) => {
                let xyz = three("tcp.xyz", &t.xyz)?;
                let rpy = match &t.rpy {
                    Some(r) => three("tcp.rpy", r)?,
                    None => Vec3::zeros(),
                };
                Some(Pose::from_parts(
                    xyz,
                    nalgebra::Rotation3::from_euler_angles(rpy.x, rpy.y, rpy.z),
                ))
            }
        };
        let name = file.name.unwrap_or_else(|| source_name.to_string());
        let model = Self::new(name, a, d, alpha, theta, limits)?;
        Ok((model, tcp))
    }
}

fn line_of(text: &str, byte_offset: usize) -> usize {
    text.as_bytes()
        .iter()
        .take(byte_offset)
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ModelFile {
    name: Option<String>,
    dh: DhSection,
    tcp: Option<TcpSection>,
    limits: Option<LimitsSection>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DhSection {
    a: toml::Spanned<Vec<f64>>,
    d: toml::Spanned<Vec<f64>>,
    alpha: toml::Spanned<Vec<f64>>,
    theta: Option<toml::Spanned<Vec<f64>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TcpSection {
    xyz: toml::Spanned<Vec<f64>>,
    rpy: Option<toml::Spanned<Vec<f64>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LimitsSection {
    position_min: Option<toml::Spanned<Vec<f64>>>,
    position_max: Option<toml::Spanned<Vec<f64>>>,
    speed_max: Option<toml::Spanned<Vec<f64>>>,
    accel_max: Option<toml::Spanned<Vec<f64>>>,
}
