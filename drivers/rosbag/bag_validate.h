#pragma once
// A check of a ROS 1 bag's record structure before rosbag_storage reads it. rosbag trusts the
// lengths and offsets it finds: on a damaged file it reads past its buffers (a bus error, not an
// exception). Reading the file's records once and checking every length, field and index offset
// turns that into an error naming the file and the byte.
#include <string>

namespace mrio::detail {

/// Why rosbag cannot open `path` from the file's own first record (not a bag, a ROS 2 file, cut
/// short, never closed), with the remedy; "" when nothing stands out.
std::string diagnoseUnopenableBag(const std::string& path);

/// Throws std::runtime_error naming the file, the byte offset and what is wrong. Compressed (bz2,
/// lz4) chunks are decompressed to walk their records.
void validateBagStructure(const std::string& path);

}  // namespace mrio::detail
