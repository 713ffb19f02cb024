#include "mrio/drivers/ti_mmwave_uart.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

namespace mrio {
namespace {

constexpr std::uint8_t kMagic[8] = {0x02, 0x01, 0x04, 0x03, 0x06, 0x05, 0x08, 0x07};
constexpr std::uint32_t kShortHeader = 40, kAreaScannerHeader = 44;
constexpr std::uint32_t kPacketAlign = 32;    // the demos pad every packet to a multiple of 32 bytes
constexpr std::uint32_t kMaxTlvType = 1100;   // SDK demos use 1-12, people counting 1010-1021
constexpr std::size_t kCompactAt = 1u << 16;  // drop consumed bytes past this
enum Tlv : std::uint32_t { kPoints = 1, kSideInfo = 7, kStaticPoints = 8, kStaticSideInfo = 9 };

std::uint32_t u32(const std::uint8_t* p) {
  return static_cast<std::uint32_t>(p[0]) | static_cast<std::uint32_t>(p[1]) << 8 |
         static_cast<std::uint32_t>(p[2]) << 16 | static_cast<std::uint32_t>(p[3]) << 24;
}
float f32(const std::uint8_t* p) {
  const std::uint32_t v = u32(p);
  float f;
  std::memcpy(&f, &v, sizeof f);
  return f;
}
std::int16_t i16(const std::uint8_t* p) {
  return static_cast<std::int16_t>(static_cast<std::uint16_t>(p[0] | p[1] << 8));
}

// True when `ntlv` TLVs from `header` fill the packet up to its padding, each of a plausible type.
bool chainFits(const std::uint8_t* pkt, std::uint32_t total, std::uint32_t header, std::uint32_t ntlv) {
  std::uint64_t at = header;
  for (std::uint32_t k = 0; k < ntlv; ++k) {
    if (at + 8 > total) return false;
    const std::uint32_t type = u32(pkt + at), len = u32(pkt + at + 4);
    at += 8;
    if (type == 0 || type > kMaxTlvType || len > total - at) return false;
    at += len;
  }
  return total - at < kPacketAlign;
}

// One 16-byte TLV 1 / 8 entry in MRIO's radar frame (x boresight, y left, z up); the sensor's own
// axes are x right, y boresight, z up.
RadarPoint toPoint(const std::uint8_t* p, bool spherical) {
  const double a = f32(p), b = f32(p + 4), c = f32(p + 8);
  RadarPoint out;
  if (spherical) {  // range, azimuth (towards the sensor's +x), elevation
    const double horizontal = a * std::cos(c);
    out.p_r = Eigen::Vector3d(horizontal * std::cos(b), -horizontal * std::sin(b), a * std::sin(c));
  } else {
    out.p_r = Eigen::Vector3d(b, -a, c);
  }
  out.doppler = f32(p + 12);  // radial velocity, positive moving away
  return out;
}

// TLV 7 / 9: SNR and noise per point (int16, 0.1 dB); false when the counts disagree.
bool applySideInfo(const std::uint8_t* p, std::uint32_t len, std::vector<RadarPoint>* points) {
  if (len % 4 != 0 || len / 4 != points->size()) return false;
  for (std::size_t k = 0; k < points->size(); ++k) (*points)[k].intensity = 0.1 * i16(p + 4 * k);
  return true;
}

}  // namespace

std::string TiUartOptions::validate() const {
  if (point_format != "auto" && point_format != "cartesian" && point_format != "spherical")
    return "point_format must be auto, cartesian or spherical";
  if (max_packet_bytes < kAreaScannerHeader) return "max_packet_bytes must be at least 44";
  return "";
}

TiMmwaveUartParser::TiMmwaveUartParser(TiUartOptions options) : options_(std::move(options)) {
  if (const std::string e = options_.validate(); !e.empty())
    throw std::invalid_argument("TI mmWave UART: " + e);
}

void TiMmwaveUartParser::feed(const std::uint8_t* data, std::size_t size) {
  if (head_ > kCompactAt) {
    buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(head_));
    head_ = 0;
  }
  buffer_.insert(buffer_.end(), data, data + size);
}

void TiMmwaveUartParser::consume(std::size_t n) { head_ += n; }

bool TiMmwaveUartParser::next(TiUartFrame* frame) {
  while (true) {
    const std::uint8_t* begin = buffer_.data() + head_;
    const std::uint8_t* end = buffer_.data() + buffer_.size();
    const std::uint8_t* m = std::search(begin, end, std::begin(kMagic), std::end(kMagic));
    if (m == end) {  // keep a tail that may hold the start of a magic word
      const std::size_t keep = std::min<std::size_t>(buffer_.size() - head_, sizeof kMagic - 1);
      stats_.bytes_skipped += buffer_.size() - head_ - keep;
      consume(buffer_.size() - head_ - keep);
      return false;
    }
    stats_.bytes_skipped += static_cast<std::size_t>(m - begin);
    consume(static_cast<std::size_t>(m - begin));
    const std::size_t available = buffer_.size() - head_;
    if (available < kAreaScannerHeader) return false;
    const std::uint8_t* pkt = buffer_.data() + head_;
    const std::uint32_t total = u32(pkt + 12), ntlv = u32(pkt + 32);
    if (total < kShortHeader || total > options_.max_packet_bytes) {
      ++stats_.frames_damaged;
      consume(1);  // search again past this magic word
      continue;
    }
    if (available < total) {
      // Frames follow each other: a magic word inside the claimed length means this length is
      // damaged (waiting for it would hold up the frames behind it).
      const std::uint8_t* later = std::search(pkt + 1, end, std::begin(kMagic), std::end(kMagic));
      if (later == end) return false;
      ++stats_.frames_damaged;
      consume(1);
      continue;
    }
    std::uint32_t header = 0;
    if (chainFits(pkt, total, kShortHeader, ntlv)) {
      header = kShortHeader;
    } else if (chainFits(pkt, total, kAreaScannerHeader, ntlv)) {
      header = kAreaScannerHeader;
    } else {
      ++stats_.frames_damaged;
      consume(1);
      continue;
    }
    TiUartFrame f;
    f.version = u32(pkt + 8);
    f.platform = u32(pkt + 16);
    f.frame_number = u32(pkt + 20);
    f.time_cpu_cycles = u32(pkt + 24);
    f.num_detected_obj = u32(pkt + 28);
    f.header_bytes = header;
    f.spherical = options_.point_format == "spherical" ||
                  (options_.point_format == "auto" && header == kAreaScannerHeader);
    bool ok = true;
    std::uint32_t at = header;
    for (std::uint32_t k = 0; k < ntlv && ok; ++k) {
      const std::uint32_t type = u32(pkt + at), len = u32(pkt + at + 4);
      const std::uint8_t* v = pkt + at + 8;
      if (type == kPoints || type == kStaticPoints) {
        ok = len % 16 == 0;
        // The Area Scanner's static points are Cartesian even where its moving ones are not (the
        // shared capture: boresight y 0.3-3.4 m, Doppler exactly 0).
        const bool spherical = type == kPoints && f.spherical;
        std::vector<RadarPoint>& dst = type == kPoints ? f.points : f.static_points;
        for (std::uint32_t i = 0; ok && i < len / 16; ++i) dst.push_back(toPoint(v + 16 * i, spherical));
      } else if (type == kSideInfo) {
        ok = applySideInfo(v, len, &f.points);
        f.has_snr = ok;
      } else if (type == kStaticSideInfo) {
        ok = applySideInfo(v, len, &f.static_points);
      } else {
        ++stats_.tlvs_unknown;
      }
      at += 8 + len;
    }
    if (!ok) {
      ++stats_.frames_damaged;
      consume(1);
      continue;
    }
    consume(total);
    ++stats_.frames;
    *frame = std::move(f);
    return true;
  }
}

double tiCyclesToSeconds(std::uint32_t from, std::uint32_t to, double clock_hz) {
  return static_cast<double>(static_cast<std::uint32_t>(to - from)) / clock_hz;
}

}  // namespace mrio
