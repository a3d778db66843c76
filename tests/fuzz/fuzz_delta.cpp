// The merger's path for a MapDelta from the wire (IDL fields as a hostile
// peer may set them): checkDelta, then the shared map. A delta that passes
// the limits is applied without overflow, and the shared map stays the sum
// of the mirrors (less forgotten evidence: expected()), under the default value limit. Also the scan and nav checks on
// the same numbers.
#include "helimap/core/delta_client.hpp"
#include "helimap/core/input_checks.hpp"
#include "helimap/core/shared_map.hpp"

#include <cstdlib>
#include <cstring>

using namespace helimap::core;

namespace {
struct Reader {
  const uint8_t* d;
  size_t n, pos = 0;
  template <class T>
  T get() {
    T v{};
    if (pos + sizeof(T) <= n) std::memcpy(&v, d + pos, sizeof(T));
    pos += sizeof(T);
    return v;
  }
  bool more() const { return pos < n; }
};
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  Reader r{data, size};
  DeltaLimits lim;
  lim.site_extent_m = 200;  // a small site, so that the fuzzer's boxes can be applied quickly
  lim.max_leaf_edge_m = 64;
  lim.max_leaf_cost = 4096;
  lim.require_lattice = true;  // the invariant below holds for leaves on the lattice
  lim.max_leaves = 64;
  KdTreeOptions o;
  o.initial_box = {Vec3(-64, -64, -16), Vec3(64, 64, 16)};
  o.min_cell_size_m = 1.0;
  SharedMap m(o, o);
  if (size > 0 && (data[size - 1] & 1)) m.setRule(MergeRule::kForgetContradicted, 810);
  uint64_t known = 0;
  for (int delta = 0; delta < 4 && r.more(); ++delta) {
    DeltaIn in{};
    in.vehicle = r.get<uint8_t>() % 4;
    in.seq = r.get<uint64_t>();
    in.token = r.get<uint64_t>();
    in.base_version = r.get<uint64_t>();
    in.version = r.get<uint64_t>();
    std::vector<DeltaLeaf> leaves(r.get<uint8_t>() % 16);
    for (auto& l : leaves) {
      // coordinates on a coarse grid mostly (as real leaves are), raw doubles sometimes
      const bool raw = r.get<uint8_t>() & 1;
      for (int a = 0; a < 3; ++a) {
        l.box.lo[a] = raw ? r.get<double>() : r.get<int8_t>();
        l.box.hi[a] = raw ? r.get<double>() : l.box.lo[a] + 1 + r.get<uint8_t>() % 16;
      }
      l.value = r.get<int32_t>();
    }
    in.leaves = leaves;
    known = m.vehicleVersion(in.vehicle);
    if (!checkDelta(in, lim, known).empty() || !checkDeltaCost(in.leaves, o, lim).empty()) continue;
    (void)m.apply(in.vehicle, in.base_version, in.version, in.leaves);
  }
  if (!m.shared().sameFunction(m.expected())) std::abort();
  // the same bytes as a scan header and a nav pose
  Reader s{data, size};
  float off[3] = {s.get<float>(), s.get<float>(), s.get<float>()};
  float rpy[3] = {s.get<float>(), s.get<float>(), s.get<float>()};
  (void)checkScanHeader(s.get<double>(), s.get<double>(), s.get<int64_t>(), s.get<int64_t>(), s.get<uint32_t>(),
                        s.get<uint64_t>(), off, rpy, ScanLimits{});
  const double pos[3] = {s.get<double>(), s.get<double>(), s.get<double>()};
  const double att[3] = {s.get<double>(), s.get<double>(), s.get<double>()};
  (void)checkNav(s.get<int64_t>(), pos, att, NavLimits{});
  return 0;
}
