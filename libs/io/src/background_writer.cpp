#include "helimap/io/background_writer.hpp"

#include "helimap/io/files.hpp"

#include <utility>

namespace helimap::io {

BackgroundWriter::BackgroundWriter(size_t max_queued, std::function<void(const std::string&)> after_write)
    : max_queued_(max_queued == 0 ? 1 : max_queued), after_write_(std::move(after_write)), thread_([this] { run(); }) {}

BackgroundWriter::~BackgroundWriter() {
  {
    std::lock_guard<std::mutex> l(m_);
    stop_ = true;
  }
  cv_.notify_all();
  thread_.join();
}

void BackgroundWriter::write(std::string path, std::vector<uint8_t> bytes) {
  {
    std::lock_guard<std::mutex> l(m_);
    if (queue_.size() >= max_queued_) {
      queue_.pop_front();
      ++report_.dropped;
    }
    queue_.push_back({std::move(path), std::move(bytes)});
  }
  cv_.notify_one();
}

BackgroundWriter::Report BackgroundWriter::take() {
  std::lock_guard<std::mutex> l(m_);
  Report r = std::move(report_);
  report_ = {};
  return r;
}

void BackgroundWriter::flush() {
  std::unique_lock<std::mutex> l(m_);
  idle_.wait(l, [this] { return queue_.empty() && !busy_; });
}

void BackgroundWriter::run() {
  std::unique_lock<std::mutex> l(m_);
  for (;;) {
    cv_.wait(l, [this] { return stop_ || !queue_.empty(); });
    if (queue_.empty()) {
      if (stop_) return;  // everything that waited is written
      continue;
    }
    Job job = std::move(queue_.front());
    queue_.pop_front();
    busy_ = true;
    l.unlock();
    std::string error;
    try {
      atomicWriteFile(job.path, job.bytes);
      if (after_write_) after_write_(job.path);
    } catch (const std::exception& e) {
      error = job.path + ": " + e.what();
    }
    l.lock();
    busy_ = false;
    if (error.empty())
      ++report_.written;
    else
      report_.errors.push_back(std::move(error));
    if (queue_.empty()) idle_.notify_all();
  }
}

}  // namespace helimap::io
