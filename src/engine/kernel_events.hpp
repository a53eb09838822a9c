// Counts of the Kokkos events that a stretch of host code makes: kernel launches (parallel_for, _reduce,
// _scan), deep copies and fences, through Kokkos' tool callbacks (Kokkos 3.4 and 4.x). While a counter is
// alive it replaces the callbacks of a tool library, if one is loaded; the previous ones come back when it
// ends. One counter at a time.
#pragma once

#include <cstdint>
#include <map>
#include <stdexcept>
#include <string>

#include <Kokkos_Core.hpp>

namespace sph {

struct KernelEvents {
  std::int64_t launches = 0, copies = 0, fences = 0;
  std::map<std::string, std::int64_t> by_name;  // launches and fences by their label, copies as "copy <dst> <- <src>"
};

class KernelEventCounter {
 public:
  KernelEventCounter() {
    if (current()) throw std::logic_error("KernelEventCounter: another counter is alive");
    saved_ = Kokkos::Tools::Experimental::get_callbacks();
    current() = &events_;
    Kokkos::Tools::Experimental::EventSet set = saved_;
    set.begin_parallel_for = &on_launch;
    set.begin_parallel_reduce = &on_launch;
    set.begin_parallel_scan = &on_launch;
    set.end_parallel_for = &on_end;
    set.end_parallel_reduce = &on_end;
    set.end_parallel_scan = &on_end;
    set.begin_deep_copy = &on_copy;
    set.end_deep_copy = &on_end_copy;
    set.begin_fence = &on_fence;
    set.end_fence = &on_end;
    Kokkos::Tools::Experimental::set_callbacks(set);
  }
  ~KernelEventCounter() {
    Kokkos::Tools::Experimental::set_callbacks(saved_);
    current() = nullptr;
  }
  KernelEventCounter(const KernelEventCounter&) = delete;
  KernelEventCounter& operator=(const KernelEventCounter&) = delete;

  const KernelEvents& events() const { return events_; }
  void reset() { events_ = KernelEvents{}; }

 private:
  static KernelEvents*& current() {
    static KernelEvents* p = nullptr;
    return p;
  }
  static void on_launch(const char* name, const std::uint32_t, std::uint64_t* id) {
    ++current()->launches;
    ++current()->by_name[name ? name : ""];
    *id = 0;
  }
  static void on_end(std::uint64_t) {}
  static void on_copy(Kokkos::Tools::SpaceHandle dst, const char*, const void*, Kokkos::Tools::SpaceHandle src,
                      const char*, const void*, std::uint64_t) {
    ++current()->copies;
    ++current()->by_name[std::string("copy ") + dst.name + " <- " + src.name];
  }
  static void on_end_copy() {}
  static void on_fence(const char* name, const std::uint32_t, std::uint64_t* id) {
    ++current()->fences;
    ++current()->by_name[std::string("fence ") + (name ? name : "")];
    *id = 0;
  }

  Kokkos::Tools::Experimental::EventSet saved_{};
  KernelEvents events_;
};

}  // namespace sph
