//! The segment tree's builder: a binary tree over the chunks (the kd-tree, its top regrouped)
//! collapsed into upper and bottom nodes.

use super::{area, BottomNode, Kind, UpperNode, WideTree, NO_CHILD, WIDTH};
use crate::geom::Aabb;
use rayon::prelude::*;

/// Subtrees of at least this many chunks are built as parallel tasks.
const PARALLEL_CHUNKS: u32 = 2048;

/// What the builder collapses: a node of the binary tree, or a run of consecutive chunks.
#[derive(Clone, Copy)]
enum Item {
    Node(u32),
    Chunks(u32, u32),
}

/// A list of at most `WIDTH` items, kept inline: the builder makes several per node, and as
/// heap lists they took a third of its time.
#[derive(Clone, Copy)]
struct Few<T: Copy> {
    len: usize,
    items: [T; WIDTH],
}

impl<T: Copy> Few<T> {
    fn new(fill: T) -> Self {
        Few {
            len: 0,
            items: [fill; WIDTH],
        }
    }

    fn push(&mut self, t: T) {
        self.items[self.len] = t;
        self.len += 1;
    }

    /// Removes item `k`, putting the last one in its place (as `Vec::swap_remove`).
    fn swap_remove(&mut self, k: usize) -> T {
        let t = self.items[k];
        self.len -= 1;
        self.items[k] = self.items[self.len];
        t
    }

    fn as_slice(&self) -> &[T] {
        &self.items[..self.len]
    }

    fn as_mut_slice(&mut self) -> &mut [T] {
        &mut self.items[..self.len]
    }
}

/// The binary tree as the wide builder sees it, by node id (the kd-tree's, as its name says,
/// or the kd-tree's subtrees under a regrouped top: `segment_index`).
pub struct KdView<'a, C, K> {
    /// Children of inner nodes (`None` for a leaf), and the chunk range (first, count) of the
    /// subtree of any node reached from the root: a subtree's chunks are consecutive.
    pub children: &'a C,
    pub chunks: &'a K,
    /// Sphere bounds of every node and every chunk.
    pub node_bounds: &'a [Aabb],
    pub chunk_bounds: &'a [Aabb],
    /// Packed photon reference of every chunk.
    pub chunk_refs: &'a [u32],
}

/// What the builder asks of a node (closures, so that they inline).
pub trait Children: Fn(u32) -> Option<[Option<u32>; 2]> + Sync {}
impl<F: Fn(u32) -> Option<[Option<u32>; 2]> + Sync> Children for F {}
pub trait ChunkRange: Fn(u32) -> (u32, u32) + Sync {}
impl<F: Fn(u32) -> (u32, u32) + Sync> ChunkRange for F {}

impl<C: Children, K: ChunkRange> KdView<'_, C, K> {
    fn bounds(&self, it: Item) -> Aabb {
        match it {
            Item::Node(i) => self.node_bounds[i as usize],
            Item::Chunks(f, n) => self.chunk_bounds[f as usize..(f + n) as usize]
                .iter()
                .fold(Aabb::EMPTY, |a, b| a.union(b)),
        }
    }

    /// A subtree of at most eight chunks is seen as its run of chunks.
    fn item(&self, i: u32) -> Item {
        let (f, n) = (self.chunks)(i);
        if n as usize <= WIDTH || (self.children)(i).is_none() {
            Item::Chunks(f, n)
        } else {
            Item::Node(i)
        }
    }

    /// How many items [`KdView::for_each_opened`] would give, without building them.
    fn open_count(&self, it: Item) -> Option<usize> {
        match it {
            Item::Node(i) => Some(match (self.children)(i) {
                Some(c) => c.iter().flatten().count(),
                None => 1,
            }),
            Item::Chunks(_, 1) => None,
            Item::Chunks(_, n) => Some(if n as usize <= WIDTH { n as usize } else { 2 }),
        }
    }

    /// Hands `add` the items an item opens into, in order; false (and nothing handed) for a
    /// single chunk. (Handed on instead of returned as a list: the builder opens several items
    /// per node, and copying their lists out was a tenth of its instructions.)
    fn for_each_opened(&self, it: Item, mut add: impl FnMut(Item)) -> bool {
        match it {
            Item::Node(i) => match (self.children)(i) {
                Some(c) => c.iter().flatten().for_each(|&c| add(self.item(c))),
                None => {
                    let (f, n) = (self.chunks)(i);
                    add(Item::Chunks(f, n));
                }
            },
            Item::Chunks(_, 1) => return false,
            Item::Chunks(f, n) => {
                if n as usize <= WIDTH {
                    (f..f + n).for_each(|c| add(Item::Chunks(c, 1)));
                } else {
                    let h = n / 2;
                    add(Item::Chunks(f, h));
                    add(Item::Chunks(f + h, n - h));
                }
            }
        }
        true
    }
}

/// An item a node may take as a child: its bounds, their area, and how many items it opens
/// into (0: it does not).
#[derive(Clone, Copy)]
struct Candidate {
    item: Item,
    bounds: Aabb,
    area: f32,
    opens: usize,
}

/// Collapses the kd-tree under `root` into wide nodes (upper node 0 is the root).
pub fn build<C: Children, K: ChunkRange>(view: &KdView<C, K>, root: u32) -> WideTree {
    let mut tree = WideTree::for_chunks((view.chunks)(root).1);
    let mut it = Item::Node(root);
    // A root that is one chunk, or a chain of single children, still gets a node.
    loop {
        let (mut count, mut only) = (0, it);
        if !view.for_each_opened(it, |i| (count, only) = (count + 1, i)) || count != 1 {
            break;
        }
        it = only;
    }
    emit(view, it, &mut tree, true);
    // Shrinking in place: the allocator gives back the tail without a copy.
    tree.upper.shrink_to_fit();
    tree.bottom.shrink_to_fit();
    tree
}

/// Emits the node for `top` (an upper one for the root) and what it holds; returns its index
/// and kind.
fn emit<C: Children, K: ChunkRange>(
    view: &KdView<C, K>,
    top: Item,
    tree: &mut WideTree,
    root: bool,
) -> (u32, Kind) {
    // Open the item with the largest bounds until eight children (or nothing opens).
    let mut candidates = Few::new(Candidate {
        item: Item::Chunks(0, 0),
        bounds: Aabb::EMPTY,
        area: 0.0,
        opens: 0,
    });
    let add = |c: &mut Few<Candidate>, item: Item| {
        let bounds = view.bounds(item);
        c.push(Candidate {
            item,
            bounds,
            area: area(&bounds),
            opens: view.open_count(item).unwrap_or(0),
        });
    };
    if !view.for_each_opened(top, |i| add(&mut candidates, i)) {
        add(&mut candidates, top);
    }
    loop {
        let room = WIDTH + 1 - candidates.len;
        let mut best: Option<(usize, f32)> = None;
        for (k, c) in candidates.as_slice().iter().enumerate() {
            if c.opens > 0 && c.opens <= room && best.is_none_or(|x| c.area > x.1) {
                best = Some((k, c.area));
            }
        }
        let Some((k, _)) = best else { break };
        let opened = candidates.swap_remove(k);
        view.for_each_opened(opened.item, |i| add(&mut candidates, i));
    }
    let items = candidates.as_slice();
    // Only chunks: a bottom node.
    if !root && items.iter().all(|c| matches!(c.item, Item::Chunks(_, 1))) {
        let mut leaves = Few::new((Aabb::EMPTY, 0));
        for c in items {
            if let Item::Chunks(chunk, _) = c.item {
                leaves.push((c.bounds, view.chunk_refs[chunk as usize]));
            }
        }
        return (push_bottom(tree, leaves.as_slice()), Kind::Bottom);
    }
    let id = tree.upper.len() as u32;
    tree.upper.push(UpperNode::EMPTY);
    // Runs of at most eight chunks that did not open share bottom nodes, packed first fit
    // by decreasing length: fewer, fuller nodes.
    let mut children = Few::new((Aabb::EMPTY, NO_CHILD, Kind::Chunk));
    let mut runs = Few::new((0u32, 0u32));
    let mut large = Few::new((0usize, Item::Chunks(0, 0)));
    for &Candidate {
        item: it,
        bounds: b,
        ..
    } in items
    {
        match it {
            Item::Chunks(c, 1) => children.push((b, view.chunk_refs[c as usize], Kind::Chunk)),
            Item::Chunks(f, n) if n as usize <= WIDTH => runs.push((f, n)),
            Item::Node(i) if (view.chunks)(i).1 >= PARALLEL_CHUNKS => {
                large.push((children.len, it));
                children.push((b, NO_CHILD, Kind::Upper));
            }
            _ => {
                let (child, kind) = emit(view, it, tree, false);
                children.push((b, child, kind));
            }
        }
    }
    // Large subtrees are built in parallel, each into its own lists, then appended. Which
    // subtrees those are depends on their size only, so the tree is the same for any thread
    // count.
    if large.len > 0 && rayon::current_num_threads() == 1 {
        // One thread: the same nodes, written in place instead of copied.
        for &(slot, it) in large.as_slice() {
            let (child, kind) = emit(view, it, tree, false);
            children.items[slot].1 = child;
            children.items[slot].2 = kind;
        }
    } else if large.len > 0 {
        let built: Vec<(WideTree, (u32, Kind))> = large
            .as_slice()
            .par_iter()
            .map(|&(_, it)| {
                let Item::Node(i) = it else {
                    unreachable!("only kd nodes are large")
                };
                let mut sub = WideTree::for_chunks((view.chunks)(i).1);
                let top = emit(view, it, &mut sub, false);
                (sub, top)
            })
            .collect();
        for (&(slot, _), (sub, (child, kind))) in large.as_slice().iter().zip(built) {
            let (upper, bottom) = (tree.upper.len() as u32, tree.bottom.len() as u32);
            let offset = if kind == Kind::Bottom { bottom } else { upper };
            children.items[slot].1 = child + offset;
            children.items[slot].2 = kind;
            tree.upper
                .extend(sub.upper.into_iter().map(|n| n.moved_by(upper, bottom)));
            tree.bottom.extend(sub.bottom);
        }
    }
    // First fit, longest runs first: each run's bin, then each bin's chunks.
    runs.as_mut_slice().sort_by_key(|r| std::cmp::Reverse(r.1));
    let (mut bin_len, mut bin_of, mut bin_count) = ([0u32; WIDTH], [0usize; WIDTH], 0);
    for (r, &(_, n)) in runs.as_slice().iter().enumerate() {
        let k = (0..bin_count)
            .find(|&k| bin_len[k] + n <= WIDTH as u32)
            .unwrap_or(bin_count);
        bin_count = bin_count.max(k + 1);
        bin_len[k] += n;
        bin_of[r] = k;
    }
    for bin in 0..bin_count {
        let mut leaves = Few::new((Aabb::EMPTY, 0));
        for (r, &(f, n)) in runs.as_slice().iter().enumerate() {
            if bin_of[r] == bin {
                for c in f..f + n {
                    let c = c as usize;
                    leaves.push((view.chunk_bounds[c], view.chunk_refs[c]));
                }
            }
        }
        let b = leaves
            .as_slice()
            .iter()
            .fold(Aabb::EMPTY, |a, l| a.union(&l.0));
        children.push((b, push_bottom(tree, leaves.as_slice()), Kind::Bottom));
    }
    tree.upper[id as usize] = UpperNode::new(children.as_slice());
    (id, Kind::Upper)
}

/// Appends the bottom node over `chunks` (bounds and packed references); returns its index.
fn push_bottom(tree: &mut WideTree, chunks: &[(Aabb, u32)]) -> u32 {
    tree.bottom.push(BottomNode::new(chunks));
    tree.bottom.len() as u32 - 1
}
