//! What a store is built from: its kind, the queries it is built for, how the hash tree
//! chooses its table levels, and the build parameters.

/// For a `#[repr(u32)]` enum, every value (`ALL`), each value's name as the command lines and
/// benchmarks spell it, the value of a name, and the value of a number (where the C ABI passes
/// one; the number back as the error when no value has it).
macro_rules! named_values {
    ($ty:ident { $($value:ident = $name:literal),+ $(,)? }) => {
        impl $ty {
            pub const ALL: [$ty; [$($ty::$value),+].len()] = [$($ty::$value),+];

            pub fn name(self) -> &'static str {
                match self {
                    $($ty::$value => $name,)+
                }
            }

            pub fn from_name(s: &str) -> Option<$ty> {
                $ty::ALL.into_iter().find(|v| v.name() == s)
            }
        }

        impl TryFrom<u32> for $ty {
            type Error = u32;
            fn try_from(v: u32) -> Result<Self, u32> {
                $ty::ALL.into_iter().find(|k| *k as u32 == v).ok_or(v)
            }
        }
    };
}

/// Which structure a store uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum StoreKind {
    /// The paper's kd-tree split at cell centres, overlaid with multi-level hash tables.
    HashTree = 0,
    /// A binary kd-tree over the centres with sphere bounds per node (the paper's baseline).
    KdTree = 1,
    /// One uniform grid stored as a hash table (pbrt's SPPM grid).
    HashedGrid = 2,
    /// Every photon tested: the oracle.
    BruteForce = 3,
}

named_values!(StoreKind {
    HashTree = "hash-tree",
    KdTree = "kd-tree",
    HashedGrid = "hashed-grid",
    BruteForce = "brute-force",
});

/// How the hash tree chooses the depths of its tables.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum LevelRule {
    /// The least expected point-query cost (probes, list lengths) plus memory, from the
    /// build's counters per depth, with the tables' bytes per photon capped.
    #[default]
    CostModel = 0,
    /// The paper's rule: the depth with the most leaves no deeper than `max_table_depth`,
    /// capped by `table_entry_budget`.
    Paper = 1,
}

named_values!(LevelRule {
    CostModel = "cost-model",
    Paper = "paper",
});

/// The queries a store is built to answer fast. The hash tree answers points from its tables
/// and segments from a second index over the same chunks; a store that is only ever asked one
/// kind (a renderer's surface photons, asked at light hits, and its volume photons, asked by
/// beams) skips the other's build (12-17% of it for points, 28-33% for segments, on the
/// captured phases). The other kind is still answered exactly, by testing every photon:
/// correct, but in linear time. The other store kinds build one structure for both and ignore
/// this.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum Queries {
    #[default]
    PointsAndSegments = 0,
    Points = 1,
    Segments = 2,
}

named_values!(Queries {
    PointsAndSegments = "points-and-segments",
    Points = "points",
    Segments = "segments",
});

impl Queries {
    /// Whether point queries get their index.
    pub fn points(self) -> bool {
        self != Queries::Segments
    }

    /// Whether segment queries get their index.
    pub fn segments(self) -> bool {
        self != Queries::Points
    }
}

/// Build parameters. Each kind reads the fields that concern it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StoreParams {
    pub kind: StoreKind,
    /// Hash tree and kd-tree: a node with at most this many photons becomes a leaf. The hash
    /// tree references a leaf in chunks of up to 8 consecutive photons (one SIMD block), each with
    /// its own bounds. 32 is the best setting for both kinds on the benchmark distributions.
    pub leaf_size: u32,
    /// Hash tree: how many levels of tables at most (1 = a single table). The default, 3,
    /// reaches photons whose spacing changes by more than `max_table_depth` levels across a
    /// table (open ground from a camera's feet to the horizon): below the root, a table gets
    /// next-level tables only where its leaves lie deeper than it may reach, and where the
    /// cost model finds them cheaper.
    pub max_table_levels: u32,
    /// Hash tree: the deepest level, relative to its node, that a table may be laid on (<= 30).
    pub max_table_depth: u32,
    /// Hash tree: a table level is admissible while its estimated cell entries stay within this
    /// many per leaf of the subtree (guards against shallow leaves covering 2^k cells). Read
    /// by the paper's level rule only.
    pub table_entry_budget: f32,
    /// Hash tree: how the table depths are chosen.
    pub level_rule: LevelRule,
    /// Hash tree: a leaf whose sphere bounds cover more cells of a table than this goes into the
    /// table's overflow list (tested by every query reaching that table) instead.
    pub overflow_cells: u32,
    /// Hashed grid: cell edge as a multiple of the largest radius (pbrt uses 1).
    pub grid_cell_scale: f32,
    /// Build threads; 0 uses the current rayon pool (the global one outside any). Another count
    /// runs on a pool that the calling thread, if it is not a rayon worker, keeps for its later
    /// builds with that count (two counts at most; [`super::release_build_scratch`] drops
    /// them). The structure does not depend on it.
    pub threads: u32,
    /// Hash tree: which queries get an index (see [`Queries`]).
    pub queries: Queries,
}

impl StoreParams {
    pub fn new(kind: StoreKind) -> Self {
        StoreParams {
            kind,
            leaf_size: 32,
            max_table_levels: 3,
            max_table_depth: 24,
            table_entry_budget: 4.0,
            level_rule: LevelRule::CostModel,
            overflow_cells: 512,
            grid_cell_scale: 1.0,
            threads: 0,
            queries: Queries::PointsAndSegments,
        }
    }

    /// These parameters, for stores asked only `queries` (where the caller knows which).
    pub fn for_queries(&self, queries: Queries) -> StoreParams {
        StoreParams { queries, ..*self }
    }
}

impl Default for StoreParams {
    fn default() -> Self {
        StoreParams::new(StoreKind::HashTree)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The names and numbers that the command lines, the benchmarks and the C ABI use, value by
    /// value and in the order of `ALL`; each leads back to its value, and a name or number of
    /// no value leads to none (the number coming back as the error).
    #[test]
    fn names_and_numbers_give_back_each_value() {
        fn check<T: Copy + PartialEq + std::fmt::Debug + TryFrom<u32, Error = u32>>(
            all: &[T],
            expected: &[(T, &str, u32)],
            name: fn(T) -> &'static str,
            from_name: fn(&str) -> Option<T>,
        ) {
            assert_eq!(all, expected.iter().map(|e| e.0).collect::<Vec<_>>());
            for &(v, n, k) in expected {
                assert_eq!(name(v), n);
                assert_eq!(from_name(n), Some(v));
                assert_eq!(T::try_from(k), Ok(v));
            }
            assert_eq!(from_name("no-such-name"), None);
            let unused = expected.iter().map(|e| e.2).max().unwrap() + 1;
            assert_eq!(T::try_from(unused), Err(unused));
        }
        use {LevelRule as L, Queries as Q, StoreKind as K};
        check(
            &K::ALL,
            &[
                (K::HashTree, "hash-tree", 0),
                (K::KdTree, "kd-tree", 1),
                (K::HashedGrid, "hashed-grid", 2),
                (K::BruteForce, "brute-force", 3),
            ],
            K::name,
            K::from_name,
        );
        check(
            &L::ALL,
            &[(L::CostModel, "cost-model", 0), (L::Paper, "paper", 1)],
            L::name,
            L::from_name,
        );
        check(
            &Q::ALL,
            &[
                (Q::PointsAndSegments, "points-and-segments", 0),
                (Q::Points, "points", 1),
                (Q::Segments, "segments", 2),
            ],
            Q::name,
            Q::from_name,
        );
    }
}
