# Pictures of maps, charts and animations: cairo (shapes, PNG/SVG/PDF),
# pango (text) and giflib (animated GIF), all from Debian.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HELIMAP_CAIRO REQUIRED IMPORTED_TARGET cairo cairo-png cairo-svg cairo-pdf pangocairo)
find_package(GIF REQUIRED)
add_library(helimap_render STATIC src/canvas.cpp src/image.cpp src/animation.cpp)
target_include_directories(helimap_render PUBLIC include)
target_link_libraries(helimap_render PUBLIC helimap_core helimap_io PRIVATE PkgConfig::HELIMAP_CAIRO GIF::GIF)
target_compile_options(helimap_render PRIVATE ${HELIMAP_WARNINGS})
helimap_layer(helimap_render render)
