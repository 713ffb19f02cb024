// `mrio uart`: what a TI mmWave radar's UART stream holds (a capture of the serial port): frames,
// their rate, points per frame, ranges, Doppler and SNR, and what was skipped or damaged. The first
// check when bringing up a radar; --csv writes every point for a closer look.
#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <fstream>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.h"
#include "mrio/drivers/ti_mmwave_uart.h"

namespace {

struct UartArgs {
  std::string capture;
  std::string format = "auto";
  double clock_hz = 200e6;
  std::string csv;
};

struct Span {
  double lo = 1e300, hi = -1e300;
  void add(double v) {
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  std::string str(int precision) const {
    return lo > hi ? "-" : fmt::format("{:.{}f} .. {:.{}f}", lo, precision, hi, precision);
  }
};

void runUart(const UartArgs& args) {
  std::ifstream in(args.capture, std::ios::binary);
  if (!in) throw std::runtime_error(fmt::format("cannot open UART capture '{}'", args.capture));
  mrio::TiUartOptions options;
  options.point_format = args.format;
  mrio::TiMmwaveUartParser parser(options);
  std::FILE* csv = nullptr;
  if (!args.csv.empty()) {
    csv = std::fopen(args.csv.c_str(), "w");
    if (!csv) throw std::runtime_error(fmt::format("cannot open '{}' for writing", args.csv));
    fmt::print(csv, "t_s,frame,static,x,y,z,doppler,snr_db\n");
  }
  std::vector<char> chunk(1 << 16);
  std::vector<std::size_t> per_frame;
  Span range, doppler, snr, period;
  std::size_t statics = 0, gaps = 0;
  mrio::TiUartFrame frame, first, last;
  double t = 0.0;
  while (in) {
    in.read(chunk.data(), static_cast<std::streamsize>(chunk.size()));
    parser.feed(reinterpret_cast<const std::uint8_t*>(chunk.data()), static_cast<std::size_t>(in.gcount()));
    while (parser.next(&frame)) {
      if (per_frame.empty()) {
        first = frame;
      } else {
        const double dt = mrio::tiCyclesToSeconds(last.time_cpu_cycles, frame.time_cpu_cycles, args.clock_hz);
        t += dt;
        period.add(dt);
        if (frame.frame_number != last.frame_number + 1) ++gaps;
      }
      per_frame.push_back(frame.points.size());
      statics += frame.static_points.size();
      for (const bool is_static : {false, true}) {
        for (const mrio::RadarPoint& p : is_static ? frame.static_points : frame.points) {
          if (!is_static) {
            range.add(p.p_r.norm());
            doppler.add(p.doppler);
            if (frame.has_snr) snr.add(p.intensity);
          }
          if (csv)
            fmt::print(csv, "{:.6f},{},{},{:.4f},{:.4f},{:.4f},{:.4f},{:.1f}\n", t, frame.frame_number,
                       is_static ? 1 : 0, p.p_r.x(), p.p_r.y(), p.p_r.z(), p.doppler, p.intensity);
        }
      }
      last = frame;
    }
  }
  if (csv && (std::fflush(csv) != 0 || std::ferror(csv))) {
    std::fclose(csv);
    throw std::runtime_error(fmt::format("error while writing '{}'", args.csv));
  }
  if (csv) std::fclose(csv);
  const mrio::TiUartStats& s = parser.stats();
  if (per_frame.empty()) {
    throw std::runtime_error(fmt::format(
        "no TI mmWave frame in '{}' ({} bytes searched for the magic word 02 01 04 03 06 05 08 07, {} "
        "damaged): is it the radar's data port, at its baud rate?",
        args.capture, s.bytes_skipped, s.frames_damaged));
  }
  std::vector<std::size_t> sorted = per_frame;
  std::sort(sorted.begin(), sorted.end());
  fmt::print("{}: {} frames ({} .. {}, {} gaps in the numbering), SDK {:#010x}, platform {:#x}\n",
             args.capture, per_frame.size(), first.frame_number, last.frame_number, gaps, last.version,
             last.platform);
  fmt::print("  header {} bytes, points read as {}\n", last.header_bytes,
             last.spherical ? "range/azimuth/elevation (Area Scanner)" : "x/y/z (out-of-box demo)");
  fmt::print("  frame period {} s at a {:.0f} MHz cycle counter ({:.1f} s in all)\n", period.str(4),
             args.clock_hz / 1e6, t);
  fmt::print("  points per frame: min {}, median {}, max {}; static points {}\n", sorted.front(),
             sorted[sorted.size() / 2], sorted.back(), statics);
  fmt::print("  range {} m, Doppler {} m/s, SNR {} dB\n", range.str(2), doppler.str(3), snr.str(1));
  fmt::print("  bytes skipped {}, damaged frames {}, TLVs of other types skipped {}\n", s.bytes_skipped,
             s.frames_damaged, s.tlvs_unknown);
  if (!args.csv.empty()) fmt::print("  points written to {}\n", args.csv);
}

}  // namespace

namespace mrio {

void registerUartCommand(CLI::App& app) {
  auto args = std::make_shared<UartArgs>();
  CLI::App* sub = app.add_subcommand(
      "uart",
      "Summarise a TI mmWave radar's UART capture: frames, rate, points, ranges, Doppler, SNR, damage");
  sub->add_option("capture", args->capture, "Bytes read from the radar's data port")->required();
  sub->add_option("--format", args->format,
                  "How TLV 1 holds points: auto (spherical with the Area Scanner's 44-byte header, "
                  "Cartesian with the 40-byte one), cartesian or spherical")
      ->check(CLI::IsMember({"auto", "cartesian", "spherical"}))
      ->capture_default_str();
  sub->add_option("--clock-hz", args->clock_hz,
                  "Rate of the frame header's cycle counter (IWR6843's R4F: 200 MHz)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  sub->add_option("--csv", args->csv,
                  "Write every point (t, frame, static, x, y, z in MRIO's radar frame, Doppler, SNR)");
  sub->callback([args]() { runUart(*args); });
}

}  // namespace mrio
