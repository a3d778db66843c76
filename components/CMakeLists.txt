# The processes: each a library (adapter from topics to the core) with a
# ComponentSpec, run by its own main in apps/ or by helimap-container.
add_subdirectory(scanner_driver)
add_subdirectory(nav_source)
add_subdirectory(local_mapper)
add_subdirectory(global_mapper)
add_subdirectory(map_merger)
add_subdirectory(map_replica)
add_subdirectory(planner)
add_subdirectory(position_fix)
add_subdirectory(ground_station)
