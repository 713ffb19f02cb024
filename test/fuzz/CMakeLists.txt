# libFuzzer targets (clang only): cmake -DCMAKE_CXX_COMPILER=clang++, then run e.g.
#   ./fuzz_pointcloud_decode -max_total_time=60
if(CMAKE_CXX_COMPILER_ID MATCHES Clang)
  set(_mrio_drivers_private ${CMAKE_CURRENT_SOURCE_DIR}/../../drivers/rosbag)
  # The decoder is compiled into the target so libFuzzer's coverage instrumentation sees it.
  add_executable(fuzz_pointcloud_decode fuzz_pointcloud_decode.cc ${_mrio_drivers_private}/pointcloud_decode.cc)
  target_include_directories(fuzz_pointcloud_decode PRIVATE ${_mrio_drivers_private})
  target_compile_options(fuzz_pointcloud_decode PRIVATE ${MRIO_WARNINGS} -fsanitize=fuzzer,address,undefined
    -fno-omit-frame-pointer)
  target_link_options(fuzz_pointcloud_decode PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(fuzz_pointcloud_decode PRIVATE mrio_core fmt::fmt)
endif()
