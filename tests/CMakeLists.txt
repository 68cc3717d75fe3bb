include(GoogleTest)
find_package(GTest REQUIRED)

# An OBJECT library so that its start-up code (the default test environment) is always linked.
add_library(danceformer_test_support OBJECT support/test_util.cpp)
target_include_directories(danceformer_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_link_libraries(danceformer_test_support PUBLIC danceformer::motion GTest::gtest)
# Defaults of the test environment variables (ctest sets them as well; a test binary run by
# hand gets these). gtest_discover_tests keeps only the first ENVIRONMENT entry of a list.
target_compile_definitions(danceformer_test_support PRIVATE
  DF_TEST_DEFAULT_SHARED_DATA="${DANCEFORMER_SHARED_DATA}"
  DF_TEST_DEFAULT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  DF_TEST_DEFAULT_BIN="$<TARGET_FILE:danceformer>"
  DF_TEST_DEFAULT_BUILD_DIR="${PROJECT_BINARY_DIR}")

# One test binary per stage: tests/<stage>/*_test.cpp -> test_<stage>.
danceformer_add_test(base LIBS danceformer::base)
danceformer_add_test(motion LIBS danceformer::motion)
danceformer_add_test(audio LIBS danceformer::audio)
danceformer_add_test(curves LIBS danceformer::curves danceformer::io)
danceformer_add_test(io LIBS danceformer::io)
danceformer_add_test(cleanup LIBS danceformer::cleanup danceformer::io)
danceformer_add_test(render LIBS danceformer::render)
danceformer_add_test(eval LIBS danceformer::eval danceformer::audio)
danceformer_add_test(data LIBS danceformer::data)
danceformer_add_test(model LIBS danceformer::model)
danceformer_add_test(pipeline LIBS danceformer::pipeline)
if(danceformer_with_torch)
  danceformer_add_test(nn LIBS danceformer::nn SPAWNS_CLI)
  danceformer_add_test(train LIBS danceformer::train SPAWNS_CLI)
endif()
# The CLI tested as a product: these spawn build/bin/danceformer.
danceformer_add_test(cli LIBS danceformer::io danceformer::data danceformer::model SPAWNS_CLI)
# The public C++ API in process (tests/api): libdanceformer.so against the command.
danceformer_add_test(api LIBS danceformer::danceformer danceformer::io danceformer::audio SPAWNS_CLI)

# The installed package: one `cmake --install` into build/test-install (the fixture
# install.prefix), then from there a separate CMake project with find_package(danceformer)
# (tests/consumer), the same program through pkg-config, the library's exported symbols
# (tests/install), and the Python module under pytest (tests/python).
set(df_test_prefix ${PROJECT_BINARY_DIR}/test-install)
add_test(NAME install.prefix
  COMMAND ${CMAKE_COMMAND} -DBUILD=${PROJECT_BINARY_DIR} -DPREFIX=${df_test_prefix}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/install/install_prefix.cmake)
set_tests_properties(install.prefix PROPERTIES FIXTURES_SETUP df_install LABELS install)
add_executable(test_install install/install_test.cpp)
target_link_libraries(test_install PRIVATE danceformer::io danceformer_test_support GTest::gtest_main)
danceformer_target_defaults(test_install)
# A sanitized library needs its runtime in the consumer programs too.
if(danceformer_sanitize)
  target_compile_definitions(test_install PRIVATE DF_TEST_CONSUMER_FLAGS="-fsanitize=address,undefined")
else()
  target_compile_definitions(test_install PRIVATE DF_TEST_CONSUMER_FLAGS="")
endif()
add_dependencies(test_install danceformer danceformer_api)
gtest_discover_tests(test_install
  DISCOVERY_MODE PRE_TEST
  PROPERTIES ENVIRONMENT "DANCEFORMER_TEST_PREFIX=${df_test_prefix}" FIXTURES_REQUIRED df_install
  TEST_PREFIX "install."
  LABELS install)

set(df_pytest_ok OFF)
if(danceformer_python_built)
  execute_process(COMMAND ${Python3_EXECUTABLE} -c "import pytest, numpy" RESULT_VARIABLE df_pytest_rc
                  OUTPUT_QUIET ERROR_QUIET)
  if(df_pytest_rc EQUAL 0)
    set(df_pytest_ok ON)
  endif()
endif()
if(df_pytest_ok)
  add_test(NAME python.pytest
    COMMAND ${Python3_EXECUTABLE} -m pytest -v -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python)
  set_tests_properties(python.pytest PROPERTIES FIXTURES_REQUIRED df_install LABELS python
    ENVIRONMENT "PYTHONPATH=${df_test_prefix}/${danceformer_python_install_dir};DANCEFORMER_TEST_PREFIX=${df_test_prefix};DANCEFORMER_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
  add_dependencies(test_install danceformer_python)
else()
  # Reported as skipped (not passed): the module or pytest is missing here.
  add_test(NAME python.pytest
    COMMAND sh -c "echo 'SKIPPED: the Python module was not built (-Ddanceformer_python=OFF, a sanitizer build, or pybind11-dev / python3-dev missing) or pytest / numpy are missing (python3-pytest, python3-numpy; scripts/setup.sh installs them)'; exit 77")
  set_tests_properties(python.pytest PROPERTIES SKIP_RETURN_CODE 77 LABELS python)
endif()
