//! Touch-off calibration: probe grids, and planes and bows read back from their touches.

use urdraw_control::calibrate::{Touch, fit, probe_grid};
use urdraw_kin::{Board as BoardFrame, Point, Vec3};
use urdraw_robot::Board;

#[test]
fn grids_span_the_board() {
    assert_eq!(
        probe_grid(3, [0.1, 0.1]),
        vec![[0.0, 0.0], [0.1, 0.0], [0.0, 0.1]]
    );
    let nine = probe_grid(9, [0.1, 0.08]);
    assert_eq!(nine.len(), 9);
    assert_eq!(nine[4], [0.05, 0.04]);
    assert_eq!(probe_grid(10, [0.1, 0.1]).len(), 10);
}

#[test]
fn a_tilted_offset_plane_and_a_bow_are_read_back() {
    use urdraw_robot::contact::{Surface, SurfaceSpec};
    let nominal = Board::horizontal(0.2);
    let spec = SurfaceSpec {
        offset_m: -0.002,
        tilt_rad: 1f64.to_radians(),
        tilt_axis_rad: 0.5,
        bow_m: 0.0015,
        ..SurfaceSpec::default()
    };
    let surface = Surface::from_spec(&nominal, 0.001, &spec);
    let touches: Vec<Touch> = probe_grid(9, [0.1, 0.1])
        .into_iter()
        .map(|xy| {
            // The surface point over the grid point, along the nominal normal.
            let mut p = nominal.base_from_board * Point::<BoardFrame>::xyz(xy[0], xy[1], 0.0);
            for _ in 0..50 {
                p.coords += Vec3::z() * surface.penetration_m(&p) / surface.normal().z;
            }
            Touch {
                board_xy_m: xy,
                xyz_m: p.coords,
            }
        })
        .collect();
    let c = fit(&nominal, 0.001, touches).unwrap();
    let planar = fit(
        &nominal,
        0.001,
        probe_grid(3, [0.1, 0.1])
            .into_iter()
            .map(|xy| {
                let mut p = nominal.base_from_board * Point::<BoardFrame>::xyz(xy[0], xy[1], 0.0);
                let flat = Surface::from_spec(&nominal, 0.001, &SurfaceSpec { bow_m: 0.0, ..spec });
                for _ in 0..50 {
                    p.coords += Vec3::z() * flat.penetration_m(&p) / flat.normal().z;
                }
                Touch {
                    board_xy_m: xy,
                    xyz_m: p.coords,
                }
            })
            .collect(),
    )
    .unwrap();
    assert!((planar.tilt_deg - 1.0).abs() < 1e-9, "{}", planar.tilt_deg);
    assert!(
        (planar.offset_mm + 2.0).abs() < 1e-9,
        "{}",
        planar.offset_mm
    );
    assert!(planar.flatness_mm < 1e-9);
    // The bow: a height map that reads the surface back between the touches.
    let map = c.height_map.unwrap();
    let frame = c.base_from_surface;
    for xy in [[0.025, 0.075], [0.06, 0.01]] {
        let mut p = nominal.base_from_board * Point::<BoardFrame>::xyz(xy[0], xy[1], 0.0);
        for _ in 0..50 {
            p.coords += Vec3::z() * surface.penetration_m(&p) / surface.normal().z;
        }
        let local = (frame.inverse() * p).coords;
        assert!((map.height_m(local.x, local.y) - local.z).abs() < 2e-6);
    }
    assert!(c.flatness_mm > 0.3);
}
