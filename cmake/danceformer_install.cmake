# `cmake --install build --prefix P` (docs/API.md, "Install layout"):
#   P/bin/danceformer (and danceformer-torch when built with LibTorch)
#   P/lib/libdanceformer.so.*                      the C++ API (shared; only danceformer:: exported)
#   P/include/danceformer/danceformer.h            its one header
#   P/share/danceformer/                           the default model, its model card, the example song
#   P/lib/cmake/danceformer/                       find_package(danceformer) -> danceformer::danceformer
#   P/lib/pkgconfig/danceformer.pc                 pkg-config danceformer
#   P/lib/python3.X/dist-packages/danceformer*.so  the Python module (when pybind11 was found)
# The installed binary finds the model at <bin>/../share/danceformer, the library at
# <lib>/../share/danceformer: nothing depends on P at build time, so any P works.
include(CMakePackageConfigHelpers)

install(TARGETS danceformer RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
if(TARGET danceformer-torch)
  install(TARGETS danceformer-torch RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
install(TARGETS danceformer_api EXPORT danceformerTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES ${PROJECT_SOURCE_DIR}/include/danceformer/danceformer.h
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/danceformer)
install(FILES ${PROJECT_SOURCE_DIR}/models/danceformer-default.dfm
  ${PROJECT_SOURCE_DIR}/samples/sectoid_metal_madness_excerpt.ogg
  ${PROJECT_SOURCE_DIR}/samples/COPYRIGHT.sectoid
  DESTINATION ${CMAKE_INSTALL_DATADIR}/danceformer)
install(FILES ${PROJECT_SOURCE_DIR}/models/README.md DESTINATION ${CMAKE_INSTALL_DATADIR}/danceformer
  RENAME danceformer-default.md)

set(df_cmake_dir ${CMAKE_INSTALL_LIBDIR}/cmake/danceformer)
set(df_datadir ${CMAKE_INSTALL_DATADIR}/danceformer)
install(EXPORT danceformerTargets NAMESPACE danceformer:: DESTINATION ${df_cmake_dir})
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/danceformerConfig.cmake.in
  ${PROJECT_BINARY_DIR}/danceformerConfig.cmake
  INSTALL_DESTINATION ${df_cmake_dir}
  PATH_VARS df_datadir)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/danceformerConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/danceformerConfig.cmake ${PROJECT_BINARY_DIR}/danceformerConfigVersion.cmake
  DESTINATION ${df_cmake_dir})

file(RELATIVE_PATH df_pc_to_prefix /prefix/${CMAKE_INSTALL_LIBDIR}/pkgconfig /prefix)
string(REGEX REPLACE "/$" "" df_pc_to_prefix "${df_pc_to_prefix}")
configure_file(${PROJECT_SOURCE_DIR}/cmake/danceformer.pc.in ${PROJECT_BINARY_DIR}/danceformer.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/danceformer.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)

# The build folder mirrors share/danceformer (links to the checkout's files), so that
# build/lib/libdanceformer.so and build/python/danceformer*.so find the model as an install does.
file(MAKE_DIRECTORY ${PROJECT_BINARY_DIR}/${CMAKE_INSTALL_DATADIR}/danceformer)
foreach(f models/danceformer-default.dfm samples/sectoid_metal_madness_excerpt.ogg)
  get_filename_component(name ${f} NAME)
  file(CREATE_LINK ${PROJECT_SOURCE_DIR}/${f} ${PROJECT_BINARY_DIR}/${CMAKE_INSTALL_DATADIR}/danceformer/${name} SYMBOLIC)
endforeach()
