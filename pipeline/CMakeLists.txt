# Pure image processing: pixels in, pixels out. No DCMTK, no sockets, no files
# (tests/scripts/check_module_boundaries.sh checks the includes).
file(GLOB PIPELINE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(scalestain_pipeline STATIC ${PIPELINE_SOURCES})
target_include_directories(scalestain_pipeline PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(scalestain_pipeline
  PUBLIC Threads::Threads
  PRIVATE PkgConfig::TURBOJPEG PkgConfig::OPENJPEG PNG::PNG)
