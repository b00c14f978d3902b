// The messages' spelling of JSON values and field paths, and the text pre-pass (json_text.h).
#include "json_text.h"

#include <charconv>
#include <cmath>
#include <nlohmann/json.hpp>
#include <set>
#include <vector>

#include "penumbra/protocol/json_parse.h"

namespace penumbra::protocol::detail {
namespace {

using nlohmann::json;

// nlohmann keeps the last of two equal keys without a word; this pass finds them (and syntax
// errors, with their byte offset) before the document is built.
class TextChecker final : public nlohmann::json_sax<json> {
 public:
  explicit TextChecker(std::string_view what) : what_(what) {}
  std::optional<Error> error;

  bool null() override { return count_element(); }
  bool boolean(bool) override { return count_element(); }
  bool number_integer(number_integer_t) override { return count_element(); }
  bool number_unsigned(number_unsigned_t) override { return count_element(); }
  bool number_float(number_float_t, const string_t&) override { return count_element(); }
  bool string(string_t&) override { return count_element(); }
  bool binary(binary_t&) override { return count_element(); }
  bool start_object(std::size_t) override {
    count_element();
    frames_.push_back({true});
    return true;
  }
  bool key(string_t& key) override {
    Frame& frame = frames_.back();
    if (!frame.keys.insert(key).second) {
      const std::string field = child(path(frames_.size() - 1), key);
      error =
          Error{"malformed_json", field + " appears more than once; give each field once", field};
      return false;
    }
    frame.key = key;
    return true;
  }
  bool end_object() override { return pop(); }
  bool start_array(std::size_t) override {
    count_element();
    frames_.push_back({false});
    return true;
  }
  bool end_array() override { return pop(); }
  // Syntax errors, and numbers beyond a double's range (nlohmann's out_of_range 406, which
  // json::parse throws as another exception than its parse_error).
  bool parse_error(std::size_t byte, const std::string&, const json::exception& e) override {
    std::string detail = e.what();
    // Drop nlohmann's "[json.exception.parse_error.101] " prefix; the rest is for people.
    if (const auto end = detail.find("] "); detail.starts_with("[") && end != std::string::npos) {
      detail.erase(0, end + 2);
    }
    // nlohmann quotes the bytes it read, which may be broken UTF-8; the message must stay
    // printable and encodable as JSON.
    for (char& c : detail) {
      if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) > 0x7e) c = '?';
    }
    error =
        Error{"malformed_json",
              what_ + " is not valid JSON (at byte " + std::to_string(byte) + "): " + detail, ""};
    return false;
  }

 private:
  std::string what_;
  struct Frame {
    bool is_object;
    std::set<std::string> keys;  // objects: keys seen so far
    std::string key;             // objects: the current key
    std::size_t count = 0;       // arrays: elements seen so far
  };

  bool count_element() {
    if (!frames_.empty() && !frames_.back().is_object) ++frames_.back().count;
    return true;
  }
  bool pop() {
    frames_.pop_back();
    return true;
  }
  // The dotted path of the value being read in frames_[0, depth).
  std::string path(std::size_t depth) const {
    std::string text;
    for (std::size_t i = 0; i < depth; ++i) {
      const Frame& frame = frames_[i];
      text = frame.is_object ? child(text, frame.key) : element(text, frame.count - 1);
    }
    return text;
  }

  std::vector<Frame> frames_;
};

}  // namespace

std::string format_number(double value) {
  if (std::isnan(value)) return "NaN";
  if (std::isinf(value)) return value > 0 ? "Infinity" : "-Infinity";
  if (value == std::trunc(value) && std::abs(value) < 1e15) {
    return std::to_string(static_cast<long long>(value));
  }
  char text[32];
  const auto [end, ec] = std::to_chars(text, text + sizeof text, value);
  return std::string(text, end);
}

std::string describe(const json& value) {
  switch (value.type()) {
    case json::value_t::string: {
      std::string text = value.get_ref<const std::string&>();
      const bool long_text = text.size() > 40;
      if (long_text) text.resize(40);
      return json(text).dump(-1, ' ', false, json::error_handler_t::replace) +
             (long_text ? "..." : "");
    }
    case json::value_t::boolean:
      return value.get<bool>() ? "true" : "false";
    case json::value_t::null:
      return "null";
    case json::value_t::object:
      return "an object";
    case json::value_t::array:
      return "an array of " + std::to_string(value.size()) + " entries";
    case json::value_t::number_integer:
    case json::value_t::number_unsigned:
      return value.dump();
    case json::value_t::number_float:
      return format_number(value.get<double>());
    default:
      return "an unsupported value";
  }
}

std::string child(std::string_view parent, std::string_view key) {
  return parent.empty() ? std::string(key) : std::string(parent) + "." + std::string(key);
}

std::string element(std::string_view parent, std::size_t index) {
  return std::string(parent) + "[" + std::to_string(index) + "]";
}

}  // namespace penumbra::protocol::detail

namespace penumbra::protocol {

using nlohmann::json;

Result<json> parse_json_text(std::string_view text, std::string_view what) {
  const std::string name(what);
  try {
    detail::TextChecker checker(name);
    if (!json::sax_parse(text, &checker) || checker.error) {
      if (checker.error) return *checker.error;
      return Error{"malformed_json", name + " is not valid JSON", ""};
    }
    return json::parse(text);
  } catch (const json::exception& e) {
    // Not expected once the checker passed; still bad input, not a failure of the daemon.
    return Error{"malformed_json", name + " is not valid JSON: " + e.what(), ""};
  } catch (const std::bad_alloc&) {
    return Error{"malformed_json", name + " is too large to read", ""};
  }
}

}  // namespace penumbra::protocol
