#include "helimap/testing/harness.hpp"

#include "helimap/core/map_codec.hpp"
#include "helimap/live/live.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <thread>

extern char** environ;

namespace fs = std::filesystem;

namespace helimap::testing {

namespace {
std::atomic<int> g_counter{0};

std::string logDir() {
  const char* d = std::getenv("HELIMAP_TEST_LOG_DIR");
  return d && *d ? d : "/tmp";
}
}  // namespace

// ---- Process

Process::Process(std::vector<std::string> argv, Options o)
    : log_(o.log.empty()
               ? logDir() + "/helimap_test_" + std::to_string(::getpid()) + "_" + std::to_string(g_counter++) + ".log"
               : o.log) {
  // everything the child needs, made before fork (only async-signal-safe calls after it)
  std::vector<char*> a;
  for (auto& s : argv) a.push_back(s.data());
  a.push_back(nullptr);
  std::vector<std::string> env_text;
  for (char** e = environ; *e; ++e) {
    const std::string kv = *e;
    const std::string k = kv.substr(0, kv.find('='));
    bool replaced = false;
    for (const auto& [ok, ov] : o.env) replaced = replaced || ok == k;
    if (!replaced) env_text.push_back(kv);
  }
  for (const auto& [k, v] : o.env) env_text.push_back(k + "=" + v);
  std::vector<char*> envp;
  for (auto& s : env_text) envp.push_back(s.data());
  envp.push_back(nullptr);
  const std::string exec_failed = "helimap::testing::Process: cannot execute " + argv.at(0) + "\n";
  const int fd = ::open(log_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  pid_ = ::fork();
  if (pid_ == 0) {
    // the child starts with no signal blocked and default dispositions, whatever this process set
    // (a test that hosts a component has SIGINT/SIGTERM blocked for its signal thread)
    sigset_t none;
    sigemptyset(&none);
    ::sigprocmask(SIG_SETMASK, &none, nullptr);
    for (int sig : {SIGINT, SIGTERM, SIGPIPE, SIGCHLD, SIGHUP}) ::signal(sig, SIG_DFL);
    if (fd >= 0) {
      ::dup2(fd, 1);
      ::dup2(fd, 2);
    }
    if (!o.cwd.empty() && ::chdir(o.cwd.c_str()) != 0) ::_exit(126);
    ::execve(a[0], a.data(), envp.data());
    [[maybe_unused]] auto n = ::write(2, exec_failed.data(), exec_failed.size());
    ::_exit(127);
  }
  if (fd >= 0) ::close(fd);
  if (pid_ < 0) {  // fork failed: it never ran (waitpid(-1) must never be called for it)
    exited_ = true;
    status_ = 127 << 8;
    const std::string msg = "helimap::testing::Process: fork failed for " + argv.at(0) + "\n";
    if (FILE* f = std::fopen(log_.c_str(), "a")) {
      std::fputs(msg.c_str(), f);
      std::fclose(f);
    }
  }
}

Process::~Process() {
  if (pid_ > 0 && !exited_) {
    ::kill(pid_, SIGKILL);
    ::waitpid(pid_, nullptr, 0);
  }
}

void Process::signal(int sig) const {
  if (pid_ > 0 && !exited_) ::kill(pid_, sig);
}
void Process::kill() const {
  signal(SIGKILL);
}
void Process::pause() const {
  signal(SIGSTOP);
}
void Process::resume() const {
  signal(SIGCONT);
}

int Process::wait(milliseconds timeout) {
  if (exited_) return status_;
  const auto end = std::chrono::steady_clock::now() + timeout;
  do {
    int st = 0;
    const pid_t r = ::waitpid(pid_, &st, WNOHANG);
    if (r == pid_) {
      exited_ = true;
      status_ = st;
      return st;
    }
    if (r < 0 && errno != EINTR) {  // not our child any more (reaped elsewhere): gone, status unknown
      exited_ = true;
      status_ = 127 << 8;
      return status_;
    }
    std::this_thread::sleep_for(milliseconds(10));
  } while (std::chrono::steady_clock::now() < end);
  return -1;
}

int Process::stop(milliseconds timeout) {
  if (exited_) return status_;
  signal(SIGCONT);  // a paused process cannot act on SIGTERM
  signal(SIGTERM);
  const int st = wait(timeout);
  if (st != -1) return st;
  kill();
  return wait(milliseconds(5000));
}

bool Process::running() {
  return wait(milliseconds(0)) == -1;
}

std::string Process::output() const {
  std::ifstream in(log_);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

bool Process::waitFor(const std::string& text, milliseconds timeout) const {
  const auto end = std::chrono::steady_clock::now() + timeout;
  do {
    if (output().find(text) != std::string::npos) return true;
    std::this_thread::sleep_for(milliseconds(20));
  } while (std::chrono::steady_clock::now() < end);
  return false;
}

int shell(const std::string& command) {
  const int st = std::system(command.c_str());
  if (st == -1 || !WIFEXITED(st)) return -1;
  return WEXITSTATUS(st);
}

// ---- network and domain

bool inPrivateNetwork() {
  const char* e = std::getenv("HELIMAP_IN_NETNS");
  return e && *e == '1';
}

bool enterPrivateNetwork(int argc, char** argv) {
  if (inPrivateNetwork() || std::getenv("HELIMAP_NO_NETNS") || ::geteuid() != 0) return false;
  // the whole recipe, once: unshare and iproute2's ip (a missing `ip` would end the test with 127)
  if (shell("unshare --net sh -c 'ip link set lo up' >/dev/null 2>&1") != 0) return false;
  ::setenv("HELIMAP_IN_NETNS", "1", 1);
  std::vector<std::string> args{"unshare", "--net", "--", "sh", "-c", "ip link set lo up && exec \"$0\" \"$@\"",
                                argv[0]};
  for (int i = 1; i < argc; ++i) args.emplace_back(argv[i]);
  std::vector<char*> a;
  for (auto& s : args) a.push_back(s.data());
  a.push_back(nullptr);
  ::execvp("unshare", a.data());
  ::unsetenv("HELIMAP_IN_NETNS");  // exec failed: run here
  return false;
}

int freshDomain() {
  static const int d = 1 + static_cast<int>(::getpid() % 200);
  return d;
}

void useLoopback(const Paths& paths) {
  const std::string uri = "file://" + paths.data_dir + "/config/dds/loopback.xml";
  ::setenv("CYCLONEDDS_URI", uri.c_str(), 1);
  ::setenv("HELIMAP_DOMAIN", std::to_string(freshDomain()).c_str(), 1);
}

int netem(const std::string& netns, const std::string& dev, const std::string& spec) {
  const std::string in = netns.empty() ? "" : "ip netns exec " + netns + " ";
  const std::string table = "helimap_netem_" + dev;  // the nftables fallback's own table
  if (spec.empty()) {
    shell(in + "nft delete table inet " + table + " >/dev/null 2>&1");
    shell(in + "tc qdisc del dev " + dev + " root >/dev/null 2>&1");
    return 0;
  }
  const int tc = shell(in + "tc qdisc replace dev " + dev + " root netem " + spec + " 2>/dev/null");
  if (tc == 0) return 0;
  // no sch_netem: "loss P%" alone can be had from nftables
  std::istringstream words(spec);
  std::string kind, pct, extra;
  words >> kind >> pct >> extra;
  if (kind != "loss" || pct.empty() || pct.back() != '%' || !extra.empty()) return tc;
  char* end = nullptr;
  const double p = std::strtod(pct.c_str(), &end);
  if (end != pct.c_str() + pct.size() - 1 || !(p >= 0 && p <= 100)) return tc;
  const long per_10k = std::lround(p * 100);
  shell(in + "nft delete table inet " + table + " >/dev/null 2>&1");
  const int nft = shell(in + "nft add table inet " + table + " && " + in + "nft add chain inet " + table +
                        " out '{ type filter hook output priority 0; }' && " + in + "nft add rule inet " + table +
                        " out oifname " + dev + " numgen random mod 10000 '<' " + std::to_string(per_10k) + " drop");
  if (nft != 0) shell(in + "nft delete table inet " + table + " >/dev/null 2>&1");
  return nft;
}

// ---- maps

std::optional<core::KdTree> fetchMap(const dds::Participant& p, uint32_t map_id, milliseconds timeout) {
  dds::Executor exec(p);
  live::ReplicaOptions o;
  o.map_id = map_id;
  live::ReplicaClient client(p, exec, o);
  const bool ready = exec.spinUntil([&] { return client.ready(); }, timeout);
  if (!ready) return std::nullopt;
  return client.replica().tree();
}

// ---- Mission

std::string missionIdentity(const Paths& paths, const std::string& out_dir, const std::string& name,
                            const std::string& role) {
  const std::string pki = out_dir + "/pki";
  const std::string cmd = paths.bin_dir + "/helimap-pki mission '" + pki + "' " + name + "=" + role + " >/dev/null";
  if (shell(cmd) != 0) return {};
  return pki + "/identities/" + name;
}

Mission::Mission(Options o) : opt_(std::move(o)) {
  out_ = opt_.out_dir.empty() ? "/tmp/helimap_mission_" + std::to_string(::getpid()) + "_" + std::to_string(g_counter++)
                              : opt_.out_dir;
  if (opt_.out_dir.empty()) fs::remove_all(out_);
  fs::create_directories(out_);
  out_ = fs::absolute(out_).string();
  identity_ = missionIdentity(opt_.paths, out_);
  std::string file = opt_.file;
  if (!file.empty() && file[0] != '/') file = opt_.paths.data_dir + "/" + file;
  std::vector<std::string> argv{opt_.paths.bin_dir + "/helimap-launch", file, "--out", out_};
  argv.insert(argv.end(), opt_.args.begin(), opt_.args.end());
  Process::Options po;
  po.env = opt_.env;
  po.cwd = opt_.paths.data_dir;
  po.log = out_ + "/launch.log";
  launcher_ = std::make_unique<Process>(argv, po);
}

void Mission::step() const {
  launcher_->signal(SIGUSR1);
}
void Mission::runFree() const {
  launcher_->signal(SIGUSR2);
}

Mission::~Mission() {
  participant_.reset();
  if (launcher_) launcher_->stop(milliseconds(30000));
}

const dds::Participant& Mission::participant() {
  if (!participant_) {
    std::optional<dds::Identity> id;
    if (!identity_.empty()) id = dds::Identity::fromDirectory(identity_);
    // the launcher's domain: the mission's env, else this process' (a mission file's own `domain:` is not read)
    std::string d = std::getenv("HELIMAP_DOMAIN") ? std::getenv("HELIMAP_DOMAIN") : "";
    for (const auto& [k, v] : opt_.env)
      if (k == "HELIMAP_DOMAIN") d = v;
    const auto domain = static_cast<dds_domainid_t>(d.empty() ? 0 : std::atoi(d.c_str()));
    participant_ = std::make_unique<dds::Participant>(domain, id, dds::Partitions::site());
  }
  return *participant_;
}

pid_t Mission::pidOf(const std::string& label) const {
  const std::regex re("started " + std::regex_replace(label, std::regex("[.]"), "\\.") + " \\(pid ([0-9]+)\\)");
  const std::string log = launcher_->output();
  pid_t pid = -1;
  for (auto it = std::sregex_iterator(log.begin(), log.end(), re); it != std::sregex_iterator(); ++it)
    pid = static_cast<pid_t>(std::stol((*it)[1]));
  return pid;
}

bool Mission::kill(const std::string& label) const {
  const pid_t p = pidOf(label);
  return p > 0 && ::kill(p, SIGKILL) == 0;
}
bool Mission::pause(const std::string& label) const {
  const pid_t p = pidOf(label);
  return p > 0 && ::kill(p, SIGSTOP) == 0;
}
bool Mission::resume(const std::string& label) const {
  const pid_t p = pidOf(label);
  return p > 0 && ::kill(p, SIGCONT) == 0;
}

bool Mission::waitForRestart(const std::string& label, pid_t old_pid, milliseconds timeout) const {
  return dds::waitFor(
      [&] {
        const pid_t p = pidOf(label);
        return p > 0 && p != old_pid;
      },
      timeout);
}

int Mission::wait(milliseconds timeout) {
  return launcher_->wait(timeout);
}

int Mission::stop(milliseconds timeout) {
  if (!launcher_->running()) return launcher_->wait(milliseconds(0));
  launcher_->signal(SIGINT);
  const int st = launcher_->wait(timeout);
  if (st != -1) return st;
  launcher_->kill();
  return launcher_->wait(milliseconds(5000));
}

std::string Mission::summary() const {
  std::ifstream in(out_ + "/summary.json");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string Mission::logOf(const std::string& label) const {
  std::stringstream in(launcher_->output());
  std::string line, out;
  const std::string lead = "[" + label + "] ";
  while (std::getline(in, line))
    if (line.compare(0, lead.size(), lead) == 0) out += line + "\n";
  return out;
}

}  // namespace helimap::testing
