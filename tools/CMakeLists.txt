# The run pipeline shared by the subcommands (config, rig resolution, outputs, summary).
mrio_add_library(mrio_pipeline INCLUDE pipeline/include SOURCES pipeline/src/*.cc)
target_link_libraries(mrio_pipeline PUBLIC mrio_factory mrio_mapping mrio_drivers mrio_config fmt::fmt Threads::Threads)
install(DIRECTORY pipeline/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

# One file per subcommand.
file(GLOB tool_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_executable(mrio ${tool_srcs})
target_compile_options(mrio PRIVATE ${MRIO_WARNINGS})
target_link_libraries(mrio PRIVATE mrio_pipeline mrio_sim mrio_uart CLI11::CLI11 fmt::fmt)
install(TARGETS mrio RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(PROGRAMS plot_run.py DESTINATION ${CMAKE_INSTALL_DATADIR}/mrio/tools OPTIONAL)
target_compile_definitions(mrio_pipeline PRIVATE MRIO_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

# The subterranean multi-radar simulator behind `mrio sim`.
mrio_add_library(mrio_sim INCLUDE sim/include SOURCES sim/src/*.cc)
target_link_libraries(mrio_sim PUBLIC mrio_core mrio_drivers mrio_pipeline)
