// helimap-ground: the ground station's live view (HTTP, WebSocket, Foxglove WebSocket protocol).
#include "helimap/ground_station/ground_station.hpp"

int main(int argc, char** argv) {
  return helimap::runtime::runMain(argc, argv, helimap::ground_station::spec());
}
