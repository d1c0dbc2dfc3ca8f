# Install rules: `cmake --install build --prefix /usr` (what the Debian package does, deploy/cmake/packaging.cmake)
# puts the programs in /usr/bin, the viewer bundle in /usr/share/scalestain/viewer, the Prometheus rules in
# /usr/share/scalestain/prometheus, the docs in /usr/share/doc/scalestain, the systemd unit in
# /lib/systemd/system and the configuration in /etc/scalestain/scalestaind.toml (always /etc: it is where the
# unit and the daemon's default --config look). The unit and the configuration name installed paths, so they
# are rendered from deploy/ at install time with the prefix the install uses (deploy/cmake/render_deploy_files.cmake).
include(GNUInstallDirs)

# The viewer bundle is built by deploy/install-deps.sh (viewer_npm: npm ci and npm run build in
# service/viewer), not by CMake. A tree without it still builds and tests; installing it fails first thing.
set(SCALESTAIN_VIEWER_DIST ${PROJECT_SOURCE_DIR}/service/viewer/dist)
if(NOT EXISTS ${SCALESTAIN_VIEWER_DIST}/index.html)
  message(WARNING "${SCALESTAIN_VIEWER_DIST}/index.html is missing: `cmake --install` and the package will "
    "fail until deploy/install-deps.sh builds the viewer bundle (its viewer_npm step)")
endif()
install(CODE "
  if(NOT EXISTS \"${SCALESTAIN_VIEWER_DIST}/index.html\")
    message(FATAL_ERROR \"the viewer bundle ${SCALESTAIN_VIEWER_DIST} is missing: run deploy/install-deps.sh \"
      \"(its viewer_npm step: npm ci and npm run build in service/viewer), then install again\")
  endif()")
install(TARGETS scalestain scalestaind RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

install(DIRECTORY ${SCALESTAIN_VIEWER_DIST}/ DESTINATION ${CMAKE_INSTALL_DATADIR}/scalestain/viewer)

install(FILES ${PROJECT_SOURCE_DIR}/deploy/prometheus/scalestain-scrape.yml
  ${PROJECT_SOURCE_DIR}/deploy/prometheus/scalestain-alerts.yml
  ${PROJECT_SOURCE_DIR}/deploy/prometheus/scalestain-alerts.test.yml
  DESTINATION ${CMAKE_INSTALL_DATADIR}/scalestain/prometheus)

install(FILES ${PROJECT_SOURCE_DIR}/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
# The upstream changelog under the name and compression Debian's policy gives it (changelog.gz, 12.7).
execute_process(COMMAND gzip -9nc ${PROJECT_SOURCE_DIR}/CHANGELOG.md OUTPUT_FILE ${PROJECT_BINARY_DIR}/changelog.gz
  RESULT_VARIABLE changelog_gzip)
if(NOT changelog_gzip EQUAL 0)
  message(FATAL_ERROR "gzip of CHANGELOG.md failed (${changelog_gzip})")
endif()
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/CHANGELOG.md)
install(FILES ${PROJECT_BINARY_DIR}/changelog.gz DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR}/docs)

# The unit and the configuration, with the install-time prefix (cmake --install --prefix, or CPack's /usr).
install(CODE "
  set(SCALESTAIN_DEPLOY_DIR \"${PROJECT_SOURCE_DIR}/deploy\")
  set(SCALESTAIN_RENDER_DIR \"${PROJECT_BINARY_DIR}/install-rendered\")
  set(SCALESTAIN_BINDIR \"${CMAKE_INSTALL_BINDIR}\")
  set(SCALESTAIN_DATADIR \"${CMAKE_INSTALL_DATADIR}\")
  set(SCALESTAIN_DOCDIR \"${CMAKE_INSTALL_DOCDIR}\")
  include(\"${CMAKE_CURRENT_LIST_DIR}/render_deploy_files.cmake\")")
