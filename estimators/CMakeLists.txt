# Ego-velocity, the two EKF stages and the estimator interface: Eigen only.
mrio_add_library(mrio_estimators INCLUDE include SOURCES
  common/*.cc ego_velocity/*.cc stage1/*.cc stage2/*.cc mrio_ekf/*.cc dead_reckoning/*.cc
  ekf_rio/*.cc)
target_link_libraries(mrio_estimators PUBLIC mrio_core)

# Radar map: PCL only here, where clouds are filtered and written.
mrio_add_library(mrio_mapping INCLUDE include SOURCES mapping/*.cc)
target_link_libraries(mrio_mapping PUBLIC mrio_core PRIVATE mrio_pcl::pcl)

# Creates any estimator by name; the only place that knows them all.
mrio_add_library(mrio_factory INCLUDE include SOURCES factory/*.cc)
target_link_libraries(mrio_factory PUBLIC mrio_estimators mrio_window mrio_config)

# The sliding-window smoother back end of mrio-window: the only library that uses Ceres.
mrio_add_library(mrio_window INCLUDE include SOURCES window/*.cc)
target_link_libraries(mrio_window PUBLIC mrio_estimators Ceres::ceres)
