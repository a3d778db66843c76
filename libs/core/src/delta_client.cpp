#include "helimap/core/delta_client.hpp"

namespace helimap::core {

const char* toString(AckResult r) {
  switch (r) {
    case AckResult::kApplied:
      return "applied";
    case AckResult::kDuplicate:
      return "duplicate";
    case AckResult::kGap:
      return "gap";
    case AckResult::kStaleToken:
      return "stale_token";
    case AckResult::kInvalid:
      return "invalid";
  }
  return "?";
}

const char* toString(ClientActions::Event e) {
  using E = ClientActions::Event;
  switch (e) {
    case E::kRequested:
      return "requested";
    case E::kGranted:
      return "granted";
    case E::kSent:
      return "sent";
    case E::kApplied:
      return "applied";
    case E::kDuplicate:
      return "duplicate";
    case E::kGap:
      return "gap";
    case E::kStaleToken:
      return "stale_token";
    case E::kInvalid:
      return "invalid";
    case E::kLeaseExpired:
      return "lease_expired";
    case E::kRequestTimeout:
      return "request_timeout";
    case E::kAckTimeout:
      return "ack_timeout";
    case E::kStaleGrant:
      return "stale_grant";
  }
  return "?";
}

DeltaClient::DeltaClient(const DeltaClientOptions& o, uint32_t incarnation, uint64_t seq)
    : opt_(o), incarnation_(incarnation), seq_(seq) {}

bool DeltaClient::hasChanges(MapVersion current) const {
  if (acked_ == 0) return true;
  const MapVersion a = MapVersion::unpack(acked_);
  return a.incarnation != current.incarnation || a.tree < current.tree;
}

ClientActions DeltaClient::tick(int64_t now, MapVersion current) {
  ClientActions out;
  if (state_ != State::kIdle) {
    if (now - since_ns_ > opt_.lock_timeout_ns) {
      if (state_ == State::kAwaitAck) {
        out.release = ReleaseOut{token_};
        out.events.push_back(ClientActions::Event::kAckTimeout);
      } else {
        out.events.push_back(ClientActions::Event::kRequestTimeout);
      }
      state_ = State::kIdle;
    }
    return out;
  }
  if (!hasChanges(current)) return out;
  out.request = LockRequestOut{++request_id_, opt_.lease_ns};
  out.events.push_back(ClientActions::Event::kRequested);
  state_ = State::kRequested;
  since_ns_ = now;
  return out;
}

ClientActions DeltaClient::onGrant(const GrantIn& g, int64_t now, MapVersion current) {
  ClientActions out;
  // a site of several mergers puts the primary's term in the tokens' high bits: a grant of an
  // earlier term than one already seen comes from a primary that has been replaced (stopped while
  // it granted, docs/reliability.md), and is not used
  const uint32_t term = static_cast<uint32_t>(g.token >> 32);
  if (g.status == GrantStatus::kGranted && term < max_term_) {
    out.events.push_back(ClientActions::Event::kStaleGrant);
    return out;
  }
  if (g.status == GrantStatus::kGranted) max_term_ = std::max(max_term_, term);
  if (g.status == GrantStatus::kGranted && state_ == State::kRequested && g.request_id == request_id_) {
    token_ = g.token;
    out.events.push_back(ClientActions::Event::kGranted);
    out.lock_wait_ns = now - since_ns_;
    const MapVersion a = MapVersion::unpack(acked_);
    const bool full = acked_ == 0 || a.incarnation != incarnation_;
    DeltaOut d{};
    d.seq = inflight_seq_ = (static_cast<uint64_t>(incarnation_) << 32) | (++seq_ & 0xffffffffu);
    d.token = token_;
    d.base_version = full ? 0 : acked_;
    d.version = inflight_version_ = MapVersion{incarnation_, current.tree}.packed();
    d.since_tree = full ? 0 : a.tree;
    out.delta = d;
    out.events.push_back(ClientActions::Event::kSent);
    state_ = State::kAwaitAck;
    since_ns_ = now;
  } else if (g.status == GrantStatus::kExpired && g.token == token_ && state_ != State::kIdle) {
    out.events.push_back(ClientActions::Event::kLeaseExpired);
    state_ = State::kIdle;
  }
  return out;
}

ClientActions DeltaClient::onAck(const AckIn& a, int64_t) {
  ClientActions out;
  if (state_ != State::kAwaitAck || a.seq != inflight_seq_) return out;
  const bool ours = MapVersion::unpack(a.applied_version).incarnation == incarnation_;
  switch (a.result) {
    case AckResult::kApplied:
      acked_ = inflight_version_;
      out.events.push_back(ClientActions::Event::kApplied);
      break;
    case AckResult::kDuplicate:
      if (ours) acked_ = a.applied_version;
      out.events.push_back(ClientActions::Event::kDuplicate);
      break;
    case AckResult::kGap:
      // the site holds less than we thought: resend from what it has
      acked_ = ours ? a.applied_version : 0;
      out.events.push_back(ClientActions::Event::kGap);
      break;
    case AckResult::kStaleToken:
      out.events.push_back(ClientActions::Event::kStaleToken);
      break;
    case AckResult::kInvalid:
      out.events.push_back(ClientActions::Event::kInvalid);
      break;
  }
  out.release = ReleaseOut{token_};
  state_ = State::kIdle;
  return out;
}

AckOut applyDelta(LockArbiter& arbiter, SharedMap& shared, const DeltaIn& d, int64_t now) {
  AckOut out{};
  out.lock_events = arbiter.tick(now);
  if (!arbiter.validate(d.vehicle, d.token, now)) {
    out.result = AckResult::kStaleToken;
  } else {
    switch (shared.apply(d.vehicle, d.base_version, d.version, d.leaves)) {
      case DeltaResult::kApplied:
        out.result = AckResult::kApplied;
        break;
      case DeltaResult::kDuplicate:
        out.result = AckResult::kDuplicate;
        break;
      case DeltaResult::kGap:
        out.result = AckResult::kGap;
        break;
      case DeltaResult::kInvalid:
        out.result = AckResult::kInvalid;
        break;
    }
  }
  out.applied_version = shared.vehicleVersion(d.vehicle);
  out.shared_version = shared.shared().version();
  return out;
}

std::string checkDeltaCost(std::span<const DeltaLeaf> leaves, const KdTreeOptions& options, const DeltaLimits& lim,
                           double* charge) {
  double w = 0;
  size_t total = 0;
  const double small = 4 * options.min_cell_size_m;
  for (size_t i = 0; i < leaves.size(); ++i) {
    // a box of a few cells is cheap whatever its alignment (at most ~10^3 nodes): no dry run needed
    // unless it must be a lattice cell (the global mapper's local cells, at 20 Hz, take this path)
    if (!lim.require_lattice && (leaves[i].box.hi - leaves[i].box.lo).maxCoeff() <= small) {
      w += 1;
      total += 1;
      continue;
    }
    bool node = false;
    const size_t c = KdTree::addCost(leaves[i].box, options, lim.max_leaf_cost, &node);
    if (c > lim.max_leaf_cost)
      return "leaf_too_costly: leaf " + std::to_string(i) + " would be cut into more than " +
             std::to_string(lim.max_leaf_cost) + " nodes (its faces are off the map's lattice)";
    if (lim.require_lattice && !node)
      return "leaf_off_lattice: leaf " + std::to_string(i) +
             " is not one cell of the map's lattice (a vehicle's tree options differ from the merger's?)";
    w += std::max(1.0, static_cast<double>(c) / 64.0);
    total += c;
    if (total > lim.max_delta_cost)
      return "delta_too_costly: its leaves would create more than " + std::to_string(lim.max_delta_cost) +
             " nodes (limits.max_delta_cost)";
  }
  if (charge) *charge = w;
  return {};
}

std::string checkLeaf(const Box& box, int32_t value, const DeltaLimits& lim, size_t index) {
  const std::string at = "leaf " + std::to_string(index);
  if (!box.lo.allFinite() || !box.hi.allFinite()) return "leaf_not_finite: " + at + " has a NaN or Inf corner";
  if (!box.valid()) return "leaf_inverted: " + at + " has lo >= hi";
  if (box.lo.minCoeff() < -lim.site_extent_m || box.hi.maxCoeff() > lim.site_extent_m)
    return "leaf_outside_site: " + at + " reaches beyond +-" + std::to_string(lim.site_extent_m) + " m";
  if ((box.hi - box.lo).maxCoeff() > lim.max_leaf_edge_m)
    return "leaf_too_large: " + at + " has an edge over " + std::to_string(lim.max_leaf_edge_m) + " m";
  if (value > lim.max_leaf_value || value < -lim.max_leaf_value)
    return "leaf_value_out_of_range: " + at + " value " + std::to_string(value) + " beyond +-" +
           std::to_string(lim.max_leaf_value);
  return {};
}

std::string checkDelta(const DeltaIn& d, const DeltaLimits& lim, uint64_t known_version) {
  if (d.leaves.size() > lim.max_leaves)
    return "too_many_leaves: " + std::to_string(d.leaves.size()) + " leaves, at most " +
           std::to_string(lim.max_leaves) + " in one delta";
  if (d.base_version > d.version)
    return "version_backwards: base version " + std::to_string(d.base_version) + " is after version " +
           std::to_string(d.version);
  const uint64_t inc = d.version >> 32, known_inc = known_version >> 32;
  if (known_version > 0 && inc > known_inc + lim.max_incarnation_jump)
    return "version_jump: incarnation " + std::to_string(inc) + " after " + std::to_string(known_inc) + " (at most +" +
           std::to_string(lim.max_incarnation_jump) + ")";
  for (size_t i = 0; i < d.leaves.size(); ++i)
    if (std::string why = checkLeaf(d.leaves[i].box, d.leaves[i].value, lim, i); !why.empty()) return why;
  return {};
}

}  // namespace helimap::core
