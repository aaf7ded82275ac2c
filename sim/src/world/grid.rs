//! A uniform grid over the map that buckets humans by position, so each
//! robot's camera looks at the few humans near it instead of all of them
//! (64 robots × 200 humans: ~20 µs brute force, a few µs with the grid).
//!
//! Rebuilt once per tick by a counting sort into reused buffers: no
//! allocation unless the crowd grew past every earlier size.

use crate::ids::HumanId;
use crate::Pos;

/// At most this many cells along an axis (bounds memory on huge maps).
const MAX_CELLS_PER_AXIS: f32 = 128.0;

#[derive(Debug, Clone)]
pub(super) struct Grid {
    /// `1 / side of a cell` (the side is at least the camera radius).
    per_metre: f32,
    nx: usize,
    ny: usize,
    /// `start[c]..start[c + 1]`: the slice of `members` in cell `c`
    /// (row-major: `c = y * nx + x`).
    start: Vec<u32>,
    /// Humans (id, position), by cell, in input order within a cell.
    members: Vec<(HumanId, Pos)>,
    /// Scratch: each human's cell, then the per-cell write cursor.
    cell_of: Vec<u32>,
    cursor: Vec<u32>,
}

impl Grid {
    /// A grid for a `width × height` map whose queries have radius `radius`.
    pub fn new(width: f32, height: f32, radius: f32) -> Grid {
        let cell = radius
            .max(width / MAX_CELLS_PER_AXIS)
            .max(height / MAX_CELLS_PER_AXIS)
            .max(f32::MIN_POSITIVE);
        let axis = |len: f32| ((len / cell).ceil() as usize).clamp(1, MAX_CELLS_PER_AXIS as usize);
        let (nx, ny) = (axis(width), axis(height));
        Grid {
            per_metre: 1.0 / cell,
            nx,
            ny,
            start: vec![0; nx * ny + 1],
            members: Vec::new(),
            cell_of: Vec::new(),
            cursor: vec![0; nx * ny],
        }
    }

    /// Cell coordinates of `v` on an axis of `n` cells (clamped to the grid:
    /// points off the map land in the edge cells, which keeps queries exact).
    fn axis_cell(&self, v: f32, n: usize) -> usize {
        // `as` truncates toward zero (= floor for v >= 0) and saturates;
        // NaN goes to 0. No libm `floorf` call on the hot path.
        let c = v * self.per_metre;
        if c > 0.0 {
            (c as usize).min(n - 1)
        } else {
            0
        }
    }

    /// Buckets `humans`; within a cell they keep their input order.
    pub fn rebuild(&mut self, humans: impl ExactSizeIterator<Item = (HumanId, Pos)> + Clone) {
        let n = humans.len();
        self.cell_of.clear();
        self.start.fill(0);
        for (_, p) in humans.clone() {
            let c = self.axis_cell(p.y, self.ny) * self.nx + self.axis_cell(p.x, self.nx);
            self.cell_of.push(c as u32);
            self.start[c + 1] += 1;
        }
        for c in 0..self.nx * self.ny {
            self.start[c + 1] += self.start[c];
        }
        self.cursor
            .copy_from_slice(&self.start[..self.nx * self.ny]);
        self.members.clear();
        self.members.resize(n, (HumanId(0), Pos::origin()));
        for (h, &c) in humans.zip(&self.cell_of) {
            let slot = &mut self.cursor[c as usize];
            self.members[*slot as usize] = h;
            *slot += 1;
        }
    }

    /// Calls `f` with every human in a cell that meets the square of
    /// half-side `radius` around `centre` (a superset of the disc).
    pub fn near(&self, centre: Pos, radius: f32, mut f: impl FnMut(HumanId, Pos)) {
        let x0 = self.axis_cell(centre.x - radius, self.nx);
        let x1 = self.axis_cell(centre.x + radius, self.nx);
        let y0 = self.axis_cell(centre.y - radius, self.ny);
        let y1 = self.axis_cell(centre.y + radius, self.ny);
        for y in y0..=y1 {
            // The cells x0..=x1 of a row are contiguous in `members`.
            let from = self.start[y * self.nx + x0] as usize;
            let to = self.start[y * self.nx + x1 + 1] as usize;
            for &(id, pos) in &self.members[from..to] {
                f(id, pos);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn near_finds_every_point_in_the_square_and_clamps_off_map_points() {
        let mut g = Grid::new(100.0, 50.0, 10.0);
        let pts = [
            Pos::new(5.0, 5.0),
            Pos::new(15.0, 5.0),
            Pos::new(99.0, 49.0),
            Pos::new(-3.0, 60.0),
            Pos::new(50.0, 25.0),
        ];
        g.rebuild(pts.iter().enumerate().map(|(i, &p)| (HumanId(i as u32), p)));
        let mut found = Vec::new();
        g.near(Pos::new(8.0, 8.0), 10.0, |id, _| found.push(id.0));
        found.sort();
        assert_eq!(found, [0, 1]);
        found.clear();
        g.near(Pos::new(-8.0, 55.0), 10.0, |id, _| found.push(id.0));
        assert_eq!(found, [3]);
        found.clear();
        g.near(Pos::new(50.0, 25.0), 200.0, |id, _| found.push(id.0));
        found.sort();
        assert_eq!(found, [0, 1, 2, 3, 4]);
    }
}
