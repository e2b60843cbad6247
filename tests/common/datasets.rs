//! Seeded photon distributions for the oracle tests and the benchmark.
#![allow(dead_code)]

/// SplitMix64: small, seeded, good enough for test data.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.f32()
    }
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
    pub fn gauss(&mut self) -> f32 {
        let u1 = self.f32().max(1e-7);
        let u2 = self.f32();
        (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
    }
    pub fn unit_vec(&mut self) -> [f32; 3] {
        loop {
            let v = [
                self.range(-1.0, 1.0),
                self.range(-1.0, 1.0),
                self.range(-1.0, 1.0),
            ];
            let l2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
            if l2 > 1e-4 && l2 <= 1.0 {
                let l = l2.sqrt();
                return v.map(|x| x / l);
            }
        }
    }
}

pub struct Photons {
    pub name: &'static str,
    pub centers: Vec<[f32; 3]>,
    pub radii: Vec<f32>,
}

/// A distribution by name, as the benchmarks and profilers take it: `NAME@F` moves it by F
/// times its extent, `NAME~S` scales its radii by S (e.g. `room@20000`, `room~0.3`); `None`
/// for a name it does not know.
pub fn by_name(name: &str, n: usize, seed: u64) -> Option<Photons> {
    if let Some((base, f)) = name.split_once('@') {
        return Some(moved(by_name(base, n, seed)?, f.parse().ok()?, 1.0));
    }
    if let Some((base, f)) = name.split_once('~') {
        return Some(moved(by_name(base, n, seed)?, 0.0, f.parse().ok()?));
    }
    Some(match name {
        "room" => room(n, seed),
        "caustic" => caustic(n, seed),
        "uniform" => uniform(n, seed),
        "clusters" => clusters(n, seed),
        "wide-radii" => wide_radii(n, seed),
        "plane" => plane(n, seed),
        "lattice" => lattice(n, seed),
        "far-outliers" => far_outliers(n, seed),
        "one-point" => one_point(n, seed),
        "corridor" => corridor(n, seed),
        "fibres" => fibres(n, seed),
        "shell" => shell(n, seed),
        "spot" => spot(n, seed),
        "ground" => ground(n, seed),
        "multiscale" => multiscale(n, seed),
        "slab" => slab(n, seed),
        "object-in-room" => object_in_room(n, seed),
        "stripes" => stripes(n, seed),
        "falloff" => falloff(n, seed),
        _ => return None,
    })
}

/// The set moved by `shift` times its extent (along a fixed direction), its radii scaled by
/// `radius_scale`.
pub fn moved(mut ph: Photons, shift: f32, radius_scale: f32) -> Photons {
    use glam::Vec3;
    let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for c in &ph.centers {
        lo = lo.min(Vec3::from(*c));
        hi = hi.max(Vec3::from(*c));
    }
    let offset = Vec3::new(1.0, -0.3, 0.7) * (hi - lo).max_element() * shift;
    for c in ph.centers.iter_mut() {
        *c = (Vec3::from(*c) + offset).to_array();
    }
    for r in ph.radii.iter_mut() {
        *r *= radius_scale;
    }
    ph
}

/// Uniform in the unit cube; radii 0.5..2 times the mean spacing times `k`.
pub fn uniform(n: usize, seed: u64) -> Photons {
    let mut rng = Rng(seed);
    let spacing = (1.0 / n.max(1) as f32).cbrt();
    let centers = (0..n).map(|_| [rng.f32(), rng.f32(), rng.f32()]).collect();
    let radii = (0..n).map(|_| spacing * rng.range(0.75, 1.5)).collect();
    Photons {
        name: "uniform",
        centers,
        radii,
    }
}

/// Gaussian clusters of different widths.
pub fn clusters(n: usize, seed: u64) -> Photons {
    let mut rng = Rng(seed);
    let k = 6;
    let centres: Vec<([f32; 3], f32)> = (0..k)
        .map(|i| ([rng.f32(), rng.f32(), rng.f32()], 0.01 * (1 << i) as f32))
        .collect();
    let mut centers = Vec::with_capacity(n);
    let mut radii = Vec::with_capacity(n);
    for i in 0..n {
        let (c, s) = centres[i % k];
        centers.push([
            c[0] + s * rng.gauss(),
            c[1] + s * rng.gauss(),
            c[2] + s * rng.gauss(),
        ]);
        radii.push(s * 0.05 * rng.range(0.5, 2.0));
    }
    Photons {
        name: "clusters",
        centers,
        radii,
    }
}

/// Camera photons of a room: points on the six faces of a 4 x 2.6 x 5 box, seen from a camera
/// inside it, radius = footprint at the photon's distance (as in backward photon mapping).
pub fn room(n: usize, seed: u64) -> Photons {
    let mut rng = Rng(seed);
    let size = [4.0f32, 2.6, 5.0];
    let cam = [2.0f32, 1.3, 0.4];
    let area = 2.0 * (size[0] * size[1] + size[1] * size[2] + size[0] * size[2]);
    // Footprint such that a sphere holds about 10 other photons at the mean distance.
    let spacing = (area / n.max(1) as f32).sqrt();
    let mut centers = Vec::with_capacity(n);
    let mut radii = Vec::with_capacity(n);
    let faces = [
        (0usize, 1usize, 2usize, 0.0f32),
        (0, 1, 2, 1.0),
        (1, 0, 2, 0.0),
        (1, 0, 2, 1.0),
        (2, 0, 1, 0.0),
        (2, 0, 1, 1.0),
    ];
    let weights: Vec<f32> = faces.iter().map(|f| size[f.1] * size[f.2]).collect();
    let wsum: f32 = weights.iter().sum();
    for _ in 0..n {
        let mut pick = rng.f32() * wsum;
        let mut f = 0;
        while f + 1 < faces.len() && pick >= weights[f] {
            pick -= weights[f];
            f += 1;
        }
        let (fixed, a, b, side) = faces[f];
        let mut p = [0.0f32; 3];
        p[fixed] = side * size[fixed];
        p[a] = rng.f32() * size[a];
        p[b] = rng.f32() * size[b];
        let d =
            ((p[0] - cam[0]).powi(2) + (p[1] - cam[1]).powi(2) + (p[2] - cam[2]).powi(2)).sqrt();
        centers.push(p);
        radii.push(1.8 * spacing * (d / 2.5).clamp(0.3, 3.0));
    }
    Photons {
        name: "room",
        centers,
        radii,
    }
}

/// A caustic: half the photons in a tight focus with tiny radii, half a sparse background on a
/// floor with radii up to 1000 times larger.
pub fn caustic(n: usize, seed: u64) -> Photons {
    let mut rng = Rng(seed);
    let mut centers = Vec::with_capacity(n);
    let mut radii = Vec::with_capacity(n);
    let half = n / 2;
    let focus_sigma = 0.02f32;
    let focus_spacing = focus_sigma * 2.0 / (half.max(1) as f32).sqrt();
    let floor_spacing = 4.0 / ((n - half).max(1) as f32).sqrt();
    for i in 0..n {
        if i < half {
            let (gx, gz) = (rng.gauss(), rng.gauss());
            centers.push([0.5 + focus_sigma * gx, 0.0, 0.5 + focus_sigma * gz]);
            let rho = (-(gx * gx + gz * gz) / 2.0).exp();
            radii.push(focus_spacing * 2.0 / rho.sqrt().max(0.05));
        } else {
            centers.push([rng.range(-1.5, 2.5), 0.0, rng.range(-1.5, 2.5)]);
            radii.push(floor_spacing * rng.range(1.5, 3.0));
        }
    }
    Photons {
        name: "caustic",
        centers,
        radii,
    }
}

/// Uniform centres, radii log-uniform over a 1000x range.
pub fn wide_radii(n: usize, seed: u64) -> Photons {
    let mut rng = Rng(seed);
    let spacing = (1.0 / n.max(1) as f32).cbrt();
    let centers = (0..n).map(|_| [rng.f32(), rng.f32(), rng.f32()]).collect();
    let radii = (0..n)
        .map(|_| spacing * 0.05 * 1000f32.powf(rng.f32()))
        .collect();
    Photons {
        name: "wide-radii",
        centers,
        radii,
    }
}

/// Every photon at the same point.
pub fn one_point(n: usize, seed: u64) -> Photons {
    let mut rng = Rng(seed);
    Photons {
        name: "one-point",
        centers: vec![[0.25, -3.0, 7.5]; n],
        radii: (0..n).map(|_| rng.range(0.01, 0.2)).collect(),
    }
}

/// Photons on the plane z = 0.5 (no extent along z).
pub fn plane(n: usize, seed: u64) -> Photons {
    let mut rng = Rng(seed);
    let spacing = (1.0 / n.max(1) as f32).sqrt();
    let centers = (0..n).map(|_| [rng.f32(), rng.f32(), 0.5]).collect();
    let radii = (0..n).map(|_| spacing * rng.range(1.0, 2.5)).collect();
    Photons {
        name: "plane",
        centers,
        radii,
    }
}

/// Photons on an integer lattice (many centres exactly on cell faces), with duplicates.
pub fn lattice(n: usize, seed: u64) -> Photons {
    let mut rng = Rng(seed);
    let side = ((n as f32).cbrt().ceil() as usize).max(1);
    let centers = (0..n)
        .map(|i| {
            [
                (i % side) as f32,
                ((i / side) % side) as f32,
                (i / (side * side) % side) as f32,
            ]
        })
        .collect();
    let radii = (0..n).map(|_| [0.5f32, 1.0, 1.5][rng.below(3)]).collect();
    Photons {
        name: "lattice",
        centers,
        radii,
    }
}

/// A room whose light also lands far away: 99% of the photons as [`room`], 1% spread over a
/// box 1000 times as large around it (a distant ground or sky), with radii of their own
/// spacing. The store's bounds are then 1000 times the room's, and the room a small corner.
pub fn far_outliers(n: usize, seed: u64) -> Photons {
    outliers_over(n, seed, 5000.0)
}

/// As [`far_outliers`], with the distant 1% over a box `side` wide. From about 1e5 on, the
/// room's photons crowd finer than the split paths' deepest cells (2^-20 of the bounds).
pub fn outliers_over(n: usize, seed: u64, side: f32) -> Photons {
    let far = n / 100;
    let mut ph = room(n - far, seed);
    let mut rng = Rng(seed ^ 0x9e37_79b9_7f4a_7c15);
    let spacing = side / (far.max(1) as f32).cbrt();
    for _ in 0..far {
        ph.centers.push([
            rng.range(-0.5, 0.5) * side,
            rng.range(-0.5, 0.5) * side,
            rng.range(-0.5, 0.5) * side,
        ]);
        ph.radii.push(spacing * rng.range(0.75, 1.5));
    }
    ph.name = "far-outliers";
    ph
}

/// Camera photons of a corridor 60 x 2.5 x 3 (bounds 24 times longer than wide), traced from
/// a camera near one end in directions spread evenly over the sphere, as backward photon
/// mapping places them: their density falls with the square of the distance while their
/// footprints grow with it, over a 60x range.
pub fn corridor(n: usize, seed: u64) -> Photons {
    let mut rng = Rng(seed);
    let size = [60.0f32, 2.5, 3.0];
    let cam = [1.0f32, 1.25, 1.5];
    // The angle between neighbouring camera rays.
    let angle = (4.0 * std::f32::consts::PI / n.max(1) as f32).sqrt();
    let mut centers = Vec::with_capacity(n);
    let mut radii = Vec::with_capacity(n);
    for _ in 0..n {
        let d = rng.unit_vec();
        // The nearest wall the ray meets.
        let t = (0..3)
            .map(|a| {
                let wall = if d[a] > 0.0 { size[a] } else { 0.0 };
                if d[a] == 0.0 {
                    f32::INFINITY
                } else {
                    (wall - cam[a]) / d[a]
                }
            })
            .fold(f32::INFINITY, f32::min);
        let p = [0, 1, 2].map(|a| (cam[a] + d[a] * t).clamp(0.0, size[a]));
        centers.push(p);
        radii.push(2.0 * angle * t * rng.range(0.8, 1.25));
    }
    Photons {
        name: "corridor",
        centers,
        radii,
    }
}

/// Camera photons of open ground: a camera 1.7 above a plane 20 km wide, its rays spread evenly
/// over the lower half of the sphere, each footprint `t * angle / sqrt(cos)` as a pixel's
/// grows with distance and slant. Near the camera the photons are millimetres apart, 1e-7 of
/// the bounds; towards the horizon metres.
pub fn ground(n: usize, seed: u64) -> Photons {
    let mut rng = Rng(seed);
    let (height, half) = (1.7f32, 1.0e4f32);
    let angle = (2.0 * std::f32::consts::PI / n.max(1) as f32).sqrt();
    let mut centers = Vec::with_capacity(n);
    let mut radii = Vec::with_capacity(n);
    while centers.len() < n {
        let d = rng.unit_vec();
        if d[1] >= 0.0 {
            continue;
        }
        let t = height / -d[1];
        let (x, z) = (d[0] * t, d[2] * t);
        if x.abs() > half || z.abs() > half {
            continue;
        }
        centers.push([x, 0.0, z]);
        radii.push(2.0 * angle * t / (-d[1]).sqrt() * rng.range(0.8, 1.25));
    }
    Photons {
        name: "ground",
        centers,
        radii,
    }
}

/// Photons along 1000 thin fibres (hair, or light along the edges of a guide): straight runs
/// 0.1-0.6 long in the unit cube, 1e-4 thick, radii of the spacing along a fibre.
pub fn fibres(n: usize, seed: u64) -> Photons {
    // The fibres are the same for every seed (a scene), the photons on them not.
    let mut layout = Rng(0x5eed_f1b5);
    let k = 1000usize.min(n.max(1));
    let runs: Vec<([f32; 3], [f32; 3], f32)> = (0..k)
        .map(|_| {
            let a = [layout.f32(), layout.f32(), layout.f32()];
            let len = layout.range(0.1, 0.6);
            (a, layout.unit_vec(), len)
        })
        .collect();
    let mut rng = Rng(seed);
    let total: f32 = runs.iter().map(|r| r.2).sum();
    let spacing = total / n.max(1) as f32;
    let mut centers = Vec::with_capacity(n);
    let mut radii = Vec::with_capacity(n);
    for i in 0..n {
        let (a, d, len) = runs[i % k];
        let t = rng.f32() * len;
        centers.push([0, 1, 2].map(|j| a[j] + d[j] * t + 1e-4 * rng.gauss()));
        radii.push(spacing * rng.range(2.0, 6.0));
    }
    Photons {
        name: "fibres",
        centers,
        radii,
    }
}

/// Photons on a sphere of radius 1 (a dome seen from inside), radii of their spacing.
pub fn shell(n: usize, seed: u64) -> Photons {
    let mut rng = Rng(seed);
    let spacing = (4.0 * std::f32::consts::PI / n.max(1) as f32).sqrt();
    let centers = (0..n).map(|_| rng.unit_vec()).collect();
    let radii = (0..n).map(|_| spacing * rng.range(1.2, 2.4)).collect();
    Photons {
        name: "shell",
        centers,
        radii,
    }
}

/// A spotlight on a floor 10 x 10: 95% of the photons in a Gaussian pool (sigma 0.3), 5%
/// spread evenly, each radius adapted to the density where it lies (as progressive radii do),
/// so radii vary smoothly over a 100x range with the density.
pub fn spot(n: usize, seed: u64) -> Photons {
    let mut rng = Rng(seed);
    let sigma = 0.3f32;
    let pool = (n as f32 * 0.95) as usize;
    let floor_density = (n - pool).max(1) as f32 / 100.0;
    let peak = pool as f32 / (std::f32::consts::TAU * sigma * sigma);
    let mut centers = Vec::with_capacity(n);
    let mut radii = Vec::with_capacity(n);
    for i in 0..n {
        let (x, z) = if i < pool {
            (sigma * rng.gauss(), sigma * rng.gauss())
        } else {
            (rng.range(-5.0, 5.0), rng.range(-5.0, 5.0))
        };
        let density = floor_density + peak * (-(x * x + z * z) / (2.0 * sigma * sigma)).exp();
        centers.push([x, 0.0, z]);
        radii.push(2.0 * rng.range(0.8, 1.25) / density.sqrt());
    }
    Photons {
        name: "spot",
        centers,
        radii,
    }
}

/// Where the benchmarks' volume segments start (light paths in a medium): the box of a set's
/// centres, padded to a quarter of its largest side on axes where it is thinner.
pub struct VolumeBox {
    lo: glam::Vec3,
    hi: glam::Vec3,
    diag: f32,
}

impl VolumeBox {
    pub fn of(centers: &[[f32; 3]]) -> VolumeBox {
        use glam::Vec3;
        let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        for c in centers {
            lo = lo.min(Vec3::from(*c));
            hi = hi.max(Vec3::from(*c));
        }
        let pad = ((hi - lo).max_element() * 0.25 - (hi - lo)).max(Vec3::ZERO) * 0.5;
        let (lo, hi) = (lo - pad, hi + pad);
        VolumeBox {
            lo,
            hi,
            diag: (hi - lo).length(),
        }
    }

    /// A segment from a random point of the box in a random direction, up to half the box's
    /// diagonal long.
    pub fn segment(&self, rng: &mut Rng) -> bpm::Segment {
        let (lo, hi) = (self.lo, self.hi);
        let o = lo + (hi - lo) * glam::Vec3::new(rng.f32(), rng.f32(), rng.f32());
        let dir = glam::Vec3::from(rng.unit_vec());
        bpm::Segment::new(o, dir, 0.0, rng.f32() * 0.5 * self.diag)
    }
}

/// A chord: the segment between two of `centers` picked at random (often along a wall).
pub fn chord(centers: &[[f32; 3]], rng: &mut Rng) -> bpm::Segment {
    let a = glam::Vec3::from(centers[rng.below(centers.len())]);
    let b = glam::Vec3::from(centers[rng.below(centers.len())]);
    bpm::Segment::new(a, b - a, 0.0, 1.0)
}

/// Clusters of clusters: 12 groups spread 2.5 about the middle of a 10 m cube, 12 clusters
/// spread 0.5 about each, and 12 spread 0.05 about each of those, whose photons spread 5-50 mm
/// about them; radii from the smallest clusters' spacing. The clusters are the same for every
/// seed (a scene), the photons in them not.
pub fn multiscale(n: usize, seed: u64) -> Photons {
    let mut layout = Rng(0x5ca1_e5ca);
    let mut near = |c: [f32; 3], s: f32| c.map(|v| v + layout.gauss() * s);
    let tops: Vec<[f32; 3]> = (0..12).map(|_| near([5.0; 3], 2.5)).collect();
    let mids: Vec<[f32; 3]> = (0..144).map(|i| near(tops[i / 12], 0.5)).collect();
    let lows: Vec<([f32; 3], f32)> = (0..1728)
        .map(|i| {
            (
                near(mids[i / 12], 0.05),
                0.005 * (1.0 + 9.0 * (i % 10) as f32 / 9.0),
            )
        })
        .collect();
    let mut rng = Rng(seed);
    let per_cluster = (n as f32 / lows.len() as f32).max(1.0);
    let mut centers = Vec::with_capacity(n);
    let mut radii = Vec::with_capacity(n);
    for _ in 0..n {
        let (c, s) = lows[rng.below(lows.len())];
        centers.push(c.map(|v| v + rng.gauss() * s));
        radii.push(2.5 * s / per_cluster.cbrt() * rng.range(0.8, 1.25));
    }
    Photons {
        name: "multiscale",
        centers,
        radii,
    }
}

/// Ground fog: volume photons in a slab 20 x 0.1 x 20, radii of their spacing.
pub fn slab(n: usize, seed: u64) -> Photons {
    let mut rng = Rng(seed);
    let spacing = (20.0 * 0.1 * 20.0 / n.max(1) as f32).cbrt();
    let centers = (0..n)
        .map(|_| {
            [
                rng.range(-10.0, 10.0),
                rng.range(0.0, 0.1),
                rng.range(-10.0, 10.0),
            ]
        })
        .collect();
    let radii = (0..n).map(|_| spacing * rng.range(1.5, 3.0)).collect();
    Photons {
        name: "slab",
        centers,
        radii,
    }
}

/// A floor 10 m wide with half the photons on it and half on a ball 5 cm across above its
/// centre (a small lit object in a large scene: its photons 113 times closer together), radii
/// of the local spacing.
pub fn object_in_room(n: usize, seed: u64) -> Photons {
    let mut rng = Rng(seed);
    let half = (n / 2).max(1) as f32;
    let floor_spacing = 10.0 / half.sqrt();
    let ball_spacing = (4.0 * std::f32::consts::PI * 0.025f32 * 0.025 / half).sqrt();
    let mut centers = Vec::with_capacity(n);
    let mut radii = Vec::with_capacity(n);
    for i in 0..n {
        if i % 2 == 0 {
            let v = rng.unit_vec();
            centers.push([5.0 + v[0] * 0.025, 1.0 + v[1] * 0.025, 5.0 + v[2] * 0.025]);
            radii.push(ball_spacing * rng.range(1.5, 3.0));
        } else {
            centers.push([rng.range(0.0, 10.0), 0.0, rng.range(0.0, 10.0)]);
            radii.push(floor_spacing * rng.range(1.5, 3.0));
        }
    }
    Photons {
        name: "object-in-room",
        centers,
        radii,
    }
}

/// Light through blinds: 90% of the photons on 40 stripes 2 cm wide across a floor 8 m
/// wide, the rest spread evenly; radii from the density (about 9.5x apart).
pub fn stripes(n: usize, seed: u64) -> Photons {
    let mut rng = Rng(seed);
    let lit = n * 9 / 10;
    let stripe_density = lit.max(1) as f32 / (40.0 * 0.02 * 8.0);
    let dim_density = (n - lit).max(1) as f32 / 64.0;
    let mut centers = Vec::with_capacity(n);
    let mut radii = Vec::with_capacity(n);
    for i in 0..n {
        let (z, density) = if i < lit {
            (
                rng.below(40) as f32 * 0.2 + rng.range(0.0, 0.02),
                stripe_density,
            )
        } else {
            (rng.range(0.0, 8.0), dim_density)
        };
        centers.push([rng.range(0.0, 8.0), 0.0, z]);
        radii.push(2.0 / density.sqrt() * rng.range(0.8, 1.25));
    }
    Photons {
        name: "stripes",
        centers,
        radii,
    }
}

/// A lamp at one end of a hall's floor 100 x 2: density falling as `1 / (x + 0.01)^2` over
/// eight decades, radii from the density (four decades).
pub fn falloff(n: usize, seed: u64) -> Photons {
    let mut rng = Rng(seed);
    // x by inverse transform sampling of the density on [0, 100].
    let (a, b) = (1.0 / 0.01f32, 1.0 / 100.01f32);
    let per_unit = n.max(1) as f32 / (a - b) / 2.0;
    let mut centers = Vec::with_capacity(n);
    let mut radii = Vec::with_capacity(n);
    for _ in 0..n {
        let x = 1.0 / (a - rng.f32() * (a - b)) - 0.01;
        let density = per_unit / ((x + 0.01) * (x + 0.01));
        centers.push([x, 0.0, rng.range(0.0, 2.0)]);
        radii.push(2.0 / density.sqrt() * rng.range(0.8, 1.25));
    }
    Photons {
        name: "falloff",
        centers,
        radii,
    }
}
