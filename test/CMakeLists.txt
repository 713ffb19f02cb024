find_package(GTest REQUIRED)
include(GoogleTest)
# The shared data folder: $MRIO_SHARED_DIR when set (as the tests read it), else ../shared.
if(NOT "$ENV{MRIO_SHARED_DIR}" STREQUAL "")
  set(_mrio_shared_default "$ENV{MRIO_SHARED_DIR}")
else()
  set(_mrio_shared_default "${CMAKE_SOURCE_DIR}/../shared")
endif()
set(MRIO_SHARED_DIR "${_mrio_shared_default}" CACHE PATH "Shared data folder (paper, real recordings)")

# One test binary per architectural room; sources are globbed so each room owns its folder.
function(mrio_add_test_suite name folder)
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*.cc)
  if(NOT srcs)
    return()
  endif()
  add_executable(${name} ${srcs})
  target_compile_options(${name} PRIVATE ${MRIO_WARNINGS})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE ${ARGN} GTest::gtest GTest::gtest_main GTest::gmock)
  target_compile_definitions(${name} PRIVATE MRIO_SHARED_DIR_DEFAULT="${MRIO_SHARED_DIR}"
    MRIO_SOURCE_DIR="${CMAKE_SOURCE_DIR}" MRIO_BINARY_DIR="${CMAKE_BINARY_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "MRIO_BINARY_DIR=${CMAKE_BINARY_DIR}")
endfunction()

mrio_add_test_suite(test_core core mrio_core mrio_config)
mrio_add_test_suite(test_estimators estimators mrio_estimators mrio_factory mrio_mapping)
mrio_add_test_suite(test_drivers drivers mrio_drivers mrio_uart mrio_ros::rosbag)
mrio_add_test_suite(test_end_to_end end_to_end mrio_pipeline mrio_sim)
add_subdirectory(fuzz)
mrio_add_test_suite(test_sim sim mrio_sim mrio_drivers mrio_ros::rosbag)
mrio_add_test_suite(test_pipeline pipeline mrio_pipeline)

# The estimators on a loop from the independent simulator (tools/scripts/independent_sim.py), through
# the command line. Skipped (exit 77) where Debian's python3-numpy / -rosbag / -sensor-msgs are missing.
add_test(NAME CrossGenerator.EstimatorsOnTheIndependentSimulatorsLoop
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/end_to_end/cross_generator.py $<TARGET_FILE:mrio>)
set_tests_properties(CrossGenerator.EstimatorsOnTheIndependentSimulatorsLoop PROPERTIES
  SKIP_RETURN_CODE 77 TIMEOUT 600)

# tools/scripts/heading_bound.py (the information bound on heading quoted in the notes) against closed
# forms. Skipped (exit 77) where Debian's python3-numpy is missing.
add_test(NAME HeadingBound.MatchesTheClosedFormsOfAStraightDrive
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/end_to_end/heading_bound_test.py)
set_tests_properties(HeadingBound.MatchesTheClosedFormsOfAStraightDrive PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120)

# `mrio demo` (the README's main command) without plots: every estimator in its table and compare.csv.
add_test(NAME Demo.EveryEstimatorRunsAndIsTabulated
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/end_to_end/test_demo.sh $<TARGET_FILE:mrio>)
set_tests_properties(Demo.EveryEstimatorRunsAndIsTabulated PROPERTIES TIMEOUT 900)

# tools/scripts/accuracy_bench.sh (the README's tables) on two seeds of one group, and its argument errors.
add_test(NAME AccuracyBench.TwoSeedsOfOneGroupPrintTheirSummary
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/end_to_end/test_accuracy_bench.sh $<TARGET_FILE:mrio>)
set_tests_properties(AccuracyBench.TwoSeedsOfOneGroupPrintTheirSummary PROPERTIES TIMEOUT 600)

# The live node on a real ROS master (roscore, rosbag play), against the offline run of the same
# bag. Skipped (exit 77) where Debian's python3-roslaunch / python3-rosbag are missing; serial
# because the player runs at 4x real time.
if(TARGET mrio_node)
  foreach(est mrio-ekf mrio-window)
    add_test(NAME LiveNode.${est}.OnAMasterMatchesTheOfflineRun
      COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/ros/test_live_node.sh $<TARGET_FILE:mrio> $<TARGET_FILE:mrio_node> ${est})
    set_tests_properties(LiveNode.${est}.OnAMasterMatchesTheOfflineRun PROPERTIES
      SKIP_RETURN_CODE 77 TIMEOUT 180 RUN_SERIAL TRUE)
  endforeach()
  add_test(NAME LiveNode.mrio-batch.IsRefused
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/ros/test_live_node.sh $<TARGET_FILE:mrio> $<TARGET_FILE:mrio_node> mrio-batch)
  set_tests_properties(LiveNode.mrio-batch.IsRefused PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120 RUN_SERIAL TRUE)
endif()

# `mrio uart` on the real IWR6843 capture (where the shared folder is there): every frame found.
if(EXISTS ${MRIO_SHARED_DIR}/data/uart/iwr6843_area_scanner_capture.bin)
  add_test(NAME Uart.SummarisesTheRealCapture
    COMMAND $<TARGET_FILE:mrio> uart ${MRIO_SHARED_DIR}/data/uart/iwr6843_area_scanner_capture.bin)
  set_tests_properties(Uart.SummarisesTheRealCapture PROPERTIES
    PASS_REGULAR_EXPRESSION "331 frames \\(1 \\.\\. 331, 0 gaps.*damaged frames 0")
endif()
