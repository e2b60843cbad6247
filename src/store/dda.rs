//! 3D-DDA (Amanatides and Woo) over a regular grid, in f64.
//!
//! The grid maps a point `x` to the cell `floor((x - origin) * scale)` per axis, clamped to
//! `lo..=hi`. The walk yields every cell the segment passes through between `t0` and `t1`, with
//! the parameter range spent inside it. Crossing times are recomputed from the integer cell
//! each step, so no error accumulates over long walks; where a segment passes exactly through
//! an edge or corner, the walk steps one axis at a time and visits the extra cells, which only
//! makes it more conservative.

use crate::geom::SegmentF64;

pub struct Grid {
    pub origin: [f64; 3],
    pub scale: [f64; 3],
    pub lo: [i64; 3],
    pub hi: [i64; 3],
}

pub struct Dda {
    cell: [i64; 3],
    step: [i64; 3],
    t_next: [f64; 3],
    g0: [f64; 3],
    /// `1 / gd` per axis: a crossing costs a multiply, not a divide.
    inv_gd: [f64; 3],
    lo: [i64; 3],
    hi: [i64; 3],
    t: f64,
    t_end: f64,
    done: bool,
}

impl Dda {
    pub fn new(grid: &Grid, seg: &SegmentF64, t0: f64, t1: f64) -> Dda {
        let mut d = Dda {
            cell: [0; 3],
            step: [0; 3],
            t_next: [f64::INFINITY; 3],
            g0: [0.0; 3],
            inv_gd: [0.0; 3],
            lo: grid.lo,
            hi: grid.hi,
            t: t0,
            t_end: t1,
            done: t0 > t1,
        };
        for a in 0..3 {
            d.g0[a] = (seg.o[a] - grid.origin[a]) * grid.scale[a];
            let gd = seg.d[a] * grid.scale[a];
            d.inv_gd[a] = 1.0 / gd;
            let g = d.g0[a] + t0 * gd;
            d.cell[a] = (g.floor() as i64).clamp(grid.lo[a], grid.hi[a]);
            d.step[a] = if gd > 0.0 {
                1
            } else if gd < 0.0 {
                -1
            } else {
                0
            };
            d.t_next[a] = d.crossing(a);
        }
        d
    }

    /// Parameter where the walk leaves the current cell along `a`.
    fn crossing(&self, a: usize) -> f64 {
        match self.step[a] {
            1 => ((self.cell[a] + 1) as f64 - self.g0[a]) * self.inv_gd[a],
            -1 => (self.cell[a] as f64 - self.g0[a]) * self.inv_gd[a],
            _ => f64::INFINITY,
        }
    }
}

/// One cell of the walk.
pub struct Step {
    pub cell: [i64; 3],
}

impl Iterator for Dda {
    type Item = Step;

    #[inline]
    fn next(&mut self) -> Option<Step> {
        if self.done {
            return None;
        }
        let a = if self.t_next[0] <= self.t_next[1] && self.t_next[0] <= self.t_next[2] {
            0
        } else if self.t_next[1] <= self.t_next[2] {
            1
        } else {
            2
        };
        let t_out = self.t_next[a].min(self.t_end).max(self.t);
        let step = Step { cell: self.cell };
        if self.t_next[a] >= self.t_end {
            self.done = true;
        } else {
            self.cell[a] += self.step[a];
            if self.cell[a] < self.lo[a] || self.cell[a] > self.hi[a] {
                self.done = true;
            }
            self.t = t_out;
            self.t_next[a] = self.crossing(a);
        }
        Some(step)
    }
}
