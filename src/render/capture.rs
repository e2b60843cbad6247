//! One phase's photon-store workload, kept for outside benchmarks: the camera photons the
//! store was built from, and the queries of the light pass (its light hits and the segments
//! of its light paths).
//!
//! The file format ([`PhaseCapture::write_to`], [`PhaseCapture::read_from`]) is documented
//! once, with `bpm_renderer_write_capture` in `include/bpm.h`.

use crate::geom::Segment;
use glam::Vec3;
use std::io::{self, Read, Write};

pub const MAGIC: &[u8; 8] = b"BPMCAPT1";

#[derive(Clone, Debug, Default, PartialEq)]
pub struct PhaseCapture {
    pub centers: Vec<[f32; 3]>,
    pub radii: Vec<f32>,
    /// Where the light pass gathered (one point query each).
    pub points: Vec<[f32; 3]>,
    /// Every light path segment from a vertex to the next hit (in a volume capture: the
    /// light path segments in media that gathered from the volume photons).
    pub segments: Vec<Segment>,
}

fn put(w: &mut impl Write, values: &[f32]) -> io::Result<()> {
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    w.write_all(&bytes)
}

fn take(r: &mut impl Read, n: usize) -> io::Result<Vec<f32>> {
    let mut bytes = vec![0u8; n.checked_mul(4).ok_or(io::ErrorKind::InvalidData)?];
    r.read_exact(&mut bytes)?;
    Ok(bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect())
}

impl PhaseCapture {
    pub fn write_to(&self, w: &mut impl Write) -> io::Result<()> {
        w.write_all(MAGIC)?;
        for n in [self.centers.len(), self.points.len(), self.segments.len()] {
            w.write_all(&(n as u64).to_le_bytes())?;
        }
        for (c, r) in self.centers.iter().zip(&self.radii) {
            put(w, &[c[0], c[1], c[2], *r])?;
        }
        for p in &self.points {
            put(w, p)?;
        }
        for s in &self.segments {
            let (o, d) = (s.origin, s.dir);
            put(w, &[o.x, o.y, o.z, d.x, d.y, d.z, s.tmin, s.tmax])?;
        }
        Ok(())
    }

    pub fn read_from(r: &mut impl Read) -> io::Result<PhaseCapture> {
        let mut magic = [0u8; 8];
        r.read_exact(&mut magic)?;
        if &magic != MAGIC {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                "not a bpm phase capture",
            ));
        }
        let mut counts = [0usize; 3];
        for c in &mut counts {
            let mut b = [0u8; 8];
            r.read_exact(&mut b)?;
            *c = usize::try_from(u64::from_le_bytes(b)).map_err(|_| io::ErrorKind::InvalidData)?;
        }
        let photons = take(
            r,
            counts[0].checked_mul(4).ok_or(io::ErrorKind::InvalidData)?,
        )?;
        let points = take(
            r,
            counts[1].checked_mul(3).ok_or(io::ErrorKind::InvalidData)?,
        )?;
        let segments = take(
            r,
            counts[2].checked_mul(8).ok_or(io::ErrorKind::InvalidData)?,
        )?;
        Ok(PhaseCapture {
            centers: photons
                .chunks_exact(4)
                .map(|p| [p[0], p[1], p[2]])
                .collect(),
            radii: photons.chunks_exact(4).map(|p| p[3]).collect(),
            points: points.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect(),
            segments: segments
                .chunks_exact(8)
                .map(|s| {
                    Segment::new(
                        Vec3::new(s[0], s[1], s[2]),
                        Vec3::new(s[3], s[4], s[5]),
                        s[6],
                        s[7],
                    )
                })
                .collect(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip() {
        let c = PhaseCapture {
            centers: vec![[1.0, 2.0, 3.0], [-4.0, 5.5, 1e-7]],
            radii: vec![0.5, 2.0],
            points: vec![[9.0, 8.0, 7.0]],
            segments: vec![Segment::new(Vec3::ZERO, Vec3::X, 0.0, 3.5)],
        };
        let mut bytes = Vec::new();
        c.write_to(&mut bytes).unwrap();
        assert_eq!(bytes.len(), 8 + 24 + 2 * 16 + 12 + 32);
        assert_eq!(PhaseCapture::read_from(&mut bytes.as_slice()).unwrap(), c);
        bytes[0] = b'X';
        assert!(PhaseCapture::read_from(&mut bytes.as_slice()).is_err());
    }
}
