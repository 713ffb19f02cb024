#include "bag_validate.h"

#include <bzlib.h>
#include <fmt/format.h>
#include <roslz4/lz4s.h>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <unordered_set>
#include <vector>

// ROS bag format 2.0 (http://wiki.ros.org/Bags/Format/2.0): after the line "#ROSBAG V2.0\n", records
// of <u32 header length><header: fields u32 length + "name=value"><u32 data length><data>, little
// endian. The header's "op" says what a record is.
namespace mrio::detail {
namespace {

constexpr char kMagic[] = "#ROSBAG V2.0\n";
constexpr std::size_t kMagicSize = sizeof(kMagic) - 1;
enum Op : std::uint8_t {
  kMessageData = 0x02,
  kBagHeader = 0x03,
  kIndexData = 0x04,
  kChunk = 0x05,
  kChunkInfo = 0x06,
  kConnection = 0x07
};
constexpr std::uint32_t kMaxHeaderBytes = 1u << 20;  // real headers are tens of bytes (a bag's, 4 KiB)
constexpr std::uint32_t kMaxChunkBytes = 1u << 30;   // rosbag record writes 768 KiB chunks

std::uint64_t little(const char* p, int bytes) {
  std::uint64_t v = 0;
  for (int k = bytes - 1; k >= 0; --k) v = v << 8 | static_cast<std::uint8_t>(p[k]);
  return v;
}

using Fields = std::map<std::string, std::string, std::less<>>;

// Header fields of a record; nullopt when a length runs past the header or a field has no '='.
std::optional<Fields> parseFields(const char* p, std::uint32_t len) {
  Fields out;
  std::uint32_t at = 0;
  while (at < len) {
    if (len - at < 4) return std::nullopt;
    const auto field_len = static_cast<std::uint32_t>(little(p + at, 4));
    at += 4;
    if (field_len > len - at) return std::nullopt;
    const std::string_view field(p + at, field_len);
    at += field_len;
    const std::size_t eq = field.find('=');
    if (eq == std::string_view::npos) return std::nullopt;
    out.emplace(std::string(field.substr(0, eq)), std::string(field.substr(eq + 1)));
  }
  return out;
}

class Validator {
 public:
  explicit Validator(std::string path) : path_(std::move(path)), in_(path_, std::ios::binary) {
    std::error_code ec;
    size_ = std::filesystem::file_size(path_, ec);
    if (!in_ || ec) throw std::runtime_error(fmt::format("bag {}: cannot read it", path_));
  }

  void run() {
    std::uint64_t pos = kMagicSize;
    bool first = true;
    while (pos < size_) {
      const std::uint64_t start = pos;
      const Record r = readRecord(&pos, size_, "",
                                  [this](std::uint64_t at, char* out, std::size_t n) { read(at, out, n); });
      const std::uint8_t op = opOf(r.fields, start);
      if (first && op != kBagHeader) fail(start, "the first record is not the bag header");
      first = false;
      switch (op) {
        case kBagHeader:
          if (start != kMagicSize) fail(start, "a second bag header record");
          break;
        case kChunk:
          checkChunk(r, start);
          break;
        case kIndexData:
          checkIndex(r, start);
          break;
        case kConnection:
          need(r.fields, "conn", 4, start);
          need(r.fields, "topic", 0, start);
          break;
        case kChunkInfo:
          checkChunkInfo(r, start);
          break;
        default:
          fail(start, fmt::format("a record of op {:#04x} outside a chunk", op));
      }
    }
    for (const std::uint64_t chunk_pos : chunk_infos_)
      if (!chunk_starts_.count(chunk_pos)) fail(chunk_pos, "a chunk info record points here, to no chunk");
  }

 private:
  struct Record {
    Fields fields;
    std::uint64_t data_pos = 0;
    std::uint32_t data_len = 0;
  };

  [[noreturn]] void fail(std::uint64_t at, const std::string& what) const {
    throw std::runtime_error(fmt::format(
        "bag {}: damaged at byte {}: {} (rosbag would read past its buffers here)", path_, at, what));
  }

  void read(std::uint64_t at, char* out, std::size_t n) {
    if (at != file_pos_) in_.seekg(static_cast<std::streamoff>(at));  // a seek drops the stream's buffer
    in_.read(out, static_cast<std::streamsize>(n));
    if (!in_) fail(at, "cannot read");
    file_pos_ = at + n;
  }

  // The record at *pos, which must end by `end`; *pos moves past it. `inside` names the enclosing
  // chunk. `read_at(offset, out, n)` reads the bytes (of the file, or of a chunk in memory).
  template <typename ReadAt>
  Record readRecord(std::uint64_t* pos, std::uint64_t end, const char* inside, ReadAt&& read_at) {
    const std::uint64_t at = *pos;
    char len[4];
    if (end - at < 4) fail(at, fmt::format("a record header length runs past the end{}", inside));
    read_at(at, len, 4);
    const auto header_len = static_cast<std::uint32_t>(little(len, 4));
    if (header_len > kMaxHeaderBytes || header_len > end - at - 4)
      fail(at, fmt::format("a record header of {} bytes runs past the end{}", header_len, inside));
    std::string header(header_len, '\0');
    read_at(at + 4, header.data(), header_len);
    std::optional<Fields> fields = parseFields(header.data(), header_len);
    if (!fields) fail(at, "a record header whose fields do not add up");
    const std::uint64_t data_len_at = at + 4 + header_len;
    if (end - data_len_at < 4) fail(at, fmt::format("a record's data length runs past the end{}", inside));
    read_at(data_len_at, len, 4);
    const auto data_len = static_cast<std::uint32_t>(little(len, 4));
    if (data_len > end - data_len_at - 4)
      fail(at, fmt::format("record data of {} bytes runs past the end{}", data_len, inside));
    *pos = data_len_at + 4 + data_len;
    return Record{std::move(*fields), data_len_at + 4, data_len};
  }

  std::uint8_t opOf(const Fields& f, std::uint64_t at) const {
    const auto it = f.find("op");
    if (it == f.end() || it->second.size() != 1) fail(at, "a record without a one-byte op field");
    return static_cast<std::uint8_t>(it->second[0]);
  }

  // Field `name` must be there, of `bytes` bytes unless 0; returns its little-endian value.
  std::uint64_t need(const Fields& f, const char* name, std::size_t bytes, std::uint64_t at) const {
    const auto it = f.find(name);
    if (it == f.end() || (bytes > 0 && it->second.size() != bytes))
      fail(at, fmt::format("a record without a valid '{}' field", name));
    return bytes > 0 ? little(it->second.data(), static_cast<int>(bytes)) : 0;
  }

  void checkChunk(const Record& r, std::uint64_t at) {
    const auto c = r.fields.find("compression");
    if (c == r.fields.end()) fail(at, "a chunk without a compression field");
    const std::string& compression = c->second;
    const auto size = static_cast<std::uint32_t>(need(r.fields, "size", 4, at));
    chunk_starts_.insert(at);
    chunk_records_.clear();
    // The chunk's records are walked in memory: uncompressed, at their file offsets; compressed,
    // at their offsets in the decompressed chunk (which the index entries count in).
    std::vector<char> data;
    std::uint64_t base = r.data_pos;
    std::string inside = " of its chunk";
    if (compression == "none") {
      if (size != r.data_len)
        fail(at, fmt::format("an uncompressed chunk of {} bytes that says {}", r.data_len, size));
      data.resize(r.data_len);
      read(r.data_pos, data.data(), data.size());
    } else if (compression == "lz4" || compression == "bz2") {
      if (size > kMaxChunkBytes)
        fail(at, fmt::format("a {} chunk that says it holds {} bytes", compression, size));
      std::vector<char> packed(r.data_len);
      read(r.data_pos, packed.data(), packed.size());
      data.resize(size);
      unsigned int out_size = size;
      const bool ok =
          compression == "lz4"
              ? roslz4_buffToBuffDecompress(packed.data(), r.data_len, data.data(), &out_size) == ROSLZ4_OK
              : BZ2_bzBuffToBuffDecompress(data.data(), &out_size, packed.data(), r.data_len, 0, 0) == BZ_OK;
      if (!ok || out_size != size)
        fail(at,
             fmt::format("a {} chunk that does not decompress to the {} bytes it says", compression, size));
      base = 0;
      inside = fmt::format(" of the {} chunk at byte {} (offsets in it decompressed)", compression, at);
    } else {
      fail(at, fmt::format("a chunk compressed as '{}', which rosbag does not know", compression));
    }
    const auto from_chunk = [&](std::uint64_t pos, char* out, std::size_t n) {
      std::copy_n(data.data() + (pos - base), n, out);  // readRecord bounded [pos, pos + n) by the chunk
    };
    std::uint64_t pos = base;
    const std::uint64_t end = base + data.size();
    while (pos < end) {
      const std::uint64_t start = pos;
      const Record inner = readRecord(&pos, end, inside.c_str(), from_chunk);
      const std::uint8_t op = opOf(inner.fields, start);
      if (op == kMessageData) {
        need(inner.fields, "conn", 4, start);
        need(inner.fields, "time", 8, start);
      } else if (op == kConnection) {
        need(inner.fields, "conn", 4, start);
      } else {
        fail(start, fmt::format("a record of op {:#04x}{}", op, inside));
      }
      chunk_records_.insert(static_cast<std::uint32_t>(start - base));
    }
  }

  void checkIndex(const Record& r, std::uint64_t at) {
    if (chunk_starts_.empty()) fail(at, "an index record before any chunk");
    need(r.fields, "ver", 4, at);
    need(r.fields, "conn", 4, at);
    const std::uint64_t count = need(r.fields, "count", 4, at);
    if (count * 12 != r.data_len)
      fail(at, fmt::format("an index of {} entries in {} bytes", count, r.data_len));
    std::vector<char> data(r.data_len);
    read(r.data_pos, data.data(), data.size());
    for (std::uint64_t k = 0; k < count; ++k) {
      const auto offset = static_cast<std::uint32_t>(little(data.data() + 12 * k + 8, 4));
      if (!chunk_records_.count(offset))
        fail(r.data_pos + 12 * k,
             fmt::format("an index entry points to byte {} of its chunk, at no message", offset));
    }
  }

  void checkChunkInfo(const Record& r, std::uint64_t at) {
    need(r.fields, "ver", 4, at);
    const std::uint64_t chunk_pos = need(r.fields, "chunk_pos", 8, at);
    const std::uint64_t count = need(r.fields, "count", 4, at);
    need(r.fields, "start_time", 8, at);
    need(r.fields, "end_time", 8, at);
    if (count * 8 != r.data_len)
      fail(at, fmt::format("chunk info of {} connections in {} bytes", count, r.data_len));
    chunk_infos_.push_back(chunk_pos);
  }

  std::string path_;
  std::ifstream in_;
  std::uint64_t size_ = 0;
  std::uint64_t file_pos_ = 0;  ///< where the stream stands
  std::unordered_set<std::uint64_t> chunk_starts_;
  std::vector<std::uint64_t> chunk_infos_;
  std::unordered_set<std::uint32_t> chunk_records_;  ///< record offsets inside the latest chunk
};

}  // namespace

// The bag header record's index_pos is written when the recording closes: interrupted recordings,
// the common case on robots, have 0 there or an index past the end, and a remedy.
std::string diagnoseUnopenableBag(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string magic(kMagicSize, '\0');
  in.read(magic.data(), kMagicSize);
  magic.resize(static_cast<std::size_t>(in.gcount()));
  if (magic.rfind("SQLite format", 0) == 0)
    return "it is an SQLite file (a ROS 2 .db3 bag?); MRIO reads ROS 1 bags";
  if (magic.rfind("\x89MCAP", 0) == 0) return "it is an MCAP file (ROS 2?); MRIO reads ROS 1 bags";
  if (magic != kMagic) return "it does not start with the ROS 1 bag line '#ROSBAG V2.0'";
  char len_bytes[4];
  in.read(len_bytes, 4);
  const auto header_len = static_cast<std::uint32_t>(little(len_bytes, 4));
  if (!in || header_len > 4096) return "its bag header record is damaged";
  std::string header(header_len, '\0');
  in.read(header.data(), header_len);
  if (!in) return "it ends inside its bag header record";
  const std::optional<Fields> fields = parseFields(header.data(), header_len);
  if (!fields) return "its bag header record is damaged";
  std::optional<std::uint64_t> index_pos;
  if (const auto it = fields->find("index_pos"); it != fields->end() && it->second.size() == 8)
    index_pos = little(it->second.data(), 8);
  if (!index_pos) return "its bag header record has no index position";
  const std::string remedy = fmt::format(
      "`rosbag reindex {}` recovers the messages up to the cut (it keeps the original as .orig.bag)", path);
  if (*index_pos == 0) {
    return "its index was never written: the recording did not end cleanly (rosbag record killed, or "
           "power lost); " +
           remedy;
  }
  std::error_code ec;
  const std::uintmax_t size = std::filesystem::file_size(path, ec);
  if (!ec && *index_pos >= size) {
    return fmt::format(
        "the file ends at byte {}, before its index at byte {}: it was cut short (an "
        "interrupted recording or copy, or a full disk); {}",
        size, *index_pos, remedy);
  }
  return "";
}

void validateBagStructure(const std::string& path) { Validator(path).run(); }

}  // namespace mrio::detail
