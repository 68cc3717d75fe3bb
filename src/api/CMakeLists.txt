# The public C++ API: libdanceformer.so (include/danceformer/danceformer.h), exported as
# danceformer::danceformer (find_package(danceformer); docs/API.md). A shared library that holds
# the pipeline's static stages and exports only the danceformer:: symbols (hidden visibility,
# --exclude-libs), so that a consumer links one library and sees one header.
add_library(danceformer_api SHARED danceformer.cpp)
add_library(danceformer::danceformer ALIAS danceformer_api)
set_target_properties(danceformer_api PROPERTIES
  OUTPUT_NAME danceformer
  EXPORT_NAME danceformer
  VERSION ${PROJECT_VERSION}
  SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR}
  CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON
  # The build folder has the install's layout (lib/ beside share/danceformer/), so that the
  # library finds the default model the same way in both (danceformer.cpp model_candidates).
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/${CMAKE_INSTALL_LIBDIR})
target_include_directories(danceformer_api PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(danceformer_api PUBLIC cxx_std_17)
target_link_libraries(danceformer_api PRIVATE danceformer::pipeline ${CMAKE_DL_LIBS})
target_link_options(danceformer_api PRIVATE -Wl,--exclude-libs,ALL)
if(NOT danceformer_sanitize AND NOT danceformer_fuzz)
  # Every symbol resolved at link time (a sanitized library leaves the runtime's to the program).
  target_link_options(danceformer_api PRIVATE -Wl,--no-undefined)
endif()
file(RELATIVE_PATH df_lib_to_data ${CMAKE_INSTALL_FULL_LIBDIR} ${CMAKE_INSTALL_FULL_DATADIR}/danceformer)
target_compile_definitions(danceformer_api PRIVATE
  DANCEFORMER_LIB_TO_DATA="${df_lib_to_data}"
  DANCEFORMER_VERSION_STRING="${PROJECT_VERSION}")
danceformer_target_defaults(danceformer_api)
