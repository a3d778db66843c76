// Integration tests' main: re-executes itself inside a private network
// namespace (only `lo`) when run as root and `unshare --net` works, so no
// packet can leave the test; then runs Catch. CYCLONEDDS_URI is pinned to the
// loopback profile.
#define CATCH_CONFIG_RUNNER
#include <catch2/catch.hpp>

#include <unistd.h>

#include <cstdlib>
#include <string>
#include <vector>

int main(int argc, char** argv) {
  const std::string uri = std::string("file://") + HELIMAP_SOURCE_DIR + "/config/dds/loopback.xml";
  setenv("CYCLONEDDS_URI", uri.c_str(), 1);
  bool listing = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a.rfind("--list", 0) == 0) listing = true;
  }
  if (!listing && geteuid() == 0 && !std::getenv("HELIMAP_IN_NETNS") && !std::getenv("HELIMAP_NO_NETNS") &&
      system("unshare --net true >/dev/null 2>&1") == 0) {
    setenv("HELIMAP_IN_NETNS", "1", 1);
    std::vector<std::string> args{"unshare", "--net", "--", "sh", "-c", "ip link set lo up && exec \"$0\" \"$@\"",
                                  argv[0]};
    for (int i = 1; i < argc; ++i) args.emplace_back(argv[i]);
    std::vector<char*> a;
    for (auto& s : args) a.push_back(s.data());
    a.push_back(nullptr);
    execvp("unshare", a.data());
    // fall through: run here
  }
  return Catch::Session().run(argc, argv);
}
