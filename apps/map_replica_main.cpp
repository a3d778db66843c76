// helimap-map-replica: an exact replica of the shared map from a snapshot plus the delta stream.
#include "helimap/map_replica/map_replica.hpp"

int main(int argc, char** argv) {
  return helimap::runtime::runMain(argc, argv, helimap::map_replica::spec());
}
