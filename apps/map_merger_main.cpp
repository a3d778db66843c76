// helimap-map-merger: The site's shared map of all vehicles and the locking arbiter that guards it.
#include "helimap/map_merger/map_merger.hpp"

int main(int argc, char** argv) {
  return helimap::runtime::runMain(argc, argv, helimap::map_merger::spec());
}
