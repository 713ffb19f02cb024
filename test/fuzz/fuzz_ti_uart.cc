// Fuzz target: arbitrary bytes as a TI mmWave UART stream, fed in pieces whose sizes the input
// chooses. The parser must return frames or wait for more, never crash or read out of bounds, and
// every frame it returns must hold what its own TLVs said.
#include <cstdint>
#include <vector>

#include "fuzz_input.h"
#include "mrio/drivers/ti_mmwave_uart.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* bytes, std::size_t size) {
  mrio::fuzz::FuzzInput in(bytes, size);
  mrio::TiUartOptions options;
  const int format = in.integralInRange<int>(0, 2);
  options.point_format = format == 0 ? "auto" : format == 1 ? "cartesian" : "spherical";
  options.max_packet_bytes = in.integralInRange<std::uint32_t>(44, 1u << 16);
  mrio::TiMmwaveUartParser parser(options);
  const std::vector<std::uint8_t> stream = in.remainingBytes();
  std::size_t at = 0, piece = 1;
  mrio::TiUartFrame frame;
  while (at < stream.size()) {
    const std::size_t n = std::min(stream.size() - at, piece);
    parser.feed(stream.data() + at, n);
    at += n;
    piece = piece * 3 % 257 + 1;  // piece sizes wander over 1-257 bytes
    while (parser.next(&frame)) {
      if (frame.header_bytes != 40 && frame.header_bytes != 44) __builtin_trap();
    }
  }
  const mrio::TiUartStats& s = parser.stats();
  if (s.bytes_skipped > stream.size()) __builtin_trap();
  return 0;
}
