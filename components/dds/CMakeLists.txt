add_library(helimap_dds STATIC src/dds.cpp)
target_include_directories(helimap_dds PUBLIC include)
target_link_libraries(helimap_dds PUBLIC helimap_msgs CycloneDDS::ddsc Threads::Threads)
target_compile_options(helimap_dds PRIVATE ${HELIMAP_WARNINGS})
