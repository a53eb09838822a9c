#include "app/kokkos_args.hpp"

#include <Kokkos_Core.hpp>

namespace sph {

const char* kokkos_threads_option() {
#if KOKKOS_VERSION >= 30700
  return "--kokkos-num-threads";
#else
  return "--kokkos-threads";
#endif
}

KokkosArguments::KokkosArguments(int argc, char* argv[], int default_threads) {
  const std::string wanted = kokkos_threads_option();
  bool threads = false;
  for (int k = 0; k < argc; ++k) {
    std::string a = argv[k];
    for (const std::string name : {"--kokkos-threads=", "--kokkos-num-threads="})
      if (k > 0 && a.rfind(name, 0) == 0) {
        a = wanted + "=" + a.substr(name.size());
        threads = true;
        break;
      }
    strings_.push_back(a);
  }
  if (default_threads > 0 && !threads) strings_.push_back(wanted + "=" + std::to_string(default_threads));
  for (std::string& s : strings_) pointers_.push_back(s.data());
  pointers_.push_back(nullptr);
  argc_ = static_cast<int>(strings_.size());
}

}  // namespace sph
