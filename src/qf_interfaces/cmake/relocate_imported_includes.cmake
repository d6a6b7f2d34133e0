# The ROS 2 wheels on PyPI export CMake targets whose include paths name the
# machine they were built on (/opt/python/cp311-cp311/...). CMake refuses an
# imported target with a missing include directory, so every such path is
# mapped onto this machine's Python and numpy headers. On a regular ROS install
# no target names a missing path and this does nothing.

function(qf_relocate_imported_includes)
  find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)
  get_property(targets DIRECTORY PROPERTY IMPORTED_TARGETS)
  foreach(target IN LISTS targets)
    get_target_property(dirs ${target} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT dirs)
      continue()
    endif()
    set(fixed "")
    set(changed FALSE)
    foreach(dir IN LISTS dirs)
      if(NOT dir MATCHES "^\\$<" AND NOT EXISTS "${dir}")
        if(dir MATCHES "numpy/(_core|core)/include$")
          set(dir "${Python3_NumPy_INCLUDE_DIRS}")
          set(changed TRUE)
        elseif(dir MATCHES "include/python3\\.[0-9]+$")
          set(dir "${Python3_INCLUDE_DIRS}")
          set(changed TRUE)
        endif()
      endif()
      list(APPEND fixed "${dir}")
    endforeach()
    if(changed)
      set_target_properties(${target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${fixed}")
    endif()
  endforeach()
endfunction()
