// One custom reducer for any plain value type that knows how to combine itself: Value must be default
// constructible as the identity and have `KOKKOS_INLINE_FUNCTION void join(const Value&)`. Builds with
// Kokkos 3.4 and 4.x.
#pragma once

#include <Kokkos_Core.hpp>

namespace sph {

template <class Value, class Space>
struct JoinReducer {
  using reducer = JoinReducer<Value, Space>;
  using value_type = Value;
  using result_view_type = Kokkos::View<value_type, Space, Kokkos::MemoryUnmanaged>;

  KOKKOS_INLINE_FUNCTION explicit JoinReducer(value_type& value) : m_value(&value) {}
  KOKKOS_INLINE_FUNCTION void join(value_type& dest, const value_type& src) const { dest.join(src); }
#if KOKKOS_VERSION < 40000
  // Kokkos 3.x joins through volatile references on some paths; the values live in thread-private scratch,
  // so dropping the qualifier is safe. Kokkos 4.x uses only the join above.
  KOKKOS_INLINE_FUNCTION void join(volatile value_type& dest, const volatile value_type& src) const {
    join(const_cast<value_type&>(dest), const_cast<const value_type&>(src));
  }
#endif
  KOKKOS_INLINE_FUNCTION void init(value_type& v) const { v = value_type(); }
  KOKKOS_INLINE_FUNCTION value_type& reference() const { return *m_value.data(); }
  KOKKOS_INLINE_FUNCTION result_view_type view() const { return m_value; }
  KOKKOS_INLINE_FUNCTION bool references_scalar() const { return true; }

 private:
  result_view_type m_value;
};

}  // namespace sph
