//! Where each camera photon's surface ends within its disc, from the photons of nearby pixels:
//! the photons near an edge, the walls of concave corners, and the photons inside their
//! surface.

use super::camera_pass::SurfacePhotons;
use super::photon_map::KERNEL_FLATNESS;
use glam::Vec3;
use rayon::prelude::*;
use std::f32::consts::PI;
use std::time::Instant;

/// Distances, in the photon's plane, from its centre to the walls of a concave corner that
/// meet its surface there (`f32::INFINITY`: none).
pub(crate) type Walls = [f32; 2];

/// What a phase's camera photons tell of where each photon's surface ends within its disc,
/// from the photons of the pixels within two of its own (and of its own pixel; up to four
/// photons of each pixel are looked at):
///
/// - A photon behind the plane and off the surface (the floor beyond a table's edge, the
///   reflector under a light guide's dot), or a pixel without photons, puts the photon near
///   an edge ([`SurfaceLimits::edges`]), where its disc may reach past its surface: the
///   light pass measures the share of each ring on the surface with probe rays
///   ([`super::coverage`]). On the surface means off its plane by at most
///   [`KERNEL_FLATNESS`] times the distance (or the radius, if more) and facing within 60
///   degrees of it. The test errs on the side of an edge, which costs only the probes.
/// - A photon in front of the plane is an occluder or the other wall of a concave corner,
///   where no light passes the plane. A steep one (at least 30 degrees from the plane) gives a
///   wall ([`SurfaceLimits::walls`]): the line where its plane meets the photon's. The part of
///   the disc behind a wall holds no surface, so the kernel's area leaves it out
///   ([`disc_share`]); otherwise the corners of a room come out too dark. (Near an edge the
///   probes see the walls too, and replace them.)
pub(crate) struct SurfaceLimits {
    pub edges: Vec<u32>,
    pub walls: Vec<Walls>,
    /// Per photon: every neighbour checked lies on its surface (no edge, wall or occluder
    /// within two pixels).
    pub interior: Vec<bool>,
}

impl SurfaceLimits {
    #[cfg(test)]
    pub fn of(photons: &SurfacePhotons, image: (u32, u32)) -> SurfaceLimits {
        Self::of_timed(photons, image).0
    }

    /// `SurfaceLimits::of` (the tests' spelling) and the seconds it took, summed over the threads that worked on
    /// it (as the renderer's stage times count).
    pub fn of_timed(photons: &SurfacePhotons, image: (u32, u32)) -> (SurfaceLimits, f64) {
        let start = Instant::now();
        const REACH: i64 = 2;
        const SAMPLES_PER_PIXEL_CHECKED: usize = 4;
        let (width, height) = (image.0 as i64, image.1 as i64);
        let pixels = (width * height) as usize;
        // The photons of each pixel: `order[first[p]..first[p + 1]]`.
        let mut first = vec![0u32; pixels + 1];
        for p in &photons.photons {
            if (p.pixel as usize) < pixels {
                first[p.pixel as usize + 1] += 1;
            }
        }
        for i in 0..pixels {
            first[i + 1] += first[i];
        }
        let mut order = vec![0u32; first[pixels] as usize];
        let mut next = first.clone();
        for (i, p) in photons.photons.iter().enumerate() {
            if (p.pixel as usize) < pixels {
                order[next[p.pixel as usize] as usize] = i as u32;
                next[p.pixel as usize] += 1;
            }
        }
        // (near an edge, walls, interior) of photon i.
        let limits = |i: usize| -> (bool, Walls, bool) {
            let p = &photons.photons[i];
            let (n, c, r) = (p.frame.n, Vec3::from(photons.centers[i]), photons.radii[i]);
            let mut walls = [f32::INFINITY; 2];
            if p.pixel as usize >= pixels {
                return (true, walls, false);
            }
            // The in-plane direction towards the nearest wall, to tell a second one from it.
            let mut nearest_towards = Vec3::ZERO;
            let mut edge = false;
            let mut all_on_surface = true;
            let (x, y) = ((p.pixel as i64) % width, (p.pixel as i64) / width);
            for ny in (y - REACH).max(0)..=(y + REACH).min(height - 1) {
                for nx in (x - REACH).max(0)..=(x + REACH).min(width - 1) {
                    let q = (ny * width + nx) as usize;
                    let members = &order[first[q] as usize..first[q + 1] as usize];
                    edge |= members.is_empty();
                    for &j in members.iter().take(SAMPLES_PER_PIXEL_CHECKED) {
                        let q = Vec3::from(photons.centers[j as usize]);
                        let word = neighbour(n, c, r, q, photons.photons[j as usize].frame.n);
                        all_on_surface &= matches!(word, Neighbour::OnSurface);
                        match word {
                            Neighbour::OnSurface | Neighbour::InFront => {}
                            Neighbour::Behind => edge = true,
                            Neighbour::Wall { distance, towards } => {
                                let apart = towards.dot(nearest_towards) < 0.7;
                                if distance < walls[0] {
                                    if apart {
                                        walls[1] = walls[0];
                                    }
                                    walls[0] = distance;
                                    nearest_towards = towards;
                                } else if distance < walls[1] && apart {
                                    walls[1] = distance;
                                }
                            }
                        }
                    }
                }
            }
            (edge, walls, all_on_surface && !edge)
        };
        let serial = start.elapsed().as_secs_f64();
        // In parallel chunks, each timed.
        const CHUNK: usize = 4096;
        type Part = (Vec<(bool, Walls, bool)>, f64);
        let parts: Vec<Part> = (0..photons.len().div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let t = Instant::now();
                let part = (c * CHUNK..((c + 1) * CHUNK).min(photons.len()))
                    .map(limits)
                    .collect();
                (part, t.elapsed().as_secs_f64())
            })
            .collect();
        let t = Instant::now();
        let all = parts.iter().flat_map(|p| &p.0);
        let found = SurfaceLimits {
            edges: all
                .clone()
                .zip(0u32..)
                .filter(|(l, _)| l.0)
                .map(|(_, i)| i)
                .collect(),
            walls: all.clone().map(|l| l.1).collect(),
            interior: all.map(|l| l.2).collect(),
        };
        let tasks: f64 = parts.iter().map(|p| p.1).sum();
        (found, serial + tasks + t.elapsed().as_secs_f64())
    }
}

/// What a camera photon at `q` (normal `nq`) says of the surface of the photon at `c`
/// (normal `n`, radius `r`): see [`SurfaceLimits`].
enum Neighbour {
    OnSurface,
    /// Behind the plane and off the surface: the photon's surface ends near it.
    Behind,
    /// In front of the plane but not steep: an occluder.
    InFront,
    /// In front and steep: a wall whose plane meets the photon's plane at `distance` from
    /// `c`, in the in-plane direction `towards`.
    Wall {
        distance: f32,
        towards: Vec3,
    },
}

fn neighbour(n: Vec3, c: Vec3, r: f32, q: Vec3, nq: Vec3) -> Neighbour {
    let to = q - c;
    let off = n.dot(to);
    let reach2 = to.length_squared().max(r * r);
    if off * off <= KERNEL_FLATNESS * KERNEL_FLATNESS * reach2 && n.dot(nq) >= 0.5 {
        return Neighbour::OnSurface;
    }
    if off <= 0.0 {
        return Neighbour::Behind;
    }
    // The wall's line at in-plane distance `d` (the wall faces the photon, so the centre is
    // on its open side).
    let m = nq - n * n.dot(nq);
    let sin = m.length();
    let d = nq.dot(-to) / sin.max(f32::MIN_POSITIVE);
    if sin < 0.5 || d.is_nan() || d < 0.0 {
        return Neighbour::InFront;
    }
    Neighbour::Wall {
        distance: d,
        towards: -m / sin,
    }
}

/// The share of a disc of radius `radius` on the open side of walls at distances `walls`
/// from its centre: the circular segment beyond each wall is cut off (for two walls each
/// share is taken alone and the two multiplied, which is exact for perpendicular walls unless
/// both cut the same part of the disc).
pub(crate) fn disc_share(walls: Walls, radius: f32) -> f32 {
    let share = |d: f32| {
        if d >= radius {
            return 1.0;
        }
        // The circular segment beyond a chord at t radii from the centre, over the disc.
        let t = (d / radius).max(0.0);
        1.0 - (t.acos() - t * (1.0 - t * t).sqrt()) / PI
    };
    share(walls[0]) * share(walls[1])
}

/// Scales the radius of every photon inside its surface ([`SurfaceLimits::interior`]) by
/// `scale` ([`RenderParams::interior_radius_scale`](crate::render::params::RenderParams::interior_radius_scale)).
pub(crate) fn widen_interior(photons: &mut SurfacePhotons, limits: &SurfaceLimits, scale: f32) {
    if scale == 1.0 {
        return;
    }
    for (r, &inside) in photons.radii.iter_mut().zip(&limits.interior) {
        if inside {
            *r *= scale;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::bsdf::Bsdf;
    use crate::render::photon::photon_map::GatherPhoton;
    use crate::render::photon::test_scenes::photon;
    use crate::render::sampling::Frame;

    #[test]
    fn photons_near_an_edge_are_told_from_those_inside_their_surface() {
        // An 8 x 8 image, a photon per pixel on the plane z = 0, but those of column 7 on a
        // step 1 lower. A photon is near an edge when a photon of the 5 x 5 pixels around it
        // lies behind its plane: columns 5 and 6 see the step. Column 7 sees only photons in
        // front of its plane (the step's wall, as in a corner), and pixels beyond the image
        // say nothing.
        let mut photons = SurfacePhotons::default();
        let diffuse = Bsdf::Diffuse { albedo: Vec3::ONE };
        for pixel in 0..64u32 {
            let (x, y) = (pixel % 8, pixel / 8);
            let mut p = photon(diffuse, Vec3::Z, 0);
            p.pixel = pixel;
            photons.photons.push(p);
            let z = if x == 7 { -1.0 } else { 0.0 };
            photons.centers.push([x as f32, y as f32, z]);
            photons.radii.push(0.5);
        }
        let limits = SurfaceLimits::of(&photons, (8, 8));
        let want: Vec<u32> = (0..64).filter(|p| (5..=6).contains(&(p % 8))).collect();
        assert_eq!(limits.edges, want);
        // Inside: columns 0 to 4, whose 5 x 5 pixels all hold photons of their plane; not the
        // step (a wall in front) nor the columns that see it.
        for (i, &inside) in limits.interior.iter().enumerate() {
            assert_eq!(inside, i % 8 <= 4, "photon {i}");
        }
        let mut widened = photons.clone();
        widen_interior(&mut widened, &limits, 2.0);
        for (i, &r) in widened.radii.iter().enumerate() {
            assert_eq!(r, if i % 8 <= 4 { 1.0 } else { 0.5 }, "photon {i}");
        }
        // A gentle curve (z = -x^2 / 200, a radius of 100) keeps photons inside; a pixel
        // without a photon does not.
        for (i, c) in photons.centers.iter_mut().enumerate() {
            let x = (i % 8) as f32;
            *c = [x, (i / 8) as f32, -x * x / 200.0];
        }
        photons.photons[0].pixel = 63;
        let edges = SurfaceLimits::of(&photons, (8, 8)).edges;
        assert!(!edges.contains(&(8 * 3 + 5)), "curved but inside");
        assert!(
            edges.contains(&(8 * 2 + 2)),
            "next to the pixel without a photon"
        );
    }

    #[test]
    fn walls_of_a_corner_cut_the_disc_area() {
        assert_eq!(disc_share([f32::INFINITY; 2], 1.0), 1.0);
        assert_eq!(disc_share([2.0, f32::INFINITY], 1.0), 1.0);
        assert!((disc_share([0.0, f32::INFINITY], 1.0) - 0.5).abs() < 1e-6);
        assert!((disc_share([0.0, 0.0], 1.0) - 0.25).abs() < 1e-6);
        // A chord half a radius from the centre leaves 1 - (pi/3 - sqrt(3)/4) / pi.
        let want = 1.0 - (PI / 3.0 - 3f32.sqrt() / 4.0) / PI;
        assert!((disc_share([0.5, f32::INFINITY], 1.0) - want).abs() < 1e-6);
        // A floor (z = 0, facing +z) seen in columns 0 to 6 of an 8 x 8 image, and in column 7
        // a wall at x = 6.5 facing -x, in front of the floor's plane: the floor photons of
        // columns 5 and 6 have the wall 1.5 and 0.5 away; the others see no wall.
        let mut photons = SurfacePhotons::default();
        let diffuse = Bsdf::Diffuse { albedo: Vec3::ONE };
        for pixel in 0..64u32 {
            let (x, y) = ((pixel % 8) as f32, (pixel / 8) as f32);
            let (n, c) = if x < 7.0 {
                (Vec3::Z, [x, y, 0.0])
            } else {
                (Vec3::NEG_X, [6.5, y, 1.0])
            };
            let mut p = photon(diffuse, Vec3::Z, 0);
            p.frame = Frame::new(n);
            p.pixel = pixel;
            photons.photons.push(p);
            photons.centers.push(c);
            photons.radii.push(0.5);
        }
        let limits = SurfaceLimits::of(&photons, (8, 8));
        for y in 0..8 {
            let wall = |x: u32| limits.walls[(8 * y + x) as usize][0];
            assert!((wall(5) - 1.5).abs() < 1e-5 && (wall(6) - 0.5).abs() < 1e-5);
            assert_eq!(wall(4), f32::INFINITY);
            assert_eq!(limits.walls[(8 * y + 6) as usize][1], f32::INFINITY);
        }
        assert!(
            limits.edges.is_empty(),
            "a corner is no edge: {:?}",
            limits.edges
        );
        let g = GatherPhoton::new(&photons.photons[6], Vec3::new(6.0, 0.0, 0.0), 1.0)
            .with_walls(limits.walls[6]);
        let want = PI * 0.25 * disc_share([0.5, f32::INFINITY], 0.5);
        assert!((g.ring_area(1) - want).abs() < 1e-6);
    }
}
