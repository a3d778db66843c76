// The loaders that read a path get the fuzzer's bytes through a file in
// /dev/shm (one per process).
#pragma once

#include <unistd.h>

#include <cstdio>
#include <string>

inline std::string fuzzFile(const uint8_t* data, size_t size, const char* ext) {
  static const std::string path = "/dev/shm/helimap_fuzz_" + std::to_string(::getpid()) + ext;
  FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) return path;
  std::fwrite(data, 1, size, f);
  std::fclose(f);
  return path;
}
