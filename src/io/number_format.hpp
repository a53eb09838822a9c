// Numbers with their standard errors, as tables print them: the error to two significant digits and the value
// rounded to the same decimal place ("0.05409 ± 0.00073"), so that no digit is shown that the error makes
// meaningless. No Kokkos header (the host-only sources use it).
#pragma once

#include <algorithm>
#include <cmath>
#include <string>

#include <fmt/format.h>

namespace sph {

// The value's text, rounded to the second significant digit of `error`. With an error that is not a finite
// number > 0 (unknown, or exactly 0), `fallback_digits` significant digits.
inline std::string rounded_to_error(double value, double error, int fallback_digits = 6) {
  if (!std::isfinite(value)) return fmt::format("{}", value);
  if (!(std::isfinite(error) && error > 0)) return fmt::format("{:.{}g}", value, fallback_digits);
  const int err_exp = static_cast<int>(std::floor(std::log10(error)));
  const int last = err_exp - 1;  // the decimal place of the error's second digit
  if (value == 0.0 || std::fabs(value) < error) {
    // The value is below its error: shown at the error's decimal place (fixed while that stays readable).
    if (last >= -6 && last <= 0) return fmt::format("{:.{}f}", value, -last);
    return fmt::format("{:.2g}", value);
  }
  const int val_exp = static_cast<int>(std::floor(std::log10(std::fabs(value))));
  if (val_exp < -6 || val_exp > 9) {
    // Scientific, with the mantissa's digits down to the error's second digit (trailing zeros kept).
    const int digits = std::clamp(val_exp - last + 1, 1, 17);
    return fmt::format("{:.{}e}", value, digits - 1);
  }
  if (last >= 0) {  // an error of 10 or more: the value rounded to tens, hundreds, ...
    const double unit = std::pow(10.0, last);
    return fmt::format("{:.0f}", std::round(value / unit) * unit);
  }
  return fmt::format("{:.{}f}", value, -last);
}

// The error to two significant digits, written like its value ("0.00073", "0.00020", "1200"; "4.1e-11" beyond
// 1e-6 .. 1e10); "?" when it is not a finite number >= 0.
inline std::string error_text(double error) {
  if (!(std::isfinite(error) && error >= 0)) return "?";
  if (error == 0.0) return "0";
  const int exp = static_cast<int>(std::floor(std::log10(error)));
  const int last = exp - 1;
  if (exp < -6 || exp > 9) return fmt::format("{:.1e}", error);
  if (last >= 0) {
    const double unit = std::pow(10.0, last);
    return fmt::format("{:.0f}", std::round(error / unit) * unit);
  }
  return fmt::format("{:.{}f}", error, -last);
}

// "0.05409 ± 0.00073".
inline std::string with_error(double value, double error) {
  return rounded_to_error(value, error) + " ± " + error_text(error);
}

}  // namespace sph
