// helimap::testing — a harness for testing a system with helimap in it over
// DDS (docs/testing.md): start a mission or single components in a private
// network namespace with a fresh domain, wait for a topic sample matching a
// predicate, read maps through the live map, inject faults (kill, pause,
// resume, netem on a namespace's link), collect logs and the summary.
//
// It knows no test framework: every call returns what happened (a bool, an
// optional, an exit status) for the caller's own assertions (Catch2's REQUIRE,
// GoogleTest's ASSERT_TRUE, a plain if). helimap's own integration tests run on it.
#pragma once

#include "helimap/core/kd_tree.hpp"
#include "helimap/dds/dds.hpp"
#include "helimap/introspect/topics.hpp"

#include <sys/types.h>

#include <chrono>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace helimap::testing {

using Env = std::vector<std::pair<std::string, std::string>>;
using std::chrono::milliseconds;

// Where helimap's executables and its data (config/: DDS profiles, component
// configs, missions, flights, worlds) are.
struct Paths {
  std::string bin_dir;
  std::string data_dir;
};
// $HELIMAP_BIN_DIR / $HELIMAP_DATA_DIR when set, else what the build said:
// an installed helimap's bin/ and share/helimap (helimap::testing's
// compile definitions), or helimap's own build and source tree.
inline Paths defaultPaths();

// ---- processes -------------------------------------------------------------------

// A child process (fork + exec); stdout and stderr go to one log file. The
// destructor kills it (SIGKILL) if it still runs.
class Process {
 public:
  struct Options {
    Env env;          // set in the child (on top of this process' environment)
    std::string cwd;  // "" : this process' working directory
    std::string log;  // "" : $HELIMAP_TEST_LOG_DIR (or /tmp)/helimap_test_PID_N.log
  };
  Process(std::vector<std::string> argv, Options o);
  explicit Process(std::vector<std::string> argv, Env env = {})
      : Process(std::move(argv), Options{std::move(env), "", ""}) {}
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;
  ~Process();

  [[nodiscard]] pid_t pid() const { return pid_; }
  [[nodiscard]] const std::string& logPath() const { return log_; }
  void signal(int sig) const;
  void kill() const;    // SIGKILL
  void pause() const;   // SIGSTOP
  void resume() const;  // SIGCONT
  // Waits for the exit: the wait status (WIFEXITED / WEXITSTATUS), or -1 on timeout.
  int wait(milliseconds timeout);
  // SIGTERM, then SIGKILL after `timeout`; the wait status.
  int stop(milliseconds timeout = milliseconds(10000));
  [[nodiscard]] bool running();
  // Everything it wrote so far.
  [[nodiscard]] std::string output() const;
  // Waits until its output contains `text`.
  bool waitFor(const std::string& text, milliseconds timeout) const;

 private:
  pid_t pid_ = -1;
  std::string log_;
  bool exited_ = false;
  int status_ = 0;
};

// Runs a shell command (sh -c), returns its exit status (-1 when it could not run).
int shell(const std::string& command);

// ---- the network and the domain ------------------------------------------------------

// Re-executes this program inside a private network namespace that has only
// `lo` (unshare --net; needs root), so no packet of the test can leave it and
// tests running at once cannot see each other. Call it first in main(); it
// returns false without doing anything when it cannot (not root, no unshare,
// $HELIMAP_NO_NETNS set) or when already inside; on success it does not return.
bool enterPrivateNetwork(int argc, char** argv);
// True inside the namespace enterPrivateNetwork made.
bool inPrivateNetwork();
// A DDS domain of its own for this test process (1..200, from the pid), set as
// $HELIMAP_DOMAIN for every process it starts.
int freshDomain();
// Sets CYCLONEDDS_URI to the loopback profile (unicast 127.0.0.1, no multicast)
// and HELIMAP_DOMAIN to freshDomain(); every Process and Mission inherits both.
void useLoopback(const Paths& paths = defaultPaths());
// Faults on a link: `tc qdisc replace dev DEV root netem SPEC` inside network
// namespace `netns` ("" : this one), e.g. spec "delay 50ms 10ms loss 5%";
// an empty spec removes it. Where the kernel has no sch_netem, a spec of loss
// only ("loss 5%") is carried out with nftables instead (packets leaving DEV
// dropped at random); delay, jitter and reordering need sch_netem. Returns 0
// when done, else tc's (or nft's) exit status, and then changes nothing.
int netem(const std::string& netns, const std::string& dev, const std::string& spec);

// ---- topics --------------------------------------------------------------------------

// Reads `topic` (a helimap topic: its type's QoS profile, relaxed to match every
// writer) until a sample satisfies pred or the timeout passes. A transient-local
// topic's kept samples count. Returns whether one did; pred may copy out what it needs.
template <class T>
bool waitForSample(const dds::Participant& p, const std::string& topic, const std::function<bool(const T&)>& pred,
                   milliseconds timeout) {
  const introspect::TopicEntry* e = introspect::findTopic(topic);
  const dds::Qos q = e ? e->anyWriterReaderQos() : dds::Qos::reliableAll(milliseconds(1000));
  dds::Subscription<T> sub(p, e ? e->name : topic, e ? e->qos : q, q);
  bool hit = false;
  dds::waitFor(
      [&] {
        sub.take([&](const T& s, const dds_sample_info_t&) { hit = hit || pred(s); });
        return hit;
      },
      timeout);
  return hit;
}

// Map `map_id` (0: the shared map; N: vehicle N's local window) as it is now,
// through the live map (a snapshot over DDS from the merger, a replica or a
// local mapper); nullopt when none came within the timeout.
std::optional<core::KdTree> fetchMap(const dds::Participant& p, uint32_t map_id, milliseconds timeout);

// ---- a mission -----------------------------------------------------------------------

// helimap-launch running a mission file, with a PKI and an observer identity
// (role reader) made before the start, so the test can watch it over DDS.
class Mission {
 public:
  struct Options {
    std::string file;               // the mission (YAML); relative: to paths.data_dir
    std::string out_dir;            // "" : /tmp/helimap_mission_PID_N (removed first)
    std::vector<std::string> args;  // more helimap-launch arguments (e.g. "--speed", "10")
    Paths paths = defaultPaths();
    Env env;
  };
  explicit Mission(Options o);
  // The mission file (relative: to the data folder), more helimap-launch
  // arguments, the output folder ("" : a fresh one in /tmp).
  explicit Mission(std::string file, std::vector<std::string> args = {}, std::string out_dir = "")
      : Mission(Options{std::move(file), std::move(out_dir), std::move(args), defaultPaths(), {}}) {}
  ~Mission();  // stops the mission if it still runs
  Mission(const Mission&) = delete;
  Mission& operator=(const Mission&) = delete;

  [[nodiscard]] const std::string& outDir() const { return out_; }
  // HELIMAP_IDENTITY for a process of the test that watches the mission.
  [[nodiscard]] const std::string& identity() const { return identity_; }
  // A participant with that identity (made on first use), in the site's partitions.
  const dds::Participant& participant();
  Process& launcher() { return *launcher_; }
  [[nodiscard]] std::string log() const { return launcher_->output(); }
  bool waitForLog(const std::string& text, milliseconds timeout) const { return launcher_->waitFor(text, timeout); }

  // The pid of a mission process by its label ("map_merger", "global_mapper.2"),
  // as the launcher last started it; -1 if it never did.
  [[nodiscard]] pid_t pidOf(const std::string& label) const;
  // Faults: SIGKILL (the launcher restarts it per the mission's restart policy),
  // SIGSTOP, SIGCONT. False when the process is not known.
  bool kill(const std::string& label) const;
  bool pause(const std::string& label) const;
  bool resume(const std::string& label) const;
  // Waits until the launcher started `label` again after `old_pid` (a restart).
  bool waitForRestart(const std::string& label, pid_t old_pid, milliseconds timeout) const;

  // A stepped mission (args {"--step", "S"}): the clock stands until step() (one more step of S
  // mission seconds, SIGUSR1 to the launcher); runFree() lets it run to the end (SIGUSR2).
  void step() const;
  void runFree() const;

  // Waits for the mission's end: helimap-launch's wait status, -1 on timeout.
  int wait(milliseconds timeout);
  // Ends it now (SIGINT to the launcher: every process stops and saves); the wait status.
  int stop(milliseconds timeout = milliseconds(60000));
  // out/summary.json as text ("" until the launcher wrote it).
  [[nodiscard]] std::string summary() const;
  // The lines one process logged ("map_merger", "local_mapper.1"): the launcher
  // multiplexes its processes' output, each line led by "[label] ".
  [[nodiscard]] std::string logOf(const std::string& label) const;

 private:
  Options opt_;
  std::string out_, identity_;
  std::unique_ptr<Process> launcher_;
  std::unique_ptr<dds::Participant> participant_;
};

// Makes (or keeps) the PKI `out_dir`/pki that helimap-launch --out out_dir uses,
// with an identity `name` of role `role`; returns its folder ("" on failure).
std::string missionIdentity(const Paths& paths, const std::string& out_dir, const std::string& name = "observer",
                            const std::string& role = "reader");

// ---------------------------------------------------------------------------------------

inline Paths defaultPaths() {
  Paths p;
#if defined(HELIMAP_INSTALL_BIN_DIR)
  p.bin_dir = HELIMAP_INSTALL_BIN_DIR;
  p.data_dir = HELIMAP_INSTALL_DATA_DIR;
#elif defined(HELIMAP_BIN_DIR)
  p.bin_dir = HELIMAP_BIN_DIR;
  p.data_dir = HELIMAP_SOURCE_DIR;
#endif
  if (const char* b = std::getenv("HELIMAP_BIN_DIR"); b && *b) p.bin_dir = b;
  if (const char* d = std::getenv("HELIMAP_DATA_DIR"); d && *d) p.data_dir = d;
  return p;
}

}  // namespace helimap::testing
