# Runs at install time (from deploy/cmake/install.cmake's install(CODE)): writes deploy/scalestaind.service and
# deploy/scalestaind.toml with the paths of this install and installs them. deploy/ keeps the /usr/local
# paths of a manual install (the unit's header says how); CMAKE_INSTALL_PREFIX here is the install's own
# (`cmake --install --prefix`, or /usr when CPack builds the package), not the configure-time one.
set(prefix "${CMAKE_INSTALL_PREFIX}")
string(REGEX REPLACE "/+$" "" prefix "${prefix}")

file(READ "${SCALESTAIN_DEPLOY_DIR}/scalestaind.service" unit)
string(REPLACE "/usr/local/bin/scalestaind" "${prefix}/${SCALESTAIN_BINDIR}/scalestaind" unit "${unit}")
string(REPLACE "/usr/local/share/doc/scalestain" "${prefix}/${SCALESTAIN_DOCDIR}" unit "${unit}")
if(unit MATCHES "/usr/local/")
  message(FATAL_ERROR "deploy/scalestaind.service names a /usr/local path this install does not rewrite")
endif()

file(READ "${SCALESTAIN_DEPLOY_DIR}/scalestaind.toml" config)
string(REPLACE "\"/usr/share/scalestain/viewer\"" "\"${prefix}/${SCALESTAIN_DATADIR}/scalestain/viewer\""
  config "${config}")

# One folder per prefix, so that installs to different prefixes (a DESTDIR test, CPack) never share a file.
string(MAKE_C_IDENTIFIER "${prefix}" prefix_id)
set(rendered "${SCALESTAIN_RENDER_DIR}/${prefix_id}")
file(MAKE_DIRECTORY "${rendered}")
file(WRITE "${rendered}/scalestaind.service" "${unit}")
file(WRITE "${rendered}/scalestaind.toml" "${config}")

# Debian 12 keeps packaged units in /lib/systemd/system (not yet /usr/lib: the /usr-merge moratorium);
# any other prefix gets PREFIX/lib/systemd/system, which systemd also reads for /usr/local.
if(prefix STREQUAL "/usr")
  set(unit_dir "/lib/systemd/system")
else()
  set(unit_dir "${prefix}/lib/systemd/system")
endif()
file(INSTALL DESTINATION "${unit_dir}" TYPE FILE PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ
  FILES "${rendered}/scalestaind.service")
file(INSTALL DESTINATION "/etc/scalestain" TYPE FILE PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ
  FILES "${rendered}/scalestaind.toml")
