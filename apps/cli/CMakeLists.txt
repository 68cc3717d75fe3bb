# The one binary, build/bin/danceformer. Every cmd_*.cpp registers its subcommand itself
# (see command.h), so adding a command touches no other file.
find_package(CLI11 REQUIRED)
file(GLOB cli_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(NOT danceformer_with_torch)
  list(FILTER cli_srcs EXCLUDE REGEX ".*/cmd_torch_[^/]*\\.cpp$")
endif()
configure_file(version.h.in ${CMAKE_CURRENT_BINARY_DIR}/generated/version.h @ONLY)
add_executable(danceformer ${cli_srcs})
target_include_directories(danceformer PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(danceformer PRIVATE danceformer::base danceformer::motion danceformer::audio
  danceformer::curves danceformer::io danceformer::render danceformer::eval danceformer::data CLI11::CLI11)
if(danceformer_with_torch)
  target_link_libraries(danceformer PRIVATE danceformer::model danceformer::train)
  target_compile_definitions(danceformer PRIVATE DANCEFORMER_WITH_TORCH=1)
endif()
danceformer_target_defaults(danceformer)
