// Kokkos' command-line options across the Kokkos versions the project builds against. The thread count is
// --kokkos-threads=N in Kokkos 3.4 and --kokkos-num-threads=N from Kokkos 3.7 on, where the old name is
// deprecated (a warning at every start, and Kokkos 4 may drop it). The program, the tests and the benchmarks
// accept both names and hand Kokkos the one it knows.
#pragma once

#include <string>
#include <vector>

namespace sph {

// The thread option's name for the Kokkos this build uses.
const char* kokkos_threads_option();

// argv with every --kokkos-threads=N / --kokkos-num-threads=N spelled as kokkos_threads_option() (the other
// arguments as they are). The strings live in the object; argv() gives the array Kokkos::initialize takes.
class KokkosArguments {
 public:
  // default_threads > 0: that thread count when the arguments give none.
  KokkosArguments(int argc, char* argv[], int default_threads = 0);
  int& argc() { return argc_; }
  char** argv() { return pointers_.data(); }

 private:
  std::vector<std::string> strings_;
  std::vector<char*> pointers_;
  int argc_ = 0;
};

}  // namespace sph
