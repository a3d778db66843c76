# libFuzzer targets for every parser and every check of untrusted input
# (docs/reliability.md). A project of its own, built with Debian's clang and
# libFuzzer under ASan + UBSan: `scripts/fuzz.sh TARGET SECONDS` configures,
# builds (build-fuzz/) and runs one. It compiles the pure libraries' sources
# itself (core, io, schema, options, link and the launcher's mission loader)
# and needs no DDS.
cmake_minimum_required(VERSION 3.22)
project(helimap_fuzz CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)

set(ROOT ${CMAKE_CURRENT_SOURCE_DIR}/../..)
set(SAN -fsanitize=address,undefined,float-cast-overflow -fno-sanitize-recover=undefined,float-cast-overflow
        -fno-omit-frame-pointer)
file(GLOB CORE ${ROOT}/libs/core/src/*.cpp)
add_library(fuzz_libs STATIC ${CORE}
  ${ROOT}/libs/io/src/files.cpp ${ROOT}/libs/io/src/map_files.cpp ${ROOT}/libs/io/src/bt_reader.cpp
  ${ROOT}/libs/io/src/journal_file.cpp
  ${ROOT}/libs/schema/src/schema.cpp ${ROOT}/libs/options/src/core_options.cpp
  ${ROOT}/libs/link/src/leaf_pack.cpp ${ROOT}/apps/launch/mission.cpp)
target_include_directories(fuzz_libs PUBLIC
  ${ROOT}/libs/core/include ${ROOT}/libs/io/include ${ROOT}/libs/schema/include ${ROOT}/libs/options/include
  ${ROOT}/libs/link/include ${ROOT}/apps/launch)
target_link_libraries(fuzz_libs PUBLIC Eigen3::Eigen yaml-cpp PkgConfig::ZSTD)
target_compile_options(fuzz_libs PUBLIC ${SAN} -fsanitize=fuzzer-no-link)
target_link_options(fuzz_libs PUBLIC ${SAN})

set(TARGETS ascii binary map_codec journal bt nav_log calibration config world_flight mission packed_leaves delta)
foreach(t IN LISTS TARGETS)
  add_executable(fuzz_${t} fuzz_${t}.cpp)
  target_link_libraries(fuzz_${t} PRIVATE fuzz_libs)
  target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
endforeach()
add_executable(fuzz_seeds fuzz_seeds.cpp)
target_link_libraries(fuzz_seeds PRIVATE fuzz_libs)
