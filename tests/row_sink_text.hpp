// A sim::RowSink that keeps the rows as CSV-like text (header, then one line
// per row with its state), for tests that compare whole runs bit for bit.
#pragma once

#include <string>
#include <vector>

#include "sim/outputs.hpp"  // sim::AppendNumber
#include "sim/runner.hpp"

namespace testsupport {

class StringSink : public sim::RowSink {
 public:
  void Header(const std::vector<std::string>& c) override {
    for (const auto& s : c) text += s + ",";
    text += "\n";
  }
  void Row(const double* v, int n, const char* state) override {
    for (int i = 0; i < n; ++i) sim::AppendNumber(&text, v[i]), text += ',';
    text += state;
    text += '\n';
  }
  std::string text;
};

}  // namespace testsupport
