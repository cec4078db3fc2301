// One option check for the options structs' Check() functions.
//
// A field's range is stated once, as the Limits in its Visit field table; CheckLimits(options)
// applies those limits to a struct built in code (the YAML reader applies them to a job file), so
// Check() = CheckLimits(*this) + Require(...) for what a table cannot say (cross-field
// constraints, a bound tighter than the table's). Keys are relative to the struct being checked;
// a parent adds its section with CheckUnder (options.h), e.g. "filters." + "ransac.p_good".
#pragma once

#include <fmt/format.h>

#include <cmath>
#include <string>
#include <type_traits>

#include "pipeline/config/options.h"
#include "pipeline/core/error.h"

namespace recon {

// Throws ConfigError("must be <requirement>, got <value>", key) unless ok.
template <class T> void Require(bool ok, const std::string& key, const std::string& requirement, const T& value) {
  if (!ok) throw ConfigError(fmt::format("must be {}, got {}", requirement, value), key);
}

inline bool WithinLimits(double v, const Limits& lim) {
  return !(v < lim.min || (lim.min_open && v <= lim.min) || v > lim.max) && !std::isnan(v);
}

// Visitor: every number within its Limits, every string among its choices (keys under prefix).
class LimitChecker {
 public:
  explicit LimitChecker(std::string prefix) : prefix_(std::move(prefix)) {}
  template <class T> void operator()(const char* key, T& value, const char*, const char*, const Limits& lim = {}) {
    if constexpr (std::is_arithmetic<T>::value && !std::is_same<T, bool>::value) {
      Require(WithinLimits(static_cast<double>(value), lim), KeyPath(prefix_, key), lim.Describe(), value);
    } else if constexpr (std::is_same<T, std::string>::value) {
      if (lim.choices.empty()) return;
      for (const auto& c : lim.choices)
        if (c == value) return;
      Require(false, KeyPath(prefix_, key), lim.Describe(), "'" + value + "'");
    }
  }
  template <class E>
  void operator()(const char*, E&, const char*, const char*, const Choices<E>&) {}  // an enum is always valid
  template <class S> void Section(const char* key, S& sub, const char*) {
    LimitChecker c(KeyPath(prefix_, key));
    Visit(c, sub);
  }

 private:
  std::string prefix_;
};

// Throws ConfigError naming the first field (relative key) outside the Limits of its field table.
template <class S> void CheckLimits(S options) {
  LimitChecker c("");
  Visit(c, options);
}

}  // namespace recon
