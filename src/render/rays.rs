//! Rays leaving and aiming at surfaces, and the shading frame at a hit.

use super::bsdf::Bsdf;
use super::sampling::Frame;
use super::tracer::{Hit, Ray};
use glam::Vec3;

/// The shading frame at a hit: for a dielectric, the surface's own orientation (its sign tells
/// entering from leaving); otherwise the normal turned towards `w` (surfaces are two-sided).
pub(crate) fn shading_frame(bsdf: &Bsdf, hit: &Hit, w: Vec3) -> Frame {
    let ns = Vec3::from(hit.shading_normal);
    let ng = Vec3::from(hit.geometric_normal);
    if matches!(bsdf, Bsdf::Dielectric { .. }) {
        return Frame::new(ns);
    }
    Frame::new(if ng.dot(w) < 0.0 { -ns } else { ns })
}

/// How far off a surface at `p` a ray starts, and how far short of a target it stops: large
/// against the rounding of hit points at that magnitude.
fn surface_eps(p: Vec3) -> f32 {
    1e-4 * (1.0 + p.abs().max_element())
}

/// A ray leaving `p` along `dir`, started just off the surface on the side it leaves to.
pub(crate) fn offset_ray(p: Vec3, ng: Vec3, dir: Vec3, tmax: f32) -> Ray {
    let side = if ng.dot(dir) >= 0.0 { ng } else { -ng };
    Ray {
        origin: (p + side * surface_eps(p)).to_array(),
        tmin: 0.0,
        dir: dir.to_array(),
        tmax,
    }
}

/// A ray from a point in a medium (nothing to step off from).
pub(crate) fn free_ray(origin: Vec3, dir: Vec3) -> Ray {
    Ray {
        origin: origin.to_array(),
        tmin: 0.0,
        dir: dir.to_array(),
        tmax: f32::INFINITY,
    }
}

/// The shadow ray from the surface at `p` to the light point `q`. It starts off the surface
/// and stops short of `q` by the same kind of margin, measured from where it really starts, so
/// that neither surface occludes it.
pub(crate) fn shadow_ray(p: Vec3, ng: Vec3, q: Vec3) -> Ray {
    let to = q - p;
    let side = if ng.dot(to) >= 0.0 { ng } else { -ng };
    let origin = p + side * surface_eps(p);
    let d = q - origin;
    let len = d.length();
    Ray {
        origin: origin.to_array(),
        tmin: 0.0,
        dir: (d / len).to_array(),
        tmax: (len - surface_eps(q)).max(0.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offset_ray_leaves_on_the_side_it_goes_to() {
        let n = Vec3::Z;
        let up = offset_ray(Vec3::ZERO, n, Vec3::new(0.0, 0.6, 0.8), f32::INFINITY);
        let down = offset_ray(Vec3::ZERO, n, Vec3::new(0.0, 0.6, -0.8), f32::INFINITY);
        assert!(up.origin[2] > 0.0 && down.origin[2] < 0.0);
    }

    #[test]
    fn shadow_ray_stops_short_of_both_ends() {
        let (p, q) = (Vec3::new(1e3, 0.0, 0.0), Vec3::new(1e3, 0.0, 10.0));
        let r = shadow_ray(p, Vec3::Z, q);
        let end = Vec3::from(r.origin) + Vec3::from(r.dir) * r.tmax;
        assert!(r.origin[2] > 0.0, "starts above the surface");
        assert!(
            end.z < q.z && end.z > q.z - 1.0,
            "stops just short of the light: {end}"
        );
        assert!((Vec3::from(r.dir).length() - 1.0).abs() < 1e-6);
    }

    #[test]
    fn shading_frame_faces_the_viewer_except_for_glass() {
        let hit = Hit {
            t: 1.0,
            position: [0.0; 3],
            geometric_normal: [0.0, 0.0, 1.0],
            shading_normal: [0.0, 0.0, 1.0],
            material: 0,
            ..Hit::MISS
        };
        let below = Vec3::new(0.0, 0.0, -1.0);
        let diffuse = Bsdf::Diffuse { albedo: Vec3::ONE };
        assert_eq!(shading_frame(&diffuse, &hit, below).n, Vec3::NEG_Z);
        let glass = Bsdf::Dielectric {
            ior: 1.5,
            transmittance: Vec3::ONE,
        };
        assert_eq!(shading_frame(&glass, &hit, below).n, Vec3::Z);
    }
}
