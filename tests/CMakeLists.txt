# C and C++ programs on bpm.h, built with warnings as errors and once more under ASan + UBSan,
# and an outside project that finds the installed package (CMake and pkg-config).
set(BPM_STRICT_C -std=c99 -Wall -Wextra -Wpedantic -Werror)
set(BPM_STRICT_CXX -Wall -Wextra -Wpedantic -Werror)
set(BPM_SANITIZE -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)

function(bpm_api_test name source strict)
    add_executable(${name} ${source})
    target_compile_options(${name} PRIVATE ${strict})
    target_link_libraries(${name} PRIVATE bpm::bpm)
    add_test(NAME api.${name} COMMAND ${name})
    if(BPM_SANITIZER_TESTS)
        add_executable(${name}_asan ${source})
        target_compile_options(${name}_asan PRIVATE ${strict} ${BPM_SANITIZE})
        target_link_options(${name}_asan PRIVATE ${BPM_SANITIZE})
        target_link_libraries(${name}_asan PRIVATE bpm::bpm)
        add_test(NAME api.${name}_asan COMMAND ${name}_asan)
        # Rust's runtime is not instrumented; leaks are checked, odd-looking frames are not.
        set_tests_properties(api.${name}_asan PROPERTIES
            ENVIRONMENT "ASAN_OPTIONS=detect_leaks=1:abort_on_error=1;UBSAN_OPTIONS=print_stacktrace=1")
    endif()
endfunction()

bpm_api_test(c_store_test c/store_test.c "${BPM_STRICT_C}")
bpm_api_test(c_render_test c/render_test.c "${BPM_STRICT_C}")
bpm_api_test(c_sweep_test c/sweep_test.c "${BPM_STRICT_C}")
bpm_api_test(cpp_api_test cpp/api_test.cpp "${BPM_STRICT_CXX}")
set_target_properties(cpp_api_test PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON CXX_EXTENSIONS OFF)
if(TARGET cpp_api_test_asan)
    set_target_properties(cpp_api_test_asan PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON CXX_EXTENSIONS OFF)
endif()

# The installed tree, used from outside: find_package(bpm) and pkg-config, each with the shared
# and with the static library.
foreach(way cmake cmake-static pkg-config pkg-config-static)
    add_test(NAME package.${way}
             COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/consumer/run.sh" ${way}
                     "${CMAKE_BINARY_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}/consumer")
endforeach()
