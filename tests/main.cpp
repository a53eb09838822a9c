// The one GoogleTest main of the suite: Kokkos is initialised once for all tests.
//
//   sphshear_tests [--kokkos-threads=N] [--backend=NAME] [GoogleTest flags]
//
// --backend=NAME runs only the typed tests whose type parameter names that execution space (e.g. OpenMP:
// Kokkos::OpenMP), less those that --gtest_filter's negative patterns exclude: the suite's run with two
// threads (tests/CMakeLists.txt) selects its tests by backend this way.
#include <cstring>
#include <string>
#include <vector>

#include <Kokkos_Core.hpp>
#include <gtest/gtest.h>

#include "app/kokkos_args.hpp"

namespace {

// Removes --backend=NAME from the arguments and returns NAME ("" if absent).
std::string take_backend(int& argc, char** argv) {
  std::string backend;
  int out = 0;
  for (int i = 0; i < argc; ++i) {
    if (std::strncmp(argv[i], "--backend=", 10) == 0)
      backend = argv[i] + 10;
    else
      argv[out++] = argv[i];
  }
  argc = out;
  return backend;
}

// The filter that runs the typed tests of `backend` and keeps the negative patterns of `filter`.
std::string backend_filter(const std::string& backend, const std::string& filter) {
  std::string positive;
  const ::testing::UnitTest& unit = *::testing::UnitTest::GetInstance();
  for (int s = 0; s < unit.total_test_suite_count(); ++s) {
    const ::testing::TestSuite& suite = *unit.GetTestSuite(s);
    const char* param = suite.type_param();
    if (!param || std::string(param).find(backend) == std::string::npos) continue;
    for (int t = 0; t < suite.total_test_count(); ++t)
      positive += (positive.empty() ? "" : ":") + std::string(suite.name()) + "." + suite.GetTestInfo(t)->name();
  }
  if (positive.empty()) positive = "NoTestOfThisBackend.None";
  const std::size_t minus = filter.find('-');
  return minus == std::string::npos ? positive : positive + filter.substr(minus);
}

}  // namespace

int main(int argc, char* argv[]) {
  const std::string backend = take_backend(argc, argv);
  sph::KokkosArguments args(argc, argv);  // --kokkos-threads=N or --kokkos-num-threads=N, on any Kokkos
  Kokkos::ScopeGuard guard(args.argc(), args.argv());
  ::testing::InitGoogleTest(&args.argc(), args.argv());
  if (!backend.empty()) GTEST_FLAG_SET(filter, backend_filter(backend, GTEST_FLAG_GET(filter)));
  return RUN_ALL_TESTS();
}
