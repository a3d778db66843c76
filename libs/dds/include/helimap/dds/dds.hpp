// helimap::dds — the one wrapper over the Cyclone DDS C API (0.10.2).
//
// Contract:
//  * Every handle deletes itself (RAII, move-only).
//  * Every negative return code becomes a DdsError naming the call and carrying
//    dds_strretcode(); nothing here returns an error code.
//  * QoS profiles are named after the topic classes of docs/architecture.md and are read
//    back by tests (tests/integration/test_dds.cpp, "every topic's QoS profile").
//  * Thread safety: entities may be used from one thread at a time, except
//    Executor::requestStop(), which any thread (or the signal thread) may call.
#pragma once

#include <dds/dds.h>

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace helimap::dds {

class DdsError : public std::runtime_error {
 public:
  DdsError(const std::string& call, dds_return_t rc);
  [[nodiscard]] dds_return_t code() const { return rc_; }

 private:
  dds_return_t rc_;
};

// Throws DdsError when rc < 0; returns rc otherwise.
dds_return_t check(dds_return_t rc, const char* call);

// An owned entity handle.
class Entity {
 public:
  Entity() = default;
  explicit Entity(dds_entity_t h) : h_(h) {}
  Entity(const Entity&) = delete;
  Entity& operator=(const Entity&) = delete;
  Entity(Entity&& o) noexcept : h_(o.h_) { o.h_ = 0; }
  Entity& operator=(Entity&& o) noexcept;
  ~Entity();
  [[nodiscard]] dds_entity_t handle() const { return h_; }
  [[nodiscard]] bool valid() const { return h_ > 0; }

 protected:
  dds_entity_t h_ = 0;
};

// Owned QoS object with named profiles.
class Qos {
 public:
  Qos();
  Qos(const Qos& o);
  Qos& operator=(const Qos& o);
  ~Qos();
  [[nodiscard]] dds_qos_t* get() const { return q_; }

  // Sensor streams (ScanBatch): reliable keep-last(depth), volatile, deadline and
  // an automatic liveliness lease. keep-last so a stalled reader never blocks a
  // driver that reads a serial line.
  static Qos sensorStream(std::chrono::milliseconds deadline, std::chrono::milliseconds lease, int depth = 64);
  // State-like topics (NavState, snapshots, stats): reliable, transient-local,
  // keep-last(depth) with the writer's durability_service depth set to the same
  // depth (a late joiner gets `depth` samples per instance), liveliness lease.
  static Qos state(int depth, std::chrono::milliseconds lease,
                   std::chrono::milliseconds max_blocking = std::chrono::milliseconds(100));
  // Deltas and lock traffic: reliable keep-all, volatile; the writer blocks up to
  // max_blocking under flow control (lossless).
  static Qos reliableAll(std::chrono::milliseconds max_blocking);
  // Diagnostics: reliable keep-last(4), transient-local depth 1.
  static Qos diagnostics();

  Qos& deadline(std::chrono::nanoseconds d);
  Qos& livelinessAutomatic(std::chrono::nanoseconds lease);
  Qos& keepLast(int depth);  // history keep-last(depth) instead
  Qos& bestEffort();         // reliability best-effort (a reader that must never hold a writer back)

 private:
  dds_qos_t* q_;
};

// The DDS Security files of one participant (docs/security.md): the folder
// `helimap-pki identity` makes, one per process.
struct Identity {
  std::string dir;  // the folder, for messages
  std::string identity_ca, permissions_ca, governance, permissions, certificate, private_key;
  std::string crl;  // optional: the identity CA's revocation list ("" if none)
  // Reads DIR/{identity_ca.pem, permissions_ca.pem, governance.p7s,
  // permissions.p7s, cert.pem, key.pem[, crl.pem]}; throws std::runtime_error
  // naming the folder and the first file that is missing or unreadable.
  static Identity fromDirectory(const std::string& dir);
  // $HELIMAP_IDENTITY as a folder, or nothing when it is unset or empty.
  static std::optional<Identity> fromEnvironment();
};

// Partitions (docs/security.md, "Who may do what"): a vehicle's processes
// write in "vehicle/<id>", the site's in "site"; a vehicle's processes read
// their own vehicle's partition and the site's, the site reads every
// partition. Unsecured, readers also read the default partition "" so that
// plain DDS tools and tests still reach them.
struct Partitions {
  std::string write;              // "" : the default partition
  std::vector<std::string> read;  // empty: {"*", ""}
  static Partitions vehicle(uint32_t id);
  static Partitions site();
};
// "vehicle/<N>" -> N; anything else -> 0.
uint32_t vehicleOfPartition(const std::string& partition);

// The participant of one process (or one component in a test). With an
// identity, DDS Security (authentication, access control, cryptography) is on
// and a peer without a valid identity of the same deployment never matches.
class Participant : public Entity {
 public:
  explicit Participant(dds_domainid_t domain = DDS_DOMAIN_DEFAULT);
  Participant(dds_domainid_t domain, const std::optional<Identity>& identity, Partitions partitions);
  [[nodiscard]] dds_domainid_t domain() const { return domain_; }
  [[nodiscard]] bool secure() const { return secure_; }
  [[nodiscard]] const Partitions& partitions() const { return partitions_; }
  // The qos a writer (reader) of this participant gets: `q` with this
  // participant's partition(s), unless `q` names its own.
  [[nodiscard]] Qos writerQos(const Qos& q) const;
  [[nodiscard]] Qos readerQos(const Qos& q) const;

 private:
  dds_domainid_t domain_;
  bool secure_ = false;
  Partitions partitions_;
};

// What Cyclone's security plugins refused, as this process saw it: counted
// from Cyclone's log lines (0.10 has no other way to tell the application),
// which still go to stderr, at most one line per kind every 5 s. A peer
// without any identity is dropped by Cyclone without a word and is not
// counted here.
struct SecurityEvents {
  uint64_t handshake_failed = 0;  // a peer's certificate or permissions did not validate
  uint64_t not_allowed = 0;       // a remote reader or writer its permissions do not allow
  // "Remote secure participant ... not allowed": a secured peer that matched no local participant
  // (another governance, or only a start-up race: its announcement came before ours existed)
  uint64_t participant_unmatched = 0;
  uint64_t lines_suppressed = 0;  // log lines not printed (throttled)
};
// Starts counting (idempotent; processParticipant calls it for a secured participant).
void countSecurityEvents();
SecurityEvents securityEvents();

// The participant of a helimap process: secured with the identity in
// $HELIMAP_IDENTITY when that is set (throws when the folder is incomplete or
// Cyclone refuses it), in the partitions of vehicle `vehicle_id`, or of the
// site when it is 0.
Participant processParticipant(dds_domainid_t domain, uint32_t vehicle_id);

// Topic descriptors per generated type; specialised in types.hpp.
template <class T>
struct TopicTraits;

template <class T>
class Topic : public Entity {
 public:
  Topic(const Participant& p, const std::string& name, const Qos& qos) : Entity(create(p, name, qos)), name_(name) {}
  [[nodiscard]] const std::string& name() const { return name_; }

 private:
  static dds_entity_t create(const Participant& p, const std::string& name, const Qos& qos) {
    return check(dds_create_topic(p.handle(), TopicTraits<T>::descriptor(), name.c_str(), qos.get(), nullptr),
                 "dds_create_topic");
  }
  std::string name_;
};

// Waits until `pred` holds or the timeout passes; polls every 5 ms.
bool waitFor(const std::function<bool()>& pred, std::chrono::milliseconds timeout);

template <class T>
class Writer : public Entity {
 public:
  Writer(const Participant& p, const Topic<T>& t, const Qos& qos)
      : Entity(check(dds_create_writer(p.handle(), t.handle(), p.writerQos(qos).get(), nullptr), "dds_create_writer")) {
  }
  void write(const T& sample) const { check(dds_write(h_, &sample), "dds_write"); }
  void dispose(const T& sample) const { check(dds_dispose(h_, &sample), "dds_dispose"); }
  [[nodiscard]] uint32_t matchedReaders() const {
    dds_publication_matched_status_t st{};
    check(dds_get_publication_matched_status(h_, &st), "dds_get_publication_matched_status");
    return st.current_count;
  }
  bool waitForReaders(uint32_t n, std::chrono::milliseconds timeout) const {
    return waitFor([&] { return matchedReaders() >= n; }, timeout);
  }
};

namespace detail {
// Matched writer -> its (first) partition.
class PartitionCache {
 public:
  struct Writer {
    std::string partition;                  // its first partition ("": the default one)
    dds_instance_handle_t participant = 0;  // the participant it belongs to
  };
  std::optional<Writer> lookup(dds_entity_t reader, dds_instance_handle_t writer) const;
  // Caches every writer matched now (called when the match changes, so that a writer that
  // writes and goes away at once is still known when its last samples are taken).
  void refresh(dds_entity_t reader) const;

 private:
  mutable std::mutex mu_;
  mutable std::vector<std::pair<dds_instance_handle_t, Writer>> known_;
};
}  // namespace detail

struct LivelinessChange {
  int32_t alive_count = 0;
  int32_t not_alive_count = 0;
  int32_t alive_count_change = 0;
  int32_t not_alive_count_change = 0;
  dds_instance_handle_t last_publication_handle = 0;  // the writer whose liveliness changed
};

// A reader with loaned, typed take. Statuses that the executor dispatches:
// data available, liveliness changed, requested deadline missed.
template <class T>
class Reader : public Entity {
 public:
  Reader(const Participant& p, const Topic<T>& t, const Qos& qos)
      : Entity(check(dds_create_reader(p.handle(), t.handle(), p.readerQos(qos).get(), nullptr), "dds_create_reader")) {
    check(dds_set_status_mask(h_, DDS_DATA_AVAILABLE_STATUS | DDS_LIVELINESS_CHANGED_STATUS |
                                      DDS_REQUESTED_DEADLINE_MISSED_STATUS | DDS_SUBSCRIPTION_MATCHED_STATUS),
          "dds_set_status_mask");
  }

  // Takes every available sample with loans and calls f(sample, info) for each
  // valid one. Returns the number of valid samples taken.
  template <class F>
  size_t take(F&& f) const {
    size_t n_valid = 0;
    constexpr int kMax = 64;
    for (;;) {
      void* buf[kMax] = {};
      dds_sample_info_t info[kMax];
      const dds_return_t n = check(dds_take(h_, buf, info, kMax, kMax), "dds_take");
      for (int i = 0; i < n; ++i) {
        if (info[i].valid_data) {
          ++n_valid;
          f(*static_cast<const T*>(buf[i]), info[i]);
        }
      }
      if (n > 0) check(dds_return_loan(h_, buf, n), "dds_return_loan");
      if (n < kMax) break;
    }
    return n_valid;
  }
  [[nodiscard]] LivelinessChange liveliness() const {
    dds_liveliness_changed_status_t st{};
    check(dds_get_liveliness_changed_status(h_, &st), "dds_get_liveliness_changed_status");
    return {static_cast<int32_t>(st.alive_count), static_cast<int32_t>(st.not_alive_count), st.alive_count_change,
            st.not_alive_count_change, st.last_publication_handle};
  }
  [[nodiscard]] uint32_t deadlineMissedChange() const {
    dds_requested_deadline_missed_status_t st{};
    check(dds_get_requested_deadline_missed_status(h_, &st), "dds_get_requested_deadline_missed_status");
    return static_cast<uint32_t>(st.total_count_change);
  }
  [[nodiscard]] uint32_t matchedWriters() const {
    dds_subscription_matched_status_t st{};
    check(dds_get_subscription_matched_status(h_, &st), "dds_get_subscription_matched_status");
    return st.current_count;
  }
  bool waitForWriters(uint32_t n, std::chrono::milliseconds timeout) const {
    return waitFor([&] { return matchedWriters() >= n; }, timeout);
  }
  // The partition the writer of a sample wrote in ("" : the default one),
  // looked up among the matched writers and cached per writer; nullopt when
  // the writer is not (or no longer) matched. A reader that takes samples of
  // several vehicles checks a sample's vehicle id against it.
  [[nodiscard]] std::optional<std::string> writerPartition(const dds_sample_info_t& info) const {
    const auto w = partition_cache_.lookup(h_, info.publication_handle);
    return w ? std::optional<std::string>(w->partition) : std::nullopt;
  }
  // The participant of the writer of a sample (its instance handle), looked up and cached as
  // above: one process however many writers it makes (a budget per peer is kept per participant).
  [[nodiscard]] std::optional<dds_instance_handle_t> writerParticipant(const dds_sample_info_t& info) const {
    const auto w = partition_cache_.lookup(h_, info.publication_handle);
    return w ? std::optional<dds_instance_handle_t>(w->participant) : std::nullopt;
  }
  // Learns the partitions of the writers matched now and resets the matched status.
  void refreshWriters() const {
    dds_subscription_matched_status_t st{};
    dds_get_subscription_matched_status(h_, &st);
    partition_cache_.refresh(h_);
  }

 private:
  detail::PartitionCache partition_cache_;
};

// May the writer of this sample speak for vehicle `vid`? A writer in partition
// "vehicle/N" only for N (DDS Security grants a vehicle's identity its own
// partition alone); one in the default partition only when the reader's
// participant is unsecured (plain DDS tools, tests); nobody else.
template <class T>
bool writerMayClaim(const Reader<T>& r, const dds_sample_info_t& info, uint32_t vid, bool reader_secure) {
  const auto part = r.writerPartition(info);
  if (!part) return false;
  if (part->empty()) return !reader_secure;
  return vid > 0 && vehicleOfPartition(*part) == vid;
}

// Is the writer of this sample one of the site's processes (the merger, replicas, the ground
// station: partition "site")? One in the default partition only when the reader's participant
// is unsecured, as above.
template <class T>
bool writerIsSite(const Reader<T>& r, const dds_sample_info_t& info, bool reader_secure) {
  const auto part = r.writerPartition(info);
  return part && (*part == "site" || (part->empty() && !reader_secure));
}

namespace detail {
template <class T>
struct TopicHolder {
  Topic<T> topic_;
};
}  // namespace detail

// A topic with its writer (the topic is created first and deleted last).
template <class T>
class Publication : private detail::TopicHolder<T>, public Writer<T> {
 public:
  Publication(const Participant& p, const std::string& name, const Qos& topic_qos, const Qos& writer_qos)
      : detail::TopicHolder<T>{Topic<T>(p, name, topic_qos)}, Writer<T>(p, this->topic_, writer_qos) {}
  Publication(const Participant& p, const std::string& name, const Qos& qos) : Publication(p, name, qos, qos) {}
};

// A topic with its reader.
template <class T>
class Subscription : private detail::TopicHolder<T>, public Reader<T> {
 public:
  Subscription(const Participant& p, const std::string& name, const Qos& topic_qos, const Qos& reader_qos)
      : detail::TopicHolder<T>{Topic<T>(p, name, topic_qos)}, Reader<T>(p, this->topic_, reader_qos) {}
  Subscription(const Participant& p, const std::string& name, const Qos& qos) : Subscription(p, name, qos, qos) {}
};

// A single-threaded executor: dispatches reader events and periodic timers from
// one waitset. requestStop() (any thread) wakes it; spin() then returns.
class Executor {
 public:
  explicit Executor(const Participant& p);
  ~Executor();
  Executor(const Executor&) = delete;
  Executor& operator=(const Executor&) = delete;

  struct ReaderHandlers {
    std::function<void()> on_data;                               // call reader.take() inside
    std::function<void(const LivelinessChange&)> on_liveliness;  // optional
    std::function<void(uint32_t)> on_deadline_missed;            // optional
  };
  template <class T>
  void add(const Reader<T>& r, ReaderHandlers h) {
    const Reader<T>* rp = &r;
    addEntity(r.handle(), [rp, h] {
      const uint32_t st = statusChanges(rp->handle());
      if (st & DDS_SUBSCRIPTION_MATCHED_STATUS) rp->refreshWriters();
      if (st & DDS_LIVELINESS_CHANGED_STATUS) {
        const LivelinessChange lc = rp->liveliness();
        if (h.on_liveliness) h.on_liveliness(lc);
      }
      if (st & DDS_REQUESTED_DEADLINE_MISSED_STATUS) {
        const uint32_t missed = rp->deadlineMissedChange();
        if (h.on_deadline_missed && missed > 0) h.on_deadline_missed(missed);
      }
      if (h.on_data) {
        h.on_data();
      } else {
        rp->take([](const T&, const dds_sample_info_t&) {});
      }
    });
  }
  // Calls f every period (first call one period from now), from spin().
  // slack: how late (and how early, when the executor is awake anyway) the
  // call may be, so that the timers of the components sharing an executor
  // ride on one wake-up instead of one each (a housekeeping clock takes a
  // slack; a clock that paces data takes none). Timers due within 0.2 ms of
  // each other always fire on the same wake-up. Returns the timer's id. Not
  // from a timer's callback (it throws std::logic_error there).
  size_t every(std::chrono::nanoseconds period, std::function<void()> f,
               std::chrono::nanoseconds slack = std::chrono::nanoseconds::zero());
  // The timer's next call at `when` instead (from its own callback too: a
  // source that knows when its next sample is due sleeps until then rather
  // than polling on a short period); the period applies again after it.
  void reschedule(size_t timer, std::chrono::steady_clock::time_point when);
  // Wake-ups so far (waits that returned), for the diagnostics and benchmarks.
  [[nodiscard]] uint64_t wakeups() const { return wakeups_; }
  // Runs f on the executor's thread as soon as it wakes; callable from any
  // thread (a device reader thread hands work to the executor this way, with
  // no polling: the post wakes the waitset).
  void post(std::function<void()> f);
  // Runs until requestStop(). Exceptions thrown by handlers propagate.
  void spin();
  // Runs for at most `d`, or until requestStop().
  void spinFor(std::chrono::nanoseconds d);
  void requestStop();
  [[nodiscard]] bool stopRequested() const;
  // Dispatches (ignoring a stop request) until pred() holds or the timeout
  // passes; for a component's final flush in deactivate(). Returns pred().
  bool spinUntil(const std::function<bool()>& pred, std::chrono::nanoseconds timeout);

 private:
  static uint32_t statusChanges(dds_entity_t e);
  void addEntity(dds_entity_t e, std::function<void()> handler);
  void runOnce(std::chrono::steady_clock::time_point limit);

  struct Timer {
    std::chrono::nanoseconds period;
    std::chrono::steady_clock::time_point next;
    std::function<void()> f;
    std::chrono::nanoseconds slack;
  };
  uint64_t wakeups_ = 0;
  bool dispatching_timers_ = false;  // every() refuses to add a timer while they run
  void runPosted();

  dds_entity_t waitset_ = 0;
  dds_entity_t guard_ = 0;
  dds_entity_t post_guard_ = 0;
  std::mutex post_mu_;
  std::vector<std::function<void()>> posted_;
  std::vector<std::pair<dds_entity_t, std::function<void()>>> handlers_;
  std::vector<Timer> timers_;
};

// Blocks SIGINT and SIGTERM in the calling thread (call it first in main, before
// any thread exists, so every thread inherits the mask) and starts a thread that
// waits for them and calls on_signal(signo). Returns immediately.
void installShutdownSignals(std::function<void(int)> on_signal);

// Current time in ns on the mission clock (CLOCK_REALTIME; DDS source stamps).
int64_t nowNs();

}  // namespace helimap::dds
