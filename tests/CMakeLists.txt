# Test tree: unit (fast, pure), integration (sequences end to end), hil (real kernel drivers).
foreach(dir unit/core unit/io unit/eval unit/sim unit/photometric unit/slam unit/pipeline unit/drivers unit/app
            integration hil)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
