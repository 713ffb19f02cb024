#include "mrio/core/trajectory.h"

#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <stdexcept>

namespace mrio {
namespace {

constexpr const char* kFieldNames[8] = {"t", "x", "y", "z", "qx", "qy", "qz", "qw"};

std::string where(const std::string& path, int line) { return path + ":" + std::to_string(line) + ": "; }

// Whitespace and commas separate fields; commas tolerate CSV-like exports.
std::vector<std::string> splitFields(const std::string& s) {
  std::vector<std::string> out;
  std::string cur;
  for (const char c : s) {
    if (std::isspace(static_cast<unsigned char>(c)) || c == ',') {
      if (!cur.empty()) out.push_back(std::move(cur));
      cur.clear();
    } else {
      cur.push_back(c);
    }
  }
  if (!cur.empty()) out.push_back(std::move(cur));
  return out;
}

bool parseDouble(const std::string& tok, double* out) {
  const char* b = tok.data();
  const char* e = b + tok.size();
  if (b != e && *b == '+') ++b;  // from_chars rejects a leading '+'
  const auto res = std::from_chars(b, e, *out);
  return res.ec == std::errc() && res.ptr == e && std::isfinite(*out);
}

// Exact decimal parse: epoch seconds with 9 decimals need 19 digits, more than a double holds.
bool parseTime(const std::string& tok, Timestamp* out) {
  std::size_t i = 0;
  const std::size_t n = tok.size();
  bool negative = false;
  if (i < n && (tok[i] == '+' || tok[i] == '-')) negative = tok[i++] == '-';
  const std::size_t int_begin = i;
  while (i < n && std::isdigit(static_cast<unsigned char>(tok[i]))) ++i;
  const std::size_t int_end = i;
  std::size_t frac_begin = i, frac_end = i;
  if (i < n && tok[i] == '.') {
    frac_begin = ++i;
    while (i < n && std::isdigit(static_cast<unsigned char>(tok[i]))) ++i;
    frac_end = i;
  }
  if (i != n) {  // exponent or junk: fall back to double precision
    double s = 0.0;
    if (!parseDouble(tok, &s) || std::fabs(s) > 9.2e9) return false;
    *out = fromSeconds(s);
    return true;
  }
  if (int_end == int_begin && frac_end == frac_begin) return false;
  if (int_end - int_begin > 10) return false;  // beyond the int64 nanosecond range
  std::int64_t sec = 0;
  for (std::size_t k = int_begin; k < int_end; ++k) sec = sec * 10 + (tok[k] - '0');
  std::int64_t nsec = 0;
  for (std::size_t k = 0; k < 9; ++k) {
    const std::size_t idx = frac_begin + k;
    nsec = nsec * 10 + (idx < frac_end ? tok[idx] - '0' : 0);
  }
  if (frac_end - frac_begin > 9 && tok[frac_begin + 9] >= '5') ++nsec;  // round to nearest ns
  constexpr std::int64_t kMaxSec = std::numeric_limits<std::int64_t>::max() / 1'000'000'000LL - 1;
  if (sec > kMaxSec) return false;
  const std::int64_t t = fromSecNsec(sec, nsec);
  *out = negative ? -t : t;
  return true;
}

}  // namespace

Trajectory readTum(const std::string& path) {
  std::ifstream in(path);
  if (!in) {
    throw std::runtime_error("cannot open TUM trajectory '" + path +
                             "' for reading: " + std::strerror(errno));
  }
  return readTum(in, path);
}

Trajectory readTum(std::istream& in, const std::string& path) {
  Trajectory traj;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    const std::size_t hash = line.find('#');
    if (hash != std::string::npos) line.erase(hash);
    const std::vector<std::string> fields = splitFields(line);
    if (fields.empty()) continue;
    if (fields.size() != 8) {
      throw std::runtime_error(where(path, line_no) + "expected 8 values 't x y z qx qy qz qw', got " +
                               std::to_string(fields.size()));
    }
    StampedPose pose;
    if (!parseTime(fields[0], &pose.t)) {
      throw std::runtime_error(where(path, line_no) + "bad timestamp '" + fields[0] + "' (expected seconds)");
    }
    double v[8];
    for (int k = 1; k < 8; ++k) {
      if (!parseDouble(fields[k], &v[k])) {
        throw std::runtime_error(where(path, line_no) + "field " + std::to_string(k + 1) + " (" +
                                 kFieldNames[k] + ") '" + fields[k] + "' is not a finite number");
      }
    }
    pose.T_wb.p = Eigen::Vector3d(v[1], v[2], v[3]);
    Eigen::Quaterniond q(v[7], v[4], v[5], v[6]);
    // A clearly non-unit quaternion means a different column layout (e.g. qw first or Euler angles).
    const double norm = q.norm();
    if (std::fabs(norm - 1.0) > 0.05) {
      throw std::runtime_error(where(path, line_no) + "quaternion (qx qy qz qw) has norm " +
                               std::to_string(norm) + ", expected 1");
    }
    q.coeffs() /= norm;
    pose.T_wb.q = q;
    traj.push_back(pose);
  }
  if (in.bad()) throw std::runtime_error("error while reading TUM trajectory '" + path + "'");
  return traj;
}

std::string tumLine(const StampedPose& pose) {
  const Eigen::Vector3d& p = pose.T_wb.p;
  const Eigen::Quaterniond& q = pose.T_wb.q;
  char buf[256];
  std::snprintf(buf, sizeof(buf), " %.9f %.9f %.9f %.9f %.9f %.9f %.9f", p.x(), p.y(), p.z(), q.x(), q.y(),
                q.z(), q.w());
  return formatTime(pose.t) + buf;
}

void writeTum(const std::string& path, const Trajectory& trajectory) {
  std::ofstream out(path, std::ios::out | std::ios::trunc);
  if (!out) {
    throw std::runtime_error("cannot open '" + path + "' for writing: " + std::strerror(errno));
  }
  out << "# t x y z qx qy qz qw\n";
  for (const StampedPose& pose : trajectory) out << tumLine(pose) << '\n';
  out.flush();
  if (!out) throw std::runtime_error("error while writing TUM trajectory '" + path + "'");
}

}  // namespace mrio
