#pragma once
// Strict YAML loading: every key must be known, present (unless optional) and well typed.
// Errors throw ConfigError naming the file and the full key path, e.g.
//   "config/x.yaml: key 'stage1.accel_noise': expected a number, got 'abc'".
#include <Eigen/Core>
#include <memory>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

namespace YAML {
class Node;
}

namespace mrio {

class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A view on one YAML mapping. Reading marks keys as used; `finish()` rejects unused keys.
class YamlSection {
 public:
  /// Parses `path`; throws ConfigError naming the file on syntax errors.
  static YamlSection loadFile(const std::string& path);
  static YamlSection loadString(const std::string& text, const std::string& name);
  ~YamlSection();
  YamlSection(YamlSection&&) noexcept;
  YamlSection& operator=(YamlSection&&) noexcept;

  bool has(const std::string& key) const;
  /// Optional keys keep `value` untouched when absent.
  void read(const std::string& key, double& value);
  void read(const std::string& key, int& value);
  void read(const std::string& key, bool& value);
  void read(const std::string& key, std::string& value);
  void read(const std::string& key, Eigen::Vector3d& value);
  void read(const std::string& key, Eigen::Vector4d& value);
  /// Required keys throw when absent.
  template <typename T>
  void require(const std::string& key, T& value) {
    if (!has(key)) fail(key, "is missing");
    read(key, value);
  }
  /// Enumerated string: must be one of `allowed`.
  void readChoice(const std::string& key, std::string& value, const std::vector<std::string>& allowed);
  YamlSection section(const std::string& key);
  std::vector<YamlSection> sequence(const std::string& key);
  /// Throws on every key present that was never read.
  void finish() const;
  [[noreturn]] void fail(const std::string& key, const std::string& what) const;
  const std::string& file() const { return file_; }
  std::string path(const std::string& key) const;

 private:
  YamlSection(std::shared_ptr<void> root, const YAML::Node& node, std::string file, std::string prefix);
  std::shared_ptr<void> keepalive_;
  std::unique_ptr<YAML::Node> node_;
  std::string file_;
  std::string prefix_;
  mutable std::set<std::string> used_;
};

}  // namespace mrio

#include "mrio/core/options_visitor.h"

namespace mrio {

/// Loads visited fields from a YamlSection; absent keys keep their defaults, unknown keys are
/// rejected when the visit ends (call YamlSection::finish on the root).
class YamlReadVisitor : public OptionsVisitor {
 public:
  explicit YamlReadVisitor(YamlSection& section) : section_(section) {}
  void field(const char* key, double& value) override { section_.read(key, value); }
  void field(const char* key, int& value) override { section_.read(key, value); }
  void field(const char* key, bool& value) override { section_.read(key, value); }
  void field(const char* key, std::string& value) override { section_.read(key, value); }
  void field(const char* key, Eigen::Vector3d& value) override { section_.read(key, value); }
  void choice(const char* key, std::string& value, const std::vector<std::string>& allowed) override {
    section_.readChoice(key, value, allowed);
  }
  void section(const char* key, const std::function<void(OptionsVisitor&)>& body) override {
    YamlSection child = section_.section(key);
    YamlReadVisitor v(child);
    body(v);
    child.finish();
  }

 private:
  YamlSection& section_;
};

}  // namespace mrio
