# Shared target settings and the helpers every stage uses.

function(danceformer_target_defaults target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wno-unused-parameter)
  # GCC 12 reports "literal" + std::string as overlapping memcpy at -O2/-O3 (a false positive
  # inside libstdc++'s operator+, https://gcc.gnu.org/bugzilla/show_bug.cgi?id=105329): with
  # warnings as errors it would fail ordinary string code.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
    target_compile_options(${target} PRIVATE -Wno-restrict)
  endif()
  # Position-independent code (CMAKE_POSITION_INDEPENDENT_CODE, for libdanceformer.so) without
  # giving up inlining across functions: nothing of ours is interposed.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    target_compile_options(${target} PRIVATE -fno-semantic-interposition)
  endif()
  # Sanitizers: every report is fatal (-fno-sanitize-recover), so that a UBSan finding fails the
  # test or the fuzz run instead of only printing. The fuzz build also adds libFuzzer's coverage
  # instrumentation (fuzzer-no-link) to every library; fuzz/ links the targets with -fsanitize=fuzzer.
  if(danceformer_sanitize OR danceformer_fuzz)
    set(df_san -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
    if(danceformer_fuzz)
      list(APPEND df_san -fsanitize=fuzzer-no-link)
    endif()
    # GCC's flow analysis under the sanitizers' instrumentation reports uninitialised reads that
    # are not there (inside libstdc++'s std::regex and std::function with -fsanitize=address,
    # GCC 12-14: https://gcc.gnu.org/bugzilla/show_bug.cgi?id=105616); the plain build keeps the
    # warning.
    if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
      list(APPEND df_san -Wno-maybe-uninitialized)
    endif()
    target_compile_options(${target} PRIVATE ${df_san})
    target_link_options(${target} PRIVATE -fsanitize=address,undefined)
  endif()
endfunction()

# danceformer_add_stage(NAME DEPS dep... [TORCH]): one static library per folder src/NAME,
# its sources are every .cpp in the folder; headers are included as "NAME/file.h".
function(danceformer_add_stage name)
  cmake_parse_arguments(ARG "TORCH" "" "DEPS;SYSTEM" ${ARGN})
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
  if(srcs)
    add_library(danceformer_${name} STATIC ${srcs})
    set(scope PUBLIC)
    danceformer_target_defaults(danceformer_${name})
  else()  # a stage with headers only (or none yet)
    add_library(danceformer_${name} INTERFACE)
    set(scope INTERFACE)
  endif()
  add_library(danceformer::${name} ALIAS danceformer_${name})
  target_include_directories(danceformer_${name} ${scope} ${PROJECT_SOURCE_DIR}/src)
  foreach(dep IN LISTS ARG_DEPS)
    target_link_libraries(danceformer_${name} ${scope} danceformer::${dep})
  endforeach()
  if(ARG_SYSTEM)
    target_link_libraries(danceformer_${name} ${scope} ${ARG_SYSTEM})
  endif()
  if(ARG_TORCH)
    target_link_libraries(danceformer_${name} ${scope} torch)
  endif()
endfunction()

# danceformer_add_test(NAME LIBS lib...): one test binary per stage, every *_test.cpp in the
# folder, registered with CTest test by test. Tests find data through environment variables:
#   DANCEFORMER_SHARED_DATA  ../shared/data (may be absent: such tests GTEST_SKIP with a message)
#   DANCEFORMER_SOURCE_DIR   the checkout     DANCEFORMER_BIN  the CLI binary
# danceformer_add_test(STAGE LIBS ... [SPAWNS_CLI]): tests/STAGE/*_test.cpp -> test_STAGE, linked
# with LIBS only. SPAWNS_CLI: the tests run build/bin/danceformer (and danceformer-torch where
# built), so building test_STAGE builds them too; other test binaries build only what they test.
function(danceformer_add_test name)
  cmake_parse_arguments(ARG "SPAWNS_CLI" "" "LIBS" ${ARGN})
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${name}/*_test.cpp)
  if(NOT srcs)
    return()
  endif()
  add_executable(test_${name} ${srcs})
  target_link_libraries(test_${name} PRIVATE ${ARG_LIBS} danceformer_test_support GTest::gtest_main GTest::gmock)
  danceformer_target_defaults(test_${name})
  gtest_discover_tests(test_${name}
    DISCOVERY_MODE PRE_TEST
    # One variable only: gtest_discover_tests keeps just the first entry of an ENVIRONMENT list;
    # the others default to the build's paths in tests/support/test_util.cpp.
    PROPERTIES ENVIRONMENT "DANCEFORMER_SHARED_DATA=${DANCEFORMER_SHARED_DATA}"
    TEST_PREFIX "${name}."
    LABELS ${name})
  if(ARG_SPAWNS_CLI)
    add_dependencies(test_${name} danceformer)
    if(TARGET danceformer-torch)
      add_dependencies(test_${name} danceformer-torch)
    endif()
  endif()
endfunction()
