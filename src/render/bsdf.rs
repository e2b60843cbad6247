//! Scattering at surfaces: the four materials of the pipeline, in a local frame whose normal is
//! +z.
//!
//! Conventions (pbrt's): `wo` points to where light leaves towards (the camera side of a path),
//! `wi` to where it arrives from, both away from the surface; `f(wo, wi)` is the BSDF and
//! `|cos(wi)|` is not included. A sample returns its `weight = f |cos| / pdf`; for the specular
//! materials (mirror, smooth dielectric) the pdf is a delta and only the weight is meaningful.
//!
//! - Diffuse: Lambert, `albedo / pi`.
//! - Mirror: perfect reflection, scaled by `reflectance`.
//! - Dielectric: a smooth interface of index `ior` (outside is 1): exact Fresnel, refraction
//!   with total internal reflection, refracted light scaled by `transmittance`. Radiance that
//!   crosses into a denser medium is compressed by `(eta_i / eta_t)^2`; importance (light paths)
//!   is not ([`Transport`]).
//! - Glossy: a GGX (Trowbridge-Reitz) microfacet reflection lobe with Smith shadowing, tinted by
//!   `reflectance`, `alpha = roughness^2`, sampled from the distribution of visible normals
//!   (Heitz 2018).

use super::sampling::{cosine_hemisphere, cosine_hemisphere_pdf};
use glam::Vec3;
use std::f32::consts::{FRAC_1_PI, PI, TAU};

/// What a path carries, which matters for refraction only.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Transport {
    /// Paths from the camera (radiance arrives along them).
    Radiance,
    /// Paths from the lights (flux / importance).
    Importance,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Bsdf {
    Diffuse { albedo: Vec3 },
    Mirror { reflectance: Vec3 },
    Dielectric { ior: f32, transmittance: Vec3 },
    Glossy { reflectance: Vec3, roughness: f32 },
}

#[derive(Clone, Copy, Debug)]
pub struct BsdfSample {
    pub wi: Vec3,
    /// `f |cos(wi)| / pdf`.
    pub weight: Vec3,
    /// Density of `wi` (solid angle); 0 for a specular sample.
    pub pdf: f32,
    pub specular: bool,
}

impl Bsdf {
    /// True when the BSDF is a delta (no evaluation, no photon gathering, no light sampling).
    pub fn is_specular(&self) -> bool {
        matches!(self, Bsdf::Mirror { .. } | Bsdf::Dielectric { .. })
    }

    /// `f(wo, wi)`; zero for specular materials.
    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        match *self {
            Bsdf::Diffuse { albedo } => {
                if wo.z * wi.z > 0.0 {
                    albedo * FRAC_1_PI
                } else {
                    Vec3::ZERO
                }
            }
            Bsdf::Glossy {
                reflectance,
                roughness,
            } => {
                if wo.z * wi.z <= 0.0 {
                    return Vec3::ZERO;
                }
                let (wo, wi) = if wo.z < 0.0 { (-wo, -wi) } else { (wo, wi) };
                let alpha = ggx_alpha(roughness);
                let h = (wo + wi).normalize_or_zero();
                if h == Vec3::ZERO {
                    return Vec3::ZERO;
                }
                let d = ggx_d(h, alpha);
                let g = smith_g1(wo, alpha) * smith_g1(wi, alpha);
                reflectance * (d * g / (4.0 * wo.z * wi.z))
            }
            Bsdf::Mirror { .. } | Bsdf::Dielectric { .. } => Vec3::ZERO,
        }
    }

    /// Density with which [`Bsdf::sample`] picks `wi`; zero for specular materials.
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        match *self {
            Bsdf::Diffuse { .. } => {
                if wo.z * wi.z > 0.0 {
                    cosine_hemisphere_pdf(wi.z.abs())
                } else {
                    0.0
                }
            }
            Bsdf::Glossy { roughness, .. } => {
                if wo.z * wi.z <= 0.0 {
                    return 0.0;
                }
                let (wo, wi) = if wo.z < 0.0 { (-wo, -wi) } else { (wo, wi) };
                let h = (wo + wi).normalize_or_zero();
                if h == Vec3::ZERO {
                    return 0.0;
                }
                let alpha = ggx_alpha(roughness);
                // Visible-normal density of h, times the Jacobian of reflection.
                smith_g1(wo, alpha) * ggx_d(h, alpha) / (4.0 * wo.z)
            }
            Bsdf::Mirror { .. } | Bsdf::Dielectric { .. } => 0.0,
        }
    }

    /// Samples `wi` for `wo` with two uniform numbers and a third for the dielectric's choice
    /// between reflection and refraction. `None` when no light can scatter.
    pub fn sample(
        &self,
        wo: Vec3,
        u: [f32; 2],
        u_choice: f32,
        mode: Transport,
    ) -> Option<BsdfSample> {
        if wo.z == 0.0 {
            return None;
        }
        match *self {
            Bsdf::Diffuse { albedo } => {
                let mut wi = cosine_hemisphere(u);
                if wo.z < 0.0 {
                    wi.z = -wi.z;
                }
                let pdf = cosine_hemisphere_pdf(wi.z.abs());
                (pdf > 0.0).then_some(BsdfSample {
                    wi,
                    weight: albedo,
                    pdf,
                    specular: false,
                })
            }
            Bsdf::Mirror { reflectance } => Some(BsdfSample {
                wi: Vec3::new(-wo.x, -wo.y, wo.z),
                weight: reflectance,
                pdf: 0.0,
                specular: true,
            }),
            Bsdf::Dielectric { ior, transmittance } => {
                Some(sample_dielectric(wo, ior, transmittance, u_choice, mode))
            }
            Bsdf::Glossy {
                reflectance,
                roughness,
            } => {
                let flip = wo.z < 0.0;
                let wo_up = if flip { -wo } else { wo };
                let alpha = ggx_alpha(roughness);
                let h = sample_visible_normal(wo_up, alpha, u);
                let wi_up = reflect(wo_up, h);
                if wi_up.z <= 0.0 {
                    return None;
                }
                // With visible-normal sampling, f cos / pdf = reflectance * G2 / G1(wo) = G1(wi).
                let weight = reflectance * smith_g1(wi_up, alpha);
                let pdf = smith_g1(wo_up, alpha) * ggx_d(h, alpha) / (4.0 * wo_up.z);
                let wi = if flip { -wi_up } else { wi_up };
                (pdf > 0.0).then_some(BsdfSample {
                    wi,
                    weight,
                    pdf,
                    specular: false,
                })
            }
        }
    }
}

impl Bsdf {
    /// A smooth dielectric's reflection and refraction at once, weighted by their Fresnel
    /// shares (reflection `F`, refraction `(1 - F)` times what [`Bsdf::sample`] gives it), and
    /// `F`; `None` for other materials, at grazing `wo` and under total internal reflection.
    pub fn dielectric_branches(&self, wo: Vec3, mode: Transport) -> Option<(f32, [BsdfSample; 2])> {
        let Bsdf::Dielectric { ior, transmittance } = *self else {
            return None;
        };
        let (eta_i, eta_t) = if wo.z > 0.0 { (1.0, ior) } else { (ior, 1.0) };
        let f = fresnel_dielectric(wo.z.abs(), eta_i, eta_t);
        if wo.z == 0.0 || !(f > 0.0 && f < 1.0) {
            return None;
        }
        let mut reflected = sample_dielectric(wo, ior, transmittance, 0.0, mode);
        let mut refracted = sample_dielectric(wo, ior, transmittance, 1.0, mode);
        reflected.weight *= f;
        refracted.weight *= 1.0 - f;
        Some((f, [reflected, refracted]))
    }
}

/// Fresnel reflectance of a smooth dielectric for incidence cosine `cos_i` (> 0) going from
/// index `eta_i` into `eta_t`; 1 under total internal reflection.
pub fn fresnel_dielectric(cos_i: f32, eta_i: f32, eta_t: f32) -> f32 {
    let sin_t = eta_i / eta_t * (1.0 - cos_i * cos_i).max(0.0).sqrt();
    if sin_t >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin_t * sin_t).max(0.0).sqrt();
    let rs = (eta_i * cos_i - eta_t * cos_t) / (eta_i * cos_i + eta_t * cos_t);
    let rp = (eta_t * cos_i - eta_i * cos_t) / (eta_t * cos_i + eta_i * cos_t);
    0.5 * (rs * rs + rp * rp)
}

fn sample_dielectric(
    wo: Vec3,
    ior: f32,
    transmittance: Vec3,
    u: f32,
    mode: Transport,
) -> BsdfSample {
    let entering = wo.z > 0.0;
    let (eta_i, eta_t) = if entering { (1.0, ior) } else { (ior, 1.0) };
    let cos_o = wo.z.abs();
    let f = fresnel_dielectric(cos_o, eta_i, eta_t);
    if u < f {
        return BsdfSample {
            wi: Vec3::new(-wo.x, -wo.y, wo.z),
            weight: Vec3::ONE,
            pdf: 0.0,
            specular: true,
        };
    }
    // Refraction (Snell), on the other side of the interface.
    let eta = eta_i / eta_t;
    let sin2_t = eta * eta * (1.0 - cos_o * cos_o).max(0.0);
    let cos_t = (1.0 - sin2_t).max(0.0).sqrt();
    let wi = Vec3::new(
        -wo.x * eta,
        -wo.y * eta,
        if entering { -cos_t } else { cos_t },
    );
    let scale = match mode {
        Transport::Radiance => eta * eta,
        Transport::Importance => 1.0,
    };
    BsdfSample {
        wi: wi.normalize(),
        weight: transmittance * scale,
        pdf: 0.0,
        specular: true,
    }
}

fn reflect(v: Vec3, h: Vec3) -> Vec3 {
    2.0 * v.dot(h) * h - v
}

/// GGX width from the user-facing roughness (perceptually linear), kept away from a delta.
fn ggx_alpha(roughness: f32) -> f32 {
    (roughness * roughness).clamp(1e-3, 1.0)
}

fn ggx_d(h: Vec3, alpha: f32) -> f32 {
    if h.z <= 0.0 {
        return 0.0;
    }
    let a2 = alpha * alpha;
    let c2 = h.z * h.z;
    let denom = c2 * (a2 - 1.0) + 1.0;
    a2 / (PI * denom * denom)
}

fn smith_g1(v: Vec3, alpha: f32) -> f32 {
    let c2 = v.z * v.z;
    if c2 <= 0.0 {
        return 0.0;
    }
    let tan2 = (1.0 - c2).max(0.0) / c2;
    2.0 / (1.0 + (1.0 + alpha * alpha * tan2).sqrt())
}

/// A microfacet normal from the visible-normal distribution seen from `wo` (z > 0), Heitz 2018.
fn sample_visible_normal(wo: Vec3, alpha: f32, u: [f32; 2]) -> Vec3 {
    let vh = Vec3::new(alpha * wo.x, alpha * wo.y, wo.z).normalize();
    let len2 = vh.x * vh.x + vh.y * vh.y;
    let t1 = if len2 > 0.0 {
        Vec3::new(-vh.y, vh.x, 0.0) / len2.sqrt()
    } else {
        Vec3::X
    };
    let t2 = vh.cross(t1);
    let r = u[0].sqrt();
    let phi = TAU * u[1];
    let p1 = r * phi.cos();
    let s = 0.5 * (1.0 + vh.z);
    let p2 = (1.0 - s) * (1.0 - p1 * p1).max(0.0).sqrt() + s * r * phi.sin();
    let nh = p1 * t1 + p2 * t2 + (1.0 - p1 * p1 - p2 * p2).max(0.0).sqrt() * vh;
    Vec3::new(alpha * nh.x, alpha * nh.y, nh.z.max(1e-6)).normalize()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::rng::Rng;
    use crate::render::sampling::{uniform_sphere, UNIFORM_SPHERE_PDF};

    fn dir(theta: f32, phi: f32) -> Vec3 {
        Vec3::new(
            theta.sin() * phi.cos(),
            theta.sin() * phi.sin(),
            theta.cos(),
        )
    }

    /// Mean sample weight over `n` samples: the directional albedo `int f |cos| dwi`.
    fn albedo_by_sampling(b: &Bsdf, wo: Vec3, mode: Transport, n: usize, seed: u64) -> Vec3 {
        let mut r = Rng::new(seed, 1);
        let mut sum = glam::DVec3::ZERO;
        for _ in 0..n {
            if let Some(s) = b.sample(wo, r.next_2d(), r.next_f32(), mode) {
                sum += s.weight.as_dvec3();
            }
        }
        (sum / n as f64).as_vec3()
    }

    /// The glossy albedo by classic NDF sampling of the half vector (`D(h) cos(h)`): a second,
    /// independent estimator with low variance even for sharp lobes.
    fn glossy_albedo_by_ndf(b: &Bsdf, wo: Vec3, roughness: f32, n: usize, seed: u64) -> f32 {
        let alpha = ggx_alpha(roughness);
        let mut r = Rng::new(seed, 3);
        let mut sum = 0.0f64;
        for _ in 0..n {
            let [u0, u1] = r.next_2d();
            let tan2 = alpha * alpha * u0 / (1.0 - u0);
            let cos_h = 1.0 / (1.0 + tan2).sqrt();
            let h = dir(cos_h.acos(), TAU * u1);
            let wi = reflect(wo, h);
            if wi.z <= 0.0 {
                continue;
            }
            let pdf = ggx_d(h, alpha) * h.z / (4.0 * wo.dot(h));
            sum += (b.eval(wo, wi).x * wi.z / pdf) as f64;
        }
        (sum / n as f64) as f32
    }

    /// The same integral by uniform sphere sampling of `eval`: independent of `sample`/`pdf`.
    fn albedo_by_eval(b: &Bsdf, wo: Vec3, n: usize, seed: u64) -> Vec3 {
        let mut r = Rng::new(seed, 2);
        let mut sum = glam::DVec3::ZERO;
        for _ in 0..n {
            let wi = uniform_sphere(r.next_2d());
            sum += (b.eval(wo, wi) * wi.z.abs() / UNIFORM_SPHERE_PDF).as_dvec3();
        }
        (sum / n as f64).as_vec3()
    }

    #[test]
    fn diffuse_reflects_its_albedo_and_is_reciprocal() {
        let b = Bsdf::Diffuse {
            albedo: Vec3::new(0.8, 0.5, 0.2),
        };
        for theta in [0.1f32, 0.7, 1.4] {
            let wo = dir(theta, 0.3);
            let a = albedo_by_sampling(&b, wo, Transport::Radiance, 20_000, 1);
            assert!(
                (a - Vec3::new(0.8, 0.5, 0.2)).abs().max_element() < 1e-4,
                "{a}"
            );
            let e = albedo_by_eval(&b, wo, 400_000, 2);
            assert!(
                (e - Vec3::new(0.8, 0.5, 0.2)).abs().max_element() < 0.02,
                "{e}"
            );
            let wi = dir(0.9, 2.0);
            assert_eq!(b.eval(wo, wi), b.eval(wi, wo));
            assert_eq!(b.eval(wo, -wi), Vec3::ZERO);
        }
    }

    #[test]
    fn glossy_sampling_agrees_with_evaluation() {
        for roughness in [0.2f32, 0.5, 0.9] {
            let b = Bsdf::Glossy {
                reflectance: Vec3::ONE,
                roughness,
            };
            for theta in [0.2f32, 0.8, 1.3] {
                let wo = dir(theta, 1.1);
                let by_sample = albedo_by_sampling(&b, wo, Transport::Radiance, 200_000, 3).x;
                let by_eval = glossy_albedo_by_ndf(&b, wo, roughness, 400_000, 4);
                assert!(
                    by_sample <= 1.0 + 1e-3,
                    "energy gain {by_sample} at roughness {roughness}"
                );
                assert!((by_sample - by_eval).abs() < 0.03 * by_eval.max(0.1), "roughness {roughness}, theta {theta}: sampled {by_sample}, evaluated {by_eval}");
                // The pdf reported by sample() is the one pdf() gives, and it integrates to <= 1.
                let mut r = Rng::new(5, 0);
                for _ in 0..100 {
                    if let Some(s) = b.sample(wo, r.next_2d(), 0.5, Transport::Radiance) {
                        let p = b.pdf(wo, s.wi);
                        assert!((p - s.pdf).abs() <= 1e-3 * p.max(1.0), "{p} vs {}", s.pdf);
                        let w = b.eval(wo, s.wi) * s.wi.z.abs() / s.pdf;
                        assert!(
                            (w - s.weight).abs().max_element() < 1e-3 * w.max_element().max(1.0)
                        );
                    }
                }
                let wi = dir(0.6, 2.5);
                assert!(
                    (b.eval(wo, wi) - b.eval(wi, wo)).abs().max_element()
                        < 1e-5 * b.eval(wo, wi).max_element().max(1.0)
                );
            }
        }
    }

    #[test]
    fn mirror_reflects_about_the_normal() {
        let b = Bsdf::Mirror {
            reflectance: Vec3::splat(0.9),
        };
        let wo = dir(0.5, 0.2);
        let s = b.sample(wo, [0.3, 0.4], 0.5, Transport::Radiance).unwrap();
        assert!((s.wi - Vec3::new(-wo.x, -wo.y, wo.z)).length() < 1e-6 && s.specular);
        assert_eq!(s.weight, Vec3::splat(0.9));
        assert_eq!(b.eval(wo, s.wi), Vec3::ZERO);
    }

    #[test]
    fn dielectric_branches_are_both_samples_with_their_fresnel_shares() {
        let ior = 1.5f32;
        let tint = Vec3::new(0.9, 0.8, 0.7);
        let b = Bsdf::Dielectric {
            ior,
            transmittance: tint,
        };
        for (wo, eta_i, eta_t) in [
            (dir(0.3, 0.2), 1.0, ior),
            (dir(1.2, 2.0), 1.0, ior),
            (-dir(0.5, 1.0), ior, 1.0),
        ] {
            let f = fresnel_dielectric(wo.z.abs(), eta_i, eta_t);
            let (share, [reflected, refracted]) =
                b.dielectric_branches(wo, Transport::Radiance).unwrap();
            assert_eq!(share, f);
            let want_r = b.sample(wo, [0.5, 0.5], 0.0, Transport::Radiance).unwrap();
            let want_t = b
                .sample(wo, [0.5, 0.5], 0.999_999, Transport::Radiance)
                .unwrap();
            assert!((reflected.wi - want_r.wi).length() < 1e-6);
            assert!((refracted.wi - want_t.wi).length() < 1e-6);
            assert!((reflected.weight - want_r.weight * f).abs().max_element() < 1e-6);
            assert!(
                (refracted.weight - want_t.weight * (1.0 - f))
                    .abs()
                    .max_element()
                    < 1e-6
            );
            assert!(reflected.wi.z * wo.z > 0.0 && refracted.wi.z * wo.z < 0.0);
        }
        // Beyond the critical angle inside the glass there is one way only; other materials
        // have no branches.
        assert!(b
            .dielectric_branches(-dir(50f32.to_radians(), 0.0), Transport::Radiance)
            .is_none());
        let mirror = Bsdf::Mirror {
            reflectance: Vec3::ONE,
        };
        assert!(mirror
            .dielectric_branches(dir(0.3, 0.2), Transport::Radiance)
            .is_none());
    }

    #[test]
    fn dielectric_follows_fresnel_snell_and_total_internal_reflection() {
        let ior = 1.5f32;
        // Normal incidence: ((n - 1) / (n + 1))^2 = 0.04.
        assert!((fresnel_dielectric(1.0, 1.0, ior) - 0.04).abs() < 1e-6);
        // Beyond the critical angle (asin(1/1.5) = 41.8 degrees) inside the glass: all reflects;
        // just below it, not all.
        assert_eq!(fresnel_dielectric(43f32.to_radians().cos(), ior, 1.0), 1.0);
        assert!(fresnel_dielectric(40f32.to_radians().cos(), ior, 1.0) < 1.0);
        let b = Bsdf::Dielectric {
            ior,
            transmittance: Vec3::ONE,
        };
        let mut r = Rng::new(6, 0);
        for theta in [0.0f32, 0.6, 1.2] {
            let wo = dir(theta, 0.7);
            let f = fresnel_dielectric(wo.z, 1.0, ior);
            let (mut refl, n) = (0usize, 100_000);
            for _ in 0..n {
                let s = b
                    .sample(wo, r.next_2d(), r.next_f32(), Transport::Importance)
                    .unwrap();
                if s.wi.z > 0.0 {
                    refl += 1;
                    assert!((s.weight - Vec3::ONE).abs().max_element() < 1e-6);
                } else {
                    // Snell: sin_t = sin_i / n, on the far side, with the tangent direction reversed.
                    let sin_t = (s.wi.x * s.wi.x + s.wi.y * s.wi.y).sqrt();
                    assert!((sin_t - theta.sin() / ior).abs() < 1e-5);
                    assert!(s.wi.x * wo.x <= 1e-7 && s.wi.y * wo.y <= 1e-7);
                    assert!(
                        (s.weight - Vec3::ONE).abs().max_element() < 1e-6,
                        "importance is not compressed"
                    );
                }
            }
            assert!(
                (refl as f32 / n as f32 - f).abs() < 0.01,
                "reflected {} of {n}, Fresnel {f}",
                refl
            );
            // Radiance entering the glass is compressed by (1 / n)^2.
            let s = b
                .sample(wo, [0.5, 0.5], 0.9999, Transport::Radiance)
                .unwrap();
            assert!((s.weight.x - 1.0 / (ior * ior)).abs() < 1e-5);
        }
        // From inside at 50 degrees (beyond critical) every sample reflects.
        let wo = -dir(50f32.to_radians(), 0.0);
        for k in 0..100 {
            let s = b
                .sample(wo, [0.5, 0.5], k as f32 / 100.0, Transport::Radiance)
                .unwrap();
            assert!(s.wi.z < 0.0, "total internal reflection");
        }
    }
}
