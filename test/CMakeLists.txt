find_package(GTest REQUIRED)
include(GoogleTest)
set(MRIO_SHARED_DIR "${CMAKE_SOURCE_DIR}/../shared" CACHE PATH "Shared data folder (paper, real recordings)")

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
mrio_add_test_suite(test_drivers drivers mrio_drivers mrio_ros::rosbag)
mrio_add_test_suite(test_end_to_end end_to_end mrio_pipeline)
add_subdirectory(fuzz)
