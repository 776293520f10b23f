//! The surface, the pen's spring and the contact force: SPECs read back, forces inverted.

use urdraw_kin::Point;
use urdraw_robot::Board;
use urdraw_robot::contact::{PenSpring, Surface, SurfaceSpec};

#[test]
fn spec_parses_and_refuses_with_the_value() {
    let s: SurfaceSpec = "offset_mm=-3, tilt_deg=1,tilt_axis_deg=90,bow_mm=1.5,bow_radius_mm=80"
        .parse()
        .unwrap();
    assert!((s.offset_m + 0.003).abs() < 1e-15);
    assert!((s.tilt_rad - 1f64.to_radians()).abs() < 1e-15);
    assert!((s.bow_radius_m - 0.08).abs() < 1e-15);
    for (bad, needle) in [
        ("offset=1", "unknown key `offset`"),
        ("offset_mm", "not key=value"),
        ("tilt_deg=x", "`x` is not a finite number"),
        ("tilt_deg=90", "tilt_deg must be within -45–45 °, got 90"),
        ("bow_mm=1,bow_mm=2", "bow_mm is given twice"),
    ] {
        let e = bad.parse::<SurfaceSpec>().unwrap_err().to_string();
        assert!(e.contains(needle), "{bad}: {e}");
    }
    assert_eq!("".parse::<SurfaceSpec>().unwrap(), SurfaceSpec::default());
}

#[test]
fn springs_parse_and_invert() {
    assert_eq!("rigid".parse::<PenSpring>().unwrap(), PenSpring::Rigid);
    let p: PenSpring = "5,0.5".parse().unwrap();
    assert_eq!(p, PenSpring::default());
    assert!("5".parse::<PenSpring>().is_err());
    assert!("0,1".parse::<PenSpring>().is_err());
    for f in [0.1, 1.0, 2.5, 3.0, 30.0] {
        for pen in [p, PenSpring::Rigid] {
            assert!((pen.force_n(pen.compression_m(f)) - f).abs() < 1e-9);
        }
    }
    // Fully compressed: 2.5 N; 1 mm beyond: 102.5 N.
    assert!((p.force_n(0.005) - 2.5).abs() < 1e-12);
    assert!((p.force_n(0.006) - 102.5).abs() < 1e-9);
}

#[test]
fn tilt_turns_the_normal_about_its_axis() {
    let board = Board::horizontal(0.0);
    let spec = SurfaceSpec {
        tilt_rad: 1f64.to_radians(),
        tilt_axis_rad: 0.0,
        ..SurfaceSpec::default()
    };
    let s = Surface::from_spec(&board, 0.001, &spec);
    // About +x: the normal leans toward −y.
    let n = s.normal();
    assert!((n.y + 1f64.to_radians().sin()).abs() < 1e-12 && n.x.abs() < 1e-15);
    // At the origin the board is press_m into the surface; at y = 0.1 the surface is
    // higher by about 0.1·sin(1°).
    // (along the tilted normal: 1 mm · cos 1°)
    assert!(
        (s.penetration_m(&Point::xyz(0.0, 0.0, 0.0)) - 0.001 * 1f64.to_radians().cos()).abs()
            < 1e-12
    );
    let rise = s.penetration_m(&Point::xyz(0.0, 0.1, 0.0)) - 0.001;
    assert!(
        (rise - 0.1 * 1f64.to_radians().sin()).abs() < 1e-6,
        "{rise}"
    );
}
