cmake_minimum_required(VERSION 3.25)
project(lumaslam VERSION 0.1.0 DESCRIPTION "Inline photometrically calibrated hybrid monocular SLAM"
        LANGUAGES CXX)

# ---- Options (all prefixed LUMASLAM_) --------------------------------------------------------
option(LUMASLAM_WERROR "Treat compiler warnings as errors (CI turns this on)" OFF)
option(LUMASLAM_BUILD_TESTS "Build the test suite" ON)
option(LUMASLAM_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
set(LUMASLAM_SANITIZE "" CACHE STRING "Sanitizers: empty, 'address;undefined' or 'thread'")
# CPU tuning is opt-in and portable by default: never tuned for the build host (the binary must run on the
# board it was cross-built for). Example: -DLUMASLAM_CPU_FLAGS=-mcpu=cortex-a72
set(LUMASLAM_CPU_FLAGS "" CACHE STRING "Extra CPU tuning flags, e.g. -mcpu=cortex-a72")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

find_program(LUMASLAM_CCACHE ccache)
if(LUMASLAM_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${LUMASLAM_CCACHE})
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(LumaslamHelpers)

# ---- Dependencies: Debian 12 packages only (scripts/deps.sh installs them) -------------------
find_package(Threads REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCVModules REQUIRED COMPONENTS core imgproc imgcodecs features2d)
find_package(yaml-cpp REQUIRED)
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)
find_package(spdlog REQUIRED)
find_package(tl-expected REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
# libzip's CMake config insists on its command-line tools (zipcmp, ...); pkg-config does not.
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET libzip)
pkg_check_modules(LIBSYSTEMD REQUIRED IMPORTED_TARGET libsystemd)  # sd_notify (Type=notify)

add_subdirectory(src/core)
add_subdirectory(src/io)
add_subdirectory(src/photometric)
add_subdirectory(src/slam)
add_subdirectory(src/sim)
add_subdirectory(src/eval)
add_subdirectory(src/pipeline)
add_subdirectory(drivers)
add_subdirectory(src/app)

if(LUMASLAM_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_subdirectory(tests)
endif()
if(LUMASLAM_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()

# Install rules and the .deb (cpack -G DEB); docs/DEPLOYMENT.md.
include(Packaging)
