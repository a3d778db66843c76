# Offline replay of a recorded mission through core::VehicleMapper, and
# simulated recordings.
add_library(helimap_replay STATIC src/replay.cpp src/capture.cpp)
target_include_directories(helimap_replay PUBLIC include)
target_link_libraries(helimap_replay PUBLIC helimap_core)
target_compile_options(helimap_replay PRIVATE ${HELIMAP_WARNINGS})
helimap_layer(helimap_replay replay)
