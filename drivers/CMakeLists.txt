# ROS 1 bags (no master needed). ROS lives only here.
mrio_add_library(mrio_drivers INCLUDE include SOURCES rosbag/*.cc)
target_link_libraries(mrio_drivers PUBLIC mrio_core PRIVATE mrio_ros::rosbag fmt::fmt)
