// The pair model of the input's names (fluid.kernel, fluid.viscosity): host code that turns the names into
// the compile-time types of the registry (kernels/pair_model.hpp), once per launch site of the engine.
#pragma once

#include <stdexcept>
#include <string>

#include "pair_model.hpp"

namespace sph {

namespace detail {
template <class F>
bool dispatch_name(const std::string&, F&&, TypeList<>) {
  return false;
}
template <class F, class T, class... Rest>
bool dispatch_name(const std::string& name, F&& f, TypeList<T, Rest...>) {
  if (name == T::name) {
    f(T{});
    return true;
  }
  return dispatch_name(name, f, TypeList<Rest...>{});
}
template <class... T>
std::string names_of(TypeList<T...>) {
  std::string out;
  ((out += (out.empty() ? "" : ", ") + std::string(T::name)), ...);
  return out;
}
}  // namespace detail

// The names of the registered choices, "a, b, ..." (error messages, tests).
inline std::string kernel_function_names() { return detail::names_of(KernelFunctions{}); }
inline std::string viscosity_model_names() { return detail::names_of(ViscosityModels{}); }

// f(PairModel<K, V>{}) for the kernel function and viscosity model of these names; std::invalid_argument
// for a name that is not registered.
template <class F>
void with_pair_model(const std::string& kernel, const std::string& viscosity, F&& f) {
  bool viscosity_found = false;
  const bool kernel_found = detail::dispatch_name(
      kernel,
      [&](auto k) {
        viscosity_found = detail::dispatch_name(
            viscosity, [&](auto v) { f(PairModel<decltype(k), decltype(v)>{}); }, ViscosityModels{});
      },
      KernelFunctions{});
  if (!kernel_found)
    throw std::invalid_argument("fluid.kernel = \"" + kernel + "\" is not a kernel function of this build (" +
                                kernel_function_names() + ")");
  if (!viscosity_found)
    throw std::invalid_argument("fluid.viscosity = \"" + viscosity + "\" is not a viscosity model of this build (" +
                                viscosity_model_names() + ")");
}

}  // namespace sph
