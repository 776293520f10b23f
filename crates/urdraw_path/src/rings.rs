//! Rings of buckets in a uniform grid, for nearest-neighbour searches that look outward from
//! a point's bucket until the next ring is further than the best found (the stroke ordering's
//! grid of ends, the stippling's grid of dots).

/// The buckets (`row·columns + column`) of ring `ring` around bucket `(c0, r0)` of a grid of
/// `columns × rows`: ring 0 is the bucket itself, ring k the border of the (2k + 1)² square.
pub(crate) fn ring(
    (c0, r0): (usize, usize),
    ring: usize,
    columns: usize,
    rows: usize,
) -> impl Iterator<Item = usize> {
    let (c0, r0, ring) = (c0 as isize, r0 as isize, ring as isize);
    let (columns, rows) = (columns as isize, rows as isize);
    ((r0 - ring)..=(r0 + ring))
        .filter(move |r| (0..rows).contains(r))
        .flat_map(move |r| {
            // Inside the ring only its two edge columns.
            let edge_row = r == r0 - ring || r == r0 + ring;
            let step = if edge_row || ring == 0 {
                1
            } else {
                2 * ring as usize
            };
            ((c0 - ring)..=(c0 + ring))
                .step_by(step)
                .filter(move |c| (0..columns).contains(c))
                .map(move |c| (r * columns + c) as usize)
        })
}

/// How near ring `ring` of buckets `cell` wide can come to a point anywhere in its centre
/// bucket.
pub(crate) fn reach(ring: usize, cell: f64) -> f64 {
    (ring as f64 - 1.0).max(0.0) * cell
}
