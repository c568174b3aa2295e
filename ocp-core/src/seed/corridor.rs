//! Corridors: which way round each blocked region of the plane a path
//! goes. The seeder knows no obstacles, only the model's path constraints,
//! so the blocked regions are found by evaluating those constraints on a
//! grid over the plane's box; each connected blocked region gets one
//! point deep inside it, and a path's class is its winding number around
//! each of those points, closed by the straight line back to its start.
//! Two paths between the same ends with the same winding numbers pass
//! every blocked region on the same side (they are homologous in the
//! plane with the regions removed), which is the distinction a local
//! solver cannot cross.

use std::collections::VecDeque;
use std::f64::consts::PI;

/// Grid cells per side of the plane's box.
pub const GRID: usize = 80;

/// A blocked region of fewer cells than this is taken for noise of the
/// grid (a constraint grazed at one cell) rather than an obstacle.
const MIN_CELLS: usize = 2;

/// The blocked regions of the plane, each by one point deep inside it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BlockMap {
    /// One point per blocked region (first two plane coordinates).
    pub points: Vec<[f64; 2]>,
}

/// A path's corridor: its winding number around each blocked region's point.
pub type Class = Vec<i32>;

impl BlockMap {
    /// The regions of a `GRID` x `GRID` grid over `[lo, hi]` (two
    /// coordinates) where `blocked` says the cell centres are blocked.
    /// `blocked` takes all the centres at once, row by row (x fastest), and
    /// returns one flag each.
    pub fn from_grid(
        lo: [f64; 2],
        hi: [f64; 2],
        blocked: impl FnOnce(&[[f64; 2]]) -> Vec<bool>,
    ) -> BlockMap {
        let n = GRID;
        let step = [(hi[0] - lo[0]) / n as f64, (hi[1] - lo[1]) / n as f64];
        let centre = |i: usize, j: usize| {
            [
                lo[0] + (i as f64 + 0.5) * step[0],
                lo[1] + (j as f64 + 0.5) * step[1],
            ]
        };
        let centres: Vec<[f64; 2]> = (0..n * n).map(|c| centre(c % n, c / n)).collect();
        let flags = blocked(&centres);
        if flags.len() != n * n {
            return BlockMap::default();
        }
        let depth = depth_in_cells(&flags, n);
        let mut label = vec![usize::MAX; n * n];
        let mut points = Vec::new();
        for seed in 0..n * n {
            if !flags[seed] || label[seed] != usize::MAX {
                continue;
            }
            // one region by a 4-connected flood fill; its point is the
            // deepest cell, the first one found among equals
            let id = points.len();
            let (mut cells, mut deepest) = (0, seed);
            let mut queue = VecDeque::from([seed]);
            label[seed] = id;
            while let Some(c) = queue.pop_front() {
                cells += 1;
                if depth[c] > depth[deepest] {
                    deepest = c;
                }
                for nb in neighbours(c, n) {
                    if flags[nb] && label[nb] == usize::MAX {
                        label[nb] = id;
                        queue.push_back(nb);
                    }
                }
            }
            if cells >= MIN_CELLS {
                points.push(centre(deepest % n, deepest / n));
            } else {
                points.push([f64::NAN; 2]);
            }
        }
        points.retain(|p| p[0].is_finite());
        BlockMap { points }
    }

    /// The class of the path through `pts` (its first two coordinates,
    /// `dim` values per point, from start to end).
    pub fn class_of(&self, pts: &[f64], dim: usize) -> Class {
        let n = pts.len() / dim.max(1);
        if n < 2 {
            return vec![0; self.points.len()];
        }
        let at = |k: usize| [pts[k * dim], pts[k * dim + 1]];
        let (first, last) = (at(0), at(n - 1));
        self.points
            .iter()
            .map(|&r| {
                let mut turn: f64 = (1..n).map(|k| swept(r, at(k - 1), at(k))).sum();
                turn += swept(r, last, first);
                (turn / (2.0 * PI)).round() as i32
            })
            .collect()
    }
}

/// The signed angle from `a` to `b` as seen from `r`, in (-pi, pi].
fn swept(r: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (ax, ay) = (a[0] - r[0], a[1] - r[1]);
    let (bx, by) = (b[0] - r[0], b[1] - r[1]);
    (ax * by - ay * bx).atan2(ax * bx + ay * by)
}

/// The cells next to cell `c` of an `n` x `n` grid (4-connected).
fn neighbours(c: usize, n: usize) -> impl Iterator<Item = usize> {
    let (i, j) = (c % n, c / n);
    let mut out = [usize::MAX; 4];
    if i > 0 {
        out[0] = c - 1;
    }
    if i + 1 < n {
        out[1] = c + 1;
    }
    if j > 0 {
        out[2] = c - n;
    }
    if j + 1 < n {
        out[3] = c + n;
    }
    out.into_iter().filter(|&x| x != usize::MAX)
}

/// Each blocked cell's distance in cells (4-connected) to the nearest free
/// cell or the edge of the grid; 0 for free cells.
fn depth_in_cells(flags: &[bool], n: usize) -> Vec<usize> {
    let mut depth = vec![usize::MAX; n * n];
    let mut queue = VecDeque::new();
    for c in 0..n * n {
        let (i, j) = (c % n, c / n);
        let edge = i == 0 || j == 0 || i + 1 == n || j + 1 == n;
        if !flags[c] {
            depth[c] = 0;
            queue.push_back(c);
        } else if edge {
            depth[c] = 1;
            queue.push_back(c);
        }
    }
    while let Some(c) = queue.pop_front() {
        for nb in neighbours(c, n) {
            if depth[nb] == usize::MAX {
                depth[nb] = depth[c] + 1;
                queue.push_back(nb);
            }
        }
    }
    depth
}

#[cfg(test)]
mod tests {
    use super::*;

    fn disc(c: [f64; 2], r: f64) -> impl Fn(&[f64; 2]) -> bool {
        move |p| (p[0] - c[0]).hypot(p[1] - c[1]) < r
    }

    #[test]
    fn two_discs_are_two_regions_with_points_inside() {
        let (a, b) = (disc([3.0, 3.0], 1.5), disc([7.0, 6.0], 1.0));
        let map = BlockMap::from_grid([0.0, 0.0], [10.0, 10.0], |cs| {
            cs.iter().map(|p| a(p) || b(p)).collect()
        });
        assert_eq!(map.points.len(), 2);
        assert!(a(&map.points[0]) && b(&map.points[1]));
    }

    #[test]
    fn paths_on_either_side_of_a_disc_differ_in_class() {
        let d = disc([5.0, 5.0], 1.0);
        let map = BlockMap::from_grid([0.0, 0.0], [10.0, 10.0], |cs| cs.iter().map(&d).collect());
        assert_eq!(map.points.len(), 1);
        // from (0, 5) to (10, 5): over the top, under the bottom, and a
        // loop once around before going over the top
        let above = [0.0, 5.0, 5.0, 8.0, 10.0, 5.0];
        let below = [0.0, 5.0, 5.0, 2.0, 10.0, 5.0];
        let looped = [
            0.0, 5.0, 5.0, 8.0, 8.0, 5.0, 5.0, 2.0, 2.0, 5.0, 5.0, 8.0, 10.0, 5.0,
        ];
        let (ca, cb, cl) = (
            map.class_of(&above, 2),
            map.class_of(&below, 2),
            map.class_of(&looped, 2),
        );
        assert_ne!(ca, cb);
        assert_eq!((ca[0] - cb[0]).abs(), 1);
        assert_eq!((cl[0] - ca[0]).abs(), 1);
        assert_ne!(cl, cb);
        // a path in 3-D is classed by its first two coordinates
        let above3 = [0.0, 5.0, 1.0, 5.0, 9.0, 2.0, 10.0, 5.0, 3.0];
        assert_eq!(map.class_of(&above3, 3), ca);
    }

    #[test]
    fn a_single_grazed_cell_is_not_a_region() {
        let map = BlockMap::from_grid([0.0, 0.0], [10.0, 10.0], |cs| {
            cs.iter()
                .enumerate()
                .map(|(k, _)| k == GRID * 40 + 40)
                .collect()
        });
        assert!(map.points.is_empty());
    }
}
