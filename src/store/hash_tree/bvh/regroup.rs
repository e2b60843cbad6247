//! The wide tree's upper levels regrouped by the surface area heuristic.
//!
//! The kd-tree splits at cell centres, so near its root a cell holds parts of several surfaces
//! (a corner holds a floor and two walls), and its sphere bounds fill the cell: a segment
//! through the room's empty middle meets them. Below some size the kd subtrees are tight and
//! lie together in memory, so they are kept as they are, and only the tree above them is
//! built again, by the surface area heuristic over their bounds, as ray-tracing trees are.

use super::area;
use crate::geom::Aabb;
use glam::Vec3;

/// Bins of the split search per node.
const BINS: usize = 16;

/// A binary tree over items given by their bounds: each node is a run of `order`.
pub struct SahTree {
    /// Children of each node (`None`: one item); node 0 is the root.
    pub children: Vec<Option<[u32; 2]>>,
    /// The run of `order` under each node: (first, count).
    pub range: Vec<(u32, u32)>,
    pub bounds: Vec<Aabb>,
    /// The items in the tree's order.
    pub order: Vec<u32>,
}

/// An item as the build moves it: its bounds' centre, its bounds, its index, and its bin in
/// the split under way.
#[derive(Clone, Copy)]
struct Item {
    centre: Vec3,
    bounds: Aabb,
    index: u32,
    bin: u32,
}

/// The boxes of a run's items and of their centres.
#[derive(Clone, Copy)]
struct Run {
    bounds: Aabb,
    centres: Aabb,
}

impl Run {
    const EMPTY: Run = Run {
        bounds: Aabb::EMPTY,
        centres: Aabb::EMPTY,
    };

    fn add(&mut self, it: &Item) {
        self.bounds = self.bounds.union(&it.bounds);
        self.centres = self.centres.union(&Aabb {
            min: it.centre,
            max: it.centre,
        });
    }

    fn union(&self, o: &Run) -> Run {
        Run {
            bounds: self.bounds.union(&o.bounds),
            centres: self.centres.union(&o.centres),
        }
    }

    fn of(items: &[Item]) -> Run {
        let mut r = Run::EMPTY;
        items.iter().for_each(|it| r.add(it));
        r
    }
}

/// The tree over `items` (bounds, none empty), split down to single items: at each node, the
/// split of its items' centres into bins along their widest axis ([`BINS`], [`SHORT_BINS`]
/// for runs of at most [`SHORT_RUN`], halves for two) with the least `area(low) * count(low) +
/// area(high) * count(high)`; in the middle of the run when the centres coincide. Built with a
/// stack of its own: one-sided splits could in theory go as deep as there are items, though
/// the kd cells under the items keep it shallow in practice (the collapse above recurses
/// once per eight-wide level).
pub fn build(items: &[Aabb]) -> SahTree {
    let mut t = SahTree {
        children: Vec::new(),
        range: Vec::new(),
        bounds: Vec::new(),
        order: Vec::new(),
    };
    if items.is_empty() {
        return t;
    }
    // The items themselves are moved, not indices to them: each split reads its run in order.
    let mut work: Vec<Item> = items
        .iter()
        .enumerate()
        .map(|(i, b)| Item {
            centre: (b.min + b.max) * 0.5,
            bounds: *b,
            index: i as u32,
            bin: 0,
        })
        .collect();
    let node = |t: &mut SahTree, first: usize, count: usize, bounds: Aabb| {
        t.children.push(None);
        t.range.push((first as u32, count as u32));
        t.bounds.push(bounds);
        t.children.len() as u32 - 1
    };
    let all = Run::of(&work);
    let root = node(&mut t, 0, items.len(), all.bounds);
    let mut stack = vec![(root, all.centres)];
    while let Some((id, centres)) = stack.pop() {
        let (first, count) = t.range[id as usize];
        let (first, count) = (first as usize, count as usize);
        if count <= 1 {
            continue;
        }
        let (mid, low_run, high_run) = split(&mut work[first..first + count], &centres);
        // Both sides hold items, or the stack would never empty.
        debug_assert!(0 < mid && mid < count, "split {mid} of {count}");
        let low = node(&mut t, first, mid, low_run.bounds);
        let high = node(&mut t, first + mid, count - mid, high_run.bounds);
        t.children[id as usize] = Some([low, high]);
        stack.extend([(high, high_run.centres), (low, low_run.centres)]);
    }
    t.order = work.iter().map(|it| it.index).collect();
    t
}

/// Orders `run` (whose items' centres lie in `centres`) so that its low side comes first;
/// returns the low side's length (0 < it < `run.len()`) and both sides' boxes. Short runs
/// take fewer bins: setting up sixteen was most of a short run's split.
fn split(run: &mut [Item], centres: &Aabb) -> (usize, Run, Run) {
    match run.len() {
        2 => halves(run),
        3..=SHORT_RUN => split_binned::<SHORT_BINS>(run, centres),
        _ => split_binned::<BINS>(run, centres),
    }
}

/// Runs of at most this many items are split with [`SHORT_BINS`] bins.
const SHORT_RUN: usize = 16;
const SHORT_BINS: usize = 4;

fn halves(run: &[Item]) -> (usize, Run, Run) {
    let half = run.len() / 2;
    (half, Run::of(&run[..half]), Run::of(&run[half..]))
}

fn split_binned<const B: usize>(run: &mut [Item], centres: &Aabb) -> (usize, Run, Run) {
    let (lo, ext) = (centres.min, centres.max - centres.min);
    let axis = if ext.x >= ext.y && ext.x >= ext.z {
        0
    } else if ext.y >= ext.z {
        1
    } else {
        2
    };
    if ext[axis] <= 0.0 {
        return halves(run);
    }
    let scale = B as f32 / ext[axis];
    let (mut bins, mut counts) = ([Run::EMPTY; B], [0usize; B]);
    for it in run.iter_mut() {
        let k = (((it.centre[axis] - lo[axis]) * scale) as usize).min(B - 1);
        it.bin = k as u32;
        bins[k].add(it);
        counts[k] += 1;
    }
    // Each side's boxes and cost: the high side from each bin on, the low side up to each.
    let (mut high_runs, mut high_cost) = ([Run::EMPTY; B], [0.0f32; B]);
    let (mut r, mut n) = (Run::EMPTY, 0);
    for k in (1..B).rev() {
        r = r.union(&bins[k]);
        n += counts[k];
        (high_runs[k], high_cost[k]) = (r, area(&r.bounds) * n as f32);
    }
    let (mut r, mut n) = (Run::EMPTY, 0);
    let mut best: Option<(f32, usize, Run)> = None;
    for k in 0..B - 1 {
        r = r.union(&bins[k]);
        n += counts[k];
        if n == 0 || n == run.len() {
            continue;
        }
        let cost = area(&r.bounds) * n as f32 + high_cost[k + 1];
        if best.is_none_or(|(c, _, _)| cost < c) {
            best = Some((cost, k, r));
        }
    }
    let Some((_, last_low, low_run)) = best else {
        return halves(run);
    };
    let mut low = 0;
    for j in 0..run.len() {
        if run[j].bin as usize <= last_low {
            run.swap(low, j);
            low += 1;
        }
    }
    (low, low_run, high_runs[last_low + 1])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every item is in exactly one leaf, every node's run is its children's runs side by
    /// side, and its bounds are the union of its items'; also for coinciding centres and a
    /// single item.
    #[test]
    fn the_tree_holds_every_item_once_in_runs() {
        let mut next = crate::test_rng::unit_f32s(0x5a11_7ee5_f00d_b0c5);
        for n in [1usize, 2, 3, 17, 300, 2000] {
            for same in [false, true] {
                let items: Vec<Aabb> = (0..n)
                    .map(|k| {
                        let c = if same {
                            Vec3::splat(1.5)
                        } else if k % 3 == 0 {
                            // A wall and a floor: flat boxes.
                            Vec3::new(next() * 10.0, 0.0, next() * 10.0)
                        } else {
                            Vec3::new(0.0, next() * 10.0, next() * 10.0)
                        };
                        let r = 0.05 + next() * 0.3;
                        Aabb {
                            min: c - r,
                            max: c + r,
                        }
                    })
                    .collect();
                let t = build(&items);
                let mut seen = vec![0; n];
                for (id, kids) in t.children.iter().enumerate() {
                    let (f, c) = t.range[id];
                    let run = &t.order[f as usize..(f + c) as usize];
                    let b = run
                        .iter()
                        .fold(Aabb::EMPTY, |a, &i| a.union(&items[i as usize]));
                    assert_eq!(b.min, t.bounds[id].min);
                    assert_eq!(b.max, t.bounds[id].max);
                    match kids {
                        None => {
                            assert_eq!(c, 1);
                            seen[run[0] as usize] += 1;
                        }
                        Some([l, h]) => {
                            let (lf, lc) = t.range[*l as usize];
                            let (hf, hc) = t.range[*h as usize];
                            assert!(lc > 0 && hc > 0);
                            assert_eq!((lf, hf, lc + hc), (f, f + lc, c));
                        }
                    }
                }
                assert!(seen.iter().all(|&s| s == 1), "{n} items");
            }
        }
    }
}
