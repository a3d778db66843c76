cmake_minimum_required(VERSION 3.22)
# idlc emits C99: the project must enable C as well as C++ (docs/dds.md).
project(helimap VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_C_STANDARD 99)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# Warnings for the project's own code only (generated C is built without them).
set(HELIMAP_WARNINGS -Wall -Wextra -Wpedantic)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(CycloneDDS REQUIRED)
find_package(Threads REQUIRED)

option(HELIMAP_BUILD_TESTS "Build the tests" ON)
option(HELIMAP_BUILD_BENCH "Build helimap-bench (needs liboctomap-dev)" ON)

list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
include(HelimapLayers)

add_subdirectory(idl)
add_subdirectory(libs)
add_subdirectory(components)
add_subdirectory(apps)
add_subdirectory(python)

if(HELIMAP_BUILD_TESTS)
  find_package(Catch2 2 REQUIRED)
  include(CTest)
  include(Catch)
  add_subdirectory(tests)
endif()

# A file of extra CMake read before the layering check (the layering test uses
# it to add an upward link and expects the configure to fail).
set(HELIMAP_EXTRA_CMAKE "" CACHE FILEPATH "extra CMake file included before the layering check")
if(HELIMAP_EXTRA_CMAKE)
  include(${HELIMAP_EXTRA_CMAKE})
endif()
helimap_check_layers()

include(HelimapInstall)
