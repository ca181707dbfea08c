# Drop non-existent absolute include directories from every imported target of this directory.
#
# The ros-jazzy-* wheels on PyPI install CMake export files whose *__rosidl_generator_py targets list
# include directories of the machine that built the wheels (/opt/python/cp311-cp311/...).  CMake refuses
# to generate a build system that names a missing include directory of an imported target, so
# `colcon build` of any interface package fails.  Directories that exist are kept untouched.
get_property(_vsfuzzy_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_target IN LISTS _vsfuzzy_imported)
  get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(NOT _dirs)
    continue()
  endif()
  set(_kept "")
  set(_dropped FALSE)
  foreach(_dir IN LISTS _dirs)
    if(IS_ABSOLUTE "${_dir}" AND NOT _dir MATCHES "^\\$<" AND NOT EXISTS "${_dir}")
      set(_dropped TRUE)
    else()
      list(APPEND _kept "${_dir}")
    endif()
  endforeach()
  if(_dropped)
    set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
  endif()
endforeach()
