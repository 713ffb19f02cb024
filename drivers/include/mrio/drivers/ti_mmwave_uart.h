#pragma once
// The TI mmWave SDK demos' UART output (IWR6843AOP and relatives): frames that start with the magic
// word 02 01 04 03 06 05 08 07, a header, then TLVs. Parsed from a byte stream in pieces of any
// size (a serial port, a capture file), with resynchronisation on damaged or partial frames. No
// middleware: RadarScan points in MRIO's radar frame (x boresight, y left, z up).
//
// Header: 40 bytes (SDK 3.x out-of-box demo) or 44 (the Area Scanner demo, a 9th field
// numStaticDetectedObj); told apart by which one makes the TLV chain fill the packet.
// TLV 1 (detected points) holds x, y, z, Doppler floats in the sensor's axes (x right, y boresight,
// z up) in the out-of-box demo, and range, azimuth, elevation, Doppler in the Area Scanner.
// TLV 7 holds each point's SNR and noise (int16, 0.1 dB). TLV 8 / 9 (Area Scanner) are the static
// points (Cartesian) and their side info. Other TLVs are counted and skipped.
#include <cstdint>
#include <string>
#include <vector>

#include "mrio/core/types.h"

namespace mrio {

struct TiUartOptions {
  /// "auto": spherical with the Area Scanner's 44-byte header, Cartesian with the 40-byte one.
  std::string point_format = "auto";          ///< "auto", "cartesian" or "spherical"
  std::uint32_t max_packet_bytes = 1u << 16;  ///< a longer claimed packet is damage
  std::string validate() const;
};

struct TiUartFrame {
  std::uint32_t version = 0;   ///< SDK version, e.g. 0x03050004
  std::uint32_t platform = 0;  ///< e.g. 0xA6843
  std::uint32_t frame_number = 0;
  std::uint32_t time_cpu_cycles = 0;      ///< wraps at 2^32
  std::uint32_t num_detected_obj = 0;     ///< as the header says (TLV 1 holds that many)
  std::uint32_t header_bytes = 0;         ///< 40 or 44
  bool spherical = false;                 ///< how TLV 1 was read
  std::vector<RadarPoint> points;         ///< TLV 1 (+ TLV 7 SNR as intensity, dB)
  std::vector<RadarPoint> static_points;  ///< TLV 8 (+ 9), Area Scanner
  bool has_snr = false;                   ///< TLV 7 came with the points
};

struct TiUartStats {
  std::uint64_t frames = 0;
  std::uint64_t bytes_skipped = 0;   ///< searched over for a magic word
  std::uint64_t frames_damaged = 0;  ///< a magic word whose header or TLV chain did not add up
  std::uint64_t tlvs_unknown = 0;    ///< skipped TLV types
};

class TiMmwaveUartParser {
 public:
  explicit TiMmwaveUartParser(TiUartOptions options = {});  ///< throws std::invalid_argument
  /// Appends bytes; complete frames become available to next().
  void feed(const std::uint8_t* data, std::size_t size);
  /// The next complete frame, in stream order; false when none is complete yet.
  bool next(TiUartFrame* frame);
  const TiUartStats& stats() const { return stats_; }

 private:
  void consume(std::size_t n);
  TiUartOptions options_;
  std::vector<std::uint8_t> buffer_;
  std::size_t head_ = 0;  ///< bytes of buffer_ already consumed
  TiUartStats stats_;
};

/// Seconds between two frames' time_cpu_cycles at `clock_hz` (the counter wraps at 2^32).
double tiCyclesToSeconds(std::uint32_t from, std::uint32_t to, double clock_hz);

}  // namespace mrio
