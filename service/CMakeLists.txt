# Daemon and CLI wiring, one library per stage of the daemon's flow:
#   convert/  slide conversion, used by the CLI and the daemon alike: a WSI series in, its Scale Stain derived
#             series (and the blended preview) out
#   synth/    synthetic IHC slides with their ground truth, written as a scanner would (`scalestain synth`,
#             tests and benchmarks; the daemon does not link it)
#   common/   errors to statuses, logging, metrics, JSON text (nlohmann-json), the database interface (SQLite,
#             PostgreSQL) and the index schema
#   store/    the durable instance store, its layout on disk, recovery and the catalog of what it holds
#   jobs/     intake (store, then schedule), the job queue, the scheduler, processing rules, the workers
#   forward/  the outbox and the forwarder that sends derived series to the destinations
#   publish/  a conversion's result into the store and the outbox, withdrawing the series it replaces
#   dimse/    the daemon's answers to DICOM traffic: C-STORE into the intake, C-FIND/C-MOVE/C-GET from the
#             catalog
#   http/     the HTTP(S) server, its access gate and its routes (health, job API)
#   dicomweb/ DICOMweb (QIDO-RS, WADO-RS, STOW-RS) on the HTTP server, from the catalog and into the intake
#   daemon/   configuration and the Daemon that wires the stages; main() stays thin
#   cli/      the scalestain command line
find_package(SQLite3 REQUIRED)
find_package(Boost 1.74 REQUIRED)
find_package(OpenSSL REQUIRED)
pkg_check_modules(TOMLPLUSPLUS REQUIRED IMPORTED_TARGET tomlplusplus)
pkg_check_modules(LIBPQ REQUIRED IMPORTED_TARGET libpq)

scalestain_module(scalestain_convert service/convert PUBLIC scalestain_dicom)
scalestain_module(scalestain_synth service/synth PUBLIC scalestain_convert nlohmann_json::nlohmann_json)
scalestain_module(scalestain_service_common service/common
  PUBLIC scalestain_pipeline nlohmann_json::nlohmann_json Threads::Threads PRIVATE SQLite::SQLite3 PkgConfig::LIBPQ)
scalestain_module(scalestain_service_store service/store
  PUBLIC scalestain_service_common scalestain_dicom_core)
scalestain_module(scalestain_service_forward service/forward
  PUBLIC scalestain_service_common scalestain_dicom_net)
scalestain_module(scalestain_service_publish service/publish
  PUBLIC scalestain_service_store scalestain_service_forward scalestain_convert)
scalestain_module(scalestain_service_jobs service/jobs
  PUBLIC scalestain_service_store scalestain_service_forward scalestain_service_publish scalestain_convert)
scalestain_module(scalestain_service_dimse service/dimse
  PUBLIC scalestain_service_jobs scalestain_dicom_net)
# HTTPS: Asio's SSL layer over OpenSSL's libssl.
scalestain_module(scalestain_service_http service/http
  PUBLIC scalestain_service_jobs Boost::boost OpenSSL::SSL OpenSSL::Crypto)
scalestain_module(scalestain_service_dicomweb service/dicomweb
  PUBLIC scalestain_service_http scalestain_service_dimse scalestain_service_jobs scalestain_dicom_read)
scalestain_module(scalestain_service_daemon service/daemon
  PUBLIC scalestain_service_dimse scalestain_service_http scalestain_service_dicomweb scalestain_service_forward scalestain_service_jobs
  PRIVATE PkgConfig::TOMLPLUSPLUS)
# Where the viewer's bundle is by default: this source tree's (deploy/install-deps.sh runs the bundle step).
target_compile_definitions(scalestain_service_daemon PUBLIC
  SCALESTAIN_VIEWER_DIRECTORY="${PROJECT_SOURCE_DIR}/service/viewer/dist")

file(GLOB CLI_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/service/cli/*.cpp)
add_executable(scalestain ${CLI_SOURCES})
target_link_libraries(scalestain PRIVATE scalestain_synth scalestain_service_common scalestain_service_http)

add_executable(scalestaind ${PROJECT_SOURCE_DIR}/service/daemon/main.cpp)
target_link_libraries(scalestaind PRIVATE scalestain_service_daemon)
