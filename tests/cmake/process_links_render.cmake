# Included by the layering test: a process linking picture code. The configure must fail.
target_link_libraries(helimap_local_mapper PRIVATE helimap_render)
