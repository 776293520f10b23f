//! The surface the pen really meets, and the pen that meets it.
//!
//! A plan believes in a board: the plane through the taught points, where the pen tip is
//! *while it draws*, pressed into the surface by [`ContactSettings::press_m`]. The surface that plan
//! implies lies `press_m` above those points along the board normal ([`Surface::implied`]).
//! The world may differ: a [`SurfaceSpec`] (`--surface offset_mm=…,tilt_deg=…,bow_mm=…`)
//! places the true surface relative to the surface a *reference* board implies, and stays put
//! in the world whatever board a command then draws on.
//!
//! The pen is a spring-loaded holder ([`PenSpring`]): the tip meets the surface, the spring
//! compresses up to its travel, beyond which the pen is rigid ([`RIGID_N_PER_M`]: holder,
//! arm and board together) and the force climbs steeply. Ink is where the contact force is
//! at least [`INK_FORCE_N`]; above [`Contact::max_force_n`] the controller makes a
//! protective stop.
//!
//! # Example
//!
//! ```
//! use urdraw_robot::Board;
//! use urdraw_robot::contact::{Contact, PenSpring, Surface, SurfaceSpec};
//!
//! let board = Board::horizontal(0.1);
//! // The true surface 3 mm below the one the board implies.
//! let spec: SurfaceSpec = "offset_mm=-3".parse()?;
//! let surface = Surface::from_spec(&board, 0.001, &spec);
//! let contact = Contact::new(surface, PenSpring::default(), 20.0);
//! // The pen tip where the plan draws (1 mm into the surface it believes in) is 2 mm above
//! // the true surface: no force, no ink.
//! let tip = urdraw_kin::Point::xyz(0.0, 0.0, 0.1);
//! assert_eq!(contact.force_n(&tip), 0.0);
//! // 4 mm lower, it presses the spring 2 mm: 1 N.
//! let tip = urdraw_kin::Point::xyz(0.0, 0.0, 0.096);
//! assert!((contact.force_n(&tip) - 1.0).abs() < 1e-9);
//! # Ok::<(), urdraw_robot::contact::SpecError>(())
//! ```

use urdraw_kin::{Base, Board as BoardFrame, Point, Pose, Vec3};

use crate::Board;

/// The contact force at which the pen leaves ink, N.
pub const INK_FORCE_N: f64 = 0.2;

/// How far pen-down paths press into the surface the plan believes in, by default, m (1 mm).
pub const DEFAULT_PRESS_M: f64 = 0.001;

/// The default spring-loaded holder's travel, m (5 mm).
pub const DEFAULT_SPRING_TRAVEL_M: f64 = 0.005;

/// The default spring-loaded holder's stiffness, N/m (0.5 N/mm: 2.5 N fully compressed).
pub const DEFAULT_SPRING_N_PER_M: f64 = 500.0;

/// The stiffness of a rigid pen, and of a spring pen beyond its travel, N/m (100 N/mm:
/// holder, arm and board together).
pub const RIGID_N_PER_M: f64 = 100_000.0;

/// The contact force over which the controller makes a protective stop, by default, N.
pub const DEFAULT_MAX_CONTACT_FORCE_N: f64 = 20.0;

/// The bow's radius when a SPEC names none, m (100 mm).
pub const DEFAULT_BOW_RADIUS_M: f64 = 0.1;

/// Where the true surface is, relative to the surface a reference board implies: the
/// values of `--surface offset_mm=…,tilt_deg=…,tilt_axis_deg=…,bow_mm=…,bow_radius_mm=…`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceSpec {
    /// Along the board's normal, positive toward the pen, m.
    pub offset_m: f64,
    /// A right-handed rotation about an axis in the board plane through the board origin,
    /// rad.
    pub tilt_rad: f64,
    /// The tilt axis's angle from the board's x axis toward its y axis, rad.
    pub tilt_axis_rad: f64,
    /// How far the surface rises at the board origin: `bow·(1 − d²/R²)` at distance d in the
    /// plane, m.
    pub bow_m: f64,
    /// The bow's R, m.
    pub bow_radius_m: f64,
}

impl Default for SurfaceSpec {
    /// The implied surface itself.
    fn default() -> Self {
        Self {
            offset_m: 0.0,
            tilt_rad: 0.0,
            tilt_axis_rad: 0.0,
            bow_m: 0.0,
            bow_radius_m: DEFAULT_BOW_RADIUS_M,
        }
    }
}

/// Why a SPEC or a pen spring cannot be read.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct SpecError(String);

/// The largest offset or bow a SPEC may give, mm: beyond this nothing a pen meets is a board.
pub const MAX_SPEC_MM: f64 = 1000.0;

impl std::str::FromStr for SurfaceSpec {
    type Err = SpecError;

    /// `key=value` pairs separated by commas: `offset_mm`, `tilt_deg`, `tilt_axis_deg`,
    /// `bow_mm`, `bow_radius_mm`; each at most once.
    fn from_str(text: &str) -> Result<Self, SpecError> {
        let mut spec = SurfaceSpec::default();
        let mut seen: Vec<&str> = Vec::new();
        for pair in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (key, value) = pair.split_once('=').ok_or_else(|| {
                SpecError(format!(
                    "`{pair}` is not key=value (keys: offset_mm, tilt_deg, tilt_axis_deg, bow_mm, bow_radius_mm)"
                ))
            })?;
            let (key, value) = (key.trim(), value.trim());
            let v: f64 = value
                .parse()
                .ok()
                .filter(|v: &f64| v.is_finite())
                .ok_or_else(|| SpecError(format!("{key}: `{value}` is not a finite number")))?;
            if seen.contains(&key) {
                return Err(SpecError(format!("{key} is given twice")));
            }
            let within = |lo: f64, hi: f64, unit: &str| {
                if (lo..=hi).contains(&v) {
                    Ok(v)
                } else {
                    Err(SpecError(format!(
                        "{key} must be within {lo}–{hi} {unit}, got {value}"
                    )))
                }
            };
            match key {
                "offset_mm" => spec.offset_m = within(-MAX_SPEC_MM, MAX_SPEC_MM, "mm")? * 1e-3,
                "tilt_deg" => spec.tilt_rad = within(-45.0, 45.0, "°")?.to_radians(),
                "tilt_axis_deg" => spec.tilt_axis_rad = within(-360.0, 360.0, "°")?.to_radians(),
                "bow_mm" => spec.bow_m = within(-MAX_SPEC_MM, MAX_SPEC_MM, "mm")? * 1e-3,
                "bow_radius_mm" => spec.bow_radius_m = within(1.0, 1e4, "mm")? * 1e-3,
                _ => {
                    return Err(SpecError(format!(
                        "unknown key `{key}` (keys: offset_mm, tilt_deg, tilt_axis_deg, bow_mm, bow_radius_mm)"
                    )));
                }
            }
            seen.push(key);
        }
        Ok(spec)
    }
}

/// A surface in the world: a plane (its frame in `base`, z along its normal toward the pen)
/// and a bow over it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Surface {
    /// The plane's frame in `base`: origin on the plane, z its normal toward the pen.
    pub base_from_plane: Pose<Base, BoardFrame>,
    /// The bow's height at the plane's origin, m (0: flat).
    pub bow_m: f64,
    /// The bow's R, m.
    pub bow_radius_m: f64,
}

impl Surface {
    /// The surface `board` implies: its plane moved `press_m` along its normal (the board's
    /// points are where the tip is while it draws, pressed in by `press_m`).
    pub fn implied(board: &Board, press_m: f64) -> Self {
        Self::from_spec(board, press_m, &SurfaceSpec::default())
    }

    /// The surface `spec` places relative to the surface `reference` implies.
    pub fn from_spec(reference: &Board, press_m: f64, spec: &SurfaceSpec) -> Self {
        // (cos, sin, 0) is a unit vector.
        let axis = nalgebra::Unit::new_unchecked(Vec3::new(
            spec.tilt_axis_rad.cos(),
            spec.tilt_axis_rad.sin(),
            0.0,
        ));
        let tilt = nalgebra::Rotation3::from_axis_angle(&axis, spec.tilt_rad);
        let implied_from_plane: Pose<BoardFrame, BoardFrame> =
            Pose::from_parts(Vec3::new(0.0, 0.0, press_m + spec.offset_m), tilt);
        Self {
            base_from_plane: reference.base_from_board * implied_from_plane,
            bow_m: spec.bow_m,
            bow_radius_m: spec.bow_radius_m,
        }
    }

    /// The plane's normal in `base`, toward the pen.
    pub fn normal(&self) -> Vec3 {
        self.base_from_plane
            .rotation_matrix()
            .column(2)
            .into_owned()
    }

    /// How far `tip` is into the surface, m: positive when pressed in, negative above it
    /// (measured along the plane's normal from the bowed surface over the same plane point).
    pub fn penetration_m(&self, tip: &Point<Base>) -> f64 {
        let p = (self.base_from_plane.inverse() * *tip).coords;
        self.height_m(p.x, p.y) - p.z
    }

    /// The surface's height over the plane at plane coordinates (x, y), m.
    pub fn height_m(&self, x: f64, y: f64) -> f64 {
        if self.bow_m == 0.0 {
            return 0.0;
        }
        let r2 = self.bow_radius_m * self.bow_radius_m;
        self.bow_m * (1.0 - (x * x + y * y) / r2)
    }
}

/// The pen's compliance along its axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PenSpring {
    /// A spring-loaded holder: `travel_m` of spring at `n_per_m`, rigid beyond.
    Spring {
        /// How far the spring compresses before the holder is rigid, m.
        travel_m: f64,
        /// Its stiffness, N/m.
        n_per_m: f64,
    },
    /// A rigid pen: [`RIGID_N_PER_M`] from first contact.
    Rigid,
}

impl Default for PenSpring {
    /// 5 mm at 0.5 N/mm.
    fn default() -> Self {
        PenSpring::Spring {
            travel_m: DEFAULT_SPRING_TRAVEL_M,
            n_per_m: DEFAULT_SPRING_N_PER_M,
        }
    }
}

impl std::str::FromStr for PenSpring {
    type Err = SpecError;

    /// `TRAVEL_MM,N_PER_MM` (travel 0.1–100 mm, 0.001–100 N/mm) or `rigid`.
    fn from_str(text: &str) -> Result<Self, SpecError> {
        let text = text.trim();
        if text.eq_ignore_ascii_case("rigid") {
            return Ok(PenSpring::Rigid);
        }
        let numbers: Vec<&str> = text.split(',').map(str::trim).collect();
        let [travel, k] = numbers.as_slice() else {
            return Err(SpecError(format!(
                "`{text}` is not TRAVEL_MM,N_PER_MM (e.g. 5,0.5) or rigid"
            )));
        };
        let number = |s: &str, what: &str, lo: f64, hi: f64| {
            s.parse::<f64>()
                .ok()
                .filter(|v| (lo..=hi).contains(v))
                .ok_or_else(|| {
                    SpecError(format!(
                        "{what} must be a number within {lo}–{hi}, got `{s}`"
                    ))
                })
        };
        Ok(PenSpring::Spring {
            travel_m: number(travel, "the spring's travel (mm)", 0.1, 100.0)? * 1e-3,
            n_per_m: number(k, "the spring's stiffness (N/mm)", 0.001, 100.0)? * 1e3,
        })
    }
}

impl PenSpring {
    /// The force at `compression_m` of the tip into the surface, N (0 when not touching).
    pub fn force_n(&self, compression_m: f64) -> f64 {
        if compression_m <= 0.0 {
            return 0.0;
        }
        match *self {
            PenSpring::Rigid => RIGID_N_PER_M * compression_m,
            PenSpring::Spring { travel_m, n_per_m } => {
                if compression_m <= travel_m {
                    n_per_m * compression_m
                } else {
                    n_per_m * travel_m + RIGID_N_PER_M * (compression_m - travel_m)
                }
            }
        }
    }

    /// The compression that gives `force_n`, m (the inverse of [`PenSpring::force_n`]).
    pub fn compression_m(&self, force_n: f64) -> f64 {
        if force_n <= 0.0 {
            return 0.0;
        }
        match *self {
            PenSpring::Rigid => force_n / RIGID_N_PER_M,
            PenSpring::Spring { travel_m, n_per_m } => {
                let full = n_per_m * travel_m;
                if force_n <= full {
                    force_n / n_per_m
                } else {
                    travel_m + (force_n - full) / RIGID_N_PER_M
                }
            }
        }
    }
}

/// A surface, the pen that meets it and the force that stops the arm: what the simulator
/// computes the contact from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// The true surface.
    pub surface: Surface,
    /// The pen.
    pub pen: PenSpring,
    /// Over this contact force the controller makes a protective stop, N.
    pub max_force_n: f64,
}

impl Contact {
    /// `pen` on `surface`, stopping over `max_force_n`.
    pub fn new(surface: Surface, pen: PenSpring, max_force_n: f64) -> Self {
        Self {
            surface,
            pen,
            max_force_n,
        }
    }

    /// The contact force with the pen tip at `tip`, N, along the surface normal.
    pub fn force_n(&self, tip: &Point<Base>) -> f64 {
        self.pen.force_n(self.surface.penetration_m(tip))
    }
}

/// What a command is told about the world: `--surface` (with the board it is relative to),
/// `--press-mm`, `--pen-spring`, `--max-contact-force-n`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactSettings {
    /// Where the true surface is, relative to the reference board's implied surface (`None`:
    /// the surface the drawing's own board implies, so the plan meets it as it believes).
    pub spec: Option<SurfaceSpec>,
    /// How far pen-down paths press into the surface the plan believes in, m.
    pub press_m: f64,
    /// The pen.
    pub pen: PenSpring,
    /// The protective stop's contact force, N.
    pub max_force_n: f64,
}

impl Default for ContactSettings {
    /// The implied surface, 1 mm of press, the default spring, 20 N.
    fn default() -> Self {
        Self {
            spec: None,
            press_m: DEFAULT_PRESS_M,
            pen: PenSpring::default(),
            max_force_n: DEFAULT_MAX_CONTACT_FORCE_N,
        }
    }
}

impl ContactSettings {
    /// The contact of a drawing on `drawing_board`: without a SPEC the surface that board
    /// implies, with one the SPEC's surface relative to the one `reference` implies (it stays
    /// put whatever board the drawing uses).
    pub fn contact(&self, drawing_board: &Board, reference: &Board) -> Contact {
        let surface = match &self.spec {
            None => Surface::implied(drawing_board, self.press_m),
            Some(spec) => Surface::from_spec(reference, self.press_m, spec),
        };
        Contact::new(surface, self.pen, self.max_force_n)
    }
}
