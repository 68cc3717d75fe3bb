# libFuzzer targets, one per parser of outside data (docs/HARDENING.md): fuzz/<name>_fuzz.cpp ->
# build-fuzz/bin/<name>_fuzz, seeds in fuzz/corpus/<name>/. Built only with danceformer_fuzz
# (preset `fuzz`, clang); the libraries carry -fsanitize=fuzzer-no-link,address,undefined
# (cmake/danceformer_helpers.cmake), the targets link libFuzzer's main.
function(danceformer_add_fuzzer name)
  add_executable(${name}_fuzz ${name}_fuzz.cpp)
  target_include_directories(${name}_fuzz PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${name}_fuzz PRIVATE ${ARGN})
  danceformer_target_defaults(${name}_fuzz)
  target_link_options(${name}_fuzz PRIVATE -fsanitize=fuzzer)
  list(APPEND DANCEFORMER_FUZZERS ${name}_fuzz)
  set(DANCEFORMER_FUZZERS ${DANCEFORMER_FUZZERS} PARENT_SCOPE)
endfunction()

set(DANCEFORMER_FUZZERS)
danceformer_add_fuzzer(audio_decode danceformer::audio)
danceformer_add_fuzzer(phantomdance danceformer::io)
danceformer_add_fuzzer(json_motion danceformer::io)
danceformer_add_fuzzer(bvh danceformer::io)
danceformer_add_fuzzer(aist danceformer::io)
danceformer_add_fuzzer(dwm danceformer::data)
danceformer_add_fuzzer(dataset danceformer::data)
# The model file loader is Torch-free (src/model), so clang builds it without LibTorch.
danceformer_add_fuzzer(model_file danceformer::model)
# `cmake --build build-fuzz --target fuzzers` builds the targets without the CLI.
add_custom_target(fuzzers DEPENDS ${DANCEFORMER_FUZZERS})
