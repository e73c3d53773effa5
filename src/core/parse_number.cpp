#include "metro/core/parse_number.h"

#include <charconv>

namespace metro {

namespace {
std::string_view strip_plus(std::string_view t) {
  if (t.size() > 1 && t[0] == '+') t.remove_prefix(1);
  return t;
}
}  // namespace

bool parse_double(std::string_view t, double& value) {
  t = strip_plus(t);
  if (t.empty()) return false;
  auto r = std::from_chars(t.data(), t.data() + t.size(), value);
  return r.ec == std::errc() && r.ptr == t.data() + t.size();
}

bool parse_int64(std::string_view t, std::int64_t& value) {
  t = strip_plus(t);
  if (t.empty()) return false;
  auto r = std::from_chars(t.data(), t.data() + t.size(), value);
  return r.ec == std::errc() && r.ptr == t.data() + t.size();
}

bool parse_uint64(std::string_view t, std::uint64_t& value) {
  t = strip_plus(t);
  if (t.empty() || t[0] == '-') return false;
  auto r = std::from_chars(t.data(), t.data() + t.size(), value);
  return r.ec == std::errc() && r.ptr == t.data() + t.size();
}

}  // namespace metro
