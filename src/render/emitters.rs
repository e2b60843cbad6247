//! Light sources: emissive triangles (one-sided, radiance `radiance` on the side the winding
//! faces) and point lights (intensity `intensity`), chosen in proportion to their power.

use super::input::{check_colour_at_most, InputError};
use super::sampling::{
    cosine_hemisphere, uniform_sphere, uniform_triangle, Frame, UNIFORM_SPHERE_PDF,
};
use crate::store::MAX_COORD;
use glam::Vec3;
use std::f32::consts::PI;

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Emitter {
    Triangle { v: [Vec3; 3], radiance: Vec3 },
    Point { position: Vec3, intensity: Vec3 },
}

/// Where a light path starts: `flux` is its power weight (`Le cos / (pdf_pos pdf_dir)` divided
/// by the probability of picking this emitter).
#[derive(Clone, Copy, Debug)]
pub struct Emission {
    pub position: Vec3,
    pub normal: Option<Vec3>,
    pub dir: Vec3,
    pub flux: Vec3,
}

/// Light arriving at a point from a sampled emitter position, for next-event estimation.
#[derive(Clone, Copy, Debug)]
pub struct DirectSample {
    /// Unit direction from the shading point towards the light.
    pub wi: Vec3,
    pub distance: f32,
    /// `Le / pdf` in solid angle (already divided by the pick probability); for a point light
    /// `I / d^2 / p_pick`.
    pub weight: Vec3,
    /// Solid-angle density of `wi` (pick probability included); `INFINITY` for a point light.
    pub pdf: f32,
}

fn mean(c: Vec3) -> f32 {
    (c.x + c.y + c.z) / 3.0
}

impl Emitter {
    fn area_normal(v: &[Vec3; 3]) -> (f32, Vec3) {
        let c = (v[1] - v[0]).cross(v[2] - v[0]);
        let len = c.length();
        (0.5 * len, if len > 0.0 { c / len } else { Vec3::ZERO })
    }

    /// Emitted power (mean over the channels): `pi A L` or `4 pi I`.
    pub fn power(&self) -> f32 {
        match self {
            Emitter::Triangle { v, radiance } => PI * Self::area_normal(v).0 * mean(*radiance),
            Emitter::Point { intensity, .. } => 4.0 * PI * mean(*intensity),
        }
    }

    /// True for a usable emitter: finite data, power > 0, and a triangle with area.
    pub fn is_valid(&self) -> bool {
        match self {
            Emitter::Triangle { v, radiance } => {
                v.iter().all(|p| p.is_finite())
                    && radiance.is_finite()
                    && radiance.min_element() >= 0.0
                    && Self::area_normal(v).0 > 0.0
                    && self.power() > 0.0
            }
            Emitter::Point {
                position,
                intensity,
            } => {
                position.is_finite()
                    && intensity.is_finite()
                    && intensity.min_element() >= 0.0
                    && self.power() > 0.0
            }
        }
    }
}

/// The largest radiance or intensity component, and the largest total power, of a scene's
/// emitters: a light path's flux times a BSDF, a kernel `1/(pi r^2)` and the sum over
/// billions of paths must stay finite in f32 (whose range ends at 3.4e38).
pub const MAX_POWER: f32 = 1e20;

/// The scene's emitters with a power-proportional choice.
#[derive(Clone, Debug)]
pub struct EmitterSet {
    emitters: Vec<Emitter>,
    /// Cumulative pick probabilities (last = 1).
    cdf: Vec<f32>,
    total_power: f32,
}

impl EmitterSet {
    /// The set of `emitters`, refused when there are none or one is invalid (NaN or
    /// infinite data, a negative colour, no area or no power).
    pub fn new(emitters: Vec<Emitter>) -> Result<EmitterSet, InputError> {
        if emitters.is_empty() {
            return Err(InputError::out_of_range("the scene has no emitters"));
        }
        for (i, e) in emitters.iter().enumerate() {
            check_emitter(e, i)?;
        }
        // In f64, so that a sum past f32's range is refused rather than infinite.
        let total = emitters.iter().map(|e| e.power() as f64).sum::<f64>();
        if total.is_nan() || total > MAX_POWER as f64 {
            return Err(InputError::out_of_range(format!(
                "the emitters' total power {total:e} exceeds {MAX_POWER:e}: light paths would overflow f32"
            )));
        }
        let total_power = total as f32;
        let mut acc = 0.0;
        let cdf = emitters
            .iter()
            .map(|e| {
                acc += e.power() / total_power;
                acc
            })
            .collect::<Vec<_>>();
        let mut set = EmitterSet {
            emitters,
            cdf,
            total_power,
        };
        *set.cdf.last_mut().expect("not empty") = 1.0;
        Ok(set)
    }

    pub fn emitters(&self) -> &[Emitter] {
        &self.emitters
    }

    pub fn total_power(&self) -> f32 {
        self.total_power
    }

    /// Probability that [`EmitterSet::pick`] returns emitter `i`.
    pub fn pick_probability(&self, i: usize) -> f32 {
        self.cdf[i] - if i == 0 { 0.0 } else { self.cdf[i - 1] }
    }

    /// An emitter index, with probability proportional to its power.
    pub fn pick(&self, u: f32) -> usize {
        self.cdf
            .partition_point(|&c| c <= u)
            .min(self.emitters.len() - 1)
    }

    /// Starts a light path: emitter by power, position by area, direction by cosine (triangles)
    /// or uniform (points).
    pub fn sample_emission(&self, u_pick: f32, u_pos: [f32; 2], u_dir: [f32; 2]) -> Emission {
        let i = self.pick(u_pick);
        let p_pick = self.pick_probability(i);
        match self.emitters[i] {
            Emitter::Triangle { v, radiance } => {
                let (area, n) = Emitter::area_normal(&v);
                let (b0, b1) = uniform_triangle(u_pos);
                let position = v[0] * b0 + v[1] * b1 + v[2] * (1.0 - b0 - b1);
                let dir = Frame::new(n).to_world(cosine_hemisphere(u_dir));
                // Le cos / (1/A * cos/pi) = Le A pi.
                Emission {
                    position,
                    normal: Some(n),
                    dir,
                    flux: radiance * (area * PI / p_pick),
                }
            }
            Emitter::Point {
                position,
                intensity,
            } => Emission {
                position,
                normal: None,
                dir: uniform_sphere(u_dir),
                flux: intensity / (UNIFORM_SPHERE_PDF * p_pick),
            },
        }
    }

    /// A light sample seen from `p`; `None` when it cannot light `p` (behind a one-sided
    /// emitter, or degenerate).
    /// The light point [`EmitterSet::sample_direct`] picks for these random numbers, whatever
    /// the shading point: equiangular sampling chooses where along a ray to scatter towards it.
    pub fn sample_point(&self, u_pick: f32, u_pos: [f32; 2]) -> Vec3 {
        match self.emitters[self.pick(u_pick)] {
            Emitter::Triangle { v, .. } => {
                let (b0, b1) = uniform_triangle(u_pos);
                v[0] * b0 + v[1] * b1 + v[2] * (1.0 - b0 - b1)
            }
            Emitter::Point { position, .. } => position,
        }
    }

    pub fn sample_direct(&self, p: Vec3, u_pick: f32, u_pos: [f32; 2]) -> Option<DirectSample> {
        let i = self.pick(u_pick);
        let p_pick = self.pick_probability(i);
        match self.emitters[i] {
            Emitter::Triangle { v, radiance } => {
                let (area, n) = Emitter::area_normal(&v);
                let (b0, b1) = uniform_triangle(u_pos);
                let q = v[0] * b0 + v[1] * b1 + v[2] * (1.0 - b0 - b1);
                let to = q - p;
                let d2 = to.length_squared();
                let distance = d2.sqrt();
                if distance <= 0.0 {
                    return None;
                }
                let wi = to / distance;
                let cos_l = -wi.dot(n);
                if cos_l <= 0.0 {
                    return None;
                }
                let pdf = p_pick * d2 / (cos_l * area);
                Some(DirectSample {
                    wi,
                    distance,
                    weight: radiance / pdf,
                    pdf,
                })
            }
            Emitter::Point {
                position,
                intensity,
            } => {
                let to = position - p;
                let d2 = to.length_squared();
                if d2 <= 0.0 {
                    return None;
                }
                let distance = d2.sqrt();
                Some(DirectSample {
                    wi: to / distance,
                    distance,
                    weight: intensity / (d2 * p_pick),
                    pdf: f32::INFINITY,
                })
            }
        }
    }

    /// Area density with which [`EmitterSet::sample_direct`] picks a point on any triangle
    /// emitter of radiance `radiance`: power-proportional picking makes it `pi mean(L) / P`,
    /// whatever the triangle. This is how a path that hits an emitter finds the light-sampling
    /// pdf for multiple importance sampling; it relies on the scene's emissive triangles being
    /// exactly the set's triangle emitters.
    pub fn area_pdf_for_radiance(&self, radiance: Vec3) -> f32 {
        PI * mean(radiance) / self.total_power
    }

    /// Solid-angle density with which [`EmitterSet::sample_direct`] would pick the point `q` on
    /// triangle emitter `i` from `p` (for multiple importance sampling).
    pub fn direct_pdf(&self, i: usize, p: Vec3, q: Vec3) -> f32 {
        match self.emitters[i] {
            Emitter::Triangle { v, .. } => {
                let (area, n) = Emitter::area_normal(&v);
                let to = q - p;
                let d2 = to.length_squared();
                let cos_l = -(to / d2.sqrt()).dot(n);
                if cos_l <= 0.0 {
                    0.0
                } else {
                    self.pick_probability(i) * d2 / (cos_l * area)
                }
            }
            Emitter::Point { .. } => 0.0,
        }
    }
}

/// Why `e`, emitter `i` of a scene, cannot light it, if it cannot.
fn check_emitter(e: &Emitter, i: usize) -> Result<(), InputError> {
    let what = format!("emitter {i}");
    let (points, colour): (&[Vec3], Vec3) = match e {
        Emitter::Triangle { v, radiance } => (v, *radiance),
        Emitter::Point {
            position,
            intensity,
        } => (std::slice::from_ref(position), *intensity),
    };
    if !points.iter().all(|p| p.is_finite()) {
        return Err(InputError::non_finite(format!(
            "{what} has a NaN or infinite vertex"
        )));
    }
    if let Some(p) = points.iter().find(|p| p.abs().max_element() > MAX_COORD) {
        return Err(InputError::out_of_range(format!(
            "{what} has a vertex {:?} beyond +-{MAX_COORD:e}",
            p.to_array()
        )));
    }
    let max_power = format!("{MAX_POWER:e}");
    check_colour_at_most(colour, &format!("{what}'s radiance"), MAX_POWER, &max_power)?;
    if !e.is_valid() {
        return Err(InputError::out_of_range(format!(
            "{what} emits nothing (zero area or zero radiance)"
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::rng::Rng;

    fn square_light(size: f32, height: f32, radiance: Vec3) -> Vec<Emitter> {
        // Facing down (-y), centred above the origin.
        let (a, b, c, d) = (
            Vec3::new(-size, height, -size),
            Vec3::new(size, height, -size),
            Vec3::new(size, height, size),
            Vec3::new(-size, height, size),
        );
        vec![
            Emitter::Triangle {
                v: [a, b, c],
                radiance,
            },
            Emitter::Triangle {
                v: [a, c, d],
                radiance,
            },
        ]
    }

    #[test]
    fn picks_follow_power_and_emission_carries_the_total_power() {
        let mut ems = square_light(0.5, 1.0, Vec3::splat(2.0));
        ems.push(Emitter::Point {
            position: Vec3::new(0.0, 0.5, 3.0),
            intensity: Vec3::splat(1.0),
        });
        let set = EmitterSet::new(ems).unwrap();
        // pi * 1 (area) * 2 = 2 pi for the square, plus 4 pi * 1 for the point.
        assert!((set.total_power() - 6.0 * PI).abs() < 1e-4);
        assert!((set.pick_probability(2) - 2.0 / 3.0).abs() < 1e-6);
        let mut r = Rng::new(1, 0);
        let n = 200_000;
        let mut flux = 0.0f64;
        for _ in 0..n {
            let e = set.sample_emission(r.next_f32(), r.next_2d(), r.next_2d());
            flux += mean(e.flux) as f64;
            if let Some(nrm) = e.normal {
                assert!(e.dir.dot(nrm) >= 0.0, "emitted behind a one-sided light");
                assert!((nrm - Vec3::NEG_Y).length() < 1e-6);
            }
        }
        assert!(
            (flux / n as f64 - set.total_power() as f64).abs() < 1e-3 * set.total_power() as f64
        );
    }

    #[test]
    fn direct_light_matches_the_analytic_irradiance() {
        // Point light: E = I cos / d^2.
        let set = EmitterSet::new(vec![Emitter::Point {
            position: Vec3::new(0.0, 2.0, 0.0),
            intensity: Vec3::splat(3.0),
        }])
        .unwrap();
        let s = set
            .sample_direct(Vec3::new(1.0, 0.0, 0.0), 0.5, [0.5, 0.5])
            .unwrap();
        let e = s.weight.x * s.wi.dot(Vec3::Y);
        assert!((e - 3.0 * (2.0 / 5f32.sqrt()) / 5.0).abs() < 1e-5);
        // A square of half-width a at height h over its centre: E = pi L F, with the form factor
        // of four a x a rectangles seen from a corner's normal, X = Y = a / h:
        // F = 4 / (2 pi) * 2 * X / sqrt(1 + X^2) * atan(X / sqrt(1 + X^2)).
        let (a, h, l) = (0.5f32, 1.0f32, 2.0f32);
        let set = EmitterSet::new(square_light(a, h, Vec3::splat(l))).unwrap();
        let mut r = Rng::new(2, 0);
        let n = 400_000;
        let mut sum = 0.0f64;
        for _ in 0..n {
            if let Some(s) = set.sample_direct(Vec3::ZERO, r.next_f32(), r.next_2d()) {
                sum += (s.weight.x * s.wi.y.max(0.0)) as f64;
            }
        }
        let x = a / h;
        let q = (1.0 + x * x).sqrt();
        let want = PI * l * (4.0 / (2.0 * PI)) * 2.0 * (x / q) * (x / q).atan();
        assert!(
            ((sum / n as f64) as f32 - want).abs() < 5e-3 * want,
            "{} vs {want}",
            sum / n as f64
        );
        // From above the light (its back side) nothing arrives.
        assert!(set
            .sample_direct(Vec3::new(0.0, 2.0, 0.0), 0.3, [0.3, 0.3])
            .is_none());
    }

    #[test]
    fn invalid_emitters_are_refused() {
        let zero_area = Emitter::Triangle {
            v: [Vec3::ZERO, Vec3::X, Vec3::X * 2.0],
            radiance: Vec3::ONE,
        };
        assert!(EmitterSet::new(vec![zero_area]).is_err());
        assert!(EmitterSet::new(vec![]).is_err());
        assert!(EmitterSet::new(vec![Emitter::Point {
            position: Vec3::NAN,
            intensity: Vec3::ONE
        }])
        .is_err());
        assert!(EmitterSet::new(vec![Emitter::Point {
            position: Vec3::ZERO,
            intensity: Vec3::ZERO
        }])
        .is_err());
    }
}
