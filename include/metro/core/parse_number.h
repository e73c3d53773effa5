#pragma once
// Parsers of text numbers (the readers' tokens, option values, caches). Each accepts the
// whole token or fails; `value` is set on success. A leading '+' is accepted.

#include <cstdint>
#include <string_view>

namespace metro {

bool parse_double(std::string_view token, double& value);
bool parse_int64(std::string_view token, std::int64_t& value);
bool parse_uint64(std::string_view token, std::uint64_t& value);

}  // namespace metro
