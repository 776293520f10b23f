//! Robot models are data: standard Denavit–Hartenberg tables (SPEC §2), joint limits, and the
//! built-in Universal Robots family.
//!
//! The nominal D-H numbers are the ones Universal Robots publishes in its "DH parameters for
//! calculations of kinematics and dynamics" article, as carried by the ur-analytic-ik package
//! and (for nine of them, with the same numbers) ROS-Industrial's `ur_kinematics`; they are
//! reproduced in SPEC §2. A real controller also carries a per-robot calibration; such a model,
//! or any custom one, is loaded from TOML with `DhModel::from_toml_str` (feature `toml`).

use std::fmt;
use std::str::FromStr;

use crate::KinError;
use crate::frame::{Pose, Tcp, Tool0};
use crate::math::{JointVector, TAU, Vec3};

const HALF_PI: f64 = std::f64::consts::FRAC_PI_2;
const PI: f64 = std::f64::consts::PI;

/// The link twists shared by every UR model, radians.
pub const UR_ALPHA_RAD: [f64; 6] = [HALF_PI, 0.0, 0.0, HALF_PI, -HALF_PI, 0.0];

/// Joint position and speed limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits {
    /// Lower position limit of each joint, rad.
    pub position_min_rad: [f64; 6],
    /// Upper position limit of each joint, rad.
    pub position_max_rad: [f64; 6],
    /// Largest joint speed the hardware allows, rad/s (always positive).
    pub speed_max_rad_per_s: [f64; 6],
    /// Largest joint acceleration the hardware allows, rad/s² (always positive). Universal
    /// Robots publishes none; the default, [`UR_ACCEL_MAX_RAD_PER_S2`], is the ceiling UR's
    /// own client libraries clamp to. A simulator refuses commands that imply more.
    pub accel_max_rad_per_s2: [f64; 6],
}

/// The default hardware joint acceleration limit, rad/s²: 40, the ceiling ur_rtde clamps every
/// joint acceleration to (`UR_JOINT_ACCELERATION_MAX` in its `rtde_control_interface.h`).
/// Universal Robots publishes no joint acceleration limit; ROS descriptions carry 180°/s² as
/// a placeholder. urdraw's *working* default is URScript `movej`'s 1.4 rad/s².
pub const UR_ACCEL_MAX_RAD_PER_S2: f64 = 40.0;

impl JointLimits {
    /// `±2π` on every joint (every UR arm), with the given speed limits and
    /// [`UR_ACCEL_MAX_RAD_PER_S2`].
    pub fn ur(speed_max_rad_per_s: [f64; 6]) -> Self {
        Self {
            position_min_rad: [-TAU; 6],
            position_max_rad: [TAU; 6],
            speed_max_rad_per_s,
            accel_max_rad_per_s2: [UR_ACCEL_MAX_RAD_PER_S2; 6],
        }
    }

    /// Whether every joint of `q` lies within its position limits (inclusive).
    pub fn contains(&self, q: &JointVector) -> bool {
        (0..6).all(|i| q[i] >= self.position_min_rad[i] && q[i] <= self.position_max_rad[i])
    }

    /// The first joint outside its position limits, as `(joint index 0..6, value rad)`.
    pub fn first_violation(&self, q: &JointVector) -> Option<(usize, f64)> {
        (0..6)
            .find(|&i| !(q[i] >= self.position_min_rad[i] && q[i] <= self.position_max_rad[i]))
            .map(|i| (i, q[i]))
    }

    pub(crate) fn validate(&self) -> Result<(), String> {
        for i in 0..6 {
            let (lo, hi) = (self.position_min_rad[i], self.position_max_rad[i]);
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(format!(
                    "joint {} position limits [{lo}, {hi}] rad are not an interval",
                    i + 1
                ));
            }
            let v = self.speed_max_rad_per_s[i];
            if !(v.is_finite() && v > 0.0) {
                return Err(format!(
                    "joint {} speed limit {v} rad/s is not positive",
                    i + 1
                ));
            }
            let a = self.accel_max_rad_per_s2[i];
            if !(a.is_finite() && a > 0.0) {
                return Err(format!(
                    "joint {} acceleration limit {a} rad/s² is not positive",
                    i + 1
                ));
            }
        }
        Ok(())
    }
}

/// How the chain is laid out, which decides the FK, Jacobian and IK algorithms.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Structure {
    /// The UR layout exactly: `alpha = [π/2, 0, 0, π/2, −π/2, 0]`, `a1 = a4 = a5 = a6 = 0`,
    /// `d2 = d3 = 0`, no joint offsets. Closed-form FK, Jacobian and IK.
    Ur,
    /// Any other D-H table (a calibrated robot, a custom arm). FK and Jacobians by the general
    /// chain; IK by the closed form of the nearest UR layout refined with Newton's method.
    General,
}

/// A six-joint arm described by standard D-H parameters (SPEC §2), with its joint limits.
///
/// `A_i = Rz(θ_i + offset_i) · Tz(d_i) · Tx(a_i) · Rx(α_i)` and
/// `T_base_tool0 = A_1 ⋯ A_6`. Immutable once built; [`DhModel::new`] validates it.
#[derive(Clone, Debug, PartialEq)]
pub struct DhModel {
    name: String,
    a_m: [f64; 6],
    d_m: [f64; 6],
    alpha_rad: [f64; 6],
    theta_offset_rad: [f64; 6],
    limits: JointLimits,
    structure: Structure,
}

impl DhModel {
    /// A model from its D-H table (metres, radians) and limits. Every number must be finite,
    /// limits must be intervals, speed limits positive.
    pub fn new(
        name: impl Into<String>,
        a_m: [f64; 6],
        d_m: [f64; 6],
        alpha_rad: [f64; 6],
        theta_offset_rad: [f64; 6],
        limits: JointLimits,
    ) -> Result<Self, KinError> {
        let name = name.into();
        let invalid = |message: String| KinError::InvalidModel {
            model: name.clone(),
            message,
        };
        for (key, values) in [
            ("a", &a_m),
            ("d", &d_m),
            ("alpha", &alpha_rad),
            ("theta", &theta_offset_rad),
        ] {
            if let Some(i) = values.iter().position(|v| !v.is_finite()) {
                return Err(invalid(format!(
                    "{key}[{i}] = {} is not a finite number",
                    values[i]
                )));
            }
        }
        limits.validate().map_err(invalid)?;
        let structure = if alpha_rad == UR_ALPHA_RAD
            && [a_m[0], a_m[3], a_m[4], a_m[5], d_m[1], d_m[2]] == [0.0; 6]
            && theta_offset_rad == [0.0; 6]
            && a_m[1] != 0.0
            && a_m[2] != 0.0
        {
            Structure::Ur
        } else {
            Structure::General
        };
        Ok(Self {
            name,
            a_m,
            d_m,
            alpha_rad,
            theta_offset_rad,
            limits,
            structure,
        })
    }

    /// A built-in Universal Robots model.
    pub fn ur(model: UrModel) -> Self {
        let [d1, a2, a3, d4, d5, d6] = model.dh_numbers();
        Self {
            name: model.name().to_string(),
            a_m: [0.0, a2, a3, 0.0, 0.0, 0.0],
            d_m: [d1, 0.0, 0.0, d4, d5, d6],
            alpha_rad: UR_ALPHA_RAD,
            theta_offset_rad: [0.0; 6],
            limits: JointLimits::ur(model.speed_max_rad_per_s()),
            structure: Structure::Ur,
        }
    }

    /// The UR5 (CB3), urdraw's default arm.
    pub fn ur5() -> Self {
        Self::ur(UrModel::Ur5)
    }

    /// The model's name (`ur5`, or the name given in a model file).
    pub fn name(&self) -> &str {
        &self.name
    }
    /// D-H `a_i`, metres.
    pub fn a_m(&self) -> &[f64; 6] {
        &self.a_m
    }
    /// D-H `d_i`, metres.
    pub fn d_m(&self) -> &[f64; 6] {
        &self.d_m
    }
    /// D-H `α_i`, radians.
    pub fn alpha_rad(&self) -> &[f64; 6] {
        &self.alpha_rad
    }
    /// Joint offsets added to `θ_i`, radians (zero for the nominal UR models).
    pub fn theta_offset_rad(&self) -> &[f64; 6] {
        &self.theta_offset_rad
    }
    /// The joint limits.
    pub fn limits(&self) -> &JointLimits {
        &self.limits
    }
    /// The chain layout.
    pub fn structure(&self) -> Structure {
        self.structure
    }

    /// The same model with other joint limits.
    pub fn with_limits(&self, limits: JointLimits) -> Result<Self, KinError> {
        limits
            .validate()
            .map_err(|message| KinError::InvalidModel {
                model: self.name.clone(),
                message,
            })?;
        Ok(Self {
            limits,
            ..self.clone()
        })
    }

    /// The UR-layout model nearest to this one (the entries that the UR layout fixes are
    /// dropped). Equal to `self` for a [`Structure::Ur`] model.
    pub fn nominal_ur(&self) -> Self {
        Self {
            name: self.name.clone(),
            a_m: [0.0, self.a_m[1], self.a_m[2], 0.0, 0.0, 0.0],
            d_m: [self.d_m[0], 0.0, 0.0, self.d_m[3], self.d_m[4], self.d_m[5]],
            alpha_rad: UR_ALPHA_RAD,
            theta_offset_rad: [0.0; 6],
            limits: self.limits,
            structure: Structure::Ur,
        }
    }

    /// The largest distance from the base axis the flange can reach, metres (a bound used to
    /// turn joint motion into Cartesian motion).
    pub fn reach_m(&self) -> f64 {
        self.a_m.iter().map(|a| a.abs()).sum::<f64>()
            + self.d_m.iter().skip(1).map(|d| d.abs()).sum::<f64>()
    }
}

macro_rules! ur_models {
    ($($(#[$doc:meta])* $variant:ident $name:literal [$($alias:literal),*]
       dh = $dh:expr, speed = $speed:expr;)*) => {
        /// The built-in Universal Robots models (SPEC §2).
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        #[non_exhaustive]
        pub enum UrModel {
            $($(#[$doc])* $variant,)*
        }

        impl UrModel {
            /// Every built-in model.
            pub const ALL: &'static [UrModel] = &[$(UrModel::$variant),*];

            /// The model's name as the CLI spells it (`ur5`, `ur10e`, …).
            pub fn name(self) -> &'static str {
                match self { $(UrModel::$variant => $name,)* }
            }

            /// `[d1, a2, a3, d4, d5, d6]`, metres: Universal Robots' nominal numbers.
            pub fn dh_numbers(self) -> [f64; 6] {
                match self { $(UrModel::$variant => $dh,)* }
            }

            /// The hardware's largest joint speeds, rad/s, from Universal Robots' data sheets
            /// (check your robot's; urdraw's default working limit is lower).
            pub fn speed_max_rad_per_s(self) -> [f64; 6] {
                match self { $(UrModel::$variant => $speed,)* }
            }
        }

        impl FromStr for UrModel {
            type Err = KinError;
            fn from_str(s: &str) -> Result<Self, KinError> {
                let key = s.to_ascii_lowercase().replace(['-', '_', ' '], "");
                match key.as_str() {
                    $($name $(| $alias)* => Ok(UrModel::$variant),)*
                    _ => Err(KinError::UnknownModel { name: s.to_string() }),
                }
            }
        }
    };
}

const S180: f64 = PI;
const S120: f64 = 2.0 * PI / 3.0;
const S150: f64 = 5.0 * PI / 6.0;
const S210: f64 = 7.0 * PI / 6.0;
const S360: f64 = TAU;

ur_models! {
    /// UR3 (CB3).
    Ur3 "ur3" [] dh = [0.1519, -0.24365, -0.21325, 0.11235, 0.08535, 0.0819],
        speed = [S180, S180, S180, S360, S360, S360];
    /// UR3e.
    Ur3e "ur3e" [] dh = [0.15185, -0.24355, -0.2132, 0.13105, 0.08535, 0.0921],
        speed = [S180, S180, S180, S360, S360, S360];
    /// UR5 (CB3), urdraw's default.
    Ur5 "ur5" [] dh = [0.089159, -0.425, -0.39225, 0.10915, 0.09465, 0.0823],
        speed = [S180; 6];
    /// UR5e (and UR7e, which shares its kinematics).
    Ur5e "ur5e" ["ur7e"] dh = [0.1625, -0.425, -0.3922, 0.1333, 0.0997, 0.0996],
        speed = [S180; 6];
    /// UR8 Long.
    Ur8Long "ur8long" ["ur8"] dh = [0.2186, -0.8989, -0.7149, 0.1824, 0.1361, 0.1434],
        speed = [S120, S120, S150, S210, S210, S210];
    /// UR10 (CB3).
    Ur10 "ur10" [] dh = [0.1273, -0.612, -0.5723, 0.163941, 0.1157, 0.0922],
        speed = [S120, S120, S180, S180, S180, S180];
    /// UR10e (and UR12e, which shares its kinematics).
    Ur10e "ur10e" ["ur12e"] dh = [0.1807, -0.6127, -0.57155, 0.17415, 0.11985, 0.11655],
        speed = [S120, S120, S180, S180, S180, S180];
    /// UR15.
    Ur15 "ur15" [] dh = [0.2186, -0.6475, -0.5164, 0.1824, 0.1361, 0.1434],
        speed = [S120, S120, S150, S210, S210, S210];
    /// UR16e.
    Ur16e "ur16e" [] dh = [0.1807, -0.4784, -0.36, 0.17415, 0.11985, 0.11655],
        speed = [S120, S120, S180, S180, S180, S180];
    /// UR18.
    Ur18 "ur18" [] dh = [0.2186, -0.475, -0.3389, 0.1824, 0.1361, 0.1434],
        speed = [S120, S120, S150, S210, S210, S210];
    /// UR20.
    Ur20 "ur20" [] dh = [0.2363, -0.8620, -0.7287, 0.2010, 0.1593, 0.1543],
        speed = [S120, S120, S150, S210, S210, S210];
    /// UR30.
    Ur30 "ur30" [] dh = [0.2363, -0.6370, -0.5037, 0.2010, 0.1593, 0.1543],
        speed = [S120, S120, S150, S210, S210, S210];
}

impl fmt::Display for UrModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The pen of SPEC §1: rotation identity, translation `[0, −0.049, 0.12228]` m in `tool0`.
pub fn tool0_from_pen() -> Pose<Tool0, Tcp> {
    Pose::from_parts(
        Vec3::new(0.0, -0.049, 0.12228),
        nalgebra::Rotation3::identity(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_model_has_ur_structure_and_parses_by_name() {
        for &m in UrModel::ALL {
            let model = DhModel::ur(m);
            assert_eq!(model.structure(), Structure::Ur, "{m}");
            assert_eq!(m.name().parse::<UrModel>().ok(), Some(m));
            let rebuilt = DhModel::new(
                m.name(),
                *model.a_m(),
                *model.d_m(),
                *model.alpha_rad(),
                [0.0; 6],
                *model.limits(),
            )
            .expect("a built-in model's numbers are valid");
            assert_eq!(rebuilt, model);
        }
        assert_eq!("UR5e".parse::<UrModel>().ok(), Some(UrModel::Ur5e));
        assert_eq!("ur7e".parse::<UrModel>().ok(), Some(UrModel::Ur5e));
        assert!("ur6".parse::<UrModel>().is_err());
    }

    #[test]
    #[cfg(feature = "toml")]
    fn toml_model_round_trips_and_errors_name_key_and_line() {
        let text = "name = \"cal\"\n[dh]\na = [0, -0.425, -0.39225, 0, 0, 0]\n\
                    d = [0.089159, 0, 0, 0.10915, 0.09465, 0.0823]\n\
                    alpha = [1.5707963267948966, 0, 0, 1.5707963267948966, -1.5707963267948966, 0]\n\
                    [tcp]\nxyz = [0, -0.049, 0.12228]\n";
        let (model, tcp) = DhModel::from_toml_str(text, "cal.toml").expect("valid file");
        assert_eq!(model.structure(), Structure::Ur);
        assert_eq!(model.a_m(), DhModel::ur5().a_m());
        assert_eq!(
            tcp.expect("[tcp]").translation(),
            tool0_from_pen().translation()
        );

        let bad = text.replace("d = [0.089159, 0, 0,", "d = [0.089159, 0,");
        let err = DhModel::from_toml_str(&bad, "cal.toml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("dh.d") && err.contains("line 4"), "{err}");

        let bad = text.replace("[tcp]", "[tcp]\ncolour = 3");
        let err = DhModel::from_toml_str(&bad, "cal.toml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("colour") && err.contains("line 7"), "{err}");

        let err = DhModel::from_toml_str("[dh]\na = [1]\n", "x.toml").unwrap_err();
        assert!(err.to_string().contains("x.toml"), "{err}");
    }
}
