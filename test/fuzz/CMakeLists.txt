# Fuzz targets for the parsers: PointCloud2 decoding, TUM trajectories (and the metrics on them), run
# configurations (and the estimator a valid one creates), simulator truth sidecars, the TI mmWave
# UART stream.
#  - clang: libFuzzer binaries (cmake -DCMAKE_CXX_COMPILER=clang++), run e.g.
#      ./fuzz_tum_eval -max_total_time=60 CORPUS_COPY/   (libFuzzer adds its finds to that folder)
#  - otherwise: linked with fuzz_driver.cc and run as tests (Fuzz.*) on a fixed seed, under the
#    sanitizers in the sanitizer build.
set(_mrio_drivers_private ${CMAKE_CURRENT_SOURCE_DIR}/../../drivers/rosbag)
set(_corpus ${CMAKE_CURRENT_SOURCE_DIR}/corpus)

# mrio_add_fuzz_target(NAME SOURCES... LIBS libs... RUNS n CORPUS paths...)
function(mrio_add_fuzz_target name)
  cmake_parse_arguments(F "" "RUNS" "SOURCES;LIBS;CORPUS" ${ARGN})
  if(CMAKE_CXX_COMPILER_ID MATCHES Clang)
    add_executable(${name} ${F_SOURCES})
    target_compile_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined -fno-omit-frame-pointer)
    target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  else()
    add_executable(${name} ${F_SOURCES} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_driver.cc)
    add_test(NAME Fuzz.${name} COMMAND ${name} --runs ${F_RUNS} --seed 1 ${F_CORPUS}
      WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
    set_tests_properties(Fuzz.${name} PROPERTIES TIMEOUT 600)
  endif()
  target_compile_options(${name} PRIVATE ${MRIO_WARNINGS})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${_mrio_drivers_private})
  target_link_libraries(${name} PRIVATE ${F_LIBS})
endfunction()

# The decoder is compiled into its target so libFuzzer's coverage instrumentation sees it.
mrio_add_fuzz_target(fuzz_pointcloud_decode RUNS 100000
  SOURCES fuzz_pointcloud_decode.cc ${_mrio_drivers_private}/pointcloud_decode.cc LIBS mrio_core fmt::fmt)
mrio_add_fuzz_target(fuzz_tum_eval RUNS 200000 SOURCES fuzz_tum_eval.cc LIBS mrio_core CORPUS ${_corpus}/tum)
mrio_add_fuzz_target(fuzz_sim_sidecar RUNS 50000 SOURCES fuzz_sim_sidecar.cc LIBS mrio_pipeline
  CORPUS ${_corpus}/sidecar)
mrio_add_fuzz_target(fuzz_run_config RUNS 10000 SOURCES fuzz_run_config.cc LIBS mrio_pipeline
  CORPUS ${_corpus}/config ${CMAKE_SOURCE_DIR}/config/ti_mmwave_demo.yaml
  ${CMAKE_SOURCE_DIR}/config/ekf_rio_published.yaml ${CMAKE_SOURCE_DIR}/config/x_rio_published.yaml)
# Seeded with the real IWR6843 capture where the shared folder is there.
set(_uart_capture ${MRIO_SHARED_DIR}/data/uart/iwr6843_area_scanner_capture.bin)
if(NOT EXISTS ${_uart_capture})
  set(_uart_capture)
endif()
mrio_add_fuzz_target(fuzz_ti_uart RUNS 5000 SOURCES fuzz_ti_uart.cc LIBS mrio_uart CORPUS ${_uart_capture})
