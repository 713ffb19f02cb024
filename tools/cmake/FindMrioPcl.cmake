# PCL's own CMake config drags in VTK (and, through it, MPI and Qt) even for pcl_common/io/
# filters. MRIO needs only those three, so wrap them in a lean imported target: mrio_pcl::pcl.
find_path(MRIO_PCL_INCLUDE_DIR pcl/point_types.h PATH_SUFFIXES pcl-1.13 pcl-1.12 pcl-1.14)
find_path(MRIO_BOOST_INCLUDE_DIR boost/version.hpp)
find_library(MRIO_PCL_COMMON_LIB pcl_common)
find_library(MRIO_PCL_IO_LIB pcl_io)
find_library(MRIO_PCL_FILTERS_LIB pcl_filters)
include(FindPackageHandleStandardArgs)
find_package_handle_standard_args(MrioPcl REQUIRED_VARS MRIO_PCL_INCLUDE_DIR MRIO_BOOST_INCLUDE_DIR
  MRIO_PCL_COMMON_LIB MRIO_PCL_IO_LIB MRIO_PCL_FILTERS_LIB)
if(MrioPcl_FOUND AND NOT TARGET mrio_pcl::pcl)
  add_library(mrio_pcl::pcl INTERFACE IMPORTED)
  set_target_properties(mrio_pcl::pcl PROPERTIES
    INTERFACE_INCLUDE_DIRECTORIES "${MRIO_PCL_INCLUDE_DIR};${MRIO_BOOST_INCLUDE_DIR}"
    INTERFACE_SYSTEM_INCLUDE_DIRECTORIES "${MRIO_PCL_INCLUDE_DIR};${MRIO_BOOST_INCLUDE_DIR}"
    INTERFACE_LINK_LIBRARIES "${MRIO_PCL_FILTERS_LIB};${MRIO_PCL_IO_LIB};${MRIO_PCL_COMMON_LIB}")
endif()
