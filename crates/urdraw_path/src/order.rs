//! The order strokes are drawn in: a path from the pen's start through every stroke, each
//! drawn either way round, as short in pen-up travel as a few local searches make it.
//!
//! 1. Greedy nearest neighbour from the pen's start (each stroke may be reversed).
//! 2. Local search to a local optimum: passes of 2-opt (reversing a run of strokes, each then
//!    drawn the other way) and Or-opt (moving a chain of one to three strokes, either way
//!    round, into the gap beside one of its 12 nearest neighbours), until no move helps.
//! 3. Iterated local search: a kick (a double bridge — two neighbouring runs of strokes
//!    swapped, a move 2-opt cannot undo one step at a time) at a random place, 2-opt around
//!    it, kept if the travel is shorter and undone if not; `KICKS_PER_STROKE` kicks a stroke
//!    (at least `MIN_KICKS`), from a fixed seed (the same strokes always give the same
//!    order). Each kick touches a window of a few dozen strokes, so its cost does not grow
//!    with the drawing. (Or-opt after each kick found the same orders at three times the
//!    cost; more kicks than one a stroke gained a few tenths of a percent for each doubling
//!    of the time.)
//!
//! The greedy step and the neighbour lists look ends up in a grid of buckets ([`EndGrid`]),
//! so neither is quadratic in the strokes: 10,000 strokes are ordered in 0.64 s, not 3.2 s.

/// A 2-D point (the drawing's `Point2`; this module sits below `drawing`, which calls it).
type Point2 = [f64; 2];

/// A stroke on the path: its index and whether it is drawn reversed.
pub(crate) type Visit = (usize, bool);

/// Kicks of the iterated local search per stroke.
const KICKS_PER_STROKE: usize = 1;

/// Kicks at the least: a small drawing's are cheap (a few milliseconds), and its order is
/// the one a user compares.
const MIN_KICKS: usize = 1000;

/// Strokes a kick's window spans at most (its two swapped runs and what they can move into).
const KICK_SPAN: usize = 16;

/// Strokes either side of a kick's window the 2-opt after it may also change.
const KICK_MARGIN: usize = 4;

/// Neighbours per stroke for Or-opt.
const NEIGHBOURS: usize = 12;

fn dist(a: &Point2, b: &Point2) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// The strokes' ends and the pen's start: what an order is measured by.
struct Tour<'a> {
    ends: &'a [(Point2, Point2)],
    origin: Point2,
}

impl Tour<'_> {
    fn start_of(&self, (i, reversed): Visit) -> Point2 {
        if reversed {
            self.ends[i].1
        } else {
            self.ends[i].0
        }
    }

    fn end_of(&self, (i, reversed): Visit) -> Point2 {
        if reversed {
            self.ends[i].0
        } else {
            self.ends[i].1
        }
    }

    /// Where the pen is before position `k` (the pen's start before the first stroke).
    fn before(&self, order: &[Visit], k: usize) -> Point2 {
        if k == 0 {
            self.origin
        } else {
            self.end_of(order[k - 1])
        }
    }

    /// The pen-up travel into positions `lo..=hi` and out of `hi` into the next.
    fn travel(&self, order: &[Visit], lo: usize, hi: usize) -> f64 {
        let mut total = 0.0;
        for k in lo..=hi.min(order.len().saturating_sub(1)) {
            total += dist(&self.before(order, k), &self.start_of(order[k]));
        }
        if hi + 1 < order.len() {
            total += dist(&self.end_of(order[hi]), &self.start_of(order[hi + 1]));
        }
        total
    }

    /// Greedy nearest neighbour from the pen's start: the nearest end of a stroke not yet
    /// drawn, found in the grid of ends (drawn strokes leave it).
    fn greedy(&self, grid: &mut EndGrid) -> Vec<Visit> {
        let n = self.ends.len();
        let mut order: Vec<Visit> = Vec::with_capacity(n);
        let mut at = self.origin;
        for _ in 0..n {
            let Some((i, reversed)) = grid.nearest(at, self.ends) else {
                break;
            };
            grid.remove(i, self.ends);
            order.push((i, reversed));
            at = self.end_of((i, reversed));
        }
        order
    }

    /// The `NEIGHBOURS` strokes nearest each stroke (by the closest pair of ends).
    fn neighbours(&self, grid: &EndGrid) -> Vec<Vec<usize>> {
        (0..self.ends.len())
            .map(|i| grid.nearest_strokes(i, self.ends, NEIGHBOURS))
            .collect()
    }

    /// One pass of 2-opt over runs starting in `lo..hi` and ending before `hi` (and at most
    /// `window` long): reversing `order[a..=b]` (each stroke then drawn the other way)
    /// replaces the jumps into `a` and out of `b` by jumps into `b`'s end and out of `a`'s
    /// start; `pos` kept up to date. Returns whether it changed anything.
    fn two_opt(
        &self,
        order: &mut [Visit],
        pos: &mut [usize],
        lo: usize,
        hi: usize,
        window: usize,
    ) -> bool {
        let n = order.len();
        let mut improved = false;
        for a in lo..hi {
            let before = self.before(order, a);
            for b in a..hi.min(a + window) {
                let old_in = dist(&before, &self.start_of(order[a]));
                let new_in = dist(&before, &self.end_of(order[b]));
                let (old_out, new_out) = if b + 1 < n {
                    let next = self.start_of(order[b + 1]);
                    (
                        dist(&self.end_of(order[b]), &next),
                        dist(&self.start_of(order[a]), &next),
                    )
                } else {
                    (0.0, 0.0)
                };
                if new_in + new_out < old_in + old_out - 1e-12 {
                    order[a..=b].reverse();
                    for (k, o) in order.iter_mut().enumerate().take(b + 1).skip(a) {
                        o.1 = !o.1;
                        pos[o.0] = k;
                    }
                    improved = true;
                }
            }
        }
        improved
    }

    /// One pass of Or-opt: each chain of one to three strokes moves (either way round) into
    /// the gap beside one of its first or last stroke's nearest neighbours where it costs
    /// least, if that is less than where it is. `pos[stroke]` is the stroke's place in
    /// `order`, kept up to date. Returns whether it changed anything.
    fn or_opt(&self, order: &mut [Visit], pos: &mut [usize], neighbours: &[Vec<usize>]) -> bool {
        let n = order.len();
        let mut improved = false;
        for chain in 1..=3usize {
            let mut i = 0;
            while n > chain + 1 && i + chain <= n {
                let (first, last) = (order[i], order[i + chain - 1]);
                let before = self.before(order, i);
                let after = (i + chain < n).then(|| self.start_of(order[i + chain]));
                let removal_gain = dist(&before, &self.start_of(first))
                    + after.map_or(0.0, |r| dist(&self.end_of(last), &r) - dist(&before, &r));
                let ends_fwd = (self.start_of(first), self.end_of(last));
                let ends_rev = (self.end_of(last), self.start_of(first));
                let mut best: Option<(f64, usize, bool)> = None;
                for &m in neighbours[first.0].iter().chain(&neighbours[last.0]) {
                    for gap in [pos[m], pos[m] + 1] {
                        if (gap >= i && gap <= i + chain) || gap > n {
                            continue;
                        }
                        let left = self.before(order, gap);
                        let right = (gap < n).then(|| self.start_of(order[gap]));
                        for (reversed, (head, tail)) in [(false, ends_fwd), (true, ends_rev)] {
                            let cost = dist(&left, &head)
                                + right.map_or(0.0, |r| dist(&tail, &r) - dist(&left, &r));
                            if cost < removal_gain - 1e-12 && best.is_none_or(|(c, _, _)| cost < c)
                            {
                                best = Some((cost, gap, reversed));
                            }
                        }
                    }
                }
                let Some((_, gap, reversed)) = best else {
                    i += 1;
                    continue;
                };
                // The chain rotated into place: only the strokes between move.
                let at = if gap > i { gap - chain } else { gap };
                if at > i {
                    order[i..at + chain].rotate_left(chain);
                } else {
                    order[at..i + chain].rotate_right(chain);
                }
                if reversed {
                    order[at..at + chain].reverse();
                    for m in &mut order[at..at + chain] {
                        m.1 = !m.1;
                    }
                }
                let (from, to) = (i.min(at), (i + chain).max(at + chain));
                for (k, o) in order.iter().enumerate().take(to).skip(from) {
                    pos[o.0] = k;
                }
                improved = true;
            }
        }
        improved
    }

    /// 2-opt and Or-opt passes over the whole order until neither helps or `max_passes` are
    /// done.
    fn local_search(
        &self,
        order: &mut [Visit],
        pos: &mut [usize],
        neighbours: &[Vec<usize>],
        window: usize,
        max_passes: usize,
    ) {
        let n = order.len();
        for _ in 0..max_passes {
            let two = self.two_opt(order, pos, 0, n, window);
            let or = self.or_opt(order, pos, neighbours);
            if !(two || or) {
                break;
            }
        }
    }
}

/// Every stroke's two ends in the buckets of a uniform grid over their bounds (about two ends
/// a bucket): nearest-end queries look at the rings of buckets around a point until the next
/// ring is further than the best end found.
struct EndGrid {
    origin: Point2,
    cell: f64,
    columns: usize,
    rows: usize,
    /// Each bucket's ends: `(stroke, is_last_end)`.
    buckets: Vec<Vec<(usize, bool)>>,
    /// Ends still in the grid.
    count: usize,
}

impl EndGrid {
    fn new(ends: &[(Point2, Point2)]) -> Self {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in ends.iter().flat_map(|(a, b)| [a, b]) {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let n = ends.len().max(1);
        let (w, h) = ((hi[0] - lo[0]).max(0.0), (hi[1] - lo[1]).max(0.0));
        // About two ends a bucket over the bounds' area (a line of ends: along its length).
        let area = (w * h).max(w.max(h).powi(2) / n as f64);
        let cell = (area / n as f64).sqrt().max(1e-12);
        let columns = ((w / cell).floor() as usize + 1).min(4 * n);
        let rows = ((h / cell).floor() as usize + 1).min(4 * n);
        let mut grid = Self {
            origin: if lo[0].is_finite() { lo } else { [0.0, 0.0] },
            cell,
            columns,
            rows,
            buckets: vec![Vec::new(); columns * rows],
            count: 0,
        };
        for (i, (a, b)) in ends.iter().enumerate() {
            for (p, last) in [(a, false), (b, true)] {
                let bucket = grid.bucket_of(p);
                grid.buckets[bucket].push((i, last));
                grid.count += 1;
            }
        }
        grid
    }

    fn cell_of(&self, p: &Point2) -> (usize, usize) {
        let c = ((p[0] - self.origin[0]) / self.cell).floor();
        let r = ((p[1] - self.origin[1]) / self.cell).floor();
        (
            (c.max(0.0) as usize).min(self.columns - 1),
            (r.max(0.0) as usize).min(self.rows - 1),
        )
    }

    fn bucket_of(&self, p: &Point2) -> usize {
        let (c, r) = self.cell_of(p);
        r * self.columns + c
    }

    /// Takes stroke `i`'s two ends out of the grid.
    fn remove(&mut self, i: usize, ends: &[(Point2, Point2)]) {
        for p in [ends[i].0, ends[i].1] {
            let bucket = self.bucket_of(&p);
            let before = self.buckets[bucket].len();
            self.buckets[bucket].retain(|(j, _)| *j != i);
            self.count -= before - self.buckets[bucket].len();
        }
    }

    fn ring(&self, centre: (usize, usize), ring: usize) -> impl Iterator<Item = usize> {
        crate::rings::ring(centre, ring, self.columns, self.rows)
    }

    fn reach(&self, ring: usize) -> f64 {
        crate::rings::reach(ring, self.cell)
    }

    /// The most rings there are.
    fn max_ring(&self) -> usize {
        self.columns.max(self.rows)
    }

    /// The nearest end to `p` (its stroke, and whether it is the stroke's last end: the
    /// stroke is then drawn reversed); ties to the lower stroke, then its first end.
    fn nearest(&self, p: Point2, ends: &[(Point2, Point2)]) -> Option<Visit> {
        if self.count == 0 {
            return None;
        }
        let centre = self.cell_of(&p);
        let mut best: Option<(f64, usize, bool)> = None;
        for ring in 0..=self.max_ring() {
            if best.is_some_and(|(d, _, _)| self.reach(ring) > d) {
                break;
            }
            for bucket in self.ring(centre, ring) {
                for &(i, last) in &self.buckets[bucket] {
                    let q = if last { ends[i].1 } else { ends[i].0 };
                    let d = dist(&p, &q);
                    if best.is_none_or(|b| (d, i, last) < b) {
                        best = Some((d, i, last));
                    }
                }
            }
        }
        best.map(|(_, i, last)| (i, last))
    }

    /// The `k` strokes nearest stroke `i` (the distance between strokes: their closest pair
    /// of ends), nearest first; ties to the lower stroke.
    fn nearest_strokes(&self, i: usize, ends: &[(Point2, Point2)], k: usize) -> Vec<usize> {
        let mut found: Vec<(f64, usize)> = Vec::new();
        if k == 0 {
            return Vec::new();
        }
        for p in [ends[i].0, ends[i].1] {
            let centre = self.cell_of(&p);
            for ring in 0..=self.max_ring() {
                if found.len() >= k {
                    found.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                    if self.reach(ring) > found[k - 1].0 {
                        break;
                    }
                }
                for bucket in self.ring(centre, ring) {
                    for &(j, last) in &self.buckets[bucket] {
                        if j == i {
                            continue;
                        }
                        let q = if last { ends[j].1 } else { ends[j].0 };
                        let d = dist(&p, &q);
                        match found.iter_mut().find(|(_, s)| *s == j) {
                            Some(entry) => entry.0 = entry.0.min(d),
                            None => found.push((d, j)),
                        }
                    }
                }
            }
        }
        found.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        found.truncate(k);
        found.into_iter().map(|(_, j)| j).collect()
    }
}

/// A small, fast, seeded generator (xorshift64*): the kicks' places and sizes.
struct Kicks(u64);

impl Kicks {
    fn below(&mut self, n: usize) -> usize {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        ((self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 32) % n.max(1) as u64) as usize
    }
}

/// The order (see the module's description) of strokes with these `(first, last)` ends from
/// `origin`, the local search stopped after `max_passes` passes (0: greedy alone, no kicks).
pub(crate) fn order(ends: &[(Point2, Point2)], origin: Point2, max_passes: usize) -> Vec<Visit> {
    let n = ends.len();
    let tour = Tour { ends, origin };
    let mut grid = EndGrid::new(ends);
    let neighbours = if max_passes == 0 || n < 2 {
        Vec::new()
    } else {
        tour.neighbours(&grid)
    };
    let mut order = tour.greedy(&mut grid);
    if max_passes == 0 || n < 2 {
        return order;
    }
    let mut pos = vec![0usize; n];
    for (k, o) in order.iter().enumerate() {
        pos[o.0] = k;
    }
    // Above a few thousand strokes the runs 2-opt tries are bounded, to keep a pass O(n·w).
    let window = if n <= 2000 { n } else { 400 };
    tour.local_search(&mut order, &mut pos, &neighbours, window, max_passes);
    if n < 4 {
        return order;
    }
    let mut kicks = Kicks(0x9E37_79B9_7F4A_7C15);
    let mut saved: Vec<Visit> = Vec::with_capacity(KICK_SPAN + 2 * KICK_MARGIN);
    for _ in 0..(KICKS_PER_STROKE * n).max(MIN_KICKS) {
        // Two neighbouring runs `order[p..q]` and `order[q..r]` swapped.
        let span = 3 + kicks.below(KICK_SPAN.min(n) - 2);
        let p = kicks.below(n - span + 1);
        let r = p + span;
        let q = p + 1 + kicks.below(span - 1);
        let (lo, hi) = (p.saturating_sub(KICK_MARGIN), (r + KICK_MARGIN).min(n));
        let last = hi - 1;
        let old = tour.travel(&order, lo, last);
        saved.clear();
        saved.extend_from_slice(&order[lo..hi]);
        order[p..r].rotate_left(q - p);
        for (k, o) in order.iter().enumerate().take(hi).skip(lo) {
            pos[o.0] = k;
        }
        for _ in 0..8 {
            if !tour.two_opt(&mut order, &mut pos, lo, hi, hi - lo) {
                break;
            }
        }
        if tour.travel(&order, lo, last) >= old - 1e-12 {
            order[lo..hi].copy_from_slice(&saved);
            for (k, o) in saved.iter().enumerate() {
                pos[o.0] = lo + k;
            }
        }
    }
    order
}
