// Tests of the render job (options, output names, images, the renderer it prepares, bad
// input), of the printed summary, and of capture files; part of bpm_host_tests, whose table
// (host_tests.cpp) takes them from add_job_tests.
#include "capture.h"
#include "cli.h"
#include "embree_tracer.h"
#include "image_io.h"
#include "job.h"
#include "renderer.h"
#include "scene.h"
#include "summary.h"

#include "host_tests.h"
#include "test_support.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

using namespace bpm_host;
using namespace bpm_host_tests;

namespace {

// What `f(FILE*)` prints.
template <typename F>
std::string printed(F f) {
    char* buf = nullptr;
    size_t len = 0;
    std::FILE* out = open_memstream(&buf, &len);
    f(out);
    std::fclose(out);
    std::string s(buf, len);
    std::free(buf);
    return s;
}

Options small_options(const std::string& scene, const std::string& out_dir) {
    return parse_args({scene, "--width", "20", "--height", "10", "--light-paths", "2000", "--phases", "1", "-q", "-o",
                       out_dir + "/o.png"});
}

void job_output_names() {
    Options o;
    o.output = "renders/out.png";
    CHECK(hdr_path_for(o) == "renders/out.pfm", "the PNG's path with .pfm: %s", hdr_path_for(o).c_str());
    o.output = "render.d/out";
    CHECK(hdr_path_for(o) == "render.d/out.pfm", "a dot in a folder name is not an extension: %s",
          hdr_path_for(o).c_str());
    o.output = "out.final.png";
    CHECK(hdr_path_for(o) == "out.final.pfm", "the last extension is replaced: %s", hdr_path_for(o).c_str());
    o.hdr_output = "raw/linear.pfm";
    CHECK(hdr_path_for(o) == "raw/linear.pfm", "--hdr wins: %s", hdr_path_for(o).c_str());
    CHECK(parse_args({"s.obj"}).output == "out.png" && hdr_path_for(parse_args({"s.obj"})) == "out.pfm",
          "the defaults are out.png and out.pfm");
}

void job_writes_images() {
    TempDir dir;
    Image img;
    img.width = 2;
    img.height = 2;
    img.rgb = {0.0f, 0.25f, 0.5f, 1.0f, 2.0f, 4.0f, 1e-3f, 0.125f, 8.0f, 0.75f, 0.5f, 0.25f};
    Options o = parse_args({"s.obj", "-o", dir.path + "/a.png"});
    CHECK(write_images(o, img) == dir.path + "/a.pfm", "returns the PFM's path");
    std::ifstream png(dir.path + "/a.png", std::ios::binary);
    char sig[8] = {};
    png.read(sig, 8);
    CHECK(std::memcmp(sig, "\x89PNG\r\n\x1a\n", 8) == 0, "the PNG is written");
    Image back = read_pfm(dir.path + "/a.pfm");
    CHECK(back.width == 2 && back.height == 2 && back.rgb == img.rgb, "the PFM holds the linear values");

    o = parse_args({"s.obj", "-o", dir.path + "/b.png", "--hdr", dir.path + "/raw.pfm"});
    CHECK(write_images(o, img) == dir.path + "/raw.pfm" && read_pfm(dir.path + "/raw.pfm").rgb == img.rgb,
          "--hdr names the PFM");
    o = parse_args({"s.obj", "-o", dir.path + "/missing/c.png"});
    CHECK(!what_of([&] { write_images(o, img); }).empty(), "an unwritable path is an error");
}

void job_prepares_renderer() {
    TempDir dir;
    Options o = parse_args({scene_path("cornell_box.obj"), "--width", "20", "--height", "10", "--store", "kd-tree",
                            "--seed", "9", "--light-paths", "3000", "--spp", "2", "--max-depth", "5", "--threads",
                            "2", "--group-by-material", "-q", "-o", dir.path + "/o.png"});
    RenderJob job = prepare_job(o);
    CHECK(job.scene.mesh.triangle_count() == 32 && job.scene.emitters.size() == 2, "the Cornell Box is loaded");
    CHECK(job.camera.width == 20 && job.camera.height == 10, "--width and --height override the camera file");
    CHECK(job.camera.position[2] == -800.0f, "the camera file beside the OBJ is read");
    const BpmRenderParams& p = job.params;
    CHECK(p.store.kind == BPM_STORE_KD_TREE && p.seed == 9 && p.light_paths == 3000 && p.samples_per_pixel == 2 &&
              p.max_depth == 5 && p.threads == 2 && p.group_by_material == 1 &&
              p.integrator == BPM_INTEGRATOR_PHOTON,
          "the options reach the render parameters");
    BpmRenderParams defaults;
    bpm_render_params_default(&defaults);
    CHECK(p.radius_scale == defaults.radius_scale, "an option not given keeps bpm's default");
    CHECK(job.tracer && job.renderer, "a tracer and a renderer");
    job.renderer->run(1);
    const Image img = job.renderer->image();
    CHECK(img.width == 20 && img.height == 10 && img.rgb.size() == 600, "the image has the options' size");
    CHECK(job.renderer->stats().phases == 1, "one phase rendered");

    // A camera file named on the command line replaces the sidecar.
    std::string cam = dir.write("c.camera", "position 278 273 -800\nlook_at 278 273 0\nresolution 8 6\n");
    o = parse_args({scene_path("cornell_box.obj"), "--camera", cam, "-q"});
    RenderJob other = prepare_job(o);
    CHECK(other.camera.width == 8 && other.camera.height == 6, "--camera: %ux%u", other.camera.width,
          other.camera.height);
}

void job_refuses_bad_input() {
    TempDir dir;
    std::string e = what_of([&] { prepare_job(small_options(dir.path + "/none.obj", dir.path)); });
    CHECK(contains(e, "cannot open"), "a missing scene: %s", e.c_str());

    std::string dark = dir.write("dark.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
    dir.write("dark.camera", "position 0 0 5\nlook_at 0 0 0\n");
    e = what_of([&] { prepare_job(small_options(dark, dir.path)); });
    CHECK(contains(e, "dark.obj: no emissive faces"), "a scene without emitters: %s", e.c_str());

    // The Cornell Box with a camera file that does not exist, then with a degenerate one.
    Options o = small_options(scene_path("cornell_box.obj"), dir.path);
    o.camera_file = dir.path + "/none.camera";
    e = what_of([&] { prepare_job(o); });
    CHECK(contains(e, "none.camera"), "a missing camera file: %s", e.c_str());
    o.camera_file = dir.write("same.camera", "position 0 0 0\nlook_at 0 0 0\n");
    BpmStatus status = BPM_OK;
    try {
        prepare_job(o);
    } catch (const BpmError& err) {
        status = err.status();
        e = err.what();
    }
    CHECK(status == BPM_ERROR_INVALID_ARGUMENT && contains(e, "bpm_renderer_create"),
          "bpm refuses a camera looking at itself: %s", e.c_str());
}

// Stats with round numbers: 4 phases, stage seconds 1 : 2 : 3 : 4 : 5 : 5 (sum 20).
BpmRenderStats sample_stats() {
    BpmRenderStats s{};
    s.phases = 4;
    s.camera_photons = 1000;
    s.volume_photons = 10;
    s.light_paths = 8000;
    s.gathers = 12345;
    s.photon_search_seconds = 1.0;
    s.photon_tracing_seconds = 2.0;
    s.store_build_seconds = 3.0;
    s.geometry_seconds = 4.0;
    s.luminance_seconds = 5.0;
    s.camera_pass_seconds = 5.0;
    s.store.photons = 250;
    s.store.bytes = 3 << 20;
    s.store.leaves = 17;
    s.store.max_depth = 9;
    s.store.tables_per_level[0] = 1;
    s.store.tables_per_level[1] = 4;
    s.store.mean_probe = 1.25f;
    s.store.max_probe = 6;
    s.store.refs_per_photon = 1.5f;
    return s;
}

const char* const kStageBlock =
    "              photon search          5.0 %\n"
    "              photon tracing        10.0 %\n"
    "              store build           15.0 %\n"
    "              geometry              20.0 %\n"
    "              luminance             25.0 %\n"
    "              camera pass (other)   25.0 %\n";

void summary_single_process() {
    Options o = parse_args({"scenes/box.obj", "--store", "hashed-grid", "--seed", "3", "-o", "box.png"});
    Scene scene;
    scene.mesh.indices = {0, 1, 2, 0, 2, 3};
    scene.materials.resize(3);
    scene.emitters.resize(2);
    CameraSpec cam;
    cam.width = 64;
    cam.height = 48;
    const BpmRenderStats s = sample_stats();
    std::string text = printed([&](std::FILE* out) { print_summary(out, o, scene, cam, s, 2.0, "box.pfm"); });
    const std::string want = std::string("scene       scenes/box.obj: 2 triangles, 3 materials, 2 emitters\n"
                                         "image       64x48 -> box.png, box.pfm\n"
                                         "integrator  photon, store hashed-grid, seed 3\n"
                                         "phases      4 in 2.00 s, 0.5000 s/phase\n"
                                         "work        1000 camera photons, 10 volume photons, 8000 light paths, "
                                         "12345 gathers\n"
                                         "stages      share of CPU time (20.00 CPU s):\n") +
                             kStageBlock +
                             "store       last phase: 250 photons, 3.0 MiB (12582.9 B/photon), 17 leaves, depth 9\n"
                             "            tables per level 1/4/0/0, probe mean 1.25 max 6, 1.50 refs/photon\n";
    CHECK(text == want, "the summary:\n%s\nwanted:\n%s", text.c_str(), want.c_str());

    // With media: a line for them; the path tracer: nothing after the phases.
    cam.media.resize(1);
    cam.ambient = "fog";
    o.integrator = BPM_INTEGRATOR_PATH;
    text = printed([&](std::FILE* out) { print_summary(out, o, scene, cam, s, 2.0, "box.pfm"); });
    CHECK(contains(text, "\nmedia       1, ambient fog\nintegrator  path, store hashed-grid, seed 3\n"), "media: %s",
          text.c_str());
    const std::string last = "phases      4 in 2.00 s, 0.5000 s/phase\n";
    CHECK(text.size() > last.size() && text.compare(text.size() - last.size(), last.size(), last) == 0,
          "the path tracer's summary ends with the phases: %s", text.c_str());
    CHECK(!contains(text, "stages") && !contains(text, "store       "), "no stages for the path tracer");
}

void summary_stages_and_ranks() {
    const StageSeconds st = stage_seconds(sample_stats());
    CHECK(st[0] == 1.0 && st[1] == 2.0 && st[2] == 3.0 && st[3] == 4.0 && st[4] == 5.0 && st[5] == 5.0,
          "stage_seconds in kStageNames' order");
    std::string text = printed([&](std::FILE* out) { print_stage_shares(out, StageSeconds{}, ""); });
    CHECK(contains(text, "(0.00 CPU s):\n") && contains(text, "camera pass (other)    0.0 %\n"),
          "no time: shares of 0, not NaN: %s", text.c_str());

    Options o = parse_args({"room.obj", "-o", "r.png"});
    DistributedSummary d;
    d.triangles = 7;
    d.width = 32;
    d.height = 16;
    d.hdr_path = "r.pfm";
    d.ranks = 2;
    d.threads = 1;
    d.local_ranks = 2;
    d.phases = 9;
    d.wall = 3.0;
    d.rank_phases = {5, 4};
    d.rank_seconds = {2.5, 0.0};
    d.reduce_seconds = 0.125;
    d.floats = 1536;
    d.stages = st;
    text = printed([&](std::FILE* out) { print_distributed_summary(out, o, d); });
    const std::string want = std::string("scene       room.obj: 7 triangles\n"
                                         "image       32x16 -> r.png, r.pfm\n"
                                         "ranks       2; rank 0 runs 1 threads (2 ranks on its machine)\n"
                                         "phases      9 in 3.00 s: 3.00 phases/s in all\n"
                                         "              rank 0: 5 phases, 2.00 phases/s\n"
                                         "              rank 1: 4 phases, 0.00 phases/s\n"
                                         "reduction   0.1250 s for 1536 floats\n"
                                         "stages      share of CPU time over all ranks (20.00 CPU s):\n") +
                             kStageBlock;
    CHECK(text == want, "the MPI summary:\n%s\nwanted:\n%s", text.c_str(), want.c_str());
}

void capture_files() {
    TempDir dir;
    Scene scene = load_obj(scene_path("cornell_box.obj"));
    EmbreeTracer tracer(scene.mesh);
    BpmRenderParams params;
    bpm_render_params_default(&params);
    params.light_paths = 2000;
    Renderer renderer(scene, small_camera(scene, 16, 16), params, tracer.callbacks());
    renderer.set_capture(true);
    renderer.run(1);
    const std::string path = dir.path + "/c.capture";
    renderer.write_capture(path);
    const Capture cap = read_capture(path);
    const BpmRenderStats s = renderer.stats();
    CHECK(cap.photons() > 0 && cap.photons() == s.camera_photons && cap.centers.size() == 3 * cap.photons(),
          "the phase's camera photons: %zu of %llu", cap.photons(), static_cast<unsigned long long>(s.camera_photons));
    bool radii = true;
    for (float r : cap.radii) radii &= r > 0.0f && std::isfinite(r);
    CHECK(radii, "every radius is positive");
    CHECK(!cap.points.empty() && cap.points.size() % 3 == 0 && !cap.segments.empty(), "light hits and segments");
    bool in_box = true;
    for (size_t k = 0; k < cap.centers.size(); ++k) in_box &= cap.centers[k] > -10.0f && cap.centers[k] < 600.0f;
    CHECK(in_box, "the photons lie in the box");
    CHECK(!renderer.write_volume_capture(dir.path + "/v.capture"), "no volume photons in the Cornell Box");

    std::string e = what_of([&] { read_capture(dir.path + "/none.capture"); });
    CHECK(contains(e, "none.capture: cannot open"), "a missing file: %s", e.c_str());
    e = what_of([&] { read_capture(dir.write("text.capture", "BPMCAPT0 and then some text")); });
    CHECK(contains(e, "text.capture: not a bpm capture"), "a wrong magic: %s", e.c_str());
    std::ifstream in(path, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::ofstream(dir.path + "/cut.capture", std::ios::binary) << bytes.substr(0, bytes.size() - 4);
    e = what_of([&] { read_capture(dir.path + "/cut.capture"); });
    CHECK(contains(e, "cut.capture: truncated"), "a truncated file: %s", e.c_str());
}

}  // namespace

void bpm_host_tests::add_job_tests(Tests& tests) {
    tests.insert({
        {"job_output_names", job_output_names},
        {"job_writes_images", job_writes_images},
        {"job_prepares_renderer", job_prepares_renderer},
        {"job_refuses_bad_input", job_refuses_bad_input},
        {"summary_single_process", summary_single_process},
        {"summary_stages_and_ranks", summary_stages_and_ranks},
        {"capture_files", capture_files},
    });
}
