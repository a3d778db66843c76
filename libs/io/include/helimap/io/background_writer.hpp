// Files written atomically on a thread of their own, for a caller on a
// latency-critical path (the local mapper's window frames, the merger's
// history copies): an fsync can take tens of milliseconds while another
// process flushes a large file, and the caller must not wait for it.
// At most `max_queued` files wait; a new one beyond that takes the place of
// the oldest waiting one (counted as dropped: these are pictures of the
// moment, the newest matters). What was written, dropped or failed is
// collected for the caller to count and log (take()).
#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace helimap::io {

class BackgroundWriter {
 public:
  // `after_write` (optional) runs on the writer's thread after each file was written (e.g. removing
  // old copies); an exception from it is reported as an error of that file.
  explicit BackgroundWriter(size_t max_queued = 4, std::function<void(const std::string&)> after_write = {});
  BackgroundWriter(const BackgroundWriter&) = delete;
  BackgroundWriter& operator=(const BackgroundWriter&) = delete;
  // Writes what still waits, then stops the thread.
  ~BackgroundWriter();

  void write(std::string path, std::vector<uint8_t> bytes);

  struct Report {
    uint64_t written = 0, dropped = 0;
    std::vector<std::string> errors;  // "path: what"
  };
  // What happened since the last take().
  Report take();
  // Blocks until nothing waits or is being written (tests, a final frame at shutdown).
  void flush();

 private:
  void run();
  struct Job {
    std::string path;
    std::vector<uint8_t> bytes;
  };
  size_t max_queued_;
  std::function<void(const std::string&)> after_write_;
  std::mutex m_;
  std::condition_variable cv_, idle_;
  std::deque<Job> queue_;
  bool busy_ = false, stop_ = false;
  Report report_;
  std::thread thread_;
};

}  // namespace helimap::io
