// Errors as values: bad input and environment failures travel as Error, never as exceptions
// across module boundaries. Only server/http maps an Error's code to an HTTP status.
#pragma once

#include <string>
#include <utility>
#include <variant>

namespace penumbra {

struct Error {
  // Stable machine-readable code, e.g. "invalid_value", "unknown_field", "device_unavailable".
  std::string code;
  // A sentence a user can act on: what was wrong and what is allowed.
  std::string message;
  // JSON pointer-like path of the offending field ("light.direction"), empty if none.
  std::string field;
};

template <class T>
class [[nodiscard]] Result {
 public:
  Result(T value) : state_(std::move(value)) {}
  Result(Error error) : state_(std::move(error)) {}

  bool ok() const { return state_.index() == 0; }
  explicit operator bool() const { return ok(); }
  T& value() & { return std::get<0>(state_); }
  const T& value() const& { return std::get<0>(state_); }
  T&& value() && { return std::get<0>(std::move(state_)); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  const Error& error() const { return std::get<1>(state_); }

 private:
  std::variant<T, Error> state_;
};

// For operations that produce nothing but can fail.
struct Ok {};
using Status = Result<Ok>;

}  // namespace penumbra
