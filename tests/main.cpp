// The one GoogleTest main of the suite: Kokkos is initialised once for all tests.
#include <Kokkos_Core.hpp>
#include <gtest/gtest.h>

#include "app/kokkos_args.hpp"

int main(int argc, char* argv[]) {
  sph::KokkosArguments args(argc, argv);  // --kokkos-threads=N or --kokkos-num-threads=N, on any Kokkos
  Kokkos::ScopeGuard guard(args.argc(), args.argv());
  ::testing::InitGoogleTest(&args.argc(), args.argv());
  return RUN_ALL_TESTS();
}
