//! Sampling routines and local shading frames.

use glam::Vec3;
use std::f32::consts::{FRAC_1_PI, PI, TAU};

/// An orthonormal frame around a unit normal `n` (Duff et al. 2017, branchless).
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    pub s: Vec3,
    pub t: Vec3,
    pub n: Vec3,
}

impl Frame {
    pub fn new(n: Vec3) -> Frame {
        let sign = 1.0f32.copysign(n.z);
        let a = -1.0 / (sign + n.z);
        let b = n.x * n.y * a;
        let s = Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
        let t = Vec3::new(b, sign + n.y * n.y * a, -n.y);
        Frame { s, t, n }
    }

    pub fn to_local(&self, v: Vec3) -> Vec3 {
        Vec3::new(v.dot(self.s), v.dot(self.t), v.dot(self.n))
    }

    pub fn to_world(&self, v: Vec3) -> Vec3 {
        self.s * v.x + self.t * v.y + self.n * v.z
    }
}

/// Cosine-weighted direction on the hemisphere around +z; pdf `cos(theta) / pi`.
pub fn cosine_hemisphere(u: [f32; 2]) -> Vec3 {
    let r = u[0].sqrt();
    let phi = TAU * u[1];
    let z = (1.0 - u[0]).max(0.0).sqrt();
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

pub fn cosine_hemisphere_pdf(cos_theta: f32) -> f32 {
    cos_theta.max(0.0) * FRAC_1_PI
}

/// Uniform direction on the unit sphere; pdf `1 / (4 pi)`.
pub fn uniform_sphere(u: [f32; 2]) -> Vec3 {
    let z = 1.0 - 2.0 * u[0];
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = TAU * u[1];
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

pub const UNIFORM_SPHERE_PDF: f32 = 1.0 / (4.0 * PI);

/// Uniform barycentric coordinates `(b0, b1)` on a triangle (the point is
/// `b0 p0 + b1 p1 + (1 - b0 - b1) p2`).
pub fn uniform_triangle(u: [f32; 2]) -> (f32, f32) {
    let su = u[0].sqrt();
    (1.0 - su, u[1] * su)
}

/// Power heuristic (beta = 2) weight of a strategy with pdf `a` against one with pdf `b`.
pub fn power_heuristic(a: f32, b: f32) -> f32 {
    let (a2, b2) = (a * a, b * b);
    if a2 + b2 > 0.0 {
        a2 / (a2 + b2)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::rng::Rng;

    #[test]
    fn frames_are_orthonormal() {
        let mut r = Rng::new(3, 0);
        for _ in 0..1000 {
            let n = uniform_sphere(r.next_2d());
            let f = Frame::new(n);
            for (a, b) in [(f.s, f.t), (f.s, f.n), (f.t, f.n)] {
                assert!(a.dot(b).abs() < 1e-5);
            }
            for v in [f.s, f.t, f.n] {
                assert!((v.length() - 1.0).abs() < 1e-5);
            }
            let v = uniform_sphere(r.next_2d());
            assert!((f.to_world(f.to_local(v)) - v).length() < 1e-5);
        }
    }

    #[test]
    fn cosine_samples_have_the_cosine_moments() {
        // E[cos] = 2/3 and E[cos^2] = 1/2 under pdf cos/pi.
        let mut r = Rng::new(4, 0);
        let n = 400_000;
        let (mut m1, mut m2) = (0.0f64, 0.0f64);
        for _ in 0..n {
            let d = cosine_hemisphere(r.next_2d());
            assert!(d.z >= 0.0 && (d.length() - 1.0).abs() < 1e-4);
            m1 += d.z as f64;
            m2 += (d.z * d.z) as f64;
        }
        assert!((m1 / n as f64 - 2.0 / 3.0).abs() < 3e-3);
        assert!((m2 / n as f64 - 0.5).abs() < 3e-3);
    }

    #[test]
    fn triangle_samples_are_uniform() {
        // The mean of uniform barycentrics is (1/3, 1/3).
        let mut r = Rng::new(5, 0);
        let n = 200_000;
        let (mut s0, mut s1) = (0.0f64, 0.0f64);
        for _ in 0..n {
            let (b0, b1) = uniform_triangle(r.next_2d());
            assert!(b0 >= 0.0 && b1 >= 0.0 && b0 + b1 <= 1.0 + 1e-6);
            s0 += b0 as f64;
            s1 += b1 as f64;
        }
        assert!((s0 / n as f64 - 1.0 / 3.0).abs() < 3e-3);
        assert!((s1 / n as f64 - 1.0 / 3.0).abs() < 3e-3);
    }
}
