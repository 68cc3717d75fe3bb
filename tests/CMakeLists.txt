include(GoogleTest)
find_package(GTest REQUIRED)

add_library(danceformer_test_support STATIC support/test_util.cpp)
target_include_directories(danceformer_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_link_libraries(danceformer_test_support PUBLIC danceformer::motion GTest::gtest)

# One test binary per stage: tests/<stage>/*_test.cpp -> test_<stage>.
danceformer_add_test(base LIBS danceformer::base)
danceformer_add_test(motion LIBS danceformer::motion)
danceformer_add_test(audio LIBS danceformer::audio)
danceformer_add_test(curves LIBS danceformer::curves danceformer::io)
danceformer_add_test(io LIBS danceformer::io)
danceformer_add_test(render LIBS danceformer::render)
danceformer_add_test(eval LIBS danceformer::eval)
danceformer_add_test(data LIBS danceformer::data)
if(danceformer_with_torch)
  danceformer_add_test(model LIBS danceformer::model)
  danceformer_add_test(train LIBS danceformer::train)
endif()
# The CLI tested as a product: these spawn build/bin/danceformer.
danceformer_add_test(cli LIBS danceformer::io)
