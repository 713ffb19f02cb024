#include "mrio/config/yaml_reader.h"

#include <fmt/format.h>
#include <yaml-cpp/depthguard.h>
#include <yaml-cpp/yaml.h>

#include <fstream>
#include <sstream>

namespace mrio {

YamlSection::YamlSection(std::shared_ptr<void> root, const YAML::Node& node, std::string file,
                         std::string prefix)
    : keepalive_(std::move(root)),
      node_(std::make_unique<YAML::Node>(node)),
      file_(std::move(file)),
      prefix_(std::move(prefix)) {}

YamlSection::~YamlSection() = default;
YamlSection::YamlSection(YamlSection&&) noexcept = default;
YamlSection& YamlSection::operator=(YamlSection&&) noexcept = default;

YamlSection YamlSection::loadString(const std::string& text, const std::string& name) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::DeepRecursion& e) {  // yaml-cpp's own message for it is "bad file"
    throw ConfigError(fmt::format("{}: YAML nested too deeply ({} levels) at line {}, column {}", name,
                                  e.depth(), e.mark.line + 1, e.mark.column + 1));
  } catch (const YAML::Exception& e) {
    throw ConfigError(fmt::format("{}: YAML syntax error at line {}, column {}: {}", name, e.mark.line + 1,
                                  e.mark.column + 1, e.msg));
  }
  if (root.IsNull()) root = YAML::Node(YAML::NodeType::Map);
  if (!root.IsMap()) throw ConfigError(fmt::format("{}: the top level must be a mapping", name));
  return YamlSection(nullptr, root, name, "");
}

YamlSection YamlSection::loadFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError(fmt::format("{}: cannot open configuration file", path));
  std::stringstream ss;
  ss << in.rdbuf();
  return loadString(ss.str(), path);
}

std::string YamlSection::path(const std::string& key) const {
  return prefix_.empty() ? key : prefix_ + "." + key;
}

void YamlSection::fail(const std::string& key, const std::string& what) const {
  throw ConfigError(fmt::format("{}: key '{}' {}", file_, path(key), what));
}

bool YamlSection::has(const std::string& key) const { return (*node_)[key].IsDefined(); }

namespace {
std::string scalarText(const YAML::Node& n) {
  if (n.IsScalar()) return "'" + n.Scalar() + "'";
  if (n.IsSequence()) return "a sequence";
  if (n.IsMap()) return "a mapping";
  return "nothing";
}
}  // namespace

template <typename T>
static bool readScalar(const YAML::Node& n, T& out) {
  if (!n.IsScalar()) return false;
  try {
    out = n.as<T>();
    return true;
  } catch (const YAML::Exception&) {
    return false;
  }
}

void YamlSection::read(const std::string& key, double& value) {
  const YAML::Node n = (*node_)[key];
  if (!n.IsDefined()) return;
  used_.insert(key);
  if (!readScalar(n, value)) fail(key, "expected a number, got " + scalarText(n));
}

void YamlSection::read(const std::string& key, int& value) {
  const YAML::Node n = (*node_)[key];
  if (!n.IsDefined()) return;
  used_.insert(key);
  if (!readScalar(n, value)) fail(key, "expected an integer, got " + scalarText(n));
}

void YamlSection::read(const std::string& key, bool& value) {
  const YAML::Node n = (*node_)[key];
  if (!n.IsDefined()) return;
  used_.insert(key);
  if (!readScalar(n, value)) fail(key, "expected true or false, got " + scalarText(n));
}

void YamlSection::read(const std::string& key, std::string& value) {
  const YAML::Node n = (*node_)[key];
  if (!n.IsDefined()) return;
  used_.insert(key);
  if (n.IsNull()) {
    value.clear();
    return;
  }
  if (!n.IsScalar()) fail(key, "expected a string, got " + scalarText(n));
  value = n.Scalar();
}

template <int N>
static void readVector(YamlSection& s, const YAML::Node& n, const std::string& key,
                       Eigen::Matrix<double, N, 1>& v) {
  if (!n.IsSequence() || n.size() != static_cast<std::size_t>(N))
    s.fail(key, fmt::format("expected a list of {} numbers, got {}", N, scalarText(n)));
  for (int i = 0; i < N; ++i) {
    double x = 0.0;
    if (!readScalar(n[static_cast<std::size_t>(i)], x))
      s.fail(key,
             fmt::format("element {} is not a number: {}", i, scalarText(n[static_cast<std::size_t>(i)])));
    v[i] = x;
  }
}

void YamlSection::read(const std::string& key, Eigen::Vector3d& value) {
  const YAML::Node n = (*node_)[key];
  if (!n.IsDefined()) return;
  used_.insert(key);
  readVector<3>(*this, n, key, value);
}

void YamlSection::read(const std::string& key, Eigen::Vector4d& value) {
  const YAML::Node n = (*node_)[key];
  if (!n.IsDefined()) return;
  used_.insert(key);
  readVector<4>(*this, n, key, value);
}

void YamlSection::readChoice(const std::string& key, std::string& value,
                             const std::vector<std::string>& allowed) {
  std::string v = value;
  read(key, v);
  for (const auto& a : allowed) {
    if (a == v) {
      value = v;
      return;
    }
  }
  fail(key, fmt::format("must be one of [{}], got '{}'", fmt::join(allowed, ", "), v));
}

YamlSection YamlSection::section(const std::string& key) {
  const YAML::Node n = (*node_)[key];
  used_.insert(key);
  if (!n.IsDefined() || n.IsNull())
    return YamlSection(keepalive_, YAML::Node(YAML::NodeType::Map), file_, path(key));
  if (!n.IsMap()) fail(key, "expected a mapping, got " + scalarText(n));
  return YamlSection(keepalive_, n, file_, path(key));
}

std::vector<YamlSection> YamlSection::sequence(const std::string& key) {
  const YAML::Node n = (*node_)[key];
  used_.insert(key);
  std::vector<YamlSection> out;
  if (!n.IsDefined() || n.IsNull()) return out;
  if (!n.IsSequence()) fail(key, "expected a list, got " + scalarText(n));
  for (std::size_t i = 0; i < n.size(); ++i) {
    if (!n[i].IsMap()) fail(fmt::format("{}[{}]", key, i), "expected a mapping");
    out.push_back(YamlSection(keepalive_, n[i], file_, fmt::format("{}[{}]", path(key), i)));
  }
  return out;
}

void YamlSection::finish() const {
  for (auto it = node_->begin(); it != node_->end(); ++it) {
    const std::string key = it->first.as<std::string>();
    if (!used_.count(key)) fail(key, "is not a known key (misspelled?)");
  }
}

}  // namespace mrio
