cmake_minimum_required(VERSION 3.25)
project(danceformer VERSION 0.1.0 LANGUAGES CXX)

# Options (lower-case, ozz style). Torch is needed only by the nn and train stages.
option(danceformer_build_tests "Build the GoogleTest suites" ON)
option(danceformer_build_bench "Build the Google Benchmark programs" ON)
option(danceformer_with_torch "Build the LibTorch stages (nn, train) and danceformer-torch" ON)
option(danceformer_sanitize "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(danceformer_fuzz "Build the libFuzzer targets (needs clang)" OFF)
option(danceformer_python "Build the Python module (pybind11; skipped with a message when pybind11 or Python's headers are missing)" ON)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# Every stage is linked into the shared libdanceformer.so (src/api) as well as into the binaries.
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
include(GNUInstallDirs)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  # CCACHE_BASEDIR makes the cache hit across clones in different folders (CI's fresh clone).
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CMAKE_COMMAND} -E env CCACHE_BASEDIR=${CMAKE_SOURCE_DIR}
      CCACHE_NOHASHDIR=1 ${CCACHE_PROGRAM})
endif()

include(cmake/danceformer_helpers.cmake)

# The shared data folder beside the checkout (tests skip what needs it when it is absent).
set(DANCEFORMER_SHARED_DATA "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH "shared/data folder")

if(danceformer_with_torch)
  find_package(Torch REQUIRED)
endif()

# One library per stage; dependencies point one way:
# base <- motion <- curves <- io ; base <- audio ; eval -> motion, curves, audio ;
# cleanup -> motion, curves ; data -> io, audio, curves, render ; render -> motion ; model -> audio, motion, curves (Torch-free: file + runtime) ;
# pipeline -> model, cleanup, io, eval (song -> dance: what generate, evaluate --data and the API share) ;
# api -> pipeline (libdanceformer.so, the public C++ API; python/ -> api) ;
# nn -> model (Torch) ; train -> nn, data ; cli -> everything (LibTorch only in danceformer-torch).
add_subdirectory(src/base)
add_subdirectory(src/motion)
add_subdirectory(src/audio)
add_subdirectory(src/curves)
add_subdirectory(src/cleanup)
add_subdirectory(src/io)
add_subdirectory(src/render)
add_subdirectory(src/eval)
add_subdirectory(src/data)
add_subdirectory(src/model)
add_subdirectory(src/pipeline)
add_subdirectory(src/api)
if(danceformer_with_torch)
  add_subdirectory(src/nn)
  add_subdirectory(src/train)
endif()
add_subdirectory(apps/cli)

# The Python module (pybind11 from Debian: pybind11-dev; /usr/bin/python3, which has numpy).
set(danceformer_python_built OFF)
if(danceformer_python AND (danceformer_sanitize OR danceformer_fuzz))
  # A sanitized libdanceformer.so cannot be loaded into an uninstrumented python3.
  message(STATUS "danceformer: the Python module is not built in a sanitizer build")
elseif(danceformer_python)
  if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python3_EXECUTABLE /usr/bin/python3)
  endif()
  find_package(Python3 COMPONENTS Interpreter Development.Module)
  if(Python3_FOUND)
    find_package(pybind11 CONFIG QUIET)
  endif()
  if(Python3_FOUND AND pybind11_FOUND)
    set(danceformer_python_install_dir "lib/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/dist-packages"
        CACHE STRING "Where the Python module is installed, relative to the prefix")
    add_subdirectory(python)
    set(danceformer_python_built ON)
  else()
    message(STATUS "danceformer: the Python module is not built: pybind11 (pybind11-dev) or Python's headers "
                   "(python3-dev) not found; scripts/setup.sh installs them")
  endif()
endif()
include(cmake/danceformer_install.cmake)

if(danceformer_build_tests)
  enable_testing()
  add_subdirectory(tests)
endif()
if(danceformer_build_bench)
  add_subdirectory(bench)
endif()
# libFuzzer targets (docs/HARDENING.md): clang only; every library is built with coverage
# instrumentation + ASan/UBSan (cmake/danceformer_helpers.cmake).
if(danceformer_fuzz)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "danceformer_fuzz needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++")
  endif()
  add_subdirectory(fuzz)
endif()

message(STATUS "danceformer ${PROJECT_VERSION}: tests=${danceformer_build_tests} bench=${danceformer_build_bench} "
               "torch=${danceformer_with_torch} sanitize=${danceformer_sanitize} fuzz=${danceformer_fuzz} "
               "python=${danceformer_python_built}")
