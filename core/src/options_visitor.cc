#include "mrio/core/options_visitor.h"

#include <cmath>
#include <cstdio>

namespace mrio {

std::string jsonEscape(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\t':
        out += "\\t";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof(buf), "\\u%04x", c);
          out += buf;
        } else {
          out += c;
        }
    }
  }
  return out + "\"";
}

std::string jsonNumber(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.10g", v);
  return buf;
}

void JsonEchoVisitor::emit(const char* key, const std::string& json_value) {
  if (!body_.empty()) body_ += ", ";
  body_ += jsonEscape(key) + ": " + json_value;
}
void JsonEchoVisitor::field(const char* key, double& value) { emit(key, jsonNumber(value)); }
void JsonEchoVisitor::field(const char* key, int& value) { emit(key, std::to_string(value)); }
void JsonEchoVisitor::field(const char* key, bool& value) { emit(key, value ? "true" : "false"); }
void JsonEchoVisitor::field(const char* key, std::string& value) { emit(key, jsonEscape(value)); }
void JsonEchoVisitor::field(const char* key, Eigen::Vector3d& v) {
  emit(key, "[" + jsonNumber(v.x()) + ", " + jsonNumber(v.y()) + ", " + jsonNumber(v.z()) + "]");
}
void JsonEchoVisitor::choice(const char* key, std::string& value, const std::vector<std::string>&) {
  emit(key, jsonEscape(value));
}
void JsonEchoVisitor::section(const char* key, const std::function<void(OptionsVisitor&)>& body) {
  JsonEchoVisitor child;
  body(child);
  emit(key, child.str());
}

}  // namespace mrio
