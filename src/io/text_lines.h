#pragma once
// Line-oriented tokenising for the text formats (OFF, OBJ, raw text): one line at a time,
// '#' comments removed, blank lines skipped, tokens as views into the line.

#include <string>
#include <string_view>
#include <vector>

#include "metro/io/input_file.h"

namespace metro::detail {

class TextLines {
public:
  explicit TextLines(InputFile& in, char comment = '#') : in_(in), comment_(comment) {}

  // Reads the next line that holds a token; false at the end of the file.
  bool next() {
    for (;;) {
      if (!in_.read_line(line_)) return false;
      ++line_no_;
      if (comment_) {
        std::size_t c = line_.find(comment_);
        if (c != std::string::npos) line_.resize(c);
      }
      split();
      if (!tokens_.empty()) return true;
    }
  }

  const std::vector<std::string_view>& tokens() const { return tokens_; }
  std::size_t size() const { return tokens_.size(); }
  std::string_view operator[](std::size_t i) const { return tokens_[i]; }
  std::uint64_t line() const { return line_no_; }

  [[noreturn]] void fail(const std::string& what) const {
    throw parse_error_at_line(in_.path(), line_no_, what);
  }
  // At the end of the file: the error names the last line.
  [[noreturn]] void fail_eof(const std::string& what) const {
    throw parse_error_at_line(in_.path(), line_no_ + 1, what);
  }

  double number(std::size_t i, const char* what) const {
    double v;
    if (i >= tokens_.size()) fail(std::string("missing ") + what);
    if (!parse_double(tokens_[i], v))
      fail(std::string("expected a number for ") + what + ", found \"" + std::string(tokens_[i].substr(0, 40)) + "\"");
    return v;
  }
  std::int64_t integer(std::size_t i, const char* what) const {
    std::int64_t v;
    if (i >= tokens_.size()) fail(std::string("missing ") + what);
    if (!parse_int64(tokens_[i], v))
      fail(std::string("expected an integer for ") + what + ", found \"" + std::string(tokens_[i].substr(0, 40)) + "\"");
    return v;
  }

private:
  void split() {
    tokens_.clear();
    const char* s = line_.data();
    std::size_t n = line_.size(), i = 0;
    while (i < n) {
      while (i < n && (s[i] == ' ' || s[i] == '\t' || s[i] == '\r' || s[i] == '\f' || s[i] == '\v')) ++i;
      std::size_t j = i;
      while (j < n && !(s[j] == ' ' || s[j] == '\t' || s[j] == '\r' || s[j] == '\f' || s[j] == '\v')) ++j;
      if (j > i) tokens_.emplace_back(s + i, j - i);
      i = j;
    }
  }

  InputFile& in_;
  char comment_;
  std::string line_;
  std::vector<std::string_view> tokens_;
  std::uint64_t line_no_ = 0;
};

}  // namespace metro::detail
