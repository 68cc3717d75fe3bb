# A separate project that uses an installed danceformer as any user's project would
# (tests/install/install_test.cpp configures and builds it against a temporary prefix):
#   cmake -S tests/consumer -B build-consumer -DCMAKE_PREFIX_PATH=P && cmake --build build-consumer
cmake_minimum_required(VERSION 3.16)
project(danceformer_consumer LANGUAGES CXX)
find_package(danceformer 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE danceformer::danceformer)
