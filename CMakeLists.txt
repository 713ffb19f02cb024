cmake_minimum_required(VERSION 3.25)
project(mrio VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(MRIO_BUILD_TESTS "Build the GoogleTest suite" ON)
option(MRIO_BUILD_BENCHMARKS "Build the Google Benchmark targets" ON)
option(MRIO_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

set(MRIO_WARNINGS -Wall -Wextra -Werror -Wno-deprecated-declarations)
if(MRIO_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
  # Eigen allocates its own aligned blocks under ASan (it does not trust ASan's malloc), the
  # Debian-built Ceres does not: a sparse matrix Eigen's templates allocate here and Ceres frees
  # there (its EIGEN_SPARSE Cholesky) is then a bad free. glibc's and ASan's malloc align to 16,
  # Eigen's default here, so both sides can use plain malloc.
  add_compile_definitions(EIGEN_MALLOC_ALREADY_ALIGNED=1)
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/tools/cmake)
include(GNUInstallDirs)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(fmt REQUIRED)
find_package(spdlog REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)
find_package(MrioPcl REQUIRED)
find_package(Ceres 2.1 REQUIRED)
find_package(MrioRos REQUIRED)

# mrio_add_library(name INCLUDE dir SOURCES glob...) : one library per architectural room.
function(mrio_add_library name)
  cmake_parse_arguments(ARG "" "INCLUDE" "SOURCES" ${ARGN})
  set(srcs)
  foreach(pattern IN LISTS ARG_SOURCES)
    file(GLOB found CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${pattern})
    list(APPEND srcs ${found})
  endforeach()
  add_library(${name} ${srcs})
  add_library(mrio::${name} ALIAS ${name})
  target_include_directories(${name} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/${ARG_INCLUDE}>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_compile_options(${name} PRIVATE ${MRIO_WARNINGS})
  set_target_properties(${name} PROPERTIES POSITION_INDEPENDENT_CODE ON EXPORT_NAME ${name})
  install(TARGETS ${name} EXPORT mrioTargets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
endfunction()

add_subdirectory(core)
add_subdirectory(estimators)
add_subdirectory(drivers)
add_subdirectory(tools)

if(MRIO_BUILD_TESTS)
  enable_testing()
  add_subdirectory(test)
endif()

# ---- install and package export ----
include(CMakePackageConfigHelpers)
install(DIRECTORY core/include/ estimators/include/ drivers/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY config/ DESTINATION ${CMAKE_INSTALL_DATADIR}/mrio/config)
install(EXPORT mrioTargets NAMESPACE mrio:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/mrio)
install(FILES tools/cmake/FindMrioRos.cmake tools/cmake/FindMrioPcl.cmake DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/mrio)
configure_package_config_file(tools/cmake/mrioConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/mrioConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/mrio)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/mrioConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/mrioConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/mrioConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/mrio)
