# Debian's ROS 1 packages (bookworm) ship catkin-style CMake configs; wrap what reading and
# writing bags needs into one imported target, mrio_ros::rosbag. No ROS master is needed.
find_path(MRIO_ROSBAG_INCLUDE_DIR rosbag/bag.h)
find_path(MRIO_PLUGINLIB_INCLUDE_DIR pluginlib/class_loader.hpp PATH_SUFFIXES pluginlib)
find_path(MRIO_CLASS_LOADER_INCLUDE_DIR class_loader/class_loader.hpp PATH_SUFFIXES class_loader)
find_path(MRIO_RCPPUTILS_INCLUDE_DIR rcpputils/filesystem_helper.hpp PATH_SUFFIXES rcpputils)
find_path(MRIO_RCUTILS_INCLUDE_DIR rcutils/types.h PATH_SUFFIXES rcutils)
find_path(MRIO_AMENT_INCLUDE_DIR ament_index_cpp/get_package_prefix.hpp PATH_SUFFIXES ament_index_cpp)
set(_mrio_ros_libs rosbag_storage roscpp_serialization rostime cpp_common console_bridge roslz4 class_loader)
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
