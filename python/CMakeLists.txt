# The `helimap` Python module (docs/python.md): saved maps and their queries,
# the occupied leaves as numpy arrays, and the pure mapping core on arrays of
# rays. pybind11 and numpy from Debian (python3-pybind11 / pybind11-dev,
# python3-numpy); built for Debian's /usr/bin/python3 into build/python/.
# Skipped (with a message) when pybind11 is not installed.
set(PYBIND11_FINDPYTHON ON)
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3)
endif()
find_package(pybind11 CONFIG QUIET)
if(NOT pybind11_FOUND)
  message(STATUS "helimap: pybind11 not found, the Python module is not built (scripts/setup.sh --tests installs it)")
  return()
endif()
# the static libraries the module links are built position-independent
set_target_properties(helimap_core helimap_io PROPERTIES POSITION_INDEPENDENT_CODE ON)
pybind11_add_module(helimap_python helimap_py.cpp)
set_target_properties(helimap_python PROPERTIES OUTPUT_NAME helimap LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python)
target_link_libraries(helimap_python PRIVATE helimap_io helimap_core)
helimap_layer(helimap_python app)
set(HELIMAP_PYTHON_MODULE_DIR ${CMAKE_BINARY_DIR}/python CACHE INTERNAL "")
set(HELIMAP_PYTHON ${Python_EXECUTABLE} CACHE INTERNAL "")
