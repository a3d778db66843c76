#include "helimap/core/lock_arbiter.hpp"

#include <algorithm>

namespace helimap::core {

LockArbiter::LockArbiter(uint64_t first_token, int64_t max_lease_ns, size_t max_queue)
    : next_token_(std::max<uint64_t>(first_token, 1)), max_lease_ns_(max_lease_ns), max_queue_(max_queue) {}

void LockArbiter::grantNext(int64_t now, std::vector<LockEvent>& ev) {
  if (holder_ || queue_.empty()) return;
  const Waiting w = queue_.front();
  queue_.pop_front();
  const int64_t lease = std::clamp<int64_t>(w.lease_ns, 1'000'000, max_lease_ns_);
  holder_ = Lease{w.requester, next_token_++, now + lease};
  holder_request_ = w.request_id;
  ++grants_;
  ev.push_back({LockEvent::Kind::kGranted, w.requester, w.request_id, holder_->token, holder_->expiry_ns, 0});
  for (size_t i = 0; i < queue_.size(); ++i)
    ev.push_back(
        {LockEvent::Kind::kQueued, queue_[i].requester, queue_[i].request_id, 0, 0, static_cast<uint32_t>(i + 1)});
}

std::vector<LockEvent> LockArbiter::request(uint32_t requester, uint64_t request_id, int64_t lease_ns, bool renew,
                                            uint64_t token, int64_t now) {
  std::vector<LockEvent> ev = tick(now);
  if (renew) {
    if (holder_ && holder_->holder == requester && holder_->token == token) {
      holder_->expiry_ns = now + std::clamp<int64_t>(lease_ns, 1'000'000, max_lease_ns_);
      ev.push_back({LockEvent::Kind::kGranted, requester, request_id, token, holder_->expiry_ns, 0});
    } else {
      ev.push_back({LockEvent::Kind::kDenied, requester, request_id, token, 0, 0});
    }
    return ev;
  }
  if (holder_ && holder_->holder == requester) {
    // already holding: answer with the current lease (a redelivered request)
    ev.push_back({LockEvent::Kind::kGranted, requester, request_id, holder_->token, holder_->expiry_ns, 0});
    return ev;
  }
  auto it = std::find_if(queue_.begin(), queue_.end(), [&](const Waiting& w) { return w.requester == requester; });
  if (it == queue_.end()) {
    if (queue_.size() >= max_queue_) {
      ev.push_back({LockEvent::Kind::kDenied, requester, request_id, 0, 0, 0});
      return ev;
    }
    queue_.push_back({requester, request_id, lease_ns});
    it = queue_.end() - 1;
  } else {
    it->request_id = request_id;
    it->lease_ns = lease_ns;
  }
  if (!holder_) {
    grantNext(now, ev);
  } else {
    ev.push_back(
        {LockEvent::Kind::kQueued, requester, request_id, 0, 0, static_cast<uint32_t>(it - queue_.begin() + 1)});
  }
  return ev;
}

std::vector<LockEvent> LockArbiter::release(uint32_t requester, uint64_t token, int64_t now) {
  std::vector<LockEvent> ev = tick(now);
  if (holder_ && holder_->holder == requester && holder_->token == token) {
    ev.push_back({LockEvent::Kind::kReleased, requester, holder_request_, token, now, 0});
    holder_.reset();
    grantNext(now, ev);
  } else {
    // a release for a lease it no longer holds: drop a queued request of it
    queue_.erase(
        std::remove_if(queue_.begin(), queue_.end(), [&](const Waiting& w) { return w.requester == requester; }),
        queue_.end());
  }
  return ev;
}

std::vector<LockEvent> LockArbiter::tick(int64_t now) {
  std::vector<LockEvent> ev;
  if (holder_ && now >= holder_->expiry_ns) {
    ev.push_back({LockEvent::Kind::kExpired, holder_->holder, holder_request_, holder_->token, holder_->expiry_ns, 0});
    holder_.reset();
    ++expirations_;
  }
  grantNext(now, ev);
  return ev;
}

bool LockArbiter::validate(uint32_t requester, uint64_t token, int64_t now) const {
  return holder_ && holder_->holder == requester && holder_->token == token && now < holder_->expiry_ns;
}

}  // namespace helimap::core
