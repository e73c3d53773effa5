#pragma once
// A small streaming JSON writer. Doubles are written in their shortest round-trip form
// (std::to_chars), so a value read back is the same bits; non-finite values become null.

#include <cstdint>
#include <string>
#include <vector>

namespace metro {

class JsonWriter {
public:
  // Appends to `out`. indent 0 writes everything on one line.
  explicit JsonWriter(std::string& out, int indent = 2) : out_(out), indent_(indent) {}

  JsonWriter& begin_object();
  JsonWriter& end_object();
  JsonWriter& begin_array();
  JsonWriter& end_array();
  JsonWriter& key(const std::string& k);
  JsonWriter& value(double v);
  JsonWriter& value(std::uint64_t v);
  JsonWriter& value(std::int64_t v);
  JsonWriter& value(int v) { return value(static_cast<std::int64_t>(v)); }
  JsonWriter& value(bool v);
  JsonWriter& value(const std::string& v);
  JsonWriter& value(const char* v) { return value(std::string(v)); }
  JsonWriter& null();
  // Inserts already-formatted JSON as a value.
  JsonWriter& raw(const std::string& json);

  template <class T>
  JsonWriter& field(const std::string& k, const T& v) {
    key(k);
    return value(v);
  }

private:
  void before_value();
  void newline();

  std::string& out_;
  int indent_;
  struct Level {
    bool object;
    bool empty;
  };
  std::vector<Level> stack_;
  bool after_key_ = false;
};

// The shortest decimal that reads back as `v` ("null" if not finite).
std::string format_double(double v);
// `s` with JSON string escapes, without the quotes.
std::string json_escape(const std::string& s);

}  // namespace metro
