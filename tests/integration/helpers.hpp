// Helpers for tests that run real processes over DDS on loopback: the
// harness (libs/testing) under the names the tests were written with.
#pragma once

#include "helimap/testing/harness.hpp"

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace helimap::testing {

// The project's own tests run on the harness users get (helimap::testing).
inline std::string binDir() {
  return defaultPaths().bin_dir;
}
inline std::string srcDir() {
  return HELIMAP_SOURCE_DIR;
}
// A unique DDS domain per test process (ctest runs test cases in parallel).
inline int testDomain() {
  return freshDomain();
}
using Child = Process;

inline std::string writeFile(const std::string& name, const std::string& text) {
  const std::string p = "/tmp/helimap_it_" + std::to_string(::getpid()) + "_" + name;
  std::ofstream(p) << text;
  return p;
}

// Makes (or keeps) the PKI a mission launched with `--out out_dir` will use,
// with an identity `observer` (role reader) for the test's own participant,
// and returns that identity's folder. Missions are secured: a test that
// watches one over DDS needs an identity of the mission's PKI.
inline std::string observerIdentity(const std::string& out_dir) {
  return missionIdentity(defaultPaths(), out_dir);
}

}  // namespace helimap::testing
