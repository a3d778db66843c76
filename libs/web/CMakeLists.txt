# The ground link's web side: the Foxglove WebSocket protocol (pure codec,
# foxglove.hpp), the map as scene tiles (scene.hpp, pure), and the embedded
# HTTP + WebSocket server around civetweb (server.hpp).
# Debian's civetweb-config.cmake also imports the civetweb server binary (package
# civetweb, not installed), so the library is found directly.
find_path(CIVETWEB_INCLUDE_DIR civetweb.h REQUIRED)
find_library(CIVETWEB_LIBRARY civetweb REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
add_library(helimap_web STATIC src/foxglove.cpp src/scene.cpp src/server.cpp)
target_include_directories(helimap_web PUBLIC include)
target_link_libraries(helimap_web PUBLIC helimap_core helimap_io nlohmann_json::nlohmann_json PRIVATE ${CIVETWEB_LIBRARY} Threads::Threads)
target_include_directories(helimap_web SYSTEM PRIVATE ${CIVETWEB_INCLUDE_DIR})
target_compile_options(helimap_web PRIVATE ${HELIMAP_WARNINGS})
helimap_layer(helimap_web web)
