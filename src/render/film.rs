//! The image both integrators accumulate: per-pixel sums of frames (phases or passes), and the
//! primary rays that start their camera paths.

use super::camera::Camera;
use super::input::{InputError, InputFault};
use super::rng::Rng;
use super::tracer::Ray;
use glam::Vec3;

/// Radiance to add to one pixel.
pub type PixelGain = (u32, Vec3);

#[derive(Clone, Debug)]
pub struct Film {
    sum: Vec<Vec3>,
    frames: u32,
}

impl Film {
    /// The empty film of `camera`'s image; `OutOfMemory` when its pixels cannot be allocated.
    pub fn new(camera: &Camera) -> Result<Film, InputError> {
        let mut sum = Vec::new();
        sum.try_reserve_exact(camera.pixels()).map_err(|_| {
            InputError::new(
                InputFault::OutOfMemory,
                format!(
                    "could not allocate the film of {} x {} pixels",
                    camera.width, camera.height
                ),
            )
        })?;
        sum.resize(camera.pixels(), Vec3::ZERO);
        Ok(Film { sum, frames: 0 })
    }

    pub fn pixels(&self) -> usize {
        self.sum.len()
    }

    pub fn frames(&self) -> u32 {
        self.frames
    }

    /// Adds one frame, given as per-pixel radiance.
    pub fn add_frame(&mut self, frame: &[Vec3]) {
        for (s, f) in self.sum.iter_mut().zip(frame) {
            *s += *f;
        }
        self.frames += 1;
    }

    /// The mean radiance of the frames so far, row by row from the top-left pixel.
    pub fn image(&self) -> Vec<Vec3> {
        let k = self.frames.max(1) as f32;
        self.sum.iter().map(|s| *s / k).collect()
    }
}

/// Sums gains, chunk by chunk in order, into a per-pixel frame (so the result does not depend on
/// how the work was split among threads, up to summation order inside a pixel).
pub fn accumulate<'g>(
    pixels: usize,
    chunks: impl IntoIterator<Item = &'g [PixelGain]>,
) -> Vec<Vec3> {
    let mut frame = vec![Vec3::ZERO; pixels];
    for chunk in chunks {
        for &(pixel, l) in chunk {
            frame[pixel as usize] += l;
        }
    }
    frame
}

/// The jittered primary ray of camera sample `item` (`spp` samples per pixel), and its pixel.
pub fn primary_ray(camera: &Camera, item: usize, spp: usize, rng: &mut Rng) -> (u32, Ray) {
    let pixel = (item / spp) as u32;
    let [jx, jy] = rng.next_2d();
    let dir = camera.direction(
        (pixel % camera.width) as f32 + jx,
        (pixel / camera.width) as f32 + jy,
    );
    (
        pixel,
        Ray {
            origin: camera.position.to_array(),
            tmin: 0.0,
            dir: dir.to_array(),
            tmax: f32::INFINITY,
        },
    )
}
