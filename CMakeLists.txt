cmake_minimum_required(VERSION 3.25)
project(coamd VERSION 0.1.0 LANGUAGES C CXX)
include(GNUInstallDirs)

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
# Sanitizer builds (scripts/sanitize.sh): every target of this build compiled and linked with
# -fsanitize=<list>, e.g. address,undefined or thread. Reports are fatal (no recovery), so a test
# that trips one fails.
set(COAMD_SANITIZE "" CACHE STRING "Sanitizers to build with, e.g. address,undefined or thread (scripts/sanitize.sh)")
if(COAMD_SANITIZE)
  add_compile_options(-fsanitize=${COAMD_SANITIZE} -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${COAMD_SANITIZE})
endif()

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

# --- the library: every src/**/*.cpp, compiled once into objects that make two libraries: `coamd`
# (static: what the CLI, tests and benchmarks link) and `coamd_shared` (libcoamd.so: what FFI,
# Python and the installed package's coamd::coamd use). Symbols are hidden (-fvisibility=hidden and
# cmake/coamd.map) unless include/coamd/coamd.h marks them COAMD_API: the shared library exports the
# C API and nothing else.
file(GLOB_RECURSE COAMD_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(coamd_objects OBJECT ${COAMD_SOURCES} ${COAMD_EMBEDDED_KERNELS} ${COAMD_MODEL_SOURCES})
if(COAMD_HAS_MODEL)
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/src/generate/bundle.cpp PROPERTIES
                              COMPILE_DEFINITIONS COAMD_DEFAULT_MODEL=1)
endif()
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/src/capi/context.cpp PROPERTIES
                            COMPILE_DEFINITIONS COAMD_PROJECT_VERSION="${PROJECT_VERSION}")
target_include_directories(coamd_objects
  PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_definitions(coamd_objects PUBLIC CL_HPP_TARGET_OPENCL_VERSION=120
                                                CL_HPP_MINIMUM_OPENCL_VERSION=120
                                                CL_TARGET_OPENCL_VERSION=120)
target_link_libraries(coamd_objects PUBLIC OpenCL::Headers OpenCL::HeadersCpp OpenCL::OpenCL clblast
                                           Eigen3::Eigen nlohmann_json::nlohmann_json Threads::Threads)
target_link_libraries(coamd_objects PRIVATE PkgConfig::CAIRO PkgConfig::GIFLIB)
target_compile_options(coamd_objects PRIVATE -Wall -Wextra -Wno-ignored-attributes)
set_target_properties(coamd_objects PROPERTIES C_VISIBILITY_PRESET hidden CXX_VISIBILITY_PRESET hidden
                                               VISIBILITY_INLINES_HIDDEN ON)

add_library(coamd STATIC $<TARGET_OBJECTS:coamd_objects>)
add_library(coamd_shared SHARED $<TARGET_OBJECTS:coamd_objects>)
foreach(lib coamd coamd_shared)
  # Only the C API header is public; the C++ internals' header-only dependencies stay in the build.
  target_include_directories(${lib} INTERFACE $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                              $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(${lib} PRIVATE OpenCL::OpenCL clblast Threads::Threads PkgConfig::CAIRO
                                       PkgConfig::GIFLIB)
  set_target_properties(${lib} PROPERTIES OUTPUT_NAME coamd LINKER_LANGUAGE CXX)
endforeach()
set_target_properties(coamd_shared PROPERTIES VERSION ${PROJECT_VERSION}
                                              SOVERSION ${PROJECT_VERSION_MAJOR})
target_link_options(coamd_shared PRIVATE -Wl,--no-undefined
                    -Wl,--version-script=${CMAKE_CURRENT_SOURCE_DIR}/cmake/coamd.map)
set_target_properties(coamd_shared PROPERTIES LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cmake/coamd.map)

# --- data-parallel training over MPI (issue 17, train/replicas.h): Debian's OpenMPI
# (libopenmpi-dev). Without it the library builds with the feature off, and a process started
# by mpirun is refused with a clear error.
find_package(MPI COMPONENTS C QUIET)
option(COAMD_MPI "Data-parallel training over MPI (mpirun -np N coamd train ...)" ${MPI_C_FOUND})
if(COAMD_MPI)
  if(NOT MPI_C_FOUND)
    message(FATAL_ERROR "COAMD_MPI is ON but no MPI was found (apt-get install libopenmpi-dev)")
  endif()
  set_property(SOURCE ${CMAKE_CURRENT_SOURCE_DIR}/src/train/replicas.cpp APPEND PROPERTY COMPILE_DEFINITIONS COAMD_MPI=1)
  target_link_libraries(coamd_objects PRIVATE MPI::MPI_C)
  foreach(lib coamd coamd_shared)
    target_link_libraries(${lib} PRIVATE MPI::MPI_C)
  endforeach()
  message(STATUS "coamd: data-parallel training over MPI (${MPI_C_LIBRARIES})")
else()
  message(STATUS "coamd: no MPI (COAMD_MPI off): mpirun runs are refused")
endif()

# Internal headers (src/) are visible to the CLI, tests and benchmarks, which exercise internals.
# The object library is an interface here: its compile usage (OpenCL C++ bindings, Eigen, JSON),
# not its objects, which come through the static library.
add_library(coamd_internal INTERFACE)
target_include_directories(coamd_internal INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(coamd_internal INTERFACE coamd coamd_objects)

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

# --- install: both libraries, the C API headers, the CLI, the default model's files, a CMake package
# (find_package(coamd): coamd::coamd is the shared library, coamd::coamd_static the static one) and
# a pkg-config file (coamd.pc; `pkg-config --static` lists what the static library needs).
include(CMakePackageConfigHelpers)
set(COAMD_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/coamd)
set_target_properties(coamd PROPERTIES EXPORT_NAME coamd_static)
set_target_properties(coamd_shared PROPERTIES EXPORT_NAME coamd)
install(TARGETS coamd coamd_shared EXPORT coamdTargets)
install(TARGETS coamd_cli)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
file(GLOB COAMD_MODEL_INSTALL_FILES ${COAMD_MODEL_DIR}/*.safetensors)
if(COAMD_MODEL_INSTALL_FILES)
  install(FILES ${COAMD_MODEL_INSTALL_FILES} DESTINATION ${CMAKE_INSTALL_DATADIR}/coamd/model)
endif()
install(EXPORT coamdTargets NAMESPACE coamd:: DESTINATION ${COAMD_CMAKE_DIR})
configure_package_config_file(cmake/coamdConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/generated/coamdConfig.cmake INSTALL_DESTINATION ${COAMD_CMAKE_DIR}
  PATH_VARS CMAKE_INSTALL_INCLUDEDIR CMAKE_INSTALL_DATADIR)
# 0.x: a minor version may change the C API.
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/generated/coamdConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/generated/coamdConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/generated/coamdConfigVersion.cmake
        DESTINATION ${COAMD_CMAKE_DIR})
# The .pc file finds its prefix from its own place, so `cmake --install --prefix` may move it.
file(RELATIVE_PATH COAMD_PC_TO_PREFIX /prefix/${CMAKE_INSTALL_LIBDIR}/pkgconfig /prefix)
string(REGEX REPLACE "/$" "" COAMD_PC_TO_PREFIX ${COAMD_PC_TO_PREFIX})
# Debian's mpi-c.pc names the default MPI implementation's C library.
set(COAMD_PC_MPI "")
if(COAMD_MPI)
  set(COAMD_PC_MPI " mpi-c")
endif()
configure_file(cmake/coamd.pc.in ${CMAKE_CURRENT_BINARY_DIR}/generated/coamd.pc @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/generated/coamd.pc
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
