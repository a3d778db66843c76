// Helpers for tests that run real processes over DDS on loopback.
#pragma once

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace helimap::testing {

inline std::string binDir() {
  return HELIMAP_BIN_DIR;
}
inline std::string srcDir() {
  return HELIMAP_SOURCE_DIR;
}

// A unique DDS domain per test process (ctest runs test cases in parallel).
inline int testDomain() {
  static const int d = 1 + static_cast<int>(::getpid() % 200);
  return d;
}

// A child process with stdout+stderr captured into a file.
class Child {
 public:
  Child(std::vector<std::string> argv, std::vector<std::pair<std::string, std::string>> env = {})
      : log_("/tmp/helimap_it_" + std::to_string(::getpid()) + "_" + std::to_string(counter()++) + ".log") {
    const std::string domain = std::to_string(testDomain());  // the parent's, before fork
    pid_ = ::fork();
    if (pid_ == 0) {
      FILE* f = std::fopen(log_.c_str(), "w");
      if (f) {
        ::dup2(fileno(f), 1);
        ::dup2(fileno(f), 2);
      }
      ::setenv("HELIMAP_DOMAIN", domain.c_str(), 1);
      for (auto& [k, v] : env) ::setenv(k.c_str(), v.c_str(), 1);
      std::vector<char*> a;
      for (auto& s : argv) a.push_back(s.data());
      a.push_back(nullptr);
      ::execv(a[0], a.data());
      std::perror("execv");
      ::_exit(127);
    }
  }
  Child(const Child&) = delete;
  ~Child() {
    if (pid_ > 0 && !exited_) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
  }
  [[nodiscard]] pid_t pid() const { return pid_; }
  void signal(int s) const { ::kill(pid_, s); }
  // Waits for the exit; returns the wait status or -1 on timeout.
  int wait(std::chrono::milliseconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      int st = 0;
      if (::waitpid(pid_, &st, WNOHANG) == pid_) {
        exited_ = true;
        status_ = st;
        return st;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return -1;
  }
  int stop(std::chrono::milliseconds timeout = std::chrono::milliseconds(10000)) {
    if (exited_) return status_;
    signal(SIGTERM);
    const int st = wait(timeout);
    if (st == -1) {
      signal(SIGKILL);
      return wait(std::chrono::milliseconds(2000));
    }
    return st;
  }
  [[nodiscard]] std::string output() const {
    std::ifstream in(log_);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }
  // Waits until the output contains `text`.
  bool waitFor(const std::string& text, std::chrono::milliseconds timeout) const {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      if (output().find(text) != std::string::npos) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
  }

 private:
  static int& counter() {
    static int c = 0;
    return c;
  }
  pid_t pid_ = -1;
  std::string log_;
  bool exited_ = false;
  int status_ = 0;
};

inline std::string writeFile(const std::string& name, const std::string& text) {
  const std::string p = "/tmp/helimap_it_" + std::to_string(::getpid()) + "_" + name;
  std::ofstream(p) << text;
  return p;
}

// Makes (or keeps) the PKI a mission launched with `--out out_dir` will use,
// with an identity `observer` (role reader) for the test's own participant,
// and returns that identity's folder. Missions are secured: a test that
// watches one over DDS needs an identity of the mission's PKI.
inline std::string observerIdentity(const std::string& out_dir) {
  const std::string pki = out_dir + "/pki";
  const std::string cmd = binDir() + "/helimap-pki mission " + pki + " observer=reader >/dev/null";
  if (std::system(cmd.c_str()) != 0) return {};
  return pki + "/identities/observer";
}

}  // namespace helimap::testing
