# Debian's ROS 1 packages (bookworm) ship catkin-style CMake configs; wrap what reading and
# writing bags needs into one imported target, mrio_ros::rosbag. No ROS master is needed.
find_path(MRIO_ROSBAG_INCLUDE_DIR rosbag/bag.h)
find_path(MRIO_PLUGINLIB_INCLUDE_DIR pluginlib/class_loader.hpp PATH_SUFFIXES pluginlib)
find_path(MRIO_CLASS_LOADER_INCLUDE_DIR class_loader/class_loader.hpp PATH_SUFFIXES class_loader)
find_path(MRIO_RCPPUTILS_INCLUDE_DIR rcpputils/filesystem_helper.hpp PATH_SUFFIXES rcpputils)
find_path(MRIO_RCUTILS_INCLUDE_DIR rcutils/types.h PATH_SUFFIXES rcutils)
find_path(MRIO_AMENT_INCLUDE_DIR ament_index_cpp/get_package_prefix.hpp PATH_SUFFIXES ament_index_cpp)
set(_mrio_ros_libs rosbag_storage roscpp_serialization rostime cpp_common console_bridge roslz4 bz2 class_loader)
set(_mrio_ros_paths)
foreach(lib IN LISTS _mrio_ros_libs)
  find_library(MRIO_ROS_LIB_${lib} ${lib})
  list(APPEND _mrio_ros_paths MRIO_ROS_LIB_${lib})
endforeach()
include(FindPackageHandleStandardArgs)
find_package_handle_standard_args(MrioRos REQUIRED_VARS MRIO_ROSBAG_INCLUDE_DIR MRIO_PLUGINLIB_INCLUDE_DIR
  MRIO_CLASS_LOADER_INCLUDE_DIR MRIO_RCPPUTILS_INCLUDE_DIR MRIO_RCUTILS_INCLUDE_DIR MRIO_AMENT_INCLUDE_DIR
  ${_mrio_ros_paths})
if(MrioRos_FOUND AND NOT TARGET mrio_ros::rosbag)
  add_library(mrio_ros::rosbag INTERFACE IMPORTED)
  set_target_properties(mrio_ros::rosbag PROPERTIES INTERFACE_INCLUDE_DIRECTORIES
    "${MRIO_ROSBAG_INCLUDE_DIR};${MRIO_PLUGINLIB_INCLUDE_DIR};${MRIO_CLASS_LOADER_INCLUDE_DIR};${MRIO_RCPPUTILS_INCLUDE_DIR};${MRIO_RCUTILS_INCLUDE_DIR};${MRIO_AMENT_INCLUDE_DIR}")
  set(_libs)
  foreach(lib IN LISTS _mrio_ros_libs)
    list(APPEND _libs ${MRIO_ROS_LIB_${lib}})
  endforeach()
  set_target_properties(mrio_ros::rosbag PROPERTIES INTERFACE_LINK_LIBRARIES "${_libs}")
  # ROS headers are not warning-clean under -Werror; mark them as system headers.
  set_target_properties(mrio_ros::rosbag PROPERTIES INTERFACE_SYSTEM_INCLUDE_DIRECTORIES
    "${MRIO_ROSBAG_INCLUDE_DIR};${MRIO_PLUGINLIB_INCLUDE_DIR};${MRIO_CLASS_LOADER_INCLUDE_DIR};${MRIO_RCPPUTILS_INCLUDE_DIR};${MRIO_RCUTILS_INCLUDE_DIR};${MRIO_AMENT_INCLUDE_DIR}")
endif()

# Optional: roscpp for the live node (drivers/ros_node). Debian: libroscpp-dev.
find_path(MRIO_ROSCPP_INCLUDE_DIR ros/node_handle.h)
find_library(MRIO_ROS_LIB_roscpp roscpp)
find_library(MRIO_ROS_LIB_rosconsole rosconsole)
find_library(MRIO_ROS_LIB_xmlrpcpp xmlrpcpp)
if(MrioRos_FOUND AND MRIO_ROSCPP_INCLUDE_DIR AND MRIO_ROS_LIB_roscpp AND MRIO_ROS_LIB_rosconsole
   AND MRIO_ROS_LIB_xmlrpcpp AND NOT TARGET mrio_ros::roscpp)
  add_library(mrio_ros::roscpp INTERFACE IMPORTED)
  set_target_properties(mrio_ros::roscpp PROPERTIES
    INTERFACE_INCLUDE_DIRECTORIES "${MRIO_ROSCPP_INCLUDE_DIR}"
    INTERFACE_SYSTEM_INCLUDE_DIRECTORIES "${MRIO_ROSCPP_INCLUDE_DIR}"
    INTERFACE_LINK_LIBRARIES "mrio_ros::rosbag;${MRIO_ROS_LIB_roscpp};${MRIO_ROS_LIB_rosconsole};${MRIO_ROS_LIB_xmlrpcpp}")
endif()
