// Integration tests' main: re-executes itself inside a private network
// namespace (only `lo`) when run as root and `unshare --net` works, so no
// packet can leave the test; then runs Catch. CYCLONEDDS_URI is pinned to the
// loopback profile and HELIMAP_DOMAIN to a domain of this process
// (helimap::testing, the harness users get).
#define CATCH_CONFIG_RUNNER
#include "helimap/testing/harness.hpp"

#include <catch2/catch.hpp>

#include <string>

int main(int argc, char** argv) {
  bool listing = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a.rfind("--list", 0) == 0) listing = true;
  }
  if (!listing) helimap::testing::enterPrivateNetwork(argc, argv);  // returns only where it cannot
  helimap::testing::useLoopback();
  return Catch::Session().run(argc, argv);
}
