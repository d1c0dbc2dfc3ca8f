cmake_minimum_required(VERSION 3.25)
project(scalestain VERSION 0.1.0 LANGUAGES C CXX)

# Release by default: the pipeline's throughput targets assume optimised code.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
add_compile_options(-Wall -Wextra)
# The version every derived instance records (private block) and every program reports.
add_compile_definitions(SCALESTAIN_VERSION="${PROJECT_VERSION}")

option(SCALESTAIN_BUILD_TESTS "Build the test suite" ON)
option(SCALESTAIN_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
# Link-time optimisation with GCC's One Definition Rule check: two different definitions of one name in one
# namespace (a struct defined in two .cpp files outside an anonymous namespace) become an error. tests/run.sh
# builds the programs this way once (build-odr/), since only whole-program linking can see such a clash.
option(SCALESTAIN_ODR_CHECK "Build with -flto and -Wodr as errors" OFF)
if(SCALESTAIN_ODR_CHECK)
  add_compile_options(-flto=auto -Wodr -Werror=odr -Wlto-type-mismatch -Werror=lto-type-mismatch)
  add_link_options(-flto=auto -Wodr -Werror=odr -Wlto-type-mismatch -Werror=lto-type-mismatch)
endif()

# libFuzzer builds of tests/fuzz (clang only; tests/fuzz/run_long.sh): every library is instrumented for
# coverage and built with AddressSanitizer and UndefinedBehaviorSanitizer, the fuzz targets link libFuzzer.
# Build only the fuzz_* targets in such a tree; the normal build replays their corpora instead.
option(SCALESTAIN_FUZZ "Build the fuzz targets for libFuzzer (needs clang)" OFF)
if(SCALESTAIN_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "SCALESTAIN_FUZZ needs clang (CXX=clang++), not ${CMAKE_CXX_COMPILER_ID}")
  endif()
  add_compile_options(-g -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
# Every dependency comes from Debian's packages (deploy/install-deps.sh installs them).
pkg_check_modules(TURBOJPEG REQUIRED IMPORTED_TARGET libturbojpeg)
pkg_check_modules(OPENJPEG REQUIRED IMPORTED_TARGET libopenjp2)
find_package(PNG REQUIRED)
find_package(DCMTK REQUIRED CONFIG)
# JSON documents (service/ and dicom/; pipeline/ writes none, see tests/scripts/check_module_boundaries.sh).
find_package(nlohmann_json 3 REQUIRED)

# One static library per folder: scalestain_module(NAME FOLDER [PUBLIC deps...] [PRIVATE deps...]) builds
# FOLDER/*.cpp and FOLDER/detail/*.cpp (detail/ holds the headers only the module itself includes). Every target puts the repository root on the include path, so headers are included by their
# path from the root ("dicom/read/wsi_series_reader.hpp"); which of them another module may include is
# checked by tests/scripts/check_module_boundaries.sh.
function(scalestain_module name folder)
  cmake_parse_arguments(ARG "" "" "PUBLIC;PRIVATE" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS
    ${PROJECT_SOURCE_DIR}/${folder}/*.cpp ${PROJECT_SOURCE_DIR}/${folder}/detail/*.cpp)
  list(FILTER sources EXCLUDE REGEX "/main\\.cpp$")  # a program's entry point is not library code
  add_library(${name} STATIC ${sources})
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(${name} PUBLIC ${ARG_PUBLIC} PRIVATE ${ARG_PRIVATE})
endfunction()

# Dependencies point one way: service -> dicom -> pipeline, and inside pipeline codecs -> pixels -> base (the
# error type every layer throws, the thread pool, files and digests).
add_subdirectory(pipeline)
add_subdirectory(dicom)
add_subdirectory(service)

# Installing (cmake --install) and the Debian package (cmake --build build --target package).
include(cmake/install.cmake)
include(cmake/packaging.cmake)

if(SCALESTAIN_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(SCALESTAIN_BUILD_TESTS OR SCALESTAIN_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
