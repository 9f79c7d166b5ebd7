# A project outside the coamd build that uses the installed package, as a user's would.
cmake_minimum_required(VERSION 3.16)
project(coamd_consumer LANGUAGES C CXX)

find_package(coamd 0.1 REQUIRED)

# C against the shared library, C against the static one (CMake must link it with the C++ runtime
# and its dependencies), C++ with the RAII header against the shared library.
add_executable(consumer_c consumer.c)
target_link_libraries(consumer_c PRIVATE coamd::coamd)
add_executable(consumer_c_static consumer.c)
target_link_libraries(consumer_c_static PRIVATE coamd::coamd_static)
add_executable(consumer_cpp consumer.cpp)
target_link_libraries(consumer_cpp PRIVATE coamd::coamd)
foreach(exe consumer_c consumer_c_static consumer_cpp)
  target_compile_definitions(${exe} PRIVATE EXPECTED_VERSION="${coamd_VERSION}")
endforeach()
