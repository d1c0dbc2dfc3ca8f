# Fuzz targets for what reads bytes from peers: the intake validator, the instance parser and the frame
# decoders. Two builds of the same sources:
#   - the normal build (GCC or any compiler): each target is linked with replay_main.cpp and ctest runs
#     it over its committed corpus (corpus/<target>: past findings and seeds) and the real files of
#     tests/data/dicom. Tests fuzz.replay.<target>.
#   - -DSCALESTAIN_FUZZ=ON with clang: libFuzzer drives the targets, with AddressSanitizer and
#     UndefinedBehaviorSanitizer (tests/fuzz/run_long.sh configures such a build and runs it).
set(fuzz_targets instance_validator instance_parser frame_decoders)
foreach(target ${fuzz_targets})
  if(SCALESTAIN_FUZZ)
    add_executable(fuzz_${target} fuzz_${target}.cpp)
    target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  else()
    add_executable(fuzz_${target} fuzz_${target}.cpp replay_main.cpp)
  endif()
  target_link_libraries(fuzz_${target} PRIVATE scalestain_dicom_read)
  if(SCALESTAIN_BUILD_TESTS AND NOT SCALESTAIN_FUZZ)
    set(inputs ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${target})
    if(NOT target STREQUAL "frame_decoders")
      list(APPEND inputs ${PROJECT_SOURCE_DIR}/tests/data/dicom)
    endif()
    add_test(NAME fuzz.replay.${target} COMMAND fuzz_${target} ${inputs})
    set_tests_properties(fuzz.replay.${target} PROPERTIES LABELS fuzz TIMEOUT 300)
  endif()
endforeach()
