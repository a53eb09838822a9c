// An environment variable set for the lifetime of an object (and restored after), for tests of the engine's
// environment switches (SPHSHEAR_PAIR_GEOMETRY, SPHSHEAR_ROW_BLOCKS, ...).
#pragma once

#include <cstdlib>
#include <string>

namespace sph::test {

class ScopedEnv {
 public:
  ScopedEnv(const char* name, const char* value) : name_(name) {
    const char* old = std::getenv(name);
    had_ = old != nullptr;
    if (had_) old_ = old;
    ::setenv(name, value, 1);
  }
  ~ScopedEnv() {
    if (had_)
      ::setenv(name_.c_str(), old_.c_str(), 1);
    else
      ::unsetenv(name_.c_str());
  }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;

 private:
  std::string name_, old_;
  bool had_ = false;
};

}  // namespace sph::test
