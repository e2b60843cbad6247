//! The pinhole camera: primary rays and pixel footprints.

use glam::Vec3;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub position: Vec3,
    /// Unit forward, right and up vectors.
    pub forward: Vec3,
    pub right: Vec3,
    pub up: Vec3,
    /// `tan(vfov / 2)`.
    pub tan_half_fov: f32,
    pub width: u32,
    pub height: u32,
}

impl Camera {
    /// A camera at `position` looking at `look_at`, `up` roughly up, vertical field of view in
    /// degrees. `None` for a degenerate frame (`look_at == position`, `up` parallel to the view),
    /// a field of view outside (0, 180) or an empty image.
    pub fn look_at(
        position: Vec3,
        look_at: Vec3,
        up: Vec3,
        vfov_degrees: f32,
        width: u32,
        height: u32,
    ) -> Option<Camera> {
        let forward = (look_at - position).normalize_or_zero();
        let right = forward.cross(up).normalize_or_zero();
        if forward == Vec3::ZERO
            || right == Vec3::ZERO
            || !(vfov_degrees > 0.0 && vfov_degrees < 180.0)
            || width == 0
            || height == 0
        {
            return None;
        }
        if !(position.is_finite() && look_at.is_finite() && up.is_finite()) {
            return None;
        }
        Some(Camera {
            position,
            forward,
            right,
            up: right.cross(forward),
            tan_half_fov: (vfov_degrees.to_radians() * 0.5).tan(),
            width,
            height,
        })
    }

    /// The number of pixels of the image.
    pub fn pixels(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Unit direction through image position `(x, y)` in pixels (0,0 is the top-left corner of
    /// the image, `(width, height)` the bottom-right).
    pub fn direction(&self, x: f32, y: f32) -> Vec3 {
        let aspect = self.width as f32 / self.height as f32;
        let sx = (2.0 * x / self.width as f32 - 1.0) * self.tan_half_fov * aspect;
        let sy = (1.0 - 2.0 * y / self.height as f32) * self.tan_half_fov;
        (self.forward + self.right * sx + self.up * sy).normalize()
    }

    /// Width of one pixel's footprint at distance `distance` along the view direction.
    pub fn footprint(&self, distance: f32) -> f32 {
        2.0 * distance * self.tan_half_fov / self.height as f32
    }

    /// Pixel index of the image position a world direction from the camera falls on, if any.
    pub fn pixel_of(&self, dir: Vec3) -> Option<(u32, u32)> {
        let z = dir.dot(self.forward);
        if z <= 0.0 {
            return None;
        }
        let aspect = self.width as f32 / self.height as f32;
        let sx = dir.dot(self.right) / z / (self.tan_half_fov * aspect);
        let sy = dir.dot(self.up) / z / self.tan_half_fov;
        let x = (sx + 1.0) * 0.5 * self.width as f32;
        let y = (1.0 - sy) * 0.5 * self.height as f32;
        (x >= 0.0 && y >= 0.0 && x < self.width as f32 && y < self.height as f32)
            .then_some((x as u32, y as u32))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cornell() -> Camera {
        Camera::look_at(
            Vec3::new(278.0, 273.0, -800.0),
            Vec3::new(278.0, 273.0, 0.0),
            Vec3::Y,
            39.3077,
            64,
            48,
        )
        .unwrap()
    }

    #[test]
    fn centre_and_edges_follow_the_field_of_view() {
        let c = cornell();
        assert!((c.direction(32.0, 24.0) - Vec3::Z).length() < 1e-6);
        // The top edge of the image is half the vertical field of view above the axis.
        let top = c.direction(32.0, 0.0);
        assert!((top.y.atan2(top.z).to_degrees() - 39.3077 / 2.0).abs() < 1e-3);
        // +x image direction is the camera's right: with up +y and forward +z that is -x.
        assert!(c.direction(64.0, 24.0).x < 0.0);
    }

    #[test]
    fn pixel_of_inverts_direction() {
        let c = cornell();
        for (x, y) in [(0.5f32, 0.5f32), (10.5, 40.5), (63.5, 47.5), (32.5, 3.5)] {
            assert_eq!(c.pixel_of(c.direction(x, y)), Some((x as u32, y as u32)));
        }
        assert_eq!(c.pixel_of(-Vec3::Z), None);
    }

    #[test]
    fn footprint_is_the_pixel_size_at_a_distance() {
        let c = cornell();
        let d = 800.0;
        let a = c.direction(32.0, 24.0) * d / c.direction(32.0, 24.0).z;
        let b = c.direction(32.0, 25.0) * d / c.direction(32.0, 25.0).z;
        assert!(((a - b).length() - c.footprint(d)).abs() < 1e-3 * c.footprint(d));
    }

    #[test]
    fn degenerate_cameras_are_refused() {
        assert!(Camera::look_at(Vec3::ZERO, Vec3::ZERO, Vec3::Y, 40.0, 8, 8).is_none());
        assert!(Camera::look_at(Vec3::ZERO, Vec3::Y, Vec3::Y, 40.0, 8, 8).is_none());
        assert!(Camera::look_at(Vec3::ZERO, Vec3::Z, Vec3::Y, 0.0, 8, 8).is_none());
        assert!(Camera::look_at(Vec3::ZERO, Vec3::Z, Vec3::Y, 40.0, 0, 8).is_none());
        assert!(
            Camera::look_at(Vec3::new(f32::NAN, 0.0, 0.0), Vec3::Z, Vec3::Y, 40.0, 8, 8).is_none()
        );
    }
}
