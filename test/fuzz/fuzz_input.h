#pragma once
// Structured values drawn from a fuzzer's bytes, front to back; past the end every value is zero
// or empty, so a target never needs to check how much input is left. (The same role as LLVM's
// FuzzedDataProvider, written here so the targets also build with gcc and run in CI's sanitizer
// build through fuzz_driver.cc.)
#include <cstdint>
#include <string>
#include <type_traits>
#include <vector>

namespace mrio::fuzz {

class FuzzInput {
 public:
  FuzzInput(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}

  template <typename T>
  T integral() {
    static_assert(std::is_integral_v<T>);
    std::make_unsigned_t<T> v = 0;
    for (std::size_t k = 0; k < sizeof(T) && pos_ < size_; ++k)
      v = static_cast<decltype(v)>((v << 8) | data_[pos_++]);
    return static_cast<T>(v);
  }

  /// Uniform enough in [lo, hi] (inclusive) for fuzzing.
  template <typename T>
  T integralInRange(T lo, T hi) {
    const std::uint64_t span = static_cast<std::uint64_t>(hi) - static_cast<std::uint64_t>(lo);
    const std::uint64_t raw = integral<std::uint64_t>();
    const std::uint64_t off = span == UINT64_MAX ? raw : raw % (span + 1);
    return static_cast<T>(static_cast<std::uint64_t>(lo) + off);
  }

  bool boolean() { return (integral<std::uint8_t>() & 1u) != 0; }

  /// Up to `max_len` bytes; a backslash followed by anything else than a backslash ends the string
  /// early (as libFuzzer's provider does), so the length is under the fuzzer's control.
  std::string string(std::size_t max_len) {
    std::string out;
    while (out.size() < max_len && pos_ < size_) {
      const char c = static_cast<char>(data_[pos_++]);
      if (c == '\\' && pos_ < size_) {
        const char next = static_cast<char>(data_[pos_++]);
        if (next != '\\') break;
      }
      out.push_back(c);
    }
    return out;
  }

  std::vector<std::uint8_t> remainingBytes() {
    std::vector<std::uint8_t> out(data_ + pos_, data_ + size_);
    pos_ = size_;
    return out;
  }

 private:
  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t pos_ = 0;
};

}  // namespace mrio::fuzz
