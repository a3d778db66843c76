// Both halves of the vehicle -> shared map protocol, as pure state machines
// over an injected clock (ns) and plain structs, so they are tested without
// DDS (tests/unit/test_delta_client.cpp) and the processes only carry
// messages:
//
//   vehicle (DeltaClient)                       site (LockArbiter + SharedMap)
//   changes? -> LockRequest(request_id, lease) ->  queue / grant(token)
//            <- LockGrant(GRANTED, token)      <-
//   MapDelta(seq, token, base -> version)      ->  applyDelta(): token valid?
//            <- DeltaAck(result, applied)      <-  applied / duplicate / gap
//   LockRelease(token)                         ->  next holder
//
// Versions are MapVersion (incarnation, tree version) packed; base 0 means
// the delta covers the whole map. A delta is applied at most once (by
// version); a lost ack makes the client send again and the site answer
// DUPLICATE; a site that lost state answers GAP and the client resends from
// what the site holds (or everything).
#pragma once

#include "helimap/core/lock_arbiter.hpp"
#include "helimap/core/pipeline.hpp"
#include "helimap/core/shared_map.hpp"

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace helimap::core {

enum class GrantStatus : uint8_t { kGranted, kQueued, kExpired, kReleased, kDenied };
enum class AckResult : uint8_t { kApplied, kDuplicate, kGap, kStaleToken, kInvalid };
const char* toString(AckResult r);

struct LockRequestOut {
  uint64_t request_id;
  int64_t lease_ns;
};
struct DeltaOut {
  uint64_t seq;           // (incarnation << 32 | per-incarnation counter)
  uint64_t token;         // the lease's fencing token
  uint64_t base_version;  // 0: the leaves cover the whole map
  uint64_t version;       // the map version the leaves bring the site to
  uint32_t since_tree;    // leaves changed after this tree version (0: all)
};
struct ReleaseOut {
  uint64_t token;
};
struct GrantIn {
  GrantStatus status;
  uint64_t request_id;
  uint64_t token;
};
struct AckIn {
  uint64_t seq;
  AckResult result;
  uint64_t applied_version;  // what the site holds of this vehicle after it
};

// What the client asks its adapter to do, and what happened (for counters and logs).
struct ClientActions {
  std::optional<LockRequestOut> request;
  std::optional<DeltaOut> delta;
  std::optional<ReleaseOut> release;
  enum class Event : uint8_t {
    kRequested,
    kGranted,
    kSent,
    kApplied,
    kDuplicate,
    kGap,
    kStaleToken,
    kInvalid,
    kLeaseExpired,
    kRequestTimeout,
    kAckTimeout,
    kStaleGrant  // a grant of an earlier merger term than one seen: ignored
  };
  std::vector<Event> events;
  int64_t lock_wait_ns = 0;  // with kGranted: how long the request waited
};
const char* toString(ClientActions::Event e);

struct DeltaClientOptions {
  int64_t lease_ns = 3'000'000'000;
  int64_t lock_timeout_ns = 5'000'000'000;  // a request not granted (or a delta not acked) in this time is retried
};

class DeltaClient {
 public:
  enum class State : uint8_t { kIdle, kRequested, kAwaitAck };

  // incarnation: this start's (bumped and saved before the first delta);
  // seq: the per-incarnation counter saved with the map (0 for a new one).
  DeltaClient(const DeltaClientOptions& o, uint32_t incarnation, uint64_t seq = 0);

  // Whether the site lacks some of `current` (the vehicle map's version now).
  [[nodiscard]] bool hasChanges(MapVersion current) const;
  // Called periodically: requests the lock when there are changes and it is
  // idle; gives up a request or an ack that took longer than lock_timeout.
  ClientActions tick(int64_t now_ns, MapVersion current);
  // A grant addressed to this vehicle: sends the delta under it.
  ClientActions onGrant(const GrantIn& g, int64_t now_ns, MapVersion current);
  // The ack of a delta of ours: records what the site holds, releases.
  ClientActions onAck(const AckIn& a, int64_t now_ns);

  [[nodiscard]] State state() const { return state_; }
  [[nodiscard]] uint64_t acked() const { return acked_; }
  [[nodiscard]] uint64_t seq() const { return seq_; }
  [[nodiscard]] uint32_t incarnation() const { return incarnation_; }
  [[nodiscard]] uint64_t token() const { return token_; }

 private:
  DeltaClientOptions opt_;
  uint32_t incarnation_;
  uint64_t seq_;
  State state_ = State::kIdle;
  uint64_t acked_ = 0;  // packed version the site holds; 0: unknown (send everything)
  uint64_t request_id_ = 0, token_ = 0, inflight_seq_ = 0, inflight_version_ = 0;
  uint32_t max_term_ = 0;  // the latest merger term seen in a grant (token >> 32)
  int64_t since_ns_ = 0;
};

// The site's half: one delta against the arbiter and the shared map.
struct DeltaIn {
  uint32_t vehicle;
  uint64_t seq;
  uint64_t token;
  uint64_t base_version;
  uint64_t version;
  std::span<const DeltaLeaf> leaves;
};
struct AckOut {
  AckResult result;
  uint64_t applied_version;  // the site's version of this vehicle after it
  uint32_t shared_version;
  std::vector<LockEvent> lock_events;  // the arbiter's tick before the check
};
AckOut applyDelta(LockArbiter& arbiter, SharedMap& shared, const DeltaIn& d, int64_t now_ns);

// What the site accepts in one delta (docs/security.md, "Every input
// validated"): a delta outside these is refused whole (DELTA_INVALID) before
// it reaches the arbiter or the shared map.
struct DeltaLimits {
  double site_extent_m = 100000;  // every leaf inside [-extent, extent]^3 (NED, metres)
  // the longest edge of one leaf: by default the whole site (a large site's tree conglomerates
  // free or unknown space into leaves kilometres long); smaller for a deployment that knows better
  double max_leaf_edge_m = 200000;
  // |value| of a leaf: 2^24, so that the shared sum of up to 128 vehicles never reaches the int32
  // limits and stays exact (beyond them it saturates, and the shared map is no longer the sum of the
  // mirrors: found by fuzzing, docs/reliability.md). The thesis' integer occupancy stays far below
  // it; a deployment on milli-log-odds can say 10000
  int32_t max_leaf_value = 1 << 24;
  size_t max_leaves = size_t(1) << 22;       // leaves in one delta (a full resync of a large map)
  uint32_t max_incarnation_jump = 1u << 20;  // a version's incarnation (restarts) may grow this much at once
  // nodes adding one leaf may create (KdTree::addCost): a leaf of a tree on the same lattice costs
  // tens; one whose faces are off it is cut down to the minimum cell (an 800 m box: 12 million nodes,
  // 380 MB), found by fuzzing (docs/reliability.md)
  size_t max_leaf_cost = 65536;
  // the nodes of a whole delta at most (the sum of its leaves' costs, each counted on an empty
  // lattice, so shared ancestors count once per leaf): a full resync of the 2-mile survey, 365 053
  // leaves, sums to ~15 million; 2^26 bounds what one delta can cost the merger to about 1 GB
  size_t max_delta_cost = size_t(1) << 26;
  // every leaf one node of the map's lattice (as the leaves of a vehicle's tree with the same tree
  // options are): only then is the shared map exactly the sum of the mirrors (a box cut in pieces is
  // rounded to the cells piece by piece, and the pieces' rounding is not the whole's). Off by
  // default: a tree's lattice near its grown roots depends on its history (a conglomerated grown root
  // is split again by the policy), so a strict check could refuse a real vehicle's leaves; the cost
  // bound above is what keeps a hostile leaf from exhausting the merger
  bool require_lattice = false;
};
// "" when the delta is within the limits; else the reason, a short word
// for the reject counter ("too_many_leaves", "leaf_not_finite", ...), then
// ": " and what was wrong. `known_version` is the site's version of this
// vehicle (0: none yet).
std::string checkDelta(const DeltaIn& d, const DeltaLimits& limits, uint64_t known_version);
// What the leaves cost the tree they go into (options: its lattice): "" when
// no leaf would create more than limits.max_leaf_cost nodes, else
// "leaf_too_costly: ...", or with limits.require_lattice a leaf that is not
// one node of the lattice: "leaf_off_lattice: ...". `charge` (may be null)
// gets the delta's weight for a rate limit: one per leaf, more for a leaf
// that costs more than 64 nodes.
std::string checkDeltaCost(std::span<const DeltaLeaf> leaves, const KdTreeOptions& options, const DeltaLimits& limits,
                           double* charge = nullptr);
// One leaf (or any valued box) against the limits: finite, lo < hi, inside
// the site, edge and value; `index` names it in the message.
std::string checkLeaf(const Box& box, int32_t value, const DeltaLimits& limits, size_t index);

}  // namespace helimap::core
