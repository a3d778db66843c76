# A project of a user: finds an installed helimap and uses the mapping core
# without DDS. Built and run by the suite (tests/cmake/check_consumer.sh).
cmake_minimum_required(VERSION 3.22)
project(helimap_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(helimap 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE helimap::core)
