#include "helimap/dds/dds.hpp"

#include <pthread.h>
#include <signal.h>

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <stdexcept>
#include <string_view>
#include <thread>

namespace helimap::dds {

DdsError::DdsError(const std::string& call, dds_return_t rc)
    : std::runtime_error(call + " failed: " + dds_strretcode(-rc) + " (" + std::to_string(rc) + ")"), rc_(rc) {}

dds_return_t check(dds_return_t rc, const char* call) {
  if (rc < 0) throw DdsError(call, rc);
  return rc;
}

Entity& Entity::operator=(Entity&& o) noexcept {
  if (this != &o) {
    if (h_ > 0) dds_delete(h_);
    h_ = o.h_;
    o.h_ = 0;
  }
  return *this;
}

Entity::~Entity() {
  if (h_ > 0) dds_delete(h_);
}

Qos::Qos() : q_(dds_create_qos()) {}
Qos::Qos(const Qos& o) : q_(dds_create_qos()) {
  dds_copy_qos(q_, o.q_);
}
Qos& Qos::operator=(const Qos& o) {
  if (this != &o) dds_copy_qos(q_, o.q_);
  return *this;
}
Qos::~Qos() {
  dds_delete_qos(q_);
}

Qos Qos::sensorStream(std::chrono::milliseconds deadline, std::chrono::milliseconds lease, int depth) {
  Qos q;
  dds_qset_reliability(q.q_, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
  dds_qset_history(q.q_, DDS_HISTORY_KEEP_LAST, depth);
  dds_qset_durability(q.q_, DDS_DURABILITY_VOLATILE);
  q.deadline(deadline).livelinessAutomatic(lease);
  return q;
}

Qos Qos::state(int depth, std::chrono::milliseconds lease, std::chrono::milliseconds max_blocking) {
  Qos q;
  dds_qset_reliability(q.q_, DDS_RELIABILITY_RELIABLE, DDS_MSECS(max_blocking.count()));
  dds_qset_history(q.q_, DDS_HISTORY_KEEP_LAST, depth);
  dds_qset_durability(q.q_, DDS_DURABILITY_TRANSIENT_LOCAL);
  // Late joiners get the durability_service depth, not the history depth
  // (docs/dds.md): set both.
  dds_qset_durability_service(q.q_, 0, DDS_HISTORY_KEEP_LAST, depth, DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED,
                              DDS_LENGTH_UNLIMITED);
  q.livelinessAutomatic(lease);
  return q;
}

Qos Qos::reliableAll(std::chrono::milliseconds max_blocking) {
  Qos q;
  dds_qset_reliability(q.q_, DDS_RELIABILITY_RELIABLE, DDS_MSECS(max_blocking.count()));
  dds_qset_history(q.q_, DDS_HISTORY_KEEP_ALL, DDS_LENGTH_UNLIMITED);
  dds_qset_durability(q.q_, DDS_DURABILITY_VOLATILE);
  return q;
}

Qos Qos::diagnostics() {
  Qos q;
  dds_qset_reliability(q.q_, DDS_RELIABILITY_RELIABLE, DDS_MSECS(50));
  dds_qset_history(q.q_, DDS_HISTORY_KEEP_LAST, 4);
  dds_qset_durability(q.q_, DDS_DURABILITY_TRANSIENT_LOCAL);
  dds_qset_durability_service(q.q_, 0, DDS_HISTORY_KEEP_LAST, 1, DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED,
                              DDS_LENGTH_UNLIMITED);
  return q;
}

Qos& Qos::deadline(std::chrono::nanoseconds d) {
  dds_qset_deadline(q_, d.count());
  return *this;
}

Qos& Qos::livelinessAutomatic(std::chrono::nanoseconds lease) {
  dds_qset_liveliness(q_, DDS_LIVELINESS_AUTOMATIC, lease.count());
  return *this;
}

Qos& Qos::keepLast(int depth) {
  dds_qset_history(q_, DDS_HISTORY_KEEP_LAST, depth);
  return *this;
}

Qos& Qos::bestEffort() {
  dds_qset_reliability(q_, DDS_RELIABILITY_BEST_EFFORT, 0);
  return *this;
}

namespace {
std::string readable(const std::string& dir, const char* name, bool required) {
  const std::string path = dir + "/" + name;
  std::error_code ec;
  const bool ok = std::filesystem::is_regular_file(path, ec) && ::access(path.c_str(), R_OK) == 0;
  if (!ok) {
    if (!required) return {};
    throw std::runtime_error("identity " + dir + ": " + name + " is missing or unreadable (make the folder with " +
                             "helimap-pki identity)");
  }
  return "file:" + std::filesystem::absolute(path).string();
}
}  // namespace

Identity Identity::fromDirectory(const std::string& dir) {
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) throw std::runtime_error("identity " + dir + ": not a folder");
  Identity id;
  id.dir = dir;
  id.identity_ca = readable(dir, "identity_ca.pem", true);
  id.permissions_ca = readable(dir, "permissions_ca.pem", true);
  id.governance = readable(dir, "governance.p7s", true);
  id.permissions = readable(dir, "permissions.p7s", true);
  id.certificate = readable(dir, "cert.pem", true);
  id.private_key = readable(dir, "key.pem", true);
  id.crl = readable(dir, "crl.pem", false);
  return id;
}

std::optional<Identity> Identity::fromEnvironment() {
  const char* e = std::getenv("HELIMAP_IDENTITY");
  if (e == nullptr || *e == 0) return std::nullopt;
  return fromDirectory(e);
}

Partitions Partitions::vehicle(uint32_t id) {
  const std::string own = "vehicle/" + std::to_string(id);
  return {own, {own, "site"}};
}

Partitions Partitions::site() {
  return {"site", {"*"}};
}

uint32_t vehicleOfPartition(const std::string& partition) {
  static constexpr std::string_view kPrefix = "vehicle/";
  if (partition.size() <= kPrefix.size() || partition.compare(0, kPrefix.size(), kPrefix) != 0) return 0;
  uint64_t v = 0;
  for (size_t i = kPrefix.size(); i < partition.size(); ++i) {
    const char c = partition[i];
    if (c < '0' || c > '9') return 0;
    v = v * 10 + static_cast<uint64_t>(c - '0');
    if (v > UINT32_MAX) return 0;
  }
  return static_cast<uint32_t>(v);
}

namespace {
dds_entity_t createParticipant(dds_domainid_t domain, const std::optional<Identity>& id) {
  if (!id) return check(dds_create_participant(domain, nullptr, nullptr), "dds_create_participant");
  Qos q;
  // the plugins by bare name (Debian's package finds them in its own folder)
  dds_qset_prop(q.get(), "dds.sec.auth.library.path", "dds_security_auth");
  dds_qset_prop(q.get(), "dds.sec.auth.library.init", "init_authentication");
  dds_qset_prop(q.get(), "dds.sec.auth.library.finalize", "finalize_authentication");
  dds_qset_prop(q.get(), "dds.sec.access.library.path", "dds_security_ac");
  dds_qset_prop(q.get(), "dds.sec.access.library.init", "init_access_control");
  dds_qset_prop(q.get(), "dds.sec.access.library.finalize", "finalize_access_control");
  dds_qset_prop(q.get(), "dds.sec.crypto.library.path", "dds_security_crypto");
  dds_qset_prop(q.get(), "dds.sec.crypto.library.init", "init_crypto");
  dds_qset_prop(q.get(), "dds.sec.crypto.library.finalize", "finalize_crypto");
  dds_qset_prop(q.get(), "dds.sec.auth.identity_ca", id->identity_ca.c_str());
  dds_qset_prop(q.get(), "dds.sec.auth.identity_certificate", id->certificate.c_str());
  dds_qset_prop(q.get(), "dds.sec.auth.private_key", id->private_key.c_str());
  dds_qset_prop(q.get(), "dds.sec.access.permissions_ca", id->permissions_ca.c_str());
  dds_qset_prop(q.get(), "dds.sec.access.governance", id->governance.c_str());
  dds_qset_prop(q.get(), "dds.sec.access.permissions", id->permissions.c_str());
  if (!id->crl.empty()) dds_qset_prop(q.get(), "org.eclipse.cyclonedds.sec.auth.crl", id->crl.c_str());
  const dds_entity_t h = dds_create_participant(domain, q.get(), nullptr);
  if (h < 0)
    throw std::runtime_error("dds_create_participant with the identity in " + id->dir +
                             " failed: " + dds_strretcode(-h) +
                             " (a certificate that is expired or not signed by its CA, a governance or permissions "
                             "document that was changed after signing, or permissions for another domain)");
  return h;
}

void setPartitions(dds_qos_t* q, const std::vector<std::string>& names) {
  std::vector<const char*> ps;
  ps.reserve(names.size());
  for (const auto& n : names) ps.push_back(n.c_str());
  dds_qset_partition(q, static_cast<uint32_t>(ps.size()), ps.data());
}

bool hasPartition(const dds_qos_t* q) {
  uint32_t n = 0;
  char** ps = nullptr;
  if (!dds_qget_partition(q, &n, &ps)) return false;
  for (uint32_t i = 0; i < n; ++i) dds_free(ps[i]);
  dds_free(ps);
  return true;
}
}  // namespace

Participant::Participant(dds_domainid_t domain) : Participant(domain, std::nullopt, Partitions{}) {}

Participant::Participant(dds_domainid_t domain, const std::optional<Identity>& identity, Partitions partitions)
    : Entity(createParticipant(domain, identity)),
      domain_(domain),
      secure_(identity.has_value()),
      partitions_(std::move(partitions)) {}

namespace {
struct SecurityCounters {
  std::atomic<uint64_t> handshake_failed{0}, not_allowed{0}, unmatched{0}, suppressed{0};
  std::atomic<int64_t> last_print[3] = {0, 0, 0};
};
SecurityCounters& securityCounters() {
  static SecurityCounters c;
  return c;
}

void logSink(void*, const dds_log_data_t* d) {
  auto& c = securityCounters();
  const std::string_view msg(d->message, d->size);
  int kind = 2;
  if (msg.find("andshake") != std::string_view::npos && msg.find("failed") != std::string_view::npos) {
    kind = 0;
    ++c.handshake_failed;
  } else if (msg.find("Remote secure participant") != std::string_view::npos &&
             msg.find("not allowed") != std::string_view::npos) {
    kind = 1;
    ++c.unmatched;
  } else if (msg.find("not allowed") != std::string_view::npos || msg.find("Not Allowed") != std::string_view::npos) {
    kind = 1;
    ++c.not_allowed;
  }
  // a refused peer retries every second: its lines are throttled, everything else printed as Cyclone would
  if (kind < 2) {
    const int64_t now = dds_time();
    if (now - c.last_print[kind].load() < DDS_SECS(5)) {
      ++c.suppressed;
      return;
    }
    c.last_print[kind] = now;
  }
  std::fwrite(d->message, 1, d->size, stderr);
  if (d->size == 0 || d->message[d->size - 1] != '\n') std::fputc('\n', stderr);
}
}  // namespace

void countSecurityEvents() {
  static std::once_flag once;
  std::call_once(once, [] { dds_set_log_sink(logSink, nullptr); });
}

SecurityEvents securityEvents() {
  auto& c = securityCounters();
  return {c.handshake_failed.load(), c.not_allowed.load(), c.unmatched.load(), c.suppressed.load()};
}

Participant processParticipant(dds_domainid_t domain, uint32_t vehicle_id) {
  auto id = Identity::fromEnvironment();
  if (id) countSecurityEvents();
  return Participant(domain, id, vehicle_id > 0 ? Partitions::vehicle(vehicle_id) : Partitions::site());
}

Qos Participant::writerQos(const Qos& q) const {
  Qos out(q);
  if (!hasPartition(q.get()) && !partitions_.write.empty()) setPartitions(out.get(), {partitions_.write});
  return out;
}

Qos Participant::readerQos(const Qos& q) const {
  Qos out(q);
  if (hasPartition(q.get())) return out;
  std::vector<std::string> read = partitions_.read;
  if (read.empty()) read = {"*"};
  // unsecured, the default partition too: plain DDS tools and tests write there
  if (!secure_ && std::find(read.begin(), read.end(), "") == read.end()) read.emplace_back("");
  setPartitions(out.get(), read);
  return out;
}

namespace detail {
std::optional<PartitionCache::Writer> PartitionCache::lookup(dds_entity_t reader, dds_instance_handle_t writer) const {
  std::lock_guard<std::mutex> g(mu_);
  for (const auto& [h, p] : known_)
    if (h == writer) return p;
  dds_builtintopic_endpoint_t* ep = dds_get_matched_publication_data(reader, writer);
  if (ep == nullptr) return std::nullopt;
  Writer w;
  w.participant = ep->participant_instance_handle;
  uint32_t n = 0;
  char** ps = nullptr;
  if (ep->qos != nullptr && dds_qget_partition(ep->qos, &n, &ps)) {
    if (n > 0 && ps[0] != nullptr) w.partition = ps[0];
    for (uint32_t i = 0; i < n; ++i) dds_free(ps[i]);
    dds_free(ps);
  }
  dds_builtintopic_free_endpoint(ep);
  if (known_.size() >= 4096) known_.erase(known_.begin());
  known_.emplace_back(writer, w);
  return w;
}

void PartitionCache::refresh(dds_entity_t reader) const {
  dds_instance_handle_t hs[256];
  const dds_return_t n = dds_get_matched_publications(reader, hs, 256);
  for (dds_return_t i = 0; i < n && i < 256; ++i) (void)lookup(reader, hs[i]);
}
}  // namespace detail

bool waitFor(const std::function<bool()>& pred, std::chrono::milliseconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (!pred()) {
    if (std::chrono::steady_clock::now() >= end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return true;
}

Executor::Executor(const Participant& p) {
  waitset_ = check(dds_create_waitset(p.handle()), "dds_create_waitset");
  guard_ = check(dds_create_guardcondition(p.handle()), "dds_create_guardcondition");
  check(dds_waitset_attach(waitset_, guard_, guard_), "dds_waitset_attach(guard)");
  post_guard_ = check(dds_create_guardcondition(p.handle()), "dds_create_guardcondition");
  check(dds_waitset_attach(waitset_, post_guard_, post_guard_), "dds_waitset_attach(post)");
}

Executor::~Executor() {
  if (post_guard_ > 0) dds_delete(post_guard_);
  if (guard_ > 0) dds_delete(guard_);
  if (waitset_ > 0) dds_delete(waitset_);
}

void Executor::addEntity(dds_entity_t e, std::function<void()> handler) {
  check(dds_waitset_attach(waitset_, e, e), "dds_waitset_attach");
  handlers_.emplace_back(e, std::move(handler));
}

uint32_t Executor::statusChanges(dds_entity_t e) {
  uint32_t st = 0;
  check(dds_get_status_changes(e, &st), "dds_get_status_changes");
  return st;
}

size_t Executor::every(std::chrono::nanoseconds period, std::function<void()> f, std::chrono::nanoseconds slack) {
  // a timer added while the timers are dispatched would move the one that is running
  if (dispatching_timers_) throw std::logic_error("dds::Executor::every() called from a timer callback");
  timers_.push_back({period, std::chrono::steady_clock::now() + period, std::move(f),
                     std::max(slack, std::chrono::nanoseconds::zero())});
  return timers_.size() - 1;
}

void Executor::reschedule(size_t timer, std::chrono::steady_clock::time_point when) {
  if (timer < timers_.size()) timers_[timer].next = when;
}

void Executor::post(std::function<void()> f) {
  {
    std::lock_guard<std::mutex> g(post_mu_);
    posted_.push_back(std::move(f));
  }
  dds_set_guardcondition(post_guard_, true);
}

void Executor::runPosted() {
  std::vector<std::function<void()>> run;
  {
    std::lock_guard<std::mutex> g(post_mu_);
    dds_set_guardcondition(post_guard_, false);
    run.swap(posted_);
  }
  for (auto& f : run) f();
}

void Executor::requestStop() {
  dds_set_guardcondition(guard_, true);
}

bool Executor::stopRequested() const {
  bool t = false;
  dds_read_guardcondition(guard_, &t);
  return t;
}

void Executor::runOnce(std::chrono::steady_clock::time_point limit) {
  using clock = std::chrono::steady_clock;
  auto next = limit;
  for (const auto& t : timers_) next = std::min(next, t.next + t.slack);
  const auto wait = std::max<clock::duration>(next - clock::now(), clock::duration::zero());
  dds_attach_t triggered[32];
  const dds_return_t n = check(
      dds_waitset_wait(waitset_, triggered, 32, std::chrono::duration_cast<std::chrono::nanoseconds>(wait).count()),
      "dds_waitset_wait");
  for (int i = 0; i < n && i < 32; ++i) {
    const auto e = static_cast<dds_entity_t>(triggered[i]);
    if (e == guard_) continue;
    if (e == post_guard_) {
      runPosted();
      continue;
    }
    for (auto& [h, f] : handlers_)
      if (h == e) f();
  }
  ++wakeups_;
  // every timer due by now, or within its slack (0.2 ms at least) from now: one wake-up for all of them
  constexpr auto kTogether = std::chrono::microseconds(200);
  const auto now = clock::now();
  dispatching_timers_ = true;
  struct Done {
    bool& flag;
    ~Done() { flag = false; }
  } done{dispatching_timers_};
  for (auto& t : timers_) {
    if (now + std::max<clock::duration>(t.slack, kTogether) >= t.next) {
      t.next += t.period;
      if (t.next < now) t.next = now + t.period;  // do not burst after a stall
      t.f();
    }
  }
}

void Executor::spin() {
  while (!stopRequested()) runOnce(std::chrono::steady_clock::now() + std::chrono::seconds(1));
}

void Executor::spinFor(std::chrono::nanoseconds d) {
  const auto end = std::chrono::steady_clock::now() + d;
  while (!stopRequested() && std::chrono::steady_clock::now() < end) runOnce(end);
}

bool Executor::spinUntil(const std::function<bool()>& pred, std::chrono::nanoseconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  dds_set_guardcondition(guard_, false);
  while (!pred() && std::chrono::steady_clock::now() < end)
    runOnce(std::min(end, std::chrono::steady_clock::now() + std::chrono::milliseconds(20)));
  dds_set_guardcondition(guard_, true);
  return pred();
}

void installShutdownSignals(std::function<void(int)> on_signal) {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  std::thread([set, cb = std::move(on_signal)]() mutable {
    for (;;) {
      int sig = 0;
      if (sigwait(&set, &sig) == 0) cb(sig);
    }
  }).detach();
}

int64_t nowNs() {
  return dds_time();
}

}  // namespace helimap::dds
