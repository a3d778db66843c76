# A user's system test: finds an installed helimap, runs the urban mission
# under helimap's harness, crashes the merger and checks the shared map
# recovers (docs/testing.md). Built and run by helimap's suite
# (tests/cmake/check_example.sh).
cmake_minimum_required(VERSION 3.22)
project(helimap_mission_test LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(helimap 0.1 REQUIRED)
find_package(Catch2 2 REQUIRED)
add_executable(mission_test test_recovery.cpp)
target_link_libraries(mission_test PRIVATE helimap::testing Catch2::Catch2)
enable_testing()
add_test(NAME mission_test COMMAND mission_test)
