// The checks of what arrives from other processes (core/input_checks.hpp): each refuses the
// hostile values a peer with a valid identity could send, with the reason word counted, and
// lets what the components themselves write pass.
#include "helimap/core/input_checks.hpp"

#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

using namespace helimap::core;

namespace {
std::string reason(const std::string& why) {
  return why.substr(0, why.find(':'));
}
constexpr int64_t kS = 1'000'000'000;
}  // namespace

TEST_CASE("input checks: a scan batch's header is refused for impossible ranges, sizes, periods, stamps and mounts",
          "[unit][input]") {
  const float off[3] = {0.1f, 0, 0.2f}, rpy[3] = {0, 0.1f, 0};
  const ScanLimits lim;
  CHECK(checkScanHeader(0.5, 20, 10 * kS, 2'000'000, 25, 24, off, rpy, lim).empty());
  CHECK(reason(checkScanHeader(0.5, 1e30, 10 * kS, 2'000'000, 25, 24, off, rpy, lim)) == "scan_bad_range_limits");
  CHECK(reason(checkScanHeader(-1, 20, 10 * kS, 2'000'000, 25, 24, off, rpy, lim)) == "scan_bad_range_limits");
  CHECK(reason(checkScanHeader(NAN, 20, 10 * kS, 2'000'000, 25, 24, off, rpy, lim)) == "scan_bad_range_limits");
  CHECK(reason(checkScanHeader(20, 20, 10 * kS, 2'000'000, 25, 24, off, rpy, lim)) == "scan_bad_range_limits");
  CHECK(reason(checkScanHeader(0.5, 20, 10 * kS, 2'000'000, 70000, 24, off, rpy, lim)) == "scan_too_many_samples");
  CHECK(reason(checkScanHeader(0.5, 20, 10 * kS, -1, 25, 24, off, rpy, lim)) == "scan_bad_period");
  CHECK(reason(checkScanHeader(0.5, 20, INT64_MAX, 2'000'000, 25, 24, off, rpy, lim)) == "scan_bad_stamp");
  // the last slot's stamp would overflow, also from the earliest stamp allowed (the fuzzer's find)
  CHECK(reason(checkScanHeader(0.5, 20, int64_t(1) << 62, kS, 2, 1, off, rpy, lim)) == "scan_bad_stamp");
  CHECK(checkScanHeader(0.5, 20, -(int64_t(1) << 62), kS, 2, 1, off, rpy, lim).empty());
  const float far[3] = {1000, 0, 0}, nan_rpy[3] = {0, NAN, 0};
  CHECK(reason(checkScanHeader(0.5, 20, 10 * kS, 2'000'000, 25, 24, far, rpy, lim)) == "scan_bad_mount");
  CHECK(reason(checkScanHeader(0.5, 20, 10 * kS, 2'000'000, 25, 24, off, nan_rpy, lim)) == "scan_bad_mount");
}

TEST_CASE("input checks: a nav state is refused for stamps past 2^62, far or non-finite positions and angles",
          "[unit][input]") {
  const double p[3] = {10, -5, -9}, a[3] = {0.1, 0, 3};
  CHECK(checkNav(5 * kS, p, a, NavLimits{}).empty());
  CHECK(reason(checkNav(INT64_MIN, p, a, NavLimits{})) == "nav_bad_stamp");
  const double far[3] = {1e9, 0, 0}, inf[3] = {0, INFINITY, 0}, big_angle[3] = {0, 0, 1e30};
  CHECK(reason(checkNav(5 * kS, far, a, NavLimits{})) == "nav_out_of_range");
  CHECK(reason(checkNav(5 * kS, inf, a, NavLimits{})) == "nav_out_of_range");
  CHECK(reason(checkNav(5 * kS, p, big_angle, NavLimits{})) == "nav_out_of_range");
}

TEST_CASE("input checks: a local-map snapshot's header fields are checked though the global mapper does not use them",
          "[unit][input]") {
  const double o[3] = {-20, -20, -12};
  const uint32_t dims[3] = {80, 80, 12};
  CHECK(checkSnapshotHeader(0, 5 * kS, 4 * kS, o, 0.5f, dims, 1).empty());
  CHECK(checkSnapshotHeader(1, 5 * kS, 0, o, 0.25f, dims, 0).empty());
  CHECK(reason(checkSnapshotHeader(2, 5 * kS, 0, o, 0.5f, dims, 1)) == "bad_header");
  CHECK(reason(checkSnapshotHeader(0, INT64_MAX, 0, o, 0.5f, dims, 1)) == "bad_header");
  CHECK(reason(checkSnapshotHeader(0, 5 * kS, INT64_MIN, o, 0.5f, dims, 1)) == "bad_header");
  CHECK(reason(checkSnapshotHeader(0, 5 * kS, 0, o, NAN, dims, 1)) == "bad_header");
  CHECK(reason(checkSnapshotHeader(0, 5 * kS, 0, o, 0.0f, dims, 1)) == "bad_header");
  CHECK(reason(checkSnapshotHeader(0, 5 * kS, 0, o, 1e9f, dims, 1)) == "bad_header");
  const double far[3] = {1e30, 0, 0};
  CHECK(reason(checkSnapshotHeader(0, 5 * kS, 0, far, 0.5f, dims, 1)) == "bad_header");
  const uint32_t zero[3] = {80, 0, 12}, huge[3] = {65536, 65536, 65536};
  CHECK(reason(checkSnapshotHeader(0, 5 * kS, 0, o, 0.5f, zero, 1)) == "bad_header");
  CHECK_THAT(checkSnapshotHeader(0, 5 * kS, 0, o, 0.5f, huge, 1), Catch::Contains("cells"));
  CHECK(reason(checkSnapshotHeader(0, 5 * kS, 0, o, 0.5f, dims, 7)) == "bad_header");
}

TEST_CASE("input checks: a shared-map delta's versions must move forward by a bounded step within one epoch",
          "[unit][input]") {
  const uint64_t e = uint64_t(3) << 32;
  CHECK(checkSharedVersions(0, e | 5).empty());  // the whole map
  CHECK(checkSharedVersions(e | 5, e | 9).empty());
  CHECK(reason(checkSharedVersions(e | 5, 0)) == "bad_version");
  CHECK(reason(checkSharedVersions(e | 9, e | 9)) == "bad_version");
  CHECK(reason(checkSharedVersions(e | 9, e | 5)) == "bad_version");
  CHECK_THAT(checkSharedVersions(e | 9, (e + (uint64_t(1) << 32)) | 1), Catch::Contains("epochs"));
  // a near-UINT64_MAX step in the epoch would make every real delta after it look stale
  CHECK(reason(checkSharedVersions(e | 9, e | 0xFFFFFFF0u)) == "bad_version");
}

TEST_CASE("input checks: a diagnostics sample's texts and counters are bounded", "[unit][input]") {
  struct C {
    const char* name;
  };
  const std::vector<C> ok{{"samples_in"}, {"latency_p99_us"}};
  CHECK(checkDiagnostics("local_mapper", "ok", ok.size(), ok).empty());
  CHECK(checkDiagnostics("local_mapper", nullptr, ok.size(), ok).empty());  // no message
  CHECK(reason(checkDiagnostics(nullptr, "ok", ok.size(), ok)) == "bad_text");
  CHECK(reason(checkDiagnostics("", "ok", ok.size(), ok)) == "bad_text");
  const std::string long_text(5000, 'x');
  CHECK(reason(checkDiagnostics(long_text.c_str(), "ok", ok.size(), ok)) == "bad_text");
  CHECK(reason(checkDiagnostics("local_mapper", long_text.c_str(), ok.size(), ok)) == "bad_text");
  const std::vector<C> unnamed{{"a"}, {nullptr}}, long_name{{long_text.c_str()}};
  CHECK(reason(checkDiagnostics("local_mapper", "ok", unnamed.size(), unnamed)) == "bad_counter");
  CHECK(reason(checkDiagnostics("local_mapper", "ok", long_name.size(), long_name)) == "bad_counter");
  const std::vector<C> many(2000, C{"n"});
  CHECK(reason(checkDiagnostics("local_mapper", "ok", many.size(), many)) == "too_many_counters");
}
