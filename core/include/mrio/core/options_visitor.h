#pragma once
// One list of fields per options struct serves loading (strict YAML), echoing (run summary)
// and documentation: each struct has `void visitOptions(OptionsVisitor&, T&)`.
#include <Eigen/Core>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

namespace mrio {

class OptionsVisitor {
 public:
  virtual ~OptionsVisitor() = default;
  virtual void field(const char* key, double& value) = 0;
  virtual void field(const char* key, int& value) = 0;
  virtual void field(const char* key, bool& value) = 0;
  virtual void field(const char* key, std::string& value) = 0;
  virtual void field(const char* key, Eigen::Vector3d& value) = 0;
  virtual void choice(const char* key, std::string& value, const std::vector<std::string>& allowed) = 0;
  virtual void section(const char* key, const std::function<void(OptionsVisitor&)>& body) = 0;
};

/// Writes the visited fields as a JSON object (used to echo the effective configuration).
class JsonEchoVisitor : public OptionsVisitor {
 public:
  void field(const char* key, double& value) override;
  void field(const char* key, int& value) override;
  void field(const char* key, bool& value) override;
  void field(const char* key, std::string& value) override;
  void field(const char* key, Eigen::Vector3d& value) override;
  void choice(const char* key, std::string& value, const std::vector<std::string>& allowed) override;
  void section(const char* key, const std::function<void(OptionsVisitor&)>& body) override;
  /// The JSON object text, e.g. {"a": 1, "b": {"c": true}}.
  std::string str() const { return "{" + body_ + "}"; }

 private:
  void emit(const char* key, const std::string& json_value);
  std::string body_;
};

/// `options` when its validate() is empty; else throws std::invalid_argument "<what>: <error>".
/// For constructors: members initialise from the checked options.
template <typename Options>
const Options& validatedOptions(const Options& options, const char* what) {
  const std::string e = options.validate();
  if (!e.empty()) throw std::invalid_argument(std::string(what) + ": " + e);
  return options;
}

std::string jsonEscape(const std::string& s);
std::string jsonNumber(double v);

}  // namespace mrio
