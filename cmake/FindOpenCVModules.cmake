# Finds the OpenCV modules lumaslam uses from Debian's per-module -dev packages
# (libopencv-core-dev, -imgproc-dev, -imgcodecs-dev, -features2d-dev). Those packages do not ship
# OpenCVConfig.cmake (only the libopencv-dev metapackage does, and it drags in the GUI modules
# and, for a cross sysroot, conflicts with the host's packages), so the targets are made here.
# Defines OpenCV::<module> imported targets and OpenCVModules_FOUND.
include(FindPackageHandleStandardArgs)
find_path(OpenCVModules_INCLUDE_DIR opencv2/core.hpp PATH_SUFFIXES opencv4)
set(_ocv_required OpenCVModules_INCLUDE_DIR)
foreach(_m IN LISTS OpenCVModules_FIND_COMPONENTS)
  find_library(OpenCVModules_${_m}_LIBRARY opencv_${_m})
  list(APPEND _ocv_required OpenCVModules_${_m}_LIBRARY)
  if(OpenCVModules_${_m}_LIBRARY AND OpenCVModules_INCLUDE_DIR AND NOT TARGET OpenCV::${_m})
    add_library(OpenCV::${_m} UNKNOWN IMPORTED)
    set_target_properties(OpenCV::${_m} PROPERTIES
      IMPORTED_LOCATION "${OpenCVModules_${_m}_LIBRARY}"
      INTERFACE_INCLUDE_DIRECTORIES "${OpenCVModules_INCLUDE_DIR}")
  endif()
endforeach()
find_package_handle_standard_args(OpenCVModules REQUIRED_VARS ${_ocv_required})
