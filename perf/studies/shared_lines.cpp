// Study (not part of the build): what a store costs when another core has just read the cache line, and
// what a streamed read costs of lines another core has just written. The row blocks of the half-list
// passes (docs/physics.md §4) cross these two ways at every step; docs/performance.md quotes the figures.
//
//   g++ -O2 -march=native -pthread perf/studies/shared_lines.cpp -o shared_lines
//   ./shared_lines [LINES]          (needs two CPUs; pins the threads to CPUs 0 and 1)
//
// Per round, thread B (CPU 1) reads LINES cache lines of an array, then thread A (CPU 0) writes all of them;
// A's write time is measured. Modes: 0 = B does not read (A's lines stay in its own cache), 1 = B reads
// them first, 2 = B reads them and A writes with streaming (non-temporal) stores. Medians of 20000 rounds.
#include <immintrin.h>
#include <pthread.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <thread>
#include <vector>

namespace {
void pin(int cpu) {
  cpu_set_t s;
  CPU_ZERO(&s);
  CPU_SET(cpu, &s);
  pthread_setaffinity_np(pthread_self(), sizeof(s), &s);
}
// A barrier of two threads that spin.
struct Barrier {
  std::atomic<int> count{0}, generation{0};
  void wait() {
    const int g = generation.load();
    if (count.fetch_add(1) == 1) {
      count.store(0);
      generation.store(g + 1);
    } else {
      while (generation.load() == g) {
      }
    }
  }
};
double ns_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

int main(int argc, char** argv) {
  const int lines = argc > 1 ? std::atoi(argv[1]) : 500;
  const int rounds = 20000;
  double* x = static_cast<double*>(std::aligned_alloc(64, 64 * static_cast<std::size_t>(lines)));
  std::memset(x, 0, 64 * static_cast<std::size_t>(lines));
  for (int mode = 0; mode < 3; ++mode) {
    Barrier bar;
    std::vector<double> write_ns(rounds), read_ns(rounds);
    double sink = 0.0;
    std::thread reader([&] {
      pin(1);
      for (int r = 0; r < rounds; ++r) {
        bar.wait();
        const auto t0 = std::chrono::steady_clock::now();
        if (mode >= 1) {
          double s = 0.0;
          for (int l = 0; l < lines; ++l) s += x[8 * l];
          sink += s;
        }
        read_ns[r] = ns_since(t0);
        bar.wait();
        bar.wait();
      }
    });
    pin(0);
    for (int r = 0; r < rounds; ++r) {
      bar.wait();
      bar.wait();  // the reader reads in between
      const auto t0 = std::chrono::steady_clock::now();
      if (mode == 2) {
        const __m512d v = _mm512_set1_pd(r);
        for (int l = 0; l < lines; ++l) _mm512_stream_pd(x + 8 * l, v);
        _mm_sfence();
      } else {
        for (int l = 0; l < lines; ++l)
          for (int e = 0; e < 8; ++e) x[8 * l + e] = r + e;
      }
      write_ns[r] = ns_since(t0);
      bar.wait();
    }
    reader.join();
    std::sort(write_ns.begin(), write_ns.end());
    std::sort(read_ns.begin(), read_ns.end());
    const char* what[3] = {"not read by the other CPU", "read by the other CPU", "read by the other CPU, streaming stores"};
    std::printf("%d lines, %-40s: write %7.0f ns (%5.1f ns/line)", lines, what[mode], write_ns[rounds / 2],
                write_ns[rounds / 2] / lines);
    if (mode >= 1) std::printf(", the other CPU's read %6.0f ns (%4.1f ns/line)", read_ns[rounds / 2], read_ns[rounds / 2] / lines);
    std::printf("%s\n", sink < 0.0 ? " " : "");
  }
  std::free(x);
}
