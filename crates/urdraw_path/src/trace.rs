//! Linking edge pixels into open polylines.
//!
//! Every edge pixel ends up in exactly one stroke, and a stroke never goes out and back over
//! itself: a stroke is a walk through unvisited pixels only. (Tracing the *border* of a
//! one-pixel-wide edge, as contour followers do, visits every pixel twice and doubles every
//! line.) Walks start at end pixels (one neighbour) first, so open curves are drawn end to
//! end; what remains are closed loops, which are walked once around and closed. At each step
//! the walk prefers a 4-connected neighbour, then the diagonal that keeps its direction best,
//! so a staircase edge is not cut into single-pixel strokes.

use crate::drawing::Point2;

const NEIGHBOURS_4: [(i64, i64); 4] = [(1, 0), (0, 1), (-1, 0), (0, -1)];
const NEIGHBOURS_8: [(i64, i64); 8] = [
    (1, 0),
    (0, 1),
    (-1, 0),
    (0, -1),
    (1, 1),
    (-1, 1),
    (-1, -1),
    (1, -1),
];

/// A binary edge map, row-major, `true` for an edge pixel.
pub struct EdgeMap<'a> {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// `width × height` flags.
    pub edges: &'a [bool],
}

impl EdgeMap<'_> {
    fn at(&self, x: i64, y: i64) -> bool {
        x >= 0
            && y >= 0
            && (x as usize) < self.width
            && (y as usize) < self.height
            && self.edges[y as usize * self.width + x as usize]
    }
}

/// Zhang–Suen thinning: reduces edges that are two or more pixels thick (Canny keeps both
/// pixels where the gradient ties across a sharp step, as in a binary image) to one-pixel
/// lines, keeping their connectivity and end points. Returns the thinned flags.
pub fn thin(map: &EdgeMap<'_>) -> Vec<bool> {
    let (w, h) = (map.width as i64, map.height as i64);
    let mut on: Vec<bool> = map.edges.to_vec();
    let get = |on: &[bool], x: i64, y: i64| {
        x >= 0 && y >= 0 && x < w && y < h && on[(y * w + x) as usize]
    };
    loop {
        let mut changed = false;
        for step in 0..2 {
            let mut remove = Vec::new();
            for y in 0..h {
                for x in 0..w {
                    if !get(&on, x, y) {
                        continue;
                    }
                    // P2..P9 clockwise from north.
                    let p = [
                        get(&on, x, y - 1),
                        get(&on, x + 1, y - 1),
                        get(&on, x + 1, y),
                        get(&on, x + 1, y + 1),
                        get(&on, x, y + 1),
                        get(&on, x - 1, y + 1),
                        get(&on, x - 1, y),
                        get(&on, x - 1, y - 1),
                    ];
                    let b = p.iter().filter(|v| **v).count();
                    let a = (0..8).filter(|&i| !p[i] && p[(i + 1) % 8]).count();
                    let (n, e, s, wv) = (p[0], p[2], p[4], p[6]);
                    let cond = if step == 0 {
                        !(e && s && (n || wv))
                    } else {
                        !(n && wv && (e || s))
                    };
                    if (2..=6).contains(&b) && a == 1 && cond {
                        remove.push((y * w + x) as usize);
                    }
                }
            }
            changed |= !remove.is_empty();
            for i in remove {
                on[i] = false;
            }
        }
        if !changed {
            break;
        }
    }
    // Staircase corners: Zhang–Suen keeps 4-connected staircases, whose corner pixels add a
    // right-angle detour at every step. Drop every pixel whose neighbours stay 8-connected
    // among themselves without it (and that has at least two), in one raster pass.
    for y in 0..h {
        for x in 0..w {
            if !get(&on, x, y) {
                continue;
            }
            let around: Vec<(i64, i64)> = NEIGHBOURS_8
                .iter()
                .copied()
                .filter(|(dx, dy)| get(&on, x + dx, y + dy))
                .collect();
            if around.len() >= 2 && connected(&around) {
                on[(y * w + x) as usize] = false;
            }
        }
    }
    on
}

/// Whether offsets (all within one pixel of the centre, the centre itself excluded) form one
/// 8-connected group.
fn connected(offsets: &[(i64, i64)]) -> bool {
    let mut reached = vec![false; offsets.len()];
    reached[0] = true;
    let mut stack = vec![0];
    while let Some(i) = stack.pop() {
        for j in 0..offsets.len() {
            let touching = (offsets[i].0 - offsets[j].0).abs() <= 1
                && (offsets[i].1 - offsets[j].1).abs() <= 1;
            if !reached[j] && touching {
                reached[j] = true;
                stack.push(j);
            }
        }
    }
    reached.iter().all(|r| *r)
}

/// Links the edge pixels into strokes of pixel-centre coordinates `(x, y)` (y down).
pub fn trace(map: &EdgeMap<'_>) -> Vec<Vec<Point2>> {
    let (w, h) = (map.width, map.height);
    let mut visited = vec![false; w * h];
    let idx = |x: i64, y: i64| y as usize * w + x as usize;
    let unvisited = |visited: &[bool], x: i64, y: i64| map.at(x, y) && !visited[idx(x, y)];
    let degree = |x: i64, y: i64| {
        NEIGHBOURS_8
            .iter()
            .filter(|(dx, dy)| map.at(x + dx, y + dy))
            .count()
    };

    let mut strokes = Vec::new();
    let walk = |visited: &mut Vec<bool>, x0: i64, y0: i64| {
        let mut stroke = vec![[x0 as f64, y0 as f64]];
        visited[idx(x0, y0)] = true;
        let (mut x, mut y) = (x0, y0);
        let mut dir = (0i64, 0i64);
        loop {
            let next = NEIGHBOURS_4
                .iter()
                .filter(|(dx, dy)| unvisited(visited, x + dx, y + dy))
                .max_by_key(|(dx, dy)| dx * dir.0 + dy * dir.1)
                .or_else(|| {
                    NEIGHBOURS_8[4..]
                        .iter()
                        .filter(|(dx, dy)| unvisited(visited, x + dx, y + dy))
                        .max_by_key(|(dx, dy)| dx * dir.0 + dy * dir.1)
                });
            match next {
                Some(&(dx, dy)) => {
                    x += dx;
                    y += dy;
                    dir = (dx, dy);
                    visited[idx(x, y)] = true;
                    stroke.push([x as f64, y as f64]);
                }
                None => break,
            }
        }
        // A loop: close it if the walk ended next to where it began.
        if stroke.len() > 2 && (x - x0).abs() <= 1 && (y - y0).abs() <= 1 {
            stroke.push([x0 as f64, y0 as f64]);
        }
        stroke
    };
    // Open curves first, from their end pixels; then whatever is left (loops, junction knots).
    for pass in 0..2 {
        for y in 0..h as i64 {
            for x in 0..w as i64 {
                if unvisited(&visited, x, y) && (pass == 1 || degree(x, y) == 1) {
                    strokes.push(walk(&mut visited, x, y));
                }
            }
        }
    }
    strokes
}
