# The Embree 3 host: the library in src/ (command line, scene loading, Embree tracer, images,
# the render job and its summary, capture reading, the chart) and the programs in apps/. The
# programs are written to this folder of the build tree (build/cpp_host/bpm-render, ...).
find_package(embree 3 REQUIRED)
find_package(tinyobjloader REQUIRED)
find_path(STB_INCLUDE_DIR stb_image_write.h PATH_SUFFIXES stb REQUIRED)
# glTF 2.0 through Debian's assimp (libassimp-dev), EXR through Debian's tinyexr (libtinyexr-dev).
find_package(assimp REQUIRED)
find_path(TINYEXR_INCLUDE_DIR tinyexr.h REQUIRED)
find_library(TINYEXR_LIBRARY tinyexr REQUIRED)

set(BPM_HOST_WARNINGS -Wall -Wextra -Wpedantic -Werror)

add_library(bpm_host STATIC
    src/capture.cpp
    src/chart.cpp
    src/cli.cpp
    src/embree_tracer.cpp
    src/exr_io.cpp
    src/gltf_scene.cpp
    src/image_io.cpp
    src/input_checks.cpp
    src/job.cpp
    src/progress.cpp
    src/renderer.cpp
    src/scene.cpp
    src/summary.cpp
    src/texture.cpp)
target_compile_features(bpm_host PUBLIC cxx_std_17)
target_compile_options(bpm_host PRIVATE ${BPM_HOST_WARNINGS})
target_include_directories(bpm_host PUBLIC src)
target_include_directories(bpm_host SYSTEM PRIVATE "${STB_INCLUDE_DIR}" "${TINYEXR_INCLUDE_DIR}")
target_link_libraries(bpm_host PUBLIC bpm::bpm embree tinyobjloader::tinyobjloader)
target_link_libraries(bpm_host PRIVATE assimp::assimp "${TINYEXR_LIBRARY}")

# bpm-render; with MPI (Debian's Open MPI) when it is found, so that `mpirun -n K bpm-render`
# spreads phases over processes. A plain start of the same binary runs without MPI. Its main
# is compiled once and linked with the MPI driver, or with the driver's stand-in (no_mpi.cpp).
if(NOT DEFINED BPM_WITH_MPI)
    find_package(MPI COMPONENTS CXX QUIET)
    set(BPM_WITH_MPI ${MPI_CXX_FOUND} CACHE BOOL "Build bpm-render with MPI")
endif()
add_library(bpm_render_main OBJECT apps/bpm-render/main.cpp)
target_compile_options(bpm_render_main PRIVATE ${BPM_HOST_WARNINGS})
target_link_libraries(bpm_render_main PRIVATE bpm_host)
add_library(bpm_render_no_mpi STATIC apps/bpm-render/no_mpi.cpp)
target_compile_options(bpm_render_no_mpi PRIVATE ${BPM_HOST_WARNINGS})
target_link_libraries(bpm_render_no_mpi PRIVATE bpm_host)
if(BPM_WITH_MPI)
    find_package(MPI REQUIRED COMPONENTS CXX)
    add_library(bpm_render_mpi STATIC apps/bpm-render/distributed.cpp)
    target_compile_options(bpm_render_mpi PRIVATE ${BPM_HOST_WARNINGS})
    target_link_libraries(bpm_render_mpi PRIVATE bpm_host MPI::MPI_CXX)
    set(BPM_RENDER_DRIVER bpm_render_mpi)
else()
    set(BPM_RENDER_DRIVER bpm_render_no_mpi)
endif()
add_executable(bpm-render $<TARGET_OBJECTS:bpm_render_main>)
target_link_libraries(bpm-render PRIVATE ${BPM_RENDER_DRIVER} bpm_host)
message(STATUS "bpm-render with MPI: ${BPM_WITH_MPI}")

# The end-to-end benchmark over the three scenes and the store kinds.
add_executable(bpm-bench apps/bpm-bench/main.cpp apps/bpm-bench/bench.cpp apps/bpm-bench/report.cpp)
target_compile_options(bpm-bench PRIVATE ${BPM_HOST_WARNINGS})
target_link_libraries(bpm-bench PRIVATE bpm_host)

# The outside peer for the stores: Embree 3 over the same spheres, on captured phases.
add_executable(bpm-store-peer apps/bpm-store-peer/main.cpp apps/bpm-store-peer/bpm_stores.cpp
                              apps/bpm-store-peer/embree_spheres.cpp)
target_compile_options(bpm-store-peer PRIVATE ${BPM_HOST_WARNINGS})
target_link_libraries(bpm-store-peer PRIVATE bpm_host)

if(BPM_BUILD_TESTS)
    add_executable(bpm_host_tests tests/host_tests.cpp tests/job_tests.cpp)
    target_compile_options(bpm_host_tests PRIVATE ${BPM_HOST_WARNINGS})
    target_compile_definitions(bpm_host_tests PRIVATE
        BPM_SCENES_DIR="${CMAKE_CURRENT_SOURCE_DIR}/scenes")
    target_link_libraries(bpm_host_tests PRIVATE bpm_host)
    foreach(name
            tracer_known_rays tracer_batch_equals_single tracer_occlusion_agrees
            tracer_threads tracer_callback_failure
            scene_materials scene_errors scene_polygons camera_file image_files
            cornell_box_scene job_output_names job_writes_images job_prepares_renderer
            job_refuses_bad_input summary_single_process summary_stages_and_ranks capture_files
            cornell_render_matches_path_tracer)
        add_test(NAME host.${name} COMMAND bpm_host_tests ${name})
    endforeach()
    set_tests_properties(host.cornell_render_matches_path_tracer PROPERTIES TIMEOUT 600)

    # The file formats: glTF scenes, textures, EXR, and the one-line errors of bad files.
    add_executable(bpm_format_tests tests/format_tests.cpp)
    target_compile_options(bpm_format_tests PRIVATE ${BPM_HOST_WARNINGS})
    target_include_directories(bpm_format_tests SYSTEM PRIVATE "${STB_INCLUDE_DIR}")
    target_link_libraries(bpm_format_tests PRIVATE bpm_host)
    foreach(name gltf_loads texture_lookup gltf_texture_renders obj_map_kd exr_round_trip bad_files)
        add_test(NAME format.${name} COMMAND bpm_format_tests ${name})
    endforeach()
    foreach(case bad_gltf missing_texture bad_exr_path render_gltf_demo)
        add_test(NAME format.cli_${case}
                 COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/tests/format_cli_test.sh" ${case}
                         $<TARGET_FILE:bpm-render> "${CMAKE_CURRENT_SOURCE_DIR}/scenes")
    endforeach()

    # The benchmark end to end on tiny images (its images must agree across store kinds), then
    # the outside peer on its captures: every store and Embree give the same answers.
    set(BENCH_SMOKE "${CMAKE_BINARY_DIR}/bench_smoke")
    add_test(NAME bench.smoke
             COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/tests/bench_smoke.sh" $<TARGET_FILE:bpm-bench>
                     "${CMAKE_CURRENT_SOURCE_DIR}/scenes" "${BENCH_SMOKE}")
    set_tests_properties(bench.smoke PROPERTIES FIXTURES_SETUP bench_captures)
    add_test(NAME bench.store_peer_equal_answers
             COMMAND $<TARGET_FILE:bpm-store-peer> --reps 1 ${BENCH_SMOKE}/cornell_box.capture
                     ${BENCH_SMOKE}/room.capture ${BENCH_SMOKE}/light_guide.capture
                     ${BENCH_SMOKE}/cornell_fog.volume.capture)
    set_tests_properties(bench.store_peer_equal_answers PROPERTIES FIXTURES_REQUIRED bench_captures)
    # The matplotlib plots of that CSV (skipped where matplotlib is not installed).
    # Debian's python3 first: that is the one apt's python3-matplotlib belongs to.
    find_program(BPM_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
    find_program(BPM_PYTHON3 python3)
    if(BPM_PYTHON3)
        add_test(NAME bench.plots
                 COMMAND bash -c "set -e; '${BPM_PYTHON3}' '${CMAKE_CURRENT_SOURCE_DIR}/apps/bpm-bench/plot.py' \
                     '${BENCH_SMOKE}/bench.csv' --out '${BENCH_SMOKE}/plots' || exit $?; \
                     test -s '${BENCH_SMOKE}/plots/bench_stages.png' && test -s '${BENCH_SMOKE}/plots/bench_speedup.png'")
        set_tests_properties(bench.plots PROPERTIES FIXTURES_REQUIRED bench_captures SKIP_RETURN_CODE 77)
    endif()

    # Distributed rendering under mpirun (when built with MPI).
    if(BPM_WITH_MPI AND MPIEXEC_EXECUTABLE)
        foreach(case equal_images time_budget failing_rank)
            add_test(NAME mpi.${case}
                     COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/tests/mpi_test.sh" ${case}
                             $<TARGET_FILE:bpm-render> $<TARGET_FILE:bpm_host_tests>
                             "${CMAKE_CURRENT_SOURCE_DIR}/scenes" "${MPIEXEC_EXECUTABLE}")
        endforeach()
        set_tests_properties(mpi.equal_images mpi.time_budget mpi.failing_rank PROPERTIES RUN_SERIAL TRUE)
        # bpm-render linked without the MPI driver renders the same image.
        add_executable(bpm-render-serial $<TARGET_OBJECTS:bpm_render_main>)
        target_link_libraries(bpm-render-serial PRIVATE bpm_render_no_mpi bpm_host)
        add_test(NAME mpi.serial_build_renders_the_same
                 COMMAND bash -c "set -e; d=$(mktemp -d); trap 'rm -rf $d' EXIT; \
                     a=(${CMAKE_CURRENT_SOURCE_DIR}/scenes/cornell_box.obj --width 32 --height 32 --light-paths 5000 --phases 3 -q); \
                     $<TARGET_FILE:bpm-render-serial> \"\${a[@]}\" -o $d/s.png; \
                     $<TARGET_FILE:bpm-render> \"\${a[@]}\" -o $d/m.png; \
                     $<TARGET_FILE:bpm_host_tests> --compare-pfm $d/s.pfm $d/m.pfm 0")
    endif()

    # Golden images: each shipped scene, small and with a fixed seed, by both integrators,
    # equals the recorded image up to summation order (cpp_host/tests/golden_test.sh record
    # re-records them when a change is meant to change images).
    foreach(scene cornell_box room light_guide cornell_fog fog_caustic caustic_glass)
        add_test(NAME golden.${scene}
                 COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/tests/golden_test.sh" check
                         $<TARGET_FILE:bpm-render> $<TARGET_FILE:bpm_host_tests>
                         "${CMAKE_CURRENT_SOURCE_DIR}/scenes" "${CMAKE_CURRENT_SOURCE_DIR}/tests/golden" ${scene})
    endforeach()

    # A seeded mutation fuzz of the shipped scene files through bpm-render (every run a finished
    # image or one error line, never a signal), and the same fuzz of a bpm-render built with
    # AddressSanitizer and UBSan (host sources instrumented; Embree and the Rust library not).
    add_executable(bpm_host_fuzz tests/fuzz.cpp)
    target_compile_options(bpm_host_fuzz PRIVATE ${BPM_HOST_WARNINGS})
    target_compile_features(bpm_host_fuzz PRIVATE cxx_std_17)
    add_test(NAME fuzz.scene_files
             COMMAND bpm_host_fuzz $<TARGET_FILE:bpm-render> "${CMAKE_CURRENT_SOURCE_DIR}/scenes"
                     "${CMAKE_BINARY_DIR}/fuzz_scene_files" --seed 13 --cases 400 --memory-cap-gib 6)
    if(BPM_SANITIZER_TESTS)
        set(BPM_HOST_SANITIZE -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
        get_target_property(bpm_host_sources bpm_host SOURCES)
        add_executable(bpm-render-asan apps/bpm-render/main.cpp apps/bpm-render/no_mpi.cpp ${bpm_host_sources})
        target_compile_features(bpm-render-asan PRIVATE cxx_std_17)
        target_compile_options(bpm-render-asan PRIVATE ${BPM_HOST_WARNINGS} ${BPM_HOST_SANITIZE})
        target_link_options(bpm-render-asan PRIVATE ${BPM_HOST_SANITIZE})
        target_include_directories(bpm-render-asan PRIVATE src)
        target_include_directories(bpm-render-asan SYSTEM PRIVATE "${STB_INCLUDE_DIR}" "${TINYEXR_INCLUDE_DIR}")
        target_link_libraries(bpm-render-asan PRIVATE bpm::bpm embree tinyobjloader::tinyobjloader
                              assimp::assimp "${TINYEXR_LIBRARY}")
        add_test(NAME fuzz.scene_files_asan
                 COMMAND bpm_host_fuzz $<TARGET_FILE:bpm-render-asan> "${CMAKE_CURRENT_SOURCE_DIR}/scenes"
                         "${CMAKE_BINARY_DIR}/fuzz_scene_files_asan" --seed 29 --cases 150)
        # A sanitizer report aborts the run (a signal), which the fuzzer counts as a failure.
        # Embree's and Rust's allocations are not instrumented, so leaks are not checked.
        set_tests_properties(fuzz.scene_files_asan PROPERTIES
            ENVIRONMENT "ASAN_OPTIONS=detect_leaks=0:abort_on_error=1;UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1")
    endif()

    # The command line: each error case exits non-zero with one line on stderr.
    foreach(case help missing_scene malformed_obj no_triangles unknown_flag negative_phases
                 bad_store phases_and_time missing_value bad_camera render_small render_fog
                 item02_memory_bound item03_not_regular_files item06_mtl_numbers item08_faces
                 item09_outputs item12_messages)
        add_test(NAME cli.${case}
                 COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/tests/cli_test.sh" ${case}
                         $<TARGET_FILE:bpm-render> "${CMAKE_CURRENT_SOURCE_DIR}/scenes")
    endforeach()
endif()
