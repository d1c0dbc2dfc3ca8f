# The Debian package, built by CPack from the install rules (deploy/cmake/install.cmake):
#   cmake --build build --target package      (builds everything first), or
#   bash deploy/package.sh                    (only the programs, then cpack)
# gives build/scalestain_VERSION-1_ARCH.deb. Its Depends come from dpkg-shlibdeps (dpkg-dev) on the two
# programs, plus adduser for the maintainer scripts (deploy/debian/: the service account, the state folder,
# the unit enabled but not started). /etc/scalestain/scalestaind.toml is a conffile: an upgrade keeps a
# site's edits. tests/integration/test_package_deb.py checks the package with dpkg-deb and lintian.
#
# lintian (Debian 12) on the package reports no error; the warnings that stay, and why:
# - no-manual-page (usr/bin/scalestain, usr/bin/scalestaind): both print their usage with --help, and the
#   README and docs/ in /usr/share/doc/scalestain are their manual; there are no man pages to install.
# - initial-upload-closes-no-bugs (changelog.Debian.gz): the package is built from the project's tree for
#   the sites that run it, not uploaded to Debian's archive, so there is no ITP bug to close.
# Its informational tags (lintian -I): hardening-no-bindnow and hardening-no-fortify-functions (the build
# uses CMake's Release flags, not dpkg-buildflags', for every tree alike), binary-has-unneeded-section
# .comment (CPack's strip keeps it), package-contains-documentation-outside-usr-share-doc (the viewer's
# index.html is the web page the daemon serves, not documentation), package-supports-alternative-init-but-
# no-init.d-script (the daemon is run by systemd only).
set(SCALESTAIN_DEB_RELEASE 1)
set(SCALESTAIN_DEB_VERSION ${PROJECT_VERSION}-${SCALESTAIN_DEB_RELEASE})

# Debian's files in the docs folder: the copyright statement and a compressed Debian changelog.
set(deb_dir ${PROJECT_BINARY_DIR}/debian)
configure_file(${PROJECT_SOURCE_DIR}/deploy/debian/changelog ${deb_dir}/changelog @ONLY)
execute_process(COMMAND gzip -9nc ${deb_dir}/changelog OUTPUT_FILE ${deb_dir}/changelog.Debian.gz
  RESULT_VARIABLE gzip_result)
if(NOT gzip_result EQUAL 0)
  message(FATAL_ERROR "gzip of ${deb_dir}/changelog failed (${gzip_result})")
endif()
install(FILES ${PROJECT_SOURCE_DIR}/deploy/debian/copyright ${deb_dir}/changelog.Debian.gz
  DESTINATION ${CMAKE_INSTALL_DOCDIR})

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME scalestain)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_VENDOR scalestain)
set(CPACK_PACKAGE_CONTACT "scalestain <dev@scalestain.invalid>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "Scale Stain pyramids for DICOM whole-slide images")
# /usr, with DESTDIR: the absolute destinations (/etc/scalestain, /lib/systemd/system) land in the package.
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_SET_DESTDIR ON)
set(CPACK_INSTALL_PREFIX /usr)  # the install prefix CPack uses with DESTDIR
set(CPACK_STRIP_FILES ON)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_RELEASE ${SCALESTAIN_DEB_RELEASE})
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
# The long description (CPack puts the summary above it as the synopsis); lines of at most 80 characters.
set(CPACK_DEBIAN_PACKAGE_DESCRIPTION "A daemon, scalestaind, runs beside a PACS: it receives slides by C-STORE,
computes their Scale Stain series (sparse IHC and special stains made visible
in the overview) and sends them back as derived DICOM series any viewer can
show; it serves them over DIMSE and DICOMweb, with a browser viewer. A CLI,
scalestain, does the same offline on files.")
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
# adduser: the service account. deb-systemd-helper and deb-systemd-invoke come from init-system-helpers,
# which is Essential in Debian 12 (lintian rejects depending on it without a version).
set(CPACK_DEBIAN_PACKAGE_DEPENDS "adduser")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA ${PROJECT_SOURCE_DIR}/deploy/debian/postinst
  ${PROJECT_SOURCE_DIR}/deploy/debian/prerm ${PROJECT_SOURCE_DIR}/deploy/debian/postrm
  ${PROJECT_SOURCE_DIR}/deploy/debian/conffiles)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
# Only the package is built here; `make package_source` has nothing to offer (the repository is the source).
set(CPACK_SOURCE_GENERATOR "")
include(CPack)
