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
danceformer_add_test(eval LIBS danceformer::eval)
danceformer_add_test(data LIBS danceformer::data)
danceformer_add_test(model LIBS danceformer::model)
if(danceformer_with_torch)
  danceformer_add_test(nn LIBS danceformer::nn SPAWNS_CLI)
  danceformer_add_test(train LIBS danceformer::train SPAWNS_CLI)
endif()
# The CLI tested as a product: these spawn build/bin/danceformer.
danceformer_add_test(cli LIBS danceformer::io danceformer::data SPAWNS_CLI)
