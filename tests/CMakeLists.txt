# Tests mirror the modules. Each tests/<module>/test_*.cpp is its own GoogleTest program linked against the
# module it tests; tests/scripts/*.py are checks against independent tools (scikit-image, pydicom), run by
# Debian's python3 so that its packages are the ones found.
find_package(GTest REQUIRED)
include(GoogleTest)

set(SCALESTAIN_TEST_DATA ${CMAKE_CURRENT_SOURCE_DIR}/data)
set(SCALESTAIN_SHARED_DATA ${PROJECT_SOURCE_DIR}/../shared/data/real)

function(scalestain_add_gtests dir library)
  # `dir` is a module's test folder (dicom/read); its tests are named dicom.read.Suite.Test and labelled with
  # the layer (dicom). Extra libraries (ARGN) are for tests that build unusual inputs with a codec library
  # directly.
  file(GLOB tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/test_*.cpp)
  string(REPLACE "/" "_" stem ${dir})
  string(REPLACE "/" "." prefix ${dir})
  string(REGEX REPLACE "/.*" "" layer ${dir})
  foreach(src ${tests})
    get_filename_component(name ${src} NAME_WE)
    set(target ${stem}_${name})
    add_executable(${target} ${src})
    target_link_libraries(${target} PRIVATE ${library} ${ARGN} GTest::gtest GTest::gtest_main)
    # Test support headers: tests/test_support/ for every test, tests/<layer>/*_support.hpp for the layer's
    # module folders.
    target_include_directories(${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/test_support
      ${CMAKE_CURRENT_SOURCE_DIR}/${layer})
    target_compile_definitions(${target} PRIVATE
      SCALESTAIN_TEST_DATA="${SCALESTAIN_TEST_DATA}"
      SCALESTAIN_SHARED_DATA="${SCALESTAIN_SHARED_DATA}")
    gtest_discover_tests(${target} TEST_PREFIX "${prefix}." DISCOVERY_MODE PRE_TEST
      PROPERTIES LABELS ${layer})
  endforeach()
endfunction()

scalestain_add_gtests(pipeline/base scalestain_base)
scalestain_add_gtests(pipeline scalestain_pipeline)
scalestain_add_gtests(pipeline/codecs scalestain_codecs PkgConfig::OPENJPEG PkgConfig::TURBOJPEG)
foreach(module core read write net)
  scalestain_add_gtests(dicom/${module} scalestain_dicom)
endforeach()
scalestain_add_gtests(service/convert scalestain_convert)
scalestain_add_gtests(service/synth scalestain_synth)
foreach(module common store jobs forward publish dimse http dicomweb daemon)
  scalestain_add_gtests(service/${module} scalestain_service_daemon)
endforeach()

# Each module includes only the modules below it, no other module's detail/ headers, and only its own
# third-party libraries (DCMTK in dicom/, SQLite in service/common/, ...); pipeline/ stays free of them all.
add_test(NAME layout.module_boundaries
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/check_module_boundaries.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(layout.module_boundaries PROPERTIES LABELS layout)
add_test(NAME layout.clang_format COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/check_format.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(layout.clang_format PROPERTIES LABELS layout)

# Script tests: each receives the CLI's path and the data folders; exit 77 means "skipped" (with a reason).
find_program(DEBIAN_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
file(GLOB script_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/scripts/test_*.py)
foreach(script ${script_tests})
  get_filename_component(name ${script} NAME_WE)
  add_test(NAME scripts.${name}
    COMMAND ${DEBIAN_PYTHON3} ${script}
      --cli $<TARGET_FILE:scalestain> --data ${SCALESTAIN_TEST_DATA} --shared ${SCALESTAIN_SHARED_DATA}
      --work ${CMAKE_CURRENT_BINARY_DIR}/work/${name})
  set_tests_properties(scripts.${name} PROPERTIES SKIP_RETURN_CODE 77 LABELS scripts)
endforeach()

# End-to-end and fault tests of scalestaind (found next to the CLI), with the same arguments. They start real
# daemons, DCMTK tools and Orthanc on free loopback ports; RUN_SERIAL keeps their timing-sensitive faults
# (kill -9 mid-transfer, mid-job) away from CPU contention by other tests.
file(GLOB integration_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/integration/test_*.py)
foreach(script ${integration_tests})
  get_filename_component(name ${script} NAME_WE)
  add_test(NAME integration.${name}
    COMMAND ${DEBIAN_PYTHON3} ${script}
      --cli $<TARGET_FILE:scalestain> --data ${SCALESTAIN_TEST_DATA} --shared ${SCALESTAIN_SHARED_DATA}
      --work ${CMAKE_CURRENT_BINARY_DIR}/work/integration/${name})
  set_tests_properties(integration.${name} PROPERTIES SKIP_RETURN_CODE 77 LABELS integration RUN_SERIAL TRUE
    TIMEOUT 600)
endforeach()

if(SCALESTAIN_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()

# Viewer checks of the derived series (Orthanc's WSI plugin above, registered by the loop over
# integration/test_*.py; dicom-microscopy-viewer in Chromium here). SCALESTAIN_VIEWER_CODEC is the codec they
# convert with: empty = the CLI's default, which is what a user gets and so what must display.
set(SCALESTAIN_VIEWER_CODEC "" CACHE STRING "codec of the viewer tests' derived series (empty: the CLI's default)")
set_tests_properties(integration.test_orthanc_wsi_tiles PROPERTIES
  ENVIRONMENT "SCALESTAIN_VIEWER_CODEC=${SCALESTAIN_VIEWER_CODEC}")
add_test(NAME browser.test_viewer_dicomweb
  COMMAND ${DEBIAN_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/browser/test_viewer_dicomweb.py
    --cli $<TARGET_FILE:scalestain> --data ${SCALESTAIN_TEST_DATA} --shared ${SCALESTAIN_SHARED_DATA}
    --work ${CMAKE_CURRENT_BINARY_DIR}/work/browser/test_viewer_dicomweb)
set_tests_properties(browser.test_viewer_dicomweb PROPERTIES SKIP_RETURN_CODE 77 LABELS browser RUN_SERIAL TRUE
  TIMEOUT 600 ENVIRONMENT "SCALESTAIN_VIEWER_CODEC=${SCALESTAIN_VIEWER_CODEC}")
# The Parametric Map carrier overlaid on its slide by dicom-microscopy-viewer over Orthanc's DICOMweb: the
# stained objects show the overlay colour blended at the opacity, the background stays the source's, a copy
# in another Frame of Reference is not drawn.
add_test(NAME browser.test_viewer_parametric_map
  COMMAND ${DEBIAN_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/browser/test_viewer_parametric_map.py
    --cli $<TARGET_FILE:scalestain> --data ${SCALESTAIN_TEST_DATA} --shared ${SCALESTAIN_SHARED_DATA}
    --work ${CMAKE_CURRENT_BINARY_DIR}/work/browser/test_viewer_parametric_map)
set_tests_properties(browser.test_viewer_parametric_map PROPERTIES SKIP_RETURN_CODE 77 LABELS browser
  RUN_SERIAL TRUE TIMEOUT 600 ENVIRONMENT "SCALESTAIN_VIEWER_CODEC=${SCALESTAIN_VIEWER_CODEC}")
# The Scale Stain viewer (service/viewer, its bundle in service/viewer/dist) over Orthanc's DICOMweb: its GPU
# blend against the formula computed from the DICOM files, the picker, the URL state. J2K maps (decoded in the
# browser by OpenJPEG's WebAssembly build) whatever SCALESTAIN_VIEWER_CODEC says.
add_test(NAME browser.test_scalestain_viewer
  COMMAND ${DEBIAN_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/browser/test_scalestain_viewer.py
    --cli $<TARGET_FILE:scalestain> --data ${SCALESTAIN_TEST_DATA} --shared ${SCALESTAIN_SHARED_DATA}
    --work ${CMAKE_CURRENT_BINARY_DIR}/work/browser/test_scalestain_viewer)
set_tests_properties(browser.test_scalestain_viewer PROPERTIES SKIP_RETURN_CODE 77 LABELS browser RUN_SERIAL TRUE
  TIMEOUT 600)
# The same viewer served by scalestaind itself (/viewer) over its own DICOMweb, as a hospital runs it.
add_test(NAME browser.test_scalestain_viewer_scalestaind
  COMMAND ${DEBIAN_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/browser/test_scalestain_viewer.py --server scalestaind
    --cli $<TARGET_FILE:scalestain> --data ${SCALESTAIN_TEST_DATA} --shared ${SCALESTAIN_SHARED_DATA}
    --work ${CMAKE_CURRENT_BINARY_DIR}/work/browser/test_scalestain_viewer_scalestaind)
set_tests_properties(browser.test_scalestain_viewer_scalestaind PROPERTIES SKIP_RETURN_CODE 77 LABELS browser
  RUN_SERIAL TRUE TIMEOUT 600)
# And with the daemon requiring a bearer token (http.tokens_file), given to the page as #token=...
add_test(NAME browser.test_scalestain_viewer_scalestaind_token
  COMMAND ${DEBIAN_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/browser/test_scalestain_viewer.py --server scalestaind
    --token --cli $<TARGET_FILE:scalestain> --data ${SCALESTAIN_TEST_DATA} --shared ${SCALESTAIN_SHARED_DATA}
    --work ${CMAKE_CURRENT_BINARY_DIR}/work/browser/test_scalestain_viewer_scalestaind_token)
set_tests_properties(browser.test_scalestain_viewer_scalestaind_token PROPERTIES SKIP_RETURN_CODE 77 LABELS browser
  RUN_SERIAL TRUE TIMEOUT 600)

# dicomweb-client (npm) in Chromium against scalestaind: QIDO-RS, WADO-RS and STOW-RS calls and their values.
add_test(NAME browser.test_dicomweb_client
  COMMAND ${DEBIAN_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/browser/test_dicomweb_client.py
    --cli $<TARGET_FILE:scalestain> --data ${SCALESTAIN_TEST_DATA} --shared ${SCALESTAIN_SHARED_DATA}
    --work ${CMAKE_CURRENT_BINARY_DIR}/work/browser/test_dicomweb_client)
set_tests_properties(browser.test_dicomweb_client PROPERTIES SKIP_RETURN_CODE 77 LABELS browser RUN_SERIAL TRUE
  TIMEOUT 600)

# The job API's viewer_url of a job the daemon ran, opened in Chromium: the viewer shows that slide.
add_test(NAME browser.test_viewer_job_link
  COMMAND ${DEBIAN_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/browser/test_viewer_job_link.py
    --cli $<TARGET_FILE:scalestain> --data ${SCALESTAIN_TEST_DATA} --shared ${SCALESTAIN_SHARED_DATA}
    --work ${CMAKE_CURRENT_BINARY_DIR}/work/browser/test_viewer_job_link)
set_tests_properties(browser.test_viewer_job_link PROPERTIES SKIP_RETURN_CODE 77 LABELS browser RUN_SERIAL TRUE
  TIMEOUT 600)

# The same viewer check against scalestaind's own DICOMweb (/dicom-web) instead of Orthanc's.
add_test(NAME browser.test_viewer_dicomweb_scalestaind
  COMMAND ${DEBIAN_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/browser/test_viewer_dicomweb.py --server scalestaind
    --cli $<TARGET_FILE:scalestain> --data ${SCALESTAIN_TEST_DATA} --shared ${SCALESTAIN_SHARED_DATA}
    --work ${CMAKE_CURRENT_BINARY_DIR}/work/browser/test_viewer_dicomweb_scalestaind)
set_tests_properties(browser.test_viewer_dicomweb_scalestaind PROPERTIES SKIP_RETURN_CODE 77 LABELS browser
  RUN_SERIAL TRUE TIMEOUT 600 ENVIRONMENT "SCALESTAIN_VIEWER_CODEC=${SCALESTAIN_VIEWER_CODEC}")
