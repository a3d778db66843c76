// helimap-nav-source: Publishes the vehicle's NavState from a simulated flight or a recorded nav.csv.
#include "helimap/nav_source/nav_source.hpp"

int main(int argc, char** argv) {
  return helimap::runtime::runMain(argc, argv, helimap::nav_source::spec());
}
