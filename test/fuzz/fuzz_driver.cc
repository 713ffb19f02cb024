// main() for the fuzz targets where libFuzzer is not there (gcc, and so CI's sanitizer build): runs
// every corpus input once, then --runs inputs made by mutating them (bit flips, byte edits,
// erased / repeated / spliced ranges, changed digits, tokens that parsers trip on), from a fixed --seed so a
// run is repeatable. A crash, a sanitizer report or an exception the target lets out ends the process; the
// input that did it is written to crash-<target>-<run>.bin first, and replays with
// `<target> crash-....bin --runs 0`.
//
//   fuzz_<target> [--runs N] [--seed S] [--max-len BYTES] [FILE_OR_FOLDER ...]
#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <random>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);
// Present in sanitizer builds only: called when a sanitizer ends the process.
extern "C" void __sanitizer_set_death_callback(void (*callback)(void)) __attribute__((weak));

namespace {

using Bytes = std::vector<std::uint8_t>;

// What a crash handler writes out; set before every input. A signal handler can reach no other state.
struct CrashRecord {
  const Bytes* input = nullptr;
  char path[512] = {0};
};
CrashRecord g_crash;

void writeCrashInput() {
  if (!g_crash.input) return;
  const int fd = ::open(g_crash.path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (fd < 0) return;
  const Bytes& in = *g_crash.input;
  std::size_t done = 0;
  while (done < in.size()) {
    const ssize_t n = ::write(fd, in.data() + done, in.size() - done);
    if (n <= 0) break;
    done += static_cast<std::size_t>(n);
  }
  ::close(fd);
  static const char kMsg[] = "fuzz driver: the failing input is written to ";
  (void)!::write(2, kMsg, sizeof(kMsg) - 1);
  (void)!::write(2, g_crash.path, std::strlen(g_crash.path));
  (void)!::write(2, "\n", 1);
  g_crash.input = nullptr;
}

void onFatalSignal(int sig) {
  writeCrashInput();
  ::signal(sig, SIG_DFL);
  ::raise(sig);
}

// Tokens that text parsers (YAML, TUM, JSON) handle specially.
const char* const kTokens[] = {"\n",
                               " ",
                               "\t",
                               "#",
                               ":",
                               ": ",
                               "- ",
                               "[",
                               "]",
                               "{",
                               "}",
                               ",",
                               "\"",
                               "'",
                               "&a",
                               "*a",
                               "!!str",
                               "---",
                               "...",
                               "nan",
                               ".nan",
                               "inf",
                               "-inf",
                               ".inf",
                               "1e309",
                               "-0",
                               "0x10",
                               "1e-320",
                               "4294967296",
                               "9223372036854775808",
                               "-9223372036854775809",
                               "null",
                               "~",
                               "true",
                               "[1, 2, 3]",
                               "{a: 1}",
                               "1700000000.123456789",
                               "\xff",
                               "\r\n",
                               "<<: *a"};

class Mutator {
 public:
  explicit Mutator(std::uint64_t seed) : rng_(seed) {}

  Bytes mutate(const std::vector<Bytes>& corpus, std::size_t max_len) {
    // Without a corpus (binary targets) every input starts as random bytes of any length; a quarter
    // of the others start from a recent mutant, so edits also pile up.
    Bytes b;
    if (corpus.empty() || below(16) == 0)
      b = randomBytes(below(max_len + 1));
    else if (!recent_.empty() && below(4) == 0)
      b = recent_[below(recent_.size())];
    else
      b = corpus[below(corpus.size())];
    const std::size_t edits = 1 + below(4);
    for (std::size_t e = 0; e < edits; ++e) edit(b, corpus);
    if (b.size() > max_len) b.resize(max_len);
    if (recent_.size() < kRecent)
      recent_.push_back(b);
    else
      recent_[below(kRecent)] = b;
    return b;
  }

 private:
  std::size_t below(std::size_t n) {
    return n == 0 ? 0 : std::uniform_int_distribution<std::size_t>(0, n - 1)(rng_);
  }
  std::uint8_t byte() { return static_cast<std::uint8_t>(below(256)); }
  Bytes randomBytes(std::size_t n) {
    Bytes b(n);
    for (std::uint8_t& c : b) c = byte();
    return b;
  }

  void edit(Bytes& b, const std::vector<Bytes>& corpus) {
    const std::size_t pos = below(b.size() + 1);
    switch (below(11)) {
      case 0:  // flip a bit
        if (!b.empty()) b[below(b.size())] ^= static_cast<std::uint8_t>(1u << below(8));
        break;
      case 1:  // overwrite a byte
        if (!b.empty()) b[below(b.size())] = byte();
        break;
      case 2:  // insert a byte
        b.insert(b.begin() + static_cast<std::ptrdiff_t>(pos), byte());
        break;
      case 3: {  // erase a range
        const std::size_t n = std::min(b.size() - std::min(pos, b.size()), 1 + below(16));
        b.erase(b.begin() + static_cast<std::ptrdiff_t>(pos),
                b.begin() + static_cast<std::ptrdiff_t>(pos + n));
        break;
      }
      case 4: {  // repeat a range somewhere else
        if (b.empty()) break;
        const std::size_t from = below(b.size());
        const std::size_t n = std::min(b.size() - from, 1 + below(64));
        const Bytes chunk(b.begin() + static_cast<std::ptrdiff_t>(from),
                          b.begin() + static_cast<std::ptrdiff_t>(from + n));
        b.insert(b.begin() + static_cast<std::ptrdiff_t>(pos), chunk.begin(), chunk.end());
        break;
      }
      case 5:
      case 6: {  // insert a token
        const char* t = kTokens[below(std::size(kTokens))];
        b.insert(b.begin() + static_cast<std::ptrdiff_t>(pos), t, t + std::strlen(t));
        break;
      }
      case 7: {  // splice: this input's head, another's tail
        if (corpus.empty()) break;
        const Bytes& other = corpus[below(corpus.size())];
        const std::size_t from = below(other.size() + 1);
        b.resize(pos);
        b.insert(b.end(), other.begin() + static_cast<std::ptrdiff_t>(from), other.end());
        break;
      }
      case 9:
      case 10: {  // change a digit: text keeps its structure, the values move
        std::vector<std::size_t> digits;
        for (std::size_t k = 0; k < b.size(); ++k)
          if (b[k] >= '0' && b[k] <= '9') digits.push_back(k);
        if (!digits.empty()) b[digits[below(digits.size())]] = static_cast<std::uint8_t>('0' + below(10));
        break;
      }
      default:  // truncate
        b.resize(pos);
        break;
    }
  }

  static constexpr std::size_t kRecent = 64;
  std::mt19937_64 rng_;
  std::vector<Bytes> recent_;
};

Bytes readFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    std::fprintf(stderr, "fuzz driver: cannot read '%s'\n", path.string().c_str());
    std::exit(2);
  }
  return Bytes(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

void run(const Bytes& input, const std::string& target, std::uint64_t index) {
  std::snprintf(g_crash.path, sizeof(g_crash.path), "crash-%s-%llu.bin", target.c_str(),
                static_cast<unsigned long long>(index));
  g_crash.input = &input;
  // An exactly sized copy, as libFuzzer passes: a vector's spare capacity would hide reads past the end.
  const std::unique_ptr<std::uint8_t[]> exact =
      std::make_unique<std::uint8_t[]>(std::max<std::size_t>(input.size(), 1));
  std::copy(input.begin(), input.end(), exact.get());
  try {
    LLVMFuzzerTestOneInput(exact.get(), input.size());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fuzz driver: the target let out an exception: %s\n", e.what());
    writeCrashInput();
    std::exit(1);
  }
  g_crash.input = nullptr;
}

}  // namespace

int main(int argc, char** argv) {
  std::uint64_t runs = 10000, seed = 1;
  std::size_t max_len = 4096;
  std::vector<std::filesystem::path> inputs;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const bool has_value = i + 1 < argc;
    if (a == "--runs" && has_value) {
      runs = std::strtoull(argv[++i], nullptr, 10);
    } else if (a == "--seed" && has_value) {
      seed = std::strtoull(argv[++i], nullptr, 10);
    } else if (a == "--max-len" && has_value) {
      max_len = std::strtoull(argv[++i], nullptr, 10);
    } else if (a.rfind("--", 0) == 0) {
      std::fprintf(stderr, "usage: %s [--runs N] [--seed S] [--max-len BYTES] [FILE_OR_FOLDER ...]\n",
                   argv[0]);
      return 2;
    } else {
      inputs.emplace_back(a);
    }
  }
  const std::string target = std::filesystem::path(argv[0]).filename().string();
  std::vector<Bytes> corpus;
  for (const std::filesystem::path& p : inputs) {
    if (std::filesystem::is_directory(p)) {
      std::vector<std::filesystem::path> files;
      for (const auto& entry : std::filesystem::directory_iterator(p))
        if (entry.is_regular_file()) files.push_back(entry.path());
      std::sort(files.begin(), files.end());  // directory order is not repeatable
      for (const auto& f : files) corpus.push_back(readFile(f));
    } else {
      corpus.push_back(readFile(p));
    }
  }
  for (const int sig : {SIGSEGV, SIGABRT, SIGBUS, SIGFPE, SIGILL}) ::signal(sig, onFatalSignal);
  if (__sanitizer_set_death_callback) __sanitizer_set_death_callback(writeCrashInput);

  const auto start = std::chrono::steady_clock::now();
  std::uint64_t index = 0;
  for (const Bytes& input : corpus) run(input, target, index++);
  Mutator mutator(seed);
  for (std::uint64_t k = 0; k < runs; ++k) run(mutator.mutate(corpus, max_len), target, index++);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("%s: %llu inputs (%zu from the corpus, %llu mutated, seed %llu) in %.1f s, no failure\n",
              target.c_str(), static_cast<unsigned long long>(index), corpus.size(),
              static_cast<unsigned long long>(runs), static_cast<unsigned long long>(seed), seconds);
  return 0;
}
