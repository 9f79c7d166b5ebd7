// Typed fields of JSON that comes from files (configs in checkpoints, tuning files, bundles).
// nlohmann's get<int>() on 2e203, or get<size_t>() on -1, is undefined behaviour, and so is
// narrowing 1e300 to float, so a value is checked against its type's range before it converts.
#pragma once

#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <type_traits>
#include <vector>

#include "runtime/error.h"

namespace coamd::io {
namespace detail {

template <class T>
struct is_vector : std::false_type {};
template <class U>
struct is_vector<std::vector<U>> : std::true_type {};

// Whether v converts to T with a defined, exact-range result.
template <class T>
bool json_fits(const nlohmann::json& v) {
  if constexpr (std::is_same_v<T, bool>) {
    return v.is_boolean();
  } else if constexpr (std::is_integral_v<T>) {
    using limits = std::numeric_limits<T>;
    if (v.is_number_unsigned()) return v.get<uint64_t>() <= static_cast<uint64_t>(limits::max());
    if (!v.is_number_integer()) return false;  // a float, even 2.0, is not an integer field
    const int64_t x = v.get<int64_t>();
    return x < 0 ? limits::is_signed && x >= static_cast<int64_t>(limits::min())
                 : static_cast<uint64_t>(x) <= static_cast<uint64_t>(limits::max());
  } else if constexpr (std::is_floating_point_v<T>) {
    if (!v.is_number()) return false;
    const double x = v.get<double>(), max = static_cast<double>(std::numeric_limits<T>::max());
    return x >= -max && x <= max;  // false for NaN and infinities too
  } else if constexpr (std::is_same_v<T, std::string>) {
    return v.is_string();
  } else {
    static_assert(is_vector<T>::value, "json_field reads bool, integers, floats, strings and vectors of them");
    if (!v.is_array()) return false;
    for (const auto& e : v)
      if (!json_fits<typename T::value_type>(e)) return false;
    return true;
  }
}

template <class T>
std::string json_kind() {
  if constexpr (std::is_same_v<T, bool>) {
    return "true or false";
  } else if constexpr (std::is_integral_v<T>) {
    return "an integer in [" + std::to_string(std::numeric_limits<T>::min()) + ", " +
           std::to_string(std::numeric_limits<T>::max()) + "]";
  } else if constexpr (std::is_floating_point_v<T>) {
    return std::string("a finite number in the range of ") + (sizeof(T) == sizeof(float) ? "float" : "double");
  } else if constexpr (std::is_same_v<T, std::string>) {
    return "a string";
  } else {
    return "an array of " + json_kind<typename T::value_type>() + " each";
  }
}

}  // namespace detail

// The value at `key` of object j as T; Status::format_error naming `what`, the key and the value
// when it is absent, of another JSON type, fractional where T is an integer, or out of T's range.
template <class T>
T json_field(const nlohmann::json& j, const std::string& key, const std::string& what) {
  const bool present = j.is_object() && j.contains(key);
  if (!present || !detail::json_fits<T>(j.at(key))) {
    std::string shown = present ? j.at(key).dump() : "missing";
    if (shown.size() > 80) shown = shown.substr(0, 80) + "...";
    fail(Status::format_error, what + ": \"" + key + "\" is " + shown + ", not " + detail::json_kind<T>());
  }
  return j.at(key).get<T>();
}

// json_field, or `fallback` when the key is absent (a config written before the key existed).
template <class T>
T json_field(const nlohmann::json& j, const std::string& key, const T& fallback, const std::string& what) {
  return j.is_object() && j.contains(key) ? json_field<T>(j, key, what) : fallback;
}

}  // namespace coamd::io
