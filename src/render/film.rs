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

/// The primary ray of camera sample `item` (`spp` samples per pixel) of phase or pass
/// `index` (from 1), and its pixel; [`pixel_offset`] places it in its pixel.
pub fn primary_ray(camera: &Camera, seed: u64, index: u64, item: usize, spp: usize) -> (u32, Ray) {
    let pixel = (item / spp) as u32;
    let at = pixel_offset(seed, pixel, sample_index(index, spp, item % spp));
    (pixel, primary_ray_at(camera, pixel, at))
}

/// The camera ray through the point `at` (in [0, 1)^2) of `pixel`.
pub fn primary_ray_at(camera: &Camera, pixel: u32, at: [f32; 2]) -> Ray {
    let dir = camera.direction(
        (pixel % camera.width) as f32 + at[0],
        (pixel / camera.width) as f32 + at[1],
    );
    Ray {
        origin: camera.position.to_array(),
        tmin: 0.0,
        dir: dir.to_array(),
        tmax: f32::INFINITY,
    }
}

/// The index, counted over all phases, of a pixel's `k`-th of `spp` samples in phase or pass
/// `index` (from 1).
pub fn sample_index(index: u64, spp: usize, k: usize) -> u64 {
    (index.max(1) - 1) * spp as u64 + k as u64
}

/// Where in its pixel the `sample`-th sample of `pixel` (counted over all phases) lies: the
/// R2 sequence (Roberts 2018, the additive recurrence of the plastic number, well spread in
/// 2D for every length), shifted by a random offset per pixel. Each sample is uniform over the
/// pixel, and the samples of successive phases stratify it: an edge through a pixel converges
/// as about 1/n instead of 1/sqrt(n). A phase's offsets still come from its index alone.
pub fn pixel_offset(seed: u64, pixel: u32, sample: u64) -> [f32; 2] {
    // Phase 0 is never rendered: its streams are free for the per-pixel offsets.
    pixel_offset_with(Rng::for_item(seed, 0, pixel as u64).next_2d(), sample)
}

/// The `sample`-th point of the R2 sequence shifted by `shift` (see [`pixel_offset`]).
pub fn pixel_offset_with(shift: [f32; 2], sample: u64) -> [f32; 2] {
    // 1/g and 1/g^2, g the plastic number (the real root of x^3 = x + 1).
    const A: [f64; 2] = [0.754_877_666_246_692_8, 0.569_840_290_998_053_3];
    let at = |i: usize| {
        let x = (shift[i] as f64 + A[i] * sample as f64).fract();
        // Rounding to f32 must not give 1.0.
        (x as f32).min(1.0 - f32::EPSILON / 2.0)
    };
    [at(0), at(1)]
}

/// A well-spread number in [0, 1) for the `j`-th photon sample of `pixel` (counted over all
/// phases): the base-2 radical inverse of `j`, shifted by a random offset per pixel. Any 2^k
/// consecutive photon samples from a multiple of 2^k put one number in each of 2^k equal
/// intervals. The camera pass places a sample's first volume photon along its ray with it, so
/// that over the phases a pixel's volume photons spread along the ray instead of clumping by
/// chance. The radical inverse, not a third additive recurrence beside [`pixel_offset`]'s: those
/// would move in step with the pixel offsets over runs of samples.
pub fn flight_offset(seed: u64, pixel: u32, j: u64) -> f32 {
    let mut rng = Rng::for_item(seed, 0, pixel as u64);
    rng.next_2d(); // the pixel offsets' shift
    let shift = rng.next_f32() as f64;
    let inverse = (j as u32).reverse_bits() as f64 / (1u64 << 32) as f64;
    // Rounding to f32 must not give 1.0.
    (((inverse + shift).fract()) as f32).min(1.0 - f32::EPSILON / 2.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flight_offsets_put_one_sample_in_each_stratum() {
        for pixel in [0, 7, 12345] {
            for k in [1u32, 3, 6] {
                let n = 1u64 << k;
                for first in [0, n, 5 * n] {
                    let mut seen = vec![0; n as usize];
                    for j in first..first + n {
                        let u = flight_offset(3, pixel, j);
                        assert!((0.0..1.0).contains(&u));
                        // The strata of the shifted grid: one number in each.
                        let shift = flight_offset(3, pixel, 0) as f64;
                        let x = (u as f64 - shift).rem_euclid(1.0);
                        seen[((x * n as f64 + 1e-6) as usize).min(n as usize - 1)] += 1;
                    }
                    assert!(
                        seen.iter().all(|&c| c == 1),
                        "{pixel} {k} {first}: {seen:?}"
                    );
                }
            }
        }
    }

    /// Mean absolute error, over `pixels` pixels, of `n` samples' estimate of the area under
    /// an edge through the pixel (the half below the diagonal x + y = 1).
    fn edge_error(pixels: u32, n: u64, offset: impl Fn(u32, u64) -> [f32; 2]) -> f64 {
        let mut sum = 0.0;
        for pixel in 0..pixels {
            let below = (0..n)
                .filter(|&s| {
                    let [x, y] = offset(pixel, s);
                    assert!((0.0..1.0).contains(&x) && (0.0..1.0).contains(&y));
                    x + y < 1.0
                })
                .count();
            sum += (below as f64 / n as f64 - 0.5).abs();
        }
        sum / pixels as f64
    }

    #[test]
    fn pixel_samples_over_phases_stratify_an_edge() {
        let n = 64;
        let spread = edge_error(500, n, |pixel, s| pixel_offset(3, pixel, s));
        let random = edge_error(500, n, |pixel, s| {
            Rng::for_item(3, s + 1, pixel as u64).next_2d()
        });
        // Independent samples: about 0.8 / (2 sqrt(n)) = 0.05.
        assert!(random > 0.03, "random {random}");
        assert!(spread < 0.5 * random, "R2 {spread} vs random {random}");
        // The offsets of one sample over many pixels are uniform: their mean is a half.
        let mean: f32 = (0..4000).map(|p| pixel_offset(3, p, 7)[0]).sum::<f32>() / 4000.0;
        assert!((mean - 0.5).abs() < 0.02, "mean {mean}");
    }
}
