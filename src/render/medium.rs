//! Homogeneous participating media: absorption and scattering coefficients per RGB channel
//! (per unit length) and a Henyey-Greenstein phase function.
//!
//! Distances are sampled with the channels' mean extinction, `sigma = mean(sigma_t)`, and the
//! estimators carry the RGB transmittance over that one density, so coloured media stay
//! unbiased. A medium that does not scatter is never sampled: its transmittance is applied in
//! closed form (Beer-Lambert), which makes absorption exact and noise-free.

use super::sampling::Frame;
use glam::Vec3;
use std::f32::consts::{PI, TAU};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Medium {
    pub sigma_a: Vec3,
    pub sigma_s: Vec3,
    /// Henyey-Greenstein asymmetry in (-1, 1): > 0 scatters forwards.
    pub g: f32,
}

/// What happened along a ray segment of length `t_max` in a medium.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Flight {
    /// Scattered at distance `t`; `weight` is `sigma_s T(t) / pdf(t)`.
    Scatter { t: f32, weight: Vec3 },
    /// Reached the segment's end; `weight` is `T(t_max) / P(no event before t_max)`.
    Pass { weight: Vec3 },
}

impl Medium {
    pub fn sigma_t(&self) -> Vec3 {
        self.sigma_a + self.sigma_s
    }

    pub fn scatters(&self) -> bool {
        self.sigma_s.max_element() > 0.0
    }

    /// Beer-Lambert transmittance over distance `d` (infinite `d` gives 0 where sigma_t > 0).
    pub fn transmittance(&self, d: f32) -> Vec3 {
        let st = self.sigma_t();
        Vec3::new(tr(st.x, d), tr(st.y, d), tr(st.z, d))
    }

    /// The one density distances are sampled with: the channels' mean extinction.
    fn flight_density(&self) -> f32 {
        let st = self.sigma_t();
        (st.x + st.y + st.z) / 3.0
    }

    /// The mean distance to an event at [`Medium::flight_density`] (a very large number for a
    /// medium that does not interact).
    pub fn mean_free_path(&self) -> f32 {
        1.0 / self.flight_density().max(f32::MIN_POSITIVE)
    }

    /// Samples a free flight from a segment's start, with `u` in [0, 1).
    pub fn sample_flight(&self, t_max: f32, u: f32) -> Flight {
        if !self.scatters() {
            return Flight::Pass {
                weight: self.transmittance(t_max),
            };
        }
        let sigma = self.flight_density();
        let t = -(1.0 - u).ln() / sigma;
        if t < t_max {
            // pdf(t) = sigma exp(-sigma t)
            let pdf = sigma * (-sigma * t).exp();
            Flight::Scatter {
                t,
                weight: self.sigma_s * self.transmittance(t) / pdf,
            }
        } else {
            let p_pass = (-sigma * t_max).exp();
            Flight::Pass {
                weight: if p_pass > 0.0 {
                    self.transmittance(t_max) / p_pass
                } else {
                    Vec3::ZERO
                },
            }
        }
    }

    /// Samples a scattering distance inside a segment of length `t_max` (which may be
    /// infinite), with `u` in [0, 1): the free-flight density conditioned on an event before
    /// `t_max`. Returns `t` and `sigma_s T(t) / pdf(t)`, an estimate of the in-scattering
    /// integral over the whole segment that never leaves it; `None` when the medium does not
    /// scatter.
    pub fn sample_in_segment(&self, t_max: f32, u: f32) -> Option<(f32, Vec3)> {
        if !self.scatters() {
            return None;
        }
        let sigma = self.flight_density();
        // The chance of an event before t_max, 1 - exp(-sigma t_max), kept accurate when small.
        let inside = -(-sigma * t_max).exp_m1();
        if inside.is_nan() || inside <= 0.0 {
            return None;
        }
        let t = (-(-u * inside).ln_1p() / sigma).min(t_max);
        let pdf = sigma * (-sigma * t).exp() / inside;
        Some((t, self.sigma_s * self.transmittance(t) / pdf))
    }

    /// The phase function, with `wo` and `wi` both pointing away from the scattering point: light
    /// arriving along `-wi` and leaving along `wo` turns by the angle whose cosine is `-wo . wi`.
    pub fn phase(&self, wo: Vec3, wi: Vec3) -> f32 {
        henyey_greenstein(-wo.dot(wi), self.g)
    }

    /// Samples `wi` for an outgoing `wo` (both pointing away); returns the direction and its
    /// density, which equals the phase function (so the weight is 1).
    pub fn sample_phase(&self, wo: Vec3, u: [f32; 2]) -> (Vec3, f32) {
        let g = self.g;
        // The cosine between the path's direction so far (-wo) and the new one (inverse CDF).
        let cos = if g.abs() < ISOTROPIC_G {
            1.0 - 2.0 * u[0]
        } else {
            let s = (1.0 - g * g) / (1.0 + g - 2.0 * g * u[0]);
            ((1.0 + g * g - s * s) / (2.0 * g)).clamp(-1.0, 1.0)
        };
        let sin = (1.0 - cos * cos).max(0.0).sqrt();
        let phi = TAU * u[1];
        let frame = Frame::new(-wo);
        let wi = frame.to_world(Vec3::new(sin * phi.cos(), sin * phi.sin(), cos));
        (wi, henyey_greenstein(cos, g))
    }
}

fn tr(sigma: f32, d: f32) -> f32 {
    if sigma == 0.0 {
        1.0
    } else {
        (-sigma * d).exp()
    }
}

/// Below this |g| the phase function is taken as isotropic, where its sampling is too.
const ISOTROPIC_G: f32 = 1e-3;

/// Henyey-Greenstein density over solid angle for the cosine between the propagation
/// directions before and after scattering (isotropic for |g| < 1e-3, as it is sampled).
/// Equiangular sampling (Kulla and Fajardo 2012) of a distance `t` in `[0, t_max]` along the
/// ray `o + t d` (unit `d`) towards the point `q`, with density proportional to
/// `1 / |o + t d - q|^2`: the light's falloff, which free-flight sampling misses near a small
/// light. Returns `t` and its density; `None` when `q` lies on the ray's line.
pub fn sample_equiangular(o: Vec3, d: Vec3, q: Vec3, t_max: f32, u: f32) -> Option<(f32, f32)> {
    let delta = (q - o).dot(d);
    let h = (q - (o + d * delta)).length();
    // NaN-safe: a NaN distance is refused too.
    if h.is_nan() || h <= 1e-7 * (1.0 + q.abs().max_element()) {
        return None;
    }
    let theta_a = (-delta / h).atan();
    let theta_b = ((t_max - delta) / h).atan();
    if theta_b.is_nan() || theta_b <= theta_a {
        return None;
    }
    let theta = theta_a + u * (theta_b - theta_a);
    let t = (delta + h * theta.tan()).clamp(0.0, t_max);
    let along = t - delta;
    let pdf = h / ((theta_b - theta_a) * (h * h + along * along));
    Some((t, pdf))
}

pub fn henyey_greenstein(cos: f32, g: f32) -> f32 {
    if g.abs() < ISOTROPIC_G {
        return 1.0 / (4.0 * PI);
    }
    let d = 1.0 + g * g - 2.0 * g * cos;
    (1.0 - g * g) / (4.0 * PI * d * d.max(1e-12).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segment_samples_integrate_the_in_scattering_over_the_segment() {
        // The mean of sigma_s T(t) / pdf(t) is the integral of sigma_s T over the segment,
        // sigma_s / sigma_t (1 - exp(-sigma_t t_max)), per channel; every t lies inside.
        let m = Medium {
            sigma_a: Vec3::new(0.1, 0.2, 0.0),
            sigma_s: Vec3::new(0.3, 0.2, 0.4),
            g: 0.0,
        };
        for t_max in [0.01f32, 2.0, f32::INFINITY] {
            let n = 20_000;
            let mut sum = Vec3::ZERO;
            for k in 0..n {
                let (t, w) = m
                    .sample_in_segment(t_max, (k as f32 + 0.5) / n as f32)
                    .unwrap();
                assert!((0.0..=t_max).contains(&t), "{t} outside [0, {t_max}]");
                sum += w;
            }
            let st = m.sigma_t();
            let want = m.sigma_s / st * (Vec3::ONE - m.transmittance(t_max));
            let got = sum / n as f32;
            assert!(
                (got - want).abs().max_element() < 2e-3 * want.max_element(),
                "{got} vs {want}"
            );
        }
        let clear = Medium {
            sigma_s: Vec3::ZERO,
            ..m
        };
        assert!(clear.sample_in_segment(1.0, 0.5).is_none());
    }

    #[test]
    fn equiangular_samples_integrate_the_inverse_square() {
        // The integral of 1 / |x(t) - q|^2 over t in [0, 5] for a point 0.3 off the ray at
        // t = 1: (atan(4 / 0.3) + atan(1 / 0.3)) / 0.3, estimated with a few samples since the
        // density is proportional to the integrand.
        let (o, d, q) = (Vec3::ZERO, Vec3::X, Vec3::new(1.0, 0.3, 0.0));
        let want = ((4.0f32 / 0.3).atan() + (1.0f32 / 0.3).atan()) / 0.3;
        for u in [0.01f32, 0.3, 0.5, 0.9, 0.999] {
            let (t, pdf) = sample_equiangular(o, d, q, 5.0, u).unwrap();
            assert!((0.0..=5.0).contains(&t));
            let f = 1.0 / (o + d * t - q).length_squared();
            assert!(
                (f / pdf - want).abs() < 1e-3 * want,
                "u {u}: {} vs {want}",
                f / pdf
            );
        }
        // An unbounded ray, and a point on the ray's line.
        let (t, _) = sample_equiangular(o, d, q, f32::INFINITY, 0.999).unwrap();
        assert!(t.is_finite() && t > 1.0);
        assert!(sample_equiangular(o, d, Vec3::new(2.0, 0.0, 0.0), 5.0, 0.5).is_none());
    }
    use crate::render::rng::Rng;

    fn fog(g: f32) -> Medium {
        Medium {
            sigma_a: Vec3::new(0.1, 0.2, 0.3),
            sigma_s: Vec3::new(0.5, 0.4, 0.3),
            g,
        }
    }

    #[test]
    fn paths_change_medium_only_through_boundaries() {
        // Fog around everything; material 1 is a glass ball with nothing inside, material 2 a
        // box of smoke (medium 1), material 0 is no boundary.
        let media = Media {
            media: vec![fog(0.0), fog(0.5)],
            ambient: Some(0),
            interior: vec![
                Interior::NotABoundary,
                Interior::Vacuum,
                Interior::Medium(1),
            ],
        };
        let n = Vec3::Z; // the surface's outward normal
        let (down, up) = (-Vec3::Z, Vec3::Z);
        // Entering (travelling against n and continuing so) and leaving (with n).
        assert_eq!(media.after_surface(Some(0), 1, n, down, down), None);
        assert_eq!(media.after_surface(None, 1, n, up, up), Some(0));
        assert_eq!(media.after_surface(Some(0), 2, n, down, down), Some(1));
        assert_eq!(media.after_surface(Some(1), 2, n, up, up), Some(0));
        // Reflection keeps the medium; so does a surface that bounds none.
        assert_eq!(media.after_surface(Some(0), 1, n, down, up), Some(0));
        assert_eq!(media.after_surface(Some(0), 0, n, down, down), Some(0));
        // Materials beyond the list bound nothing.
        assert_eq!(media.after_surface(Some(0), 9, n, down, down), Some(0));
    }

    #[test]
    fn beer_lambert_in_closed_form() {
        let m = Medium {
            sigma_a: Vec3::new(0.5, 1.0, 0.0),
            sigma_s: Vec3::ZERO,
            g: 0.0,
        };
        let t = m.transmittance(2.0);
        assert_eq!(t, Vec3::new((-1.0f32).exp(), (-2.0f32).exp(), 1.0));
        assert_eq!(m.sample_flight(2.0, 0.3), Flight::Pass { weight: t });
        assert_eq!(m.transmittance(f32::INFINITY).x, 0.0);
    }

    #[test]
    fn free_flights_estimate_transmittance_and_scattering_without_bias() {
        // E[pass weight] = T(d); E[scatter weight at t] integrates sigma_s T(t) over [0, d].
        let m = fog(0.0);
        let d = 1.5;
        let mut rng = Rng::new(3, 0);
        let (mut pass, mut scatter) = (Vec3::ZERO, Vec3::ZERO);
        let n = 400_000;
        for _ in 0..n {
            match m.sample_flight(d, rng.next_f32()) {
                Flight::Pass { weight } => pass += weight,
                Flight::Scatter { weight, t } => {
                    assert!(t >= 0.0 && t < d);
                    scatter += weight
                }
            }
        }
        let (pass, scatter) = (pass / n as f32, scatter / n as f32);
        let st = m.sigma_t();
        for c in 0..3 {
            let t = (-st[c] * d).exp();
            let s = m.sigma_s[c] / st[c] * (1.0 - t);
            assert!(
                (pass[c] - t).abs() < 0.01 * t,
                "pass {c}: {} vs {t}",
                pass[c]
            );
            assert!(
                (scatter[c] - s).abs() < 0.01 * s,
                "scatter {c}: {} vs {s}",
                scatter[c]
            );
        }
    }

    #[test]
    fn henyey_greenstein_is_normalised_and_sampled_by_its_density() {
        for g in [-0.7f32, -0.2, 0.0, 0.3, 0.85] {
            // Integral over the sphere, midpoint rule in cos.
            let n = 20_000;
            let total: f32 = (0..n)
                .map(|k| {
                    let c = -1.0 + 2.0 * (k as f32 + 0.5) / n as f32;
                    henyey_greenstein(c, g) * 2.0 * PI * (2.0 / n as f32)
                })
                .sum();
            assert!((total - 1.0).abs() < 1e-3, "g {g}: integral {total}");
            // The mean cosine of sampled directions is g; the returned pdf is the density.
            let m = fog(g);
            let wo = Vec3::new(0.3, -0.4, 0.866).normalize();
            let mut rng = Rng::new(7, g.to_bits() as u64);
            let mut mean_cos = 0.0f64;
            let samples = 200_000;
            for _ in 0..samples {
                let (wi, pdf) = m.sample_phase(wo, rng.next_2d());
                assert!((wi.length() - 1.0).abs() < 1e-4);
                assert!((pdf - m.phase(wo, wi)).abs() <= 1e-3 * pdf.max(1.0));
                mean_cos += (-wo).dot(wi) as f64;
            }
            let mean_cos = mean_cos / samples as f64;
            assert!(
                (mean_cos - g as f64).abs() < 0.01,
                "g {g}: mean cosine {mean_cos}"
            );
        }
    }
}

/// What lies behind a material's surface, on the side opposite its winding normal.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Interior {
    /// The surface bounds no medium: crossing it keeps the ray's medium.
    #[default]
    NotABoundary,
    /// A closed mesh with nothing inside (a glass ball in fog).
    Vacuum,
    /// A closed mesh filled with `Media::media[i]`.
    Medium(u32),
}

/// The media of a scene: the one outside every closed mesh (`ambient`) and those that fill
/// closed meshes, named by their materials. Media do not nest: leaving a closed mesh returns
/// to the ambient medium.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Media {
    pub media: Vec<Medium>,
    /// Index into `media` of the medium around everything; `None` for vacuum.
    pub ambient: Option<u32>,
    /// Per material index; missing entries are `NotABoundary`.
    pub interior: Vec<Interior>,
}

impl Media {
    /// One medium filling the whole scene.
    pub fn filling(medium: Medium) -> Media {
        Media {
            media: vec![medium],
            ambient: Some(0),
            interior: Vec::new(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.media.is_empty()
    }

    pub fn get(&self, id: Option<u32>) -> Option<&Medium> {
        id.and_then(|i| self.media.get(i as usize))
    }

    /// The medium a path is in after leaving a surface of `material` along `out`, having
    /// arrived along `inc` (`ng`: the surface's winding normal).
    pub fn after_surface(
        &self,
        current: Option<u32>,
        material: u32,
        ng: Vec3,
        inc: Vec3,
        out: Vec3,
    ) -> Option<u32> {
        let interior = self
            .interior
            .get(material as usize)
            .copied()
            .unwrap_or_default();
        let crossed = (inc.dot(ng) < 0.0) == (out.dot(ng) < 0.0);
        if interior == Interior::NotABoundary || !crossed {
            return current;
        }
        if out.dot(ng) < 0.0 {
            match interior {
                Interior::Medium(i) => Some(i),
                _ => None,
            }
        } else {
            self.ambient
        }
    }
}
