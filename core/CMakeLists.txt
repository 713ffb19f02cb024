# The core knows no middleware: Eigen only.
mrio_add_library(mrio_core INCLUDE include SOURCES src/*.cc)
target_link_libraries(mrio_core PUBLIC Eigen3::Eigen)

# Strict YAML configuration loading (kept out of mrio_core so the core stays Eigen-only).
mrio_add_library(mrio_config INCLUDE include SOURCES config/*.cc)
target_link_libraries(mrio_config PUBLIC mrio_core yaml-cpp fmt::fmt)
