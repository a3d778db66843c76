// helimap-local-mapper: Integrates ScanBatch samples into the local certainty grid with per-sample poses; publishes
// LocalMapSnapshot.
#include "helimap/local_mapper/local_mapper.hpp"

int main(int argc, char** argv) {
  return helimap::runtime::runMain(argc, argv, helimap::local_mapper::spec());
}
