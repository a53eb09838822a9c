// The pair model of a run: its kernel function (fluid.kernel) and its viscosity model (fluid.viscosity), as
// compile-time types of the pair kernels (kernels/density.hpp, forces.hpp, stress.hpp). The registry below
// lists the choices; a new kernel function or viscosity model is one header (with the interface of
// CubicSpline or ClearyViscosity and a `name`) and one entry in its list. The host turns the input's names
// into these types (src/engine/pair_model_names.hpp); config validates the names (src/io/config.cpp), and a
// test holds the two lists equal (PairModels.RegistryNamesAreTheInputChoices).
#pragma once

#include "cubic_spline.hpp"
#include "viscosity.hpp"
#include "wendland_c2.hpp"

namespace sph {

template <class KernelFunction, class ViscosityModel>
struct PairModel {
  using Kernel = KernelFunction;
  using Viscosity = ViscosityModel;
};

// The paper's model, the default of the input.
using DefaultPairModel = PairModel<CubicSpline, ClearyViscosity>;

template <class... T>
struct TypeList {};

// The registry.
using KernelFunctions = TypeList<CubicSpline, WendlandC2>;
using ViscosityModels = TypeList<ClearyViscosity, MorrisViscosity>;

}  // namespace sph
