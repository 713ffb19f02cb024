# A separate project that consumes an installed MRIO through find_package (run by scripts/test.sh).
cmake_minimum_required(VERSION 3.25)
project(mrio_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(mrio REQUIRED)
add_executable(mrio_consumer main.cc)
target_link_libraries(mrio_consumer PRIVATE mrio::mrio_factory mrio::mrio_drivers)
