// The locking arbiter that guards the shared map (thesis §9.1.2: "an exclusive
// lock on the global map addition and conglomeration functions"), as a pure
// state machine over an injected clock (ns).
//
//  * One holder at a time; requesters are served first come, first served.
//  * A grant carries a fencing token, strictly increasing over the arbiter's
//    life and across restarts (the caller persists nextToken()).
//  * A lease ends by release (with the holder's token), or by expiry; it can
//    be renewed by the holder before it expires.
//  * A write is valid only when validate(requester, token, now) holds: the
//    token is the current one, held by that requester, not expired.
// Thread safety: none; the merger calls it from its single executor thread.
#pragma once

#include <cstdint>
#include <deque>
#include <optional>
#include <vector>

namespace helimap::core {

struct LockEvent {
  enum class Kind { kGranted, kQueued, kExpired, kReleased, kDenied } kind;
  uint32_t requester;
  uint64_t request_id;
  uint64_t token;
  int64_t expiry_ns;
  uint32_t queue_position;
};

class LockArbiter {
 public:
  // At most max_queue requesters wait (one entry each); a request beyond that
  // is denied, so no peer can grow the queue without bound.
  explicit LockArbiter(uint64_t first_token = 1, int64_t max_lease_ns = 30'000'000'000, size_t max_queue = 64);

  // A request; a renewal when renew and token is the holder's current token.
  std::vector<LockEvent> request(uint32_t requester, uint64_t request_id, int64_t lease_ns, bool renew, uint64_t token,
                                 int64_t now_ns);
  std::vector<LockEvent> release(uint32_t requester, uint64_t token, int64_t now_ns);
  // Expires an overdue lease and grants the next requester.
  std::vector<LockEvent> tick(int64_t now_ns);
  [[nodiscard]] bool validate(uint32_t requester, uint64_t token, int64_t now_ns) const;

  struct Lease {
    uint32_t holder;
    uint64_t token;
    int64_t expiry_ns;
  };
  [[nodiscard]] std::optional<Lease> current() const { return holder_; }
  [[nodiscard]] uint64_t nextToken() const { return next_token_; }
  [[nodiscard]] size_t queueLength() const { return queue_.size(); }
  [[nodiscard]] uint64_t grants() const { return grants_; }
  [[nodiscard]] uint64_t expirations() const { return expirations_; }

 private:
  struct Waiting {
    uint32_t requester;
    uint64_t request_id;
    int64_t lease_ns;
  };
  void grantNext(int64_t now_ns, std::vector<LockEvent>& ev);
  std::optional<Lease> holder_;
  uint64_t holder_request_ = 0;
  std::deque<Waiting> queue_;
  uint64_t next_token_;
  int64_t max_lease_ns_;
  size_t max_queue_;
  uint64_t grants_ = 0, expirations_ = 0;
};

}  // namespace helimap::core
