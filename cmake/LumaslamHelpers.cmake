# Shared build settings for every lumaslam target.

# (-Wnull-dereference is left out: GCC 12 at -O2 reports false positives inside libstdc++.)
# lumaslam_options: an INTERFACE target carrying warnings, sanitizers and CPU flags. Every
# library, executable and test links it, so the settings live in exactly one place.
add_library(lumaslam_options INTERFACE)
target_compile_options(lumaslam_options INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wcast-align -Woverloaded-virtual
  -Wdouble-promotion -Wformat=2 -Wimplicit-fallthrough)
# Unity builds (the sanitizer, cross and .deb trees: CMakePresets.json, deploy_check.sh) include each .cpp into a
# generated .cxx; GCC then sees a type from a .cpp's anonymous namespace as coming from a header and
# warns that a class using it has internal linkage. That is the point of those types, so not here.
if(CMAKE_UNITY_BUILD)
  target_compile_options(lumaslam_options INTERFACE -Wno-subobject-linkage)
endif()
if(LUMASLAM_WERROR)
  target_compile_options(lumaslam_options INTERFACE -Werror)
endif()
if(LUMASLAM_CPU_FLAGS)
  separate_arguments(_lumaslam_cpu UNIX_COMMAND "${LUMASLAM_CPU_FLAGS}")
  target_compile_options(lumaslam_options INTERFACE ${_lumaslam_cpu})
endif()
# Debug builds fill uninitialised Eigen matrices with NaN so that a missed initialisation shows.
target_compile_definitions(lumaslam_options INTERFACE $<$<CONFIG:Debug>:EIGEN_INITIALIZE_MATRICES_BY_NAN>)
if(LUMASLAM_SANITIZE)
  string(REPLACE ";" "," _lumaslam_san "${LUMASLAM_SANITIZE}")
  target_compile_options(lumaslam_options INTERFACE -fsanitize=${_lumaslam_san} -fno-omit-frame-pointer
                                                    -fno-sanitize-recover=all)
  target_link_options(lumaslam_options INTERFACE -fsanitize=${_lumaslam_san})
  target_compile_definitions(lumaslam_options INTERFACE LUMASLAM_SANITIZER_BUILD=1)
endif()

# lumaslam_add_library(name SOURCES ... DEPS ...): a static module library under src/.
function(lumaslam_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_library(${name} STATIC ${ARG_SOURCES})
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(${name} PUBLIC lumaslam_options ${ARG_DEPS})
endfunction()

# lumaslam_add_test(name SOURCES ... DEPS ... [LABELS ...] [SKIP_RETURN_CODE n] [NO_GTEST_MAIN])
# Declares one GoogleTest binary and registers its tests with ctest (gtest_discover_tests).
# Labels: unit, integration or hil (one per test). The directory label tsan marks the
# threaded tests the TSan build runs (tests/unit/pipeline).
function(lumaslam_add_test name)
  cmake_parse_arguments(ARG "NO_GTEST_MAIN" "SKIP_RETURN_CODE;TIMEOUT" "SOURCES;DEPS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  if(ARG_NO_GTEST_MAIN)
    target_link_libraries(${name} PRIVATE lumaslam_options GTest::gtest GTest::gmock ${ARG_DEPS})
  else()
    target_link_libraries(${name} PRIVATE lumaslam_options GTest::gtest GTest::gmock
                                          GTest::gtest_main ${ARG_DEPS})
  endif()
  target_compile_definitions(${name} PRIVATE
    LUMASLAM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    LUMASLAM_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  # One label per test: gtest_discover_tests (CMake 3.25, PRE_TEST) splits a list-valued
  # property, so "unit;tsan" would become label "unit" plus a bogus property. Cross-cutting
  # labels (tsan: run by the TSan build) are set on the directory instead:
  #   set_property(DIRECTORY APPEND PROPERTY LABELS tsan)
  list(LENGTH ARG_LABELS _nlabels)
  if(_nlabels GREATER 1)
    message(FATAL_ERROR "lumaslam_add_test(${name}): give one label; set others on the directory")
  endif()
  set(_props LABELS "${ARG_LABELS}" TIMEOUT ${ARG_TIMEOUT})
  if(ARG_SKIP_RETURN_CODE)
    list(APPEND _props SKIP_RETURN_CODE ${ARG_SKIP_RETURN_CODE})
  endif()
  # PRE_TEST discovery: the test list is read when ctest runs, so a cross build under an
  # emulator does not need to run the binary at build time.
  gtest_discover_tests(${name} DISCOVERY_MODE PRE_TEST TEST_PREFIX "${name}." PROPERTIES ${_props})
endfunction()

# lumaslam_add_benchmark(name SOURCES ... DEPS ...): a Google Benchmark program (not a test).
function(lumaslam_add_benchmark name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE lumaslam_options benchmark::benchmark ${ARG_DEPS})
endfunction()
