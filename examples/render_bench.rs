//! Phases per second of the photon pipeline with each store kind on the tests' small room (the exhaustive
//! triangle tracer, so geometry is expensive), measured side by side in one run, and the stage
//! shares in the paper's Table 1 categories, with one store per phase or one per material.
//!
//! `cargo run --release --example render_bench [-- --phases 8 --size 64 --light-paths 100000]`

use bpm::render::camera::Camera;
use bpm::render::medium::Media;
use bpm::render::tracer::TriangleTracer;
use bpm::render::{RenderParams, Renderer, Scene};
use bpm::{StoreKind, StoreParams};
use glam::Vec3;

#[path = "../tests/common/scenes.rs"]
mod scenes;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |name: &str, default: &str| -> String {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .cloned()
            .unwrap_or_else(|| default.to_string())
    };
    let phases: u32 = arg("--phases", "6").parse().unwrap();
    let size: u32 = arg("--size", "64").parse().unwrap();
    let light_paths: u32 = arg("--light-paths", "100000").parse().unwrap();
    let mut tracer = TriangleTracer::default();
    let (materials, emitters) = scenes::small_room(&mut tracer);
    let camera = Camera::look_at(
        Vec3::new(0.0, 1.0, -5.0),
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::Y,
        45.0,
        size,
        size,
    )
    .unwrap();
    println!("| store | phases/s | ratio to kd-tree | search | tracing | build | geometry | luminance | camera pass | photons/phase | gathers/phase |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    let mut rows = Vec::new();
    for (kind, group_by_material) in [
        (StoreKind::HashTree, false),
        (StoreKind::KdTree, false),
        (StoreKind::HashedGrid, false),
        (StoreKind::HashTree, true),
        (StoreKind::KdTree, true),
    ] {
        let scene = Scene::new(
            camera,
            materials.clone(),
            emitters.clone(),
            Media::default(),
            tracer.clone(),
        )
        .unwrap();
        let params = RenderParams {
            store: StoreParams::new(kind),
            light_paths,
            samples_per_pixel: 1,
            group_by_material,
            ..RenderParams::default()
        };
        let mut r = Renderer::new(scene, params).unwrap();
        let t = Instant::now();
        for _ in 0..phases {
            r.run_phase().expect("phase");
        }
        let rate = phases as f64 / t.elapsed().as_secs_f64();
        rows.push((kind, group_by_material, rate, r.stats()));
    }
    let kd = rows
        .iter()
        .find(|r| r.0 == StoreKind::KdTree && !r.1)
        .map(|r| r.2)
        .unwrap();
    for (kind, grouped, rate, s) in rows {
        let t = s.times;
        let total = t.photon_search
            + t.photon_tracing
            + t.store_build
            + t.geometry
            + t.luminance
            + t.camera_pass;
        let pct = |v: f64| format!("{:.0}%", 100.0 * v / total);
        println!(
            "| {}{} | {:.2} | {:.2} | {} | {} | {} | {} | {} | {} | {} | {} |",
            kind.name(),
            if grouped { " (per material)" } else { "" },
            rate,
            rate / kd,
            pct(t.photon_search),
            pct(t.photon_tracing),
            pct(t.store_build),
            pct(t.geometry),
            pct(t.luminance),
            pct(t.camera_pass),
            s.camera_photons / s.phases as u64,
            s.gathers / s.phases as u64
        );
    }
}
