#include "job.h"

#include "exr_io.h"
#include "gltf_scene.h"

#include <cstdio>

namespace bpm_host {
namespace {

std::string with_extension(const std::string& path, const std::string& ext) {
    size_t slash = path.find_last_of('/');
    size_t dot = path.find_last_of('.');
    if (dot != std::string::npos && (slash == std::string::npos || dot > slash)) return path.substr(0, dot) + ext;
    return path + ext;
}

}  // namespace

RenderJob prepare_job(const Options& o) {
    RenderJob job;
    job.scene = is_gltf_path(o.scene) ? load_gltf(o.scene) : load_obj(o.scene);
    for (const std::string& w : job.scene.warnings) {
        if (!o.quiet) std::fprintf(stderr, "bpm-render: warning: %s\n", w.c_str());
    }
    if (job.scene.emitters.empty()) throw SceneError(o.scene + ": no emissive faces (give a material Ke > 0)");
    // The camera file; for a glTF scene with a camera, only when --camera names one.
    if (job.scene.has_camera && o.camera_file.empty()) {
        job.camera = job.scene.camera;
    } else {
        job.camera = load_camera(o.camera_file.empty() ? camera_path_for(o.scene) : o.camera_file);
    }
    if (o.width) job.camera.width = *o.width;
    if (o.height) job.camera.height = *o.height;

    BpmRenderParams& params = job.params;
    BpmStatus st = bpm_render_params_default(&params);
    if (st != BPM_OK) throw BpmError("bpm_render_params_default", st);
    st = bpm_store_params_default(o.store, &params.store);
    if (st != BPM_OK) throw BpmError("bpm_store_params_default", st);
    params.integrator = o.integrator;
    params.seed = o.seed;
    params.threads = o.threads;
    params.group_by_material = o.group_by_material ? 1 : 0;
    if (o.light_paths) params.light_paths = *o.light_paths;
    if (o.samples_per_pixel) params.samples_per_pixel = *o.samples_per_pixel;
    if (o.max_depth) params.max_depth = *o.max_depth;
    if (o.radius_scale) params.radius_scale = *o.radius_scale;
    if (o.adaptive_hits) params.adaptive_hits = *o.adaptive_hits;

    job.tracer = std::make_unique<EmbreeTracer>(job.scene.mesh, &job.scene.textures);
    job.renderer = std::make_unique<Renderer>(job.scene, job.camera, params, job.tracer->callbacks());
    return job;
}

std::string hdr_path_for(const Options& o) {
    if (!o.hdr_output.empty()) return o.hdr_output;
    return is_exr_path(o.output) ? o.output : with_extension(o.output, ".pfm");
}

std::string write_images(const Options& o, const Image& image) {
    const std::string hdr_path = hdr_path_for(o);
    // An EXR output is the linear image itself; any other is the tone-mapped PNG.
    if (is_exr_path(o.output)) {
        if (o.output != hdr_path) write_exr(o.output, image);
    } else {
        write_png(o.output, image, o.exposure);
    }
    write_linear(hdr_path, image);
    return hdr_path;
}

}  // namespace bpm_host
