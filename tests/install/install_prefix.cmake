# cmake -DBUILD=<build dir> -DPREFIX=<prefix> -P install_prefix.cmake: a fresh install of the
# build into PREFIX (the CTest fixture of the install and Python tests).
file(REMOVE_RECURSE "${PREFIX}")
execute_process(COMMAND "${CMAKE_COMMAND}" --install "${BUILD}" --prefix "${PREFIX}" RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "cmake --install ${BUILD} --prefix ${PREFIX} failed (${rc})")
endif()
message(STATUS "installed into ${PREFIX}")
