# bpm: the Rust library built by cargo and wrapped as the imported target bpm::bpm, the Embree
# host bpm-render, the C and C++ tests, and the install tree (bpmConfig.cmake, bpm.pc).
cmake_minimum_required(VERSION 3.19)
project(bpm VERSION 0.1.0 LANGUAGES C CXX)

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

option(BPM_BUILD_HOST "Build the Embree host bpm-render" ON)
option(BPM_BUILD_TESTS "Build the C/C++ tests and register them with ctest" ON)
option(BPM_SANITIZER_TESTS "Also build the C/C++ tests with AddressSanitizer + UBSan" ON)

find_package(Threads REQUIRED)

# --- The Rust library, built by cargo ------------------------------------------------------
# Plain CMake around cargo: one custom target runs `cargo build --release` (cargo decides what
# is stale), and an interface target carries the static library, the header and the system
# libraries that Rust's standard library needs (cargo's `--print native-static-libs`).
find_program(CARGO_EXECUTABLE cargo HINTS "$ENV{HOME}/.cargo/bin" REQUIRED)
set(BPM_CARGO_TARGET_DIR "${CMAKE_CURRENT_SOURCE_DIR}/target" CACHE PATH "cargo's target directory")
set(BPM_STATIC_LIB "${BPM_CARGO_TARGET_DIR}/release/${CMAKE_STATIC_LIBRARY_PREFIX}bpm${CMAKE_STATIC_LIBRARY_SUFFIX}")
set(BPM_INCLUDE_DIR "${CMAKE_CURRENT_SOURCE_DIR}/include")
set(BPM_SYSTEM_LIBS Threads::Threads ${CMAKE_DL_LIBS} m rt util)

add_custom_target(bpm_cargo ALL
    COMMAND ${CMAKE_COMMAND} -E env CARGO_TARGET_DIR=${BPM_CARGO_TARGET_DIR}
            ${CARGO_EXECUTABLE} build --release --locked --lib
    WORKING_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}"
    BYPRODUCTS "${BPM_STATIC_LIB}"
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

# --- Install: library, header, CMake package, pkg-config file --------------------------------
# The installed package is the static library alone: a renderer links it and the system
# libraries listed in bpmConfig.cmake and bpm.pc, and needs no run-time path.
install(FILES "${BPM_STATIC_LIB}" DESTINATION "${CMAKE_INSTALL_LIBDIR}")
install(FILES "${BPM_INCLUDE_DIR}/bpm.h" DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}")
set(BPM_CMAKE_DIR "${CMAKE_INSTALL_LIBDIR}/cmake/bpm")
file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/bpmConfig.cmake.in" [=[
# bpm: backward photon mapping, as installed; the imported target bpm::bpm.
@PACKAGE_INIT@
include(CMakeFindDependencyMacro)
find_dependency(Threads)
if(NOT TARGET bpm::bpm)
    add_library(bpm::bpm STATIC IMPORTED)
    set_target_properties(bpm::bpm PROPERTIES
        IMPORTED_LOCATION "@PACKAGE_CMAKE_INSTALL_LIBDIR@/libbpm.a"
        INTERFACE_INCLUDE_DIRECTORIES "@PACKAGE_CMAKE_INSTALL_INCLUDEDIR@"
        INTERFACE_LINK_LIBRARIES "Threads::Threads;dl;m;rt;util")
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

Name: bpm
Description: Backward photon mapping: a tree of hash tables for camera photons, with a C ABI
Version: @PROJECT_VERSION@
Cflags: -I${includedir}
Libs: -L${libdir} -lbpm -lpthread -ldl -lm -lrt -lutil
]=])
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/bpm.pc" DESTINATION "${CMAKE_INSTALL_LIBDIR}/pkgconfig")
if(BPM_BUILD_HOST)
    install(TARGETS bpm-render RUNTIME DESTINATION "${CMAKE_INSTALL_BINDIR}")
endif()
