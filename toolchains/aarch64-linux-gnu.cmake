# Cross build for 64-bit ARM boards (Debian 12 arm64): Debian's g++-aarch64-linux-gnu against the
# arm64 sysroot that scripts/sysroot.sh unpacks from Debian packages; tests run under qemu-aarch64.
# Usage: cmake --preset aarch64   (or -DCMAKE_TOOLCHAIN_FILE=toolchains/aarch64-linux-gnu.cmake)
#   LUMASLAM_SYSROOT      the sysroot (cache variable, else $LUMASLAM_SYSROOT_DIR, else the
#                         default of scripts/sysroot.sh)
#   LUMASLAM_CPU_FLAGS    optional CPU tuning, e.g. -mcpu=cortex-a72 (a project option; the
#                         default is generic armv8-a, never the build host's CPU)
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(_lumaslam_triplet aarch64-linux-gnu)

if(NOT LUMASLAM_SYSROOT)
  if(DEFINED ENV{LUMASLAM_SYSROOT_DIR} AND NOT "$ENV{LUMASLAM_SYSROOT_DIR}" STREQUAL "")
    set(_lumaslam_default_sysroot "$ENV{LUMASLAM_SYSROOT_DIR}")
  else()
    set(_lumaslam_default_sysroot "$ENV{HOME}/.cache/lumaslam/sysroot-arm64-bookworm")
  endif()
  set(LUMASLAM_SYSROOT "${_lumaslam_default_sysroot}" CACHE PATH "arm64 sysroot (scripts/sysroot.sh)")
endif()
if(NOT EXISTS "${LUMASLAM_SYSROOT}/.lumaslam-sysroot-stamp")
  message(FATAL_ERROR "lumaslam: no arm64 sysroot at ${LUMASLAM_SYSROOT}; build it with scripts/sysroot.sh "
                      "(or point LUMASLAM_SYSROOT / LUMASLAM_SYSROOT_DIR at one)")
endif()

find_program(_lumaslam_cc ${_lumaslam_triplet}-gcc)
find_program(_lumaslam_cxx ${_lumaslam_triplet}-g++)
if(NOT _lumaslam_cc OR NOT _lumaslam_cxx)
  message(FATAL_ERROR "lumaslam: ${_lumaslam_triplet}-g++ not found; install it with scripts/deps.sh --cross")
endif()
set(CMAKE_C_COMPILER "${_lumaslam_cc}")
set(CMAKE_CXX_COMPILER "${_lumaslam_cxx}")

set(CMAKE_SYSROOT "${LUMASLAM_SYSROOT}")
set(CMAKE_FIND_ROOT_PATH "${LUMASLAM_SYSROOT}")
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)

# Try-compile projects re-read this file but do not see the cache: hand them the sysroot, else
# they compile against the cross toolchain's headers alone and libstdc++ breaks
# (__GTHREAD_COND_INIT errors).
list(APPEND CMAKE_TRY_COMPILE_PLATFORM_VARIABLES LUMASLAM_SYSROOT CMAKE_SYSROOT)

# pkg-config (libzip, later libcamera/libgpiod/libsystemd) only from the sysroot.
set(ENV{PKG_CONFIG_SYSROOT_DIR} "${LUMASLAM_SYSROOT}")
set(ENV{PKG_CONFIG_LIBDIR}
    "${LUMASLAM_SYSROOT}/usr/lib/${_lumaslam_triplet}/pkgconfig:${LUMASLAM_SYSROOT}/usr/share/pkgconfig")
set(ENV{PKG_CONFIG_PATH} "")

# ctest (add_test and gtest_discover_tests) runs target binaries through this. No binfmt_misc on
# these machines, so the emulator is explicit; its -L is the sysroot (not /usr/aarch64-linux-gnu:
# that one lacks the sysroot's libraries and hangs libcamera-linked binaries).
find_program(LUMASLAM_QEMU qemu-aarch64)
if(LUMASLAM_QEMU)
  set(CMAKE_CROSSCOMPILING_EMULATOR "${LUMASLAM_QEMU};-L;${LUMASLAM_SYSROOT}")
else()
  message(WARNING "lumaslam: qemu-aarch64 not found (scripts/deps.sh --cross): the build works, ctest does not")
endif()
