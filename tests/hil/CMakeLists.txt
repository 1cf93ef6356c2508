# Hardware-in-the-loop tests (issue 7): the test programs are built for the target like any
# other, but run only inside the VM of scripts/hil.sh against the kernel's virtual devices.
# CTest runs the VM (one test per architecture the build is for); the programs themselves are
# not registered on the host, where they would only skip.
add_executable(hil_v4l2_test v4l2_hil_test.cpp)
target_link_libraries(hil_v4l2_test PRIVATE lumaslam_options lumaslam_v4l2 lumaslam_alloc_counter
                                            GTest::gtest GTest::gtest_main)
add_executable(hil_libcamera_test libcamera_hil_test.cpp)
target_link_libraries(hil_libcamera_test PRIVATE lumaslam_options lumaslam_libcamera
                                                 lumaslam_alloc_counter GTest::gtest
                                                 GTest::gtest_main)
add_executable(hil_gpio_test gpio_hil_test.cpp)
target_link_libraries(hil_gpio_test PRIVATE lumaslam_options lumaslam_gpio lumaslam_alloc_counter
                                            GTest::gtest GTest::gtest_main)

if(CMAKE_CROSSCOMPILING)
  set(_hil_arch ${CMAKE_SYSTEM_PROCESSOR})
else()
  set(_hil_arch ${CMAKE_HOST_SYSTEM_PROCESSOR})
endif()
if(_hil_arch MATCHES "^(x86_64|aarch64)$")
  # The VM boots the target's kernel with the build's binaries; 77 = skipped (no qemu, no
  # kernel package), with the reason printed.
  add_test(NAME hil_vm_${_hil_arch}
           COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/hil.sh ${_hil_arch} ${PROJECT_BINARY_DIR})
  set_tests_properties(hil_vm_${_hil_arch} PROPERTIES LABELS hil SKIP_RETURN_CODE 77 TIMEOUT 900
                                                      RUN_SERIAL TRUE)
endif()
