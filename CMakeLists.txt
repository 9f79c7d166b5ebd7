cmake_minimum_required(VERSION 3.25)
project(coamd VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(COAMD_BUILD_TESTS "Build the test suite" ON)
option(COAMD_BUILD_BENCHMARKS "Build the benchmarks" ON)
option(COAMD_FUZZ "Build the libFuzzer harnesses in fuzz/ (clang; scripts/fuzz.sh)" OFF)

find_package(OpenCLHeaders REQUIRED)
find_package(OpenCLHeadersCpp REQUIRED)
find_package(OpenCL REQUIRED)
find_package(CLBlast REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)
# Pictures of motions (src/render, src/io/gif): Cairo draws, giflib encodes.
find_package(PkgConfig REQUIRED)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)
pkg_check_modules(GIFLIB REQUIRED IMPORTED_TARGET libgif)

# --- kernels: every kernels/*.cl and *.clh is embedded into the library as a string -------------
file(GLOB COAMD_KERNEL_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/kernels/*.cl
     ${CMAKE_CURRENT_SOURCE_DIR}/kernels/*.clh)
set(COAMD_EMBEDDED_KERNELS ${CMAKE_CURRENT_BINARY_DIR}/generated/kernel_sources.cpp)
add_custom_command(
  OUTPUT ${COAMD_EMBEDDED_KERNELS}
  COMMAND ${CMAKE_COMMAND} -DOUTPUT=${COAMD_EMBEDDED_KERNELS} "-DINPUTS=${COAMD_KERNEL_FILES}"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/EmbedKernels.cmake
  DEPENDS ${COAMD_KERNEL_FILES} ${CMAKE_CURRENT_SOURCE_DIR}/cmake/EmbedKernels.cmake
  COMMENT "Embedding OpenCL kernels"
  VERBATIM)

# --- the default model: model/*.safetensors become read-only data of the library ----------------
# (generate/bundle.h). Without the three files the library builds without a default model.
set(COAMD_MODEL_DIR ${CMAKE_CURRENT_SOURCE_DIR}/model)
set(COAMD_MODEL_FILES ${COAMD_MODEL_DIR}/ae.safetensors ${COAMD_MODEL_DIR}/recognizer.safetensors
                      ${COAMD_MODEL_DIR}/generator.safetensors)
option(COAMD_EMBED_MODEL "Compile model/*.safetensors into the library as the default model" ON)
set(COAMD_HAS_MODEL OFF)
if(COAMD_EMBED_MODEL)
  set(COAMD_HAS_MODEL ON)
  foreach(f ${COAMD_MODEL_FILES})
    if(NOT EXISTS ${f})
      set(COAMD_HAS_MODEL OFF)
    endif()
  endforeach()
endif()
set(COAMD_MODEL_SOURCES)
if(COAMD_HAS_MODEL)
  enable_language(ASM)
  set(COAMD_MODEL_ASM ${CMAKE_CURRENT_BINARY_DIR}/generated/default_model.S)
  configure_file(${CMAKE_CURRENT_SOURCE_DIR}/cmake/default_model.S.in ${COAMD_MODEL_ASM} @ONLY)
  set_source_files_properties(${COAMD_MODEL_ASM} PROPERTIES OBJECT_DEPENDS "${COAMD_MODEL_FILES}")
  set(COAMD_MODEL_SOURCES ${COAMD_MODEL_ASM})
  message(STATUS "coamd: the default model (model/) is compiled into the library")
else()
  message(STATUS "coamd: no default model (model/*.safetensors missing or COAMD_EMBED_MODEL=OFF)")
endif()

# --- the library: every src/**/*.cpp -------------------------------------------------------------
file(GLOB_RECURSE COAMD_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(coamd ${COAMD_SOURCES} ${COAMD_EMBEDDED_KERNELS} ${COAMD_MODEL_SOURCES})
if(COAMD_HAS_MODEL)
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/src/generate/bundle.cpp PROPERTIES
                              COMPILE_DEFINITIONS COAMD_DEFAULT_MODEL=1)
endif()
target_include_directories(coamd
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_definitions(coamd PUBLIC CL_HPP_TARGET_OPENCL_VERSION=120
                                        CL_HPP_MINIMUM_OPENCL_VERSION=120
                                        CL_TARGET_OPENCL_VERSION=120)
target_link_libraries(coamd PUBLIC OpenCL::Headers OpenCL::HeadersCpp OpenCL::OpenCL clblast
                                    Eigen3::Eigen nlohmann_json::nlohmann_json Threads::Threads)
target_link_libraries(coamd PRIVATE PkgConfig::CAIRO PkgConfig::GIFLIB)
target_compile_options(coamd PRIVATE -Wall -Wextra -Wno-ignored-attributes)
set_target_properties(coamd PROPERTIES OUTPUT_NAME coamd)

# Internal headers (src/) are visible to the CLI, tests and benchmarks, which exercise internals.
add_library(coamd_internal INTERFACE)
target_include_directories(coamd_internal INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(coamd_internal INTERFACE coamd)

# --- the command-line tool: CLI11 is included by main.cpp only (it is slow to compile) ------------
file(GLOB COAMD_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tools/coamd/*.cpp)
add_executable(coamd_cli ${COAMD_CLI_SOURCES})
set_target_properties(coamd_cli PROPERTIES OUTPUT_NAME coamd)
target_link_libraries(coamd_cli PRIVATE coamd_internal CLI11::CLI11)

# The C API's example program (README: C API).
add_executable(example_generate tools/example_generate.c)
target_link_libraries(example_generate PRIVATE coamd)
set_target_properties(example_generate PROPERTIES C_STANDARD 90 C_EXTENSIONS OFF LINKER_LANGUAGE CXX)

if(COAMD_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(COAMD_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
if(COAMD_FUZZ)
  add_subdirectory(fuzz)
endif()

install(TARGETS coamd coamd_cli)
install(DIRECTORY include/ DESTINATION include)
