#include "job.h"

#include "exr_io.h"
#include "gltf_scene.h"

#include <sys/stat.h>
#include <unistd.h>

#include <climits>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

namespace bpm_host {
namespace {

std::string with_extension(const std::string& path, const std::string& ext) {
    size_t slash = path.find_last_of('/');
    size_t dot = path.find_last_of('.');
    if (dot != std::string::npos && (slash == std::string::npos || dot > slash)) return path.substr(0, dot) + ext;
    return path + ext;
}

std::string folder_of(const std::string& path) {
    size_t slash = path.find_last_of('/');
    if (slash == std::string::npos) return ".";
    return slash == 0 ? "/" : path.substr(0, slash);
}

// The path with its folder resolved (symbolic links, "..", "."), for comparing two outputs.
std::string resolved(const std::string& path) {
    char buf[PATH_MAX];
    const std::string folder = folder_of(path);
    if (!realpath(folder.c_str(), buf)) return path;
    size_t slash = path.find_last_of('/');
    return std::string(buf) + "/" + (slash == std::string::npos ? path : path.substr(slash + 1));
}

// The files a run writes: the output (a tone-mapped PNG, or an EXR) and the linear image,
// or one file when the output is the EXR that is the linear image itself.
std::vector<std::string> output_files(const Options& o) {
    const std::string hdr = hdr_path_for(o);
    if (is_exr_path(o.output) && hdr == o.output) return {hdr};
    return {o.output, hdr};
}

}  // namespace

void check_outputs(const Options& o) {
    const std::vector<std::string> files = output_files(o);
    if (files.size() == 2 && (files[0] == files[1] || resolved(files[0]) == resolved(files[1]))) {
        throw std::runtime_error(o.output + ": the PNG and the PFM (--hdr) would be the same file");
    }
    for (const std::string& path : files) {
        struct stat st {};
        if (stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode)) {
            throw std::runtime_error(path + ": is a directory, cannot write the image there");
        }
        const std::string folder = folder_of(path);
        if (stat(folder.c_str(), &st) != 0 || !S_ISDIR(st.st_mode)) {
            throw std::runtime_error(path + ": cannot write the image: the folder " + folder + " does not exist");
        }
        if (access(folder.c_str(), W_OK) != 0) {
            throw std::runtime_error(path + ": cannot write the image: the folder " + folder + " is not writable");
        }
    }
}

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
    if (o.memory_limit_gib) params.memory_limit = static_cast<uint64_t>(*o.memory_limit_gib * double(uint64_t(1) << 30));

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
    // The output apart from the linear image: an EXR of it, or the tone-mapped PNG.
    if (output_files(o).size() == 2) {
        if (is_exr_path(o.output)) {
            write_exr(o.output, image);
        } else {
            write_png(o.output, image, o.exposure);
        }
    }
    write_linear(hdr_path, image);
    return hdr_path;
}

}  // namespace bpm_host
