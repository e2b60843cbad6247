# bpm: the Rust library built by cargo and wrapped as the imported target bpm::bpm, the Embree
# host bpm-render, the C and C++ tests, and the install tree (bpmConfig.cmake, bpm.pc).
cmake_minimum_required(VERSION 3.19)
project(bpm VERSION 0.1.0 LANGUAGES C CXX)

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

option(BPM_BUILD_HOST "Build the Embree host bpm-render" ON)
option(BPM_BUILD_TESTS "Build the C/C++ tests and register them with ctest" ON)
option(BPM_SANITIZER_TESTS "Also build the C/C++ tests with AddressSanitizer + UBSan" ON)

# --- The Rust library, built by cargo ------------------------------------------------------
# Plain CMake around cargo: one custom target runs `cargo build --release` (cargo decides what
# is stale), and an interface target carries the static library, the header and the system
# libraries that the static library needs (Rust's standard library's and any crate's).
find_program(CARGO_EXECUTABLE cargo HINTS "$ENV{HOME}/.cargo/bin" REQUIRED)
set(BPM_CARGO_TARGET_DIR "${CMAKE_CURRENT_SOURCE_DIR}/target" CACHE PATH "cargo's target directory")
set(BPM_STATIC_LIB "${BPM_CARGO_TARGET_DIR}/release/${CMAKE_STATIC_LIBRARY_PREFIX}bpm${CMAKE_STATIC_LIBRARY_SUFFIX}")
# The same crate as a shared library (cargo's cdylib; build.rs gives it the soname libbpm.so.0).
set(BPM_SHARED_LIB "${BPM_CARGO_TARGET_DIR}/release/${CMAKE_SHARED_LIBRARY_PREFIX}bpm${CMAKE_SHARED_LIBRARY_SUFFIX}")
set(BPM_INCLUDE_DIR "${CMAKE_CURRENT_SOURCE_DIR}/include")

# Those system libraries, as cargo reports them: the note of `cargo rustc --release --lib
# --crate-type staticlib -- --print native-static-libs`. Cargo prints it only when it compiles
# the crate, so the question is asked in a target directory of its own (removed afterwards;
# target/ is left alone), once per build tree: the answer stays in the cache as
# BPM_NATIVE_STATIC_LIBS (give -DBPM_NATIVE_STATIC_LIBS="-l..." to skip the question). When
# cargo does not answer, the list falls back to what it says on Linux with glibc, with a
# warning, and the next configure asks again. This one list goes to the build tree's bpm::bpm,
# the installed bpmConfig.cmake and bpm.pc.
set(BPM_NATIVE_STATIC_LIBS_FALLBACK "-lpthread -ldl -lm -lrt -lutil")
if(NOT BPM_NATIVE_STATIC_LIBS)
    set(probe_dir "${CMAKE_CURRENT_BINARY_DIR}/native-static-libs")
    message(STATUS "Asking cargo for the static library's native libraries")
    execute_process(
        COMMAND ${CMAKE_COMMAND} -E env CARGO_TARGET_DIR=${probe_dir}
                ${CARGO_EXECUTABLE} rustc --release --locked --lib --crate-type staticlib
                -- --print native-static-libs
        WORKING_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}"
        RESULT_VARIABLE probe_status
        OUTPUT_VARIABLE probe_output
        ERROR_VARIABLE probe_output)
    file(REMOVE_RECURSE "${probe_dir}")
    if(probe_status EQUAL 0 AND probe_output MATCHES "native-static-libs: ([^\r\n]+)")
        string(STRIP "${CMAKE_MATCH_1}" probe_libs)
        set(BPM_NATIVE_STATIC_LIBS "${probe_libs}" CACHE STRING
            "System libraries for libbpm.a, from cargo's --print native-static-libs" FORCE)
    else()
        message(WARNING "cargo did not report the native libraries of libbpm.a (status ${probe_status}); "
                        "using ${BPM_NATIVE_STATIC_LIBS_FALLBACK}")
        set(BPM_NATIVE_STATIC_LIBS "${BPM_NATIVE_STATIC_LIBS_FALLBACK}")
    endif()
endif()
message(STATUS "libbpm.a needs: ${BPM_NATIVE_STATIC_LIBS}")
separate_arguments(BPM_SYSTEM_LIBS UNIX_COMMAND "${BPM_NATIVE_STATIC_LIBS}")

add_custom_target(bpm_cargo ALL
    COMMAND ${CMAKE_COMMAND} -E env CARGO_TARGET_DIR=${BPM_CARGO_TARGET_DIR}
            ${CARGO_EXECUTABLE} build --release --locked --lib
    WORKING_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}"
    BYPRODUCTS "${BPM_STATIC_LIB}" "${BPM_SHARED_LIB}"
    COMMENT "cargo build --release (libbpm)"
    USES_TERMINAL)

add_library(bpm_static STATIC IMPORTED GLOBAL)
set_target_properties(bpm_static PROPERTIES IMPORTED_LOCATION "${BPM_STATIC_LIB}")
add_library(bpm INTERFACE)
target_include_directories(bpm INTERFACE "${BPM_INCLUDE_DIR}")
target_link_libraries(bpm INTERFACE bpm_static ${BPM_SYSTEM_LIBS})
add_dependencies(bpm bpm_cargo)
add_library(bpm::bpm ALIAS bpm)

# --- Host and tests --------------------------------------------------------------------------
if(BPM_BUILD_TESTS)
    enable_testing()
endif()
if(BPM_BUILD_HOST)
    add_subdirectory(cpp_host)
endif()
if(BPM_BUILD_TESTS)
    add_subdirectory(tests)
endif()

# --- Install: libraries, header, CMake package, pkg-config file ------------------------------
# Both libraries are installed: libbpm.so.X.Y.Z with its soname link libbpm.so.X and the
# development link libbpm.so, and libbpm.a. The package's bpm::bpm is the shared library and
# bpm::bpm_static the static one with its system libraries (BPM_NATIVE_STATIC_LIBS); bpm.pc
# gives the shared one, with those libraries in Libs.private for `pkg-config --static`.
set(BPM_SONAME "libbpm.so.${PROJECT_VERSION_MAJOR}")
set(BPM_SHARED_REALNAME "libbpm.so.${PROJECT_VERSION}")
file(CREATE_LINK "${BPM_SHARED_REALNAME}" "${CMAKE_CURRENT_BINARY_DIR}/${BPM_SONAME}" SYMBOLIC)
file(CREATE_LINK "${BPM_SONAME}" "${CMAKE_CURRENT_BINARY_DIR}/libbpm.so" SYMBOLIC)
install(FILES "${BPM_STATIC_LIB}" DESTINATION "${CMAKE_INSTALL_LIBDIR}")
install(PROGRAMS "${BPM_SHARED_LIB}" DESTINATION "${CMAKE_INSTALL_LIBDIR}" RENAME "${BPM_SHARED_REALNAME}")
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/${BPM_SONAME}" "${CMAKE_CURRENT_BINARY_DIR}/libbpm.so"
        DESTINATION "${CMAKE_INSTALL_LIBDIR}")
install(FILES "${BPM_INCLUDE_DIR}/bpm.h" DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}")
set(BPM_CMAKE_DIR "${CMAKE_INSTALL_LIBDIR}/cmake/bpm")
file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/bpmConfig.cmake.in" [=[
# bpm: backward photon mapping, as installed. Imported targets:
#   bpm::bpm_shared  libbpm.so (soname @BPM_SONAME@); found at run time through the run path
#                    CMake records, or the loader's search path
#   bpm::bpm_static  libbpm.a with the system libraries it needs; nothing to find at run time
#   bpm::bpm         bpm::bpm_shared, or bpm::bpm_static when BPM_STATIC is ON before find_package
@PACKAGE_INIT@
if(NOT TARGET bpm::bpm_shared)
    add_library(bpm::bpm_shared SHARED IMPORTED)
    set_target_properties(bpm::bpm_shared PROPERTIES
        IMPORTED_LOCATION "@PACKAGE_CMAKE_INSTALL_LIBDIR@/@BPM_SHARED_REALNAME@"
        IMPORTED_SONAME "@BPM_SONAME@"
        INTERFACE_INCLUDE_DIRECTORIES "@PACKAGE_CMAKE_INSTALL_INCLUDEDIR@")
    add_library(bpm::bpm_static STATIC IMPORTED)
    set_target_properties(bpm::bpm_static PROPERTIES
        IMPORTED_LOCATION "@PACKAGE_CMAKE_INSTALL_LIBDIR@/libbpm.a"
        INTERFACE_INCLUDE_DIRECTORIES "@PACKAGE_CMAKE_INSTALL_INCLUDEDIR@"
        INTERFACE_LINK_LIBRARIES "@BPM_SYSTEM_LIBS@")
    add_library(bpm::bpm INTERFACE IMPORTED)
    if(BPM_STATIC)
        set_target_properties(bpm::bpm PROPERTIES INTERFACE_LINK_LIBRARIES bpm::bpm_static)
    else()
        set_target_properties(bpm::bpm PROPERTIES INTERFACE_LINK_LIBRARIES bpm::bpm_shared)
    endif()
endif()
check_required_components(bpm)
]=])
configure_package_config_file("${CMAKE_CURRENT_BINARY_DIR}/bpmConfig.cmake.in"
    "${CMAKE_CURRENT_BINARY_DIR}/bpmConfig.cmake"
    INSTALL_DESTINATION "${BPM_CMAKE_DIR}"
    PATH_VARS CMAKE_INSTALL_LIBDIR CMAKE_INSTALL_INCLUDEDIR)
write_basic_package_version_file("${CMAKE_CURRENT_BINARY_DIR}/bpmConfigVersion.cmake"
    COMPATIBILITY SameMinorVersion)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/bpmConfig.cmake"
              "${CMAKE_CURRENT_BINARY_DIR}/bpmConfigVersion.cmake"
        DESTINATION "${BPM_CMAKE_DIR}")
# The prefix is found from the .pc file's own place, so the installed tree can be moved.
file(RELATIVE_PATH BPM_PC_TO_PREFIX "/${CMAKE_INSTALL_LIBDIR}/pkgconfig" "/")
string(REGEX REPLACE "/$" "" BPM_PC_TO_PREFIX "${BPM_PC_TO_PREFIX}")
file(CONFIGURE OUTPUT "${CMAKE_CURRENT_BINARY_DIR}/bpm.pc" @ONLY CONTENT [=[
prefix=${pcfiledir}/@BPM_PC_TO_PREFIX@
libdir=${prefix}/@CMAKE_INSTALL_LIBDIR@
includedir=${prefix}/@CMAKE_INSTALL_INCLUDEDIR@
staticlib=${libdir}/libbpm.a

Name: bpm
Description: Backward photon mapping: a tree of hash tables for camera photons, with a C ABI
Version: @PROJECT_VERSION@
Cflags: -I${includedir}
Libs: -L${libdir} -lbpm
Libs.private: @BPM_NATIVE_STATIC_LIBS@
]=])
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/bpm.pc" DESTINATION "${CMAKE_INSTALL_LIBDIR}/pkgconfig")
if(BPM_BUILD_HOST)
    install(TARGETS bpm-render RUNTIME DESTINATION "${CMAKE_INSTALL_BINDIR}")
endif()
