# The Python module `danceformer` (pybind11 over the public API, src/api): build/python/danceformer*.so,
# installed to <prefix>/${danceformer_python_install_dir} (docs/API.md, "Python").
pybind11_add_module(danceformer_python MODULE NO_EXTRAS danceformer_module.cpp)
target_link_libraries(danceformer_python PRIVATE danceformer::danceformer)
file(RELATIVE_PATH df_py_to_lib ${CMAKE_INSTALL_PREFIX}/${danceformer_python_install_dir} ${CMAKE_INSTALL_FULL_LIBDIR})
set_target_properties(danceformer_python PROPERTIES
  OUTPUT_NAME danceformer
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python
  INSTALL_RPATH "$ORIGIN/${df_py_to_lib}")
target_compile_options(danceformer_python PRIVATE -Wall -Wextra -Wno-unused-parameter)
install(TARGETS danceformer_python LIBRARY DESTINATION ${danceformer_python_install_dir} COMPONENT python)
