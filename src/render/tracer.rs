//! Geometry reaches the pipeline only through a [`Tracer`]: batches of rays in, hits out. The C
//! host implements it with Embree; [`TriangleTracer`] is a small exhaustive one for tests and
//! tiny scenes.

use glam::Vec3;

/// A ray `origin + t dir` for `t` in `(tmin, tmax)`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct Ray {
    pub origin: [f32; 3],
    pub tmin: f32,
    pub dir: [f32; 3],
    pub tmax: f32,
}

/// No material: the ray missed.
pub const MISS: u32 = u32::MAX;

/// The closest hit of a ray.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct Hit {
    pub t: f32,
    pub position: [f32; 3],
    /// Geometric normal (unit, as the triangle winds).
    pub geometric_normal: [f32; 3],
    /// Shading normal (unit; the geometric one where the mesh has no vertex normals).
    pub shading_normal: [f32; 3],
    /// Material index, or [`MISS`].
    pub material: u32,
    /// A texture's colour at the hit (linear RGB in [0, 1]) that multiplies the material's
    /// colour there, read only when `has_albedo` is nonzero (see [`crate::render::shading`]).
    pub albedo: [f32; 3],
    /// Nonzero: `albedo` applies. 0: the material's colour alone.
    pub has_albedo: u32,
}

impl Hit {
    pub const MISS: Hit = Hit {
        t: f32::INFINITY,
        position: [0.0; 3],
        geometric_normal: [0.0; 3],
        shading_normal: [0.0; 3],
        material: MISS,
        albedo: [1.0; 3],
        has_albedo: 0,
    };

    pub fn is_hit(&self) -> bool {
        self.material != MISS
    }
}

/// A host's failure to trace a batch, with its status code.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TraceError(pub i32);

/// Ray intersection in batches, called from worker threads at once.
pub trait Tracer: Send + Sync {
    /// The closest hit of every ray (`hits.len() == rays.len()`).
    fn intersect(&self, rays: &[Ray], hits: &mut [Hit]) -> Result<(), TraceError>;
    /// Whether anything blocks each ray (`occluded.len() == rays.len()`).
    fn occluded(&self, rays: &[Ray], occluded: &mut [bool]) -> Result<(), TraceError>;
}

/// A shared tracer traces as the one it shares.
impl<T: Tracer + ?Sized> Tracer for std::sync::Arc<T> {
    fn intersect(&self, rays: &[Ray], hits: &mut [Hit]) -> Result<(), TraceError> {
        (**self).intersect(rays, hits)
    }
    fn occluded(&self, rays: &[Ray], occluded: &mut [bool]) -> Result<(), TraceError> {
        (**self).occluded(rays, occluded)
    }
}

/// One triangle of a [`TriangleTracer`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Triangle {
    pub v: [Vec3; 3],
    pub material: u32,
}

/// Every ray tested against every triangle (Moller-Trumbore): exact and simple, for tests and
/// scenes of a few hundred triangles.
#[derive(Clone, Debug, Default)]
pub struct TriangleTracer {
    pub triangles: Vec<Triangle>,
}

impl TriangleTracer {
    pub fn new(triangles: Vec<Triangle>) -> Self {
        TriangleTracer { triangles }
    }

    /// Adds the quad `a b c d` (counter-clockwise seen from the side its normal faces) as two
    /// triangles.
    pub fn add_quad(&mut self, a: Vec3, b: Vec3, c: Vec3, d: Vec3, material: u32) {
        self.triangles.push(Triangle {
            v: [a, b, c],
            material,
        });
        self.triangles.push(Triangle {
            v: [a, c, d],
            material,
        });
    }

    fn closest(&self, ray: &Ray) -> Hit {
        let (o, d) = (Vec3::from(ray.origin), Vec3::from(ray.dir));
        let mut best = Hit::MISS;
        let mut tmax = ray.tmax;
        for tri in &self.triangles {
            if let Some(t) = intersect_triangle(o, d, tri, ray.tmin, tmax) {
                tmax = t;
                let n = (tri.v[1] - tri.v[0]).cross(tri.v[2] - tri.v[0]).normalize();
                best = Hit {
                    t,
                    position: (o + d * t).to_array(),
                    geometric_normal: n.to_array(),
                    shading_normal: n.to_array(),
                    material: tri.material,
                    ..Hit::MISS
                };
            }
        }
        best
    }
}

/// Parameter of the hit of `o + t d` with the triangle in `(tmin, tmax)`, if any.
fn intersect_triangle(o: Vec3, d: Vec3, tri: &Triangle, tmin: f32, tmax: f32) -> Option<f32> {
    let e1 = tri.v[1] - tri.v[0];
    let e2 = tri.v[2] - tri.v[0];
    let p = d.cross(e2);
    let det = e1.dot(p);
    if det.abs() < 1e-12 {
        return None;
    }
    let inv = 1.0 / det;
    let s = o - tri.v[0];
    let u = s.dot(p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = s.cross(e1);
    let v = d.dot(q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = e2.dot(q) * inv;
    (t > tmin && t < tmax).then_some(t)
}

impl Tracer for TriangleTracer {
    fn intersect(&self, rays: &[Ray], hits: &mut [Hit]) -> Result<(), TraceError> {
        for (ray, hit) in rays.iter().zip(hits.iter_mut()) {
            *hit = self.closest(ray);
        }
        Ok(())
    }

    fn occluded(&self, rays: &[Ray], occluded: &mut [bool]) -> Result<(), TraceError> {
        for (ray, flag) in rays.iter().zip(occluded.iter_mut()) {
            let (o, d) = (Vec3::from(ray.origin), Vec3::from(ray.dir));
            *flag = self
                .triangles
                .iter()
                .any(|t| intersect_triangle(o, d, t, ray.tmin, ray.tmax).is_some());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ray(o: [f32; 3], d: [f32; 3]) -> Ray {
        Ray {
            origin: o,
            tmin: 1e-4,
            dir: d,
            tmax: f32::INFINITY,
        }
    }

    #[test]
    fn closest_hit_distance_normal_and_material() {
        let mut tr = TriangleTracer::default();
        // Floor y = 0 facing +y, and a higher quad y = 1 facing +y.
        tr.add_quad(
            Vec3::new(-1.0, 0.0, -1.0),
            Vec3::new(-1.0, 0.0, 1.0),
            Vec3::new(1.0, 0.0, 1.0),
            Vec3::new(1.0, 0.0, -1.0),
            3,
        );
        tr.add_quad(
            Vec3::new(-0.5, 1.0, -0.5),
            Vec3::new(-0.5, 1.0, 0.5),
            Vec3::new(0.5, 1.0, 0.5),
            Vec3::new(0.5, 1.0, -0.5),
            7,
        );
        let rays = [
            ray([0.0, 5.0, 0.0], [0.0, -1.0, 0.0]),
            ray([0.9, 5.0, 0.9], [0.0, -1.0, 0.0]),
            ray([3.0, 5.0, 0.0], [0.0, -1.0, 0.0]),
        ];
        let mut hits = [Hit::MISS; 3];
        tr.intersect(&rays, &mut hits).unwrap();
        assert_eq!((hits[0].material, hits[0].t), (7, 4.0));
        assert_eq!((hits[1].material, hits[1].t), (3, 5.0));
        assert_eq!(hits[0].geometric_normal, [0.0, 1.0, 0.0]);
        assert!(!hits[2].is_hit());
        let mut occ = [false; 3];
        tr.occluded(&rays, &mut occ).unwrap();
        assert_eq!(occ, [true, true, false]);
        // A shadow ray that stops short of the surface is not occluded.
        let short = [Ray {
            tmax: 3.5,
            ..rays[0]
        }];
        let mut o = [true];
        tr.occluded(&short, &mut o).unwrap();
        assert_eq!(o, [false]);
    }
}
