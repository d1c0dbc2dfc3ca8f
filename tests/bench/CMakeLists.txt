# Google Benchmark programs, one per file: built with the tests, run by hand (see docs/performance.md).
find_package(benchmark REQUIRED)
file(GLOB benches CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
foreach(src ${benches})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE scalestain_dicom scalestain_synth benchmark::benchmark benchmark::benchmark_main)
endforeach()

# Not a Google benchmark: the decode-only limit convert_bench.sh compares a whole conversion with.
add_executable(decode_only decode_only.cpp)
target_link_libraries(decode_only PRIVATE scalestain_dicom scalestain_synth)
