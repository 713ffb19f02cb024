# The TI mmWave demos' UART stream (no middleware).
mrio_add_library(mrio_uart INCLUDE include SOURCES uart/*.cc)
target_link_libraries(mrio_uart PUBLIC mrio_core)

# ROS 1 bags (no master needed). ROS lives only here.
mrio_add_library(mrio_drivers INCLUDE include SOURCES rosbag/*.cc)
target_link_libraries(mrio_drivers PUBLIC mrio_core PRIVATE mrio_ros::rosbag fmt::fmt)

# The live node (roscpp, optional: Debian's libroscpp-dev). It resolves its input with the run
# pipeline (tools/pipeline), so live runs and recordings follow the same config and discovery.
option(MRIO_BUILD_ROS_NODE "Build the live ROS 1 node mrio_node (needs roscpp)" ON)
if(MRIO_BUILD_ROS_NODE AND TARGET mrio_ros::roscpp)
  add_executable(mrio_node ros_node/mrio_node.cc ros_node/live_node.cc)
  target_include_directories(mrio_node PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/rosbag)
  target_compile_options(mrio_node PRIVATE ${MRIO_WARNINGS})
  target_link_libraries(mrio_node PRIVATE mrio_pipeline mrio_drivers mrio_ros::roscpp fmt::fmt)
  install(TARGETS mrio_node RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
elseif(MRIO_BUILD_ROS_NODE)
  message(STATUS "roscpp not found (libroscpp-dev): the live node mrio_node is not built")
endif()
