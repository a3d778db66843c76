# Offline replay of a recorded mission through core::VehicleMapper, simulated
# recordings, and the accuracy evaluator (OctoMap, liboctomap-dev, on the same
# samples for comparison).
find_package(octomap REQUIRED)
add_library(helimap_replay STATIC src/replay.cpp src/capture.cpp src/accuracy.cpp src/simulate.cpp src/thesis.cpp)
target_include_directories(helimap_replay PUBLIC include)
target_include_directories(helimap_replay SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
target_link_libraries(helimap_replay PUBLIC helimap_core PRIVATE ${OCTOMAP_LIBRARIES})
target_compile_options(helimap_replay PRIVATE ${HELIMAP_WARNINGS})
helimap_layer(helimap_replay replay)
