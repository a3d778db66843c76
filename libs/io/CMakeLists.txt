# Durable files (atomic writes, bounded reads, quarantine) and saved maps.
add_library(helimap_io STATIC src/files.cpp src/map_files.cpp src/bt_reader.cpp src/journal_file.cpp src/background_writer.cpp)
target_include_directories(helimap_io PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
find_package(Threads REQUIRED)
target_link_libraries(helimap_io PUBLIC helimap_core Threads::Threads)
target_compile_options(helimap_io PRIVATE ${HELIMAP_WARNINGS})
set_target_properties(helimap_io PROPERTIES EXPORT_NAME io)
helimap_layer(helimap_io io)
