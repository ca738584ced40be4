# Injected into every CMake project of the workspace with -DCMAKE_PROJECT_INCLUDE=<this file>.
#
# The ros-jazzy-* PyPI wheels export imported targets whose INTERFACE_INCLUDE_DIRECTORIES carry
# the wheel builder's paths (/opt/python/cp3XX-cp3XX/include/python3.X and .../numpy/_core/include).
# CMake refuses imported targets with non-existent include directories, so at the end of the
# directory's configure step we rewrite those entries to this machine's Python and numpy headers
# (FXTS_PYTHON_INCLUDE_DIR, FXTS_NUMPY_INCLUDE_DIR, passed by tools/setup.sh). The venv is left
# untouched.

if(NOT DEFINED FXTS_PYTHON_INCLUDE_DIR OR NOT DEFINED FXTS_NUMPY_INCLUDE_DIR)
  message(FATAL_ERROR "wheel_include_fix.cmake needs FXTS_PYTHON_INCLUDE_DIR and FXTS_NUMPY_INCLUDE_DIR")
endif()

function(fxts_fix_wheel_include_dirs)
  get_property(targets DIRECTORY "${CMAKE_SOURCE_DIR}" PROPERTY IMPORTED_TARGETS)
  foreach(target IN LISTS targets)
    get_target_property(dirs "${target}" INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT dirs)
      continue()
    endif()
    set(fixed "")
    set(changed FALSE)
    foreach(dir IN LISTS dirs)
      if(dir MATCHES "^/opt/python/[^/]+/include/python3\\.[0-9]+$")
        set(dir "${FXTS_PYTHON_INCLUDE_DIR}")
        set(changed TRUE)
      elseif(dir MATCHES "^/opt/python/.*/numpy/(_core|core)/include$")
        set(dir "${FXTS_NUMPY_INCLUDE_DIR}")
        set(changed TRUE)
      endif()
      list(APPEND fixed "${dir}")
    endforeach()
    if(changed)
      set_target_properties("${target}" PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${fixed}")
    endif()
  endforeach()
endfunction()

cmake_language(DEFER DIRECTORY "${CMAKE_SOURCE_DIR}" CALL fxts_fix_wheel_include_dirs)
