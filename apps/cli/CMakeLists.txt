# The command, build/bin/danceformer, and its LibTorch half, build/bin/danceformer-torch (train,
# bench), which danceformer runs for those subcommands (main.cpp). Every cmd_*.cpp registers its
# subcommand itself (see command.h), so adding a command touches no other file; cmd_torch_*.cpp
# go into danceformer-torch, the others into danceformer.
find_package(CLI11 REQUIRED)
file(GLOB cli_all CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
set(cli_common ${cli_all})
list(FILTER cli_common EXCLUDE REGEX ".*/cmd_[^/]*\\.cpp$")
list(FILTER cli_common EXCLUDE REGEX ".*/evaluate_data\\.cpp$")
set(cli_torch ${cli_all})
list(FILTER cli_torch INCLUDE REGEX ".*/cmd_torch_[^/]*\\.cpp$")
set(cli_main ${cli_all})
list(FILTER cli_main EXCLUDE REGEX ".*/cmd_torch_[^/]*\\.cpp$")
configure_file(version.h.in ${CMAKE_CURRENT_BINARY_DIR}/generated/version.h @ONLY)

add_executable(danceformer ${cli_main})
target_include_directories(danceformer PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(danceformer PRIVATE danceformer::base danceformer::motion danceformer::audio
  danceformer::curves danceformer::cleanup danceformer::io danceformer::render danceformer::eval danceformer::data
  danceformer::model danceformer::pipeline CLI11::CLI11)
target_compile_definitions(danceformer PRIVATE DANCEFORMER_FORWARD_TORCH=1)
danceformer_target_defaults(danceformer)

if(danceformer_with_torch)
  add_executable(danceformer-torch ${cli_common} ${cli_torch})
  target_include_directories(danceformer-torch PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/generated)
  target_link_libraries(danceformer-torch PRIVATE danceformer::nn danceformer::train danceformer::cleanup
    danceformer::pipeline CLI11::CLI11)
  danceformer_target_defaults(danceformer-torch)
  # `danceformer train` needs it: build it with danceformer.
  add_dependencies(danceformer danceformer-torch)
endif()
