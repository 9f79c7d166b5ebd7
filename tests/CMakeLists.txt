find_package(GTest REQUIRED)

# Shared harness: guarded device tensors, references, finite differences.
file(GLOB COAMD_TEST_COMMON CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/common/*.cpp)
add_library(coamd_test_common STATIC ${COAMD_TEST_COMMON})
target_include_directories(coamd_test_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/common)
target_link_libraries(coamd_test_common PUBLIC coamd_internal GTest::gtest GTest::gtest_main)

# Where the shared data lives (../shared beside the checkout); tests skip visibly without it.
get_filename_component(COAMD_SHARED_DIR ${CMAKE_SOURCE_DIR}/../shared ABSOLUTE)
set(COAMD_SHARED_DIR ${COAMD_SHARED_DIR} CACHE PATH "The shared data directory")

# One executable per directory: tests/<area>/*.cpp -> test_<area>. OpenCL test processes share one
# PoCL cache; the "opencl" lock keeps ctest -j from compiling into it concurrently (pocl #1480).
set(COAMD_POCL_CACHE ${CMAKE_BINARY_DIR}/pocl-cache CACHE PATH "PoCL kernel cache for the tests")
file(GLOB COAMD_TEST_AREAS LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(dir IN LISTS COAMD_TEST_AREAS)
  get_filename_component(area ${dir} NAME)
  if(NOT IS_DIRECTORY ${dir} OR area STREQUAL "common")
    continue()
  endif()
  file(GLOB sources CONFIGURE_DEPENDS ${dir}/*.cpp)
  if(NOT sources)
    continue()
  endif()
  add_executable(test_${area} ${sources})
  target_link_libraries(test_${area} PRIVATE coamd_test_common)
  target_compile_definitions(test_${area} PRIVATE COAMD_SHARED_DIR="${COAMD_SHARED_DIR}"
                                                  COAMD_BINARY_DIR="${CMAKE_BINARY_DIR}")
  add_test(NAME ${area} COMMAND test_${area})
  set_tests_properties(${area} PROPERTIES
    ENVIRONMENT "POCL_CACHE_DIR=${COAMD_POCL_CACHE};OPENBLAS_NUM_THREADS=1;OMP_NUM_THREADS=1"
    RESOURCE_LOCK opencl
    TIMEOUT 1200)
endforeach()

# The render and GIF tests decode what was written with giflib and Cairo themselves.
target_link_libraries(test_render PRIVATE PkgConfig::CAIRO PkgConfig::GIFLIB)
target_link_libraries(test_io PRIVATE PkgConfig::GIFLIB)

# The generate tests run the CLI on models they save, and decode its GIF with giflib.
add_dependencies(test_generate coamd_cli)
target_link_libraries(test_generate PRIVATE PkgConfig::GIFLIB)

# The C API header compiled as C89 (pedantic: what an FFI or an old compiler sees).
add_executable(test_capi_c capi/c_header_check.c)
target_link_libraries(test_capi_c PRIVATE coamd)
set_target_properties(test_capi_c PROPERTIES LINKER_LANGUAGE CXX C_STANDARD 90 C_EXTENSIONS OFF)
target_compile_options(test_capi_c PRIVATE -Wall -Wextra -pedantic-errors)
add_test(NAME capi_c COMMAND test_capi_c)
set_tests_properties(capi_c PROPERTIES ENVIRONMENT "POCL_CACHE_DIR=${COAMD_POCL_CACHE}" RESOURCE_LOCK opencl)

# The C API's tests, written in C and linked against the shared library. A tiny random model
# bundle (tests/capi/tiny_bundle) is written first; the tests run generation, editing, recognition,
# embeddings and file output on it, check every argument's status, and run threads at once.
set(COAMD_CAPI_BUNDLE ${CMAKE_CURRENT_BINARY_DIR}/capi-tiny-bundle)
set(COAMD_CAPI_ENV "POCL_CACHE_DIR=${COAMD_POCL_CACHE};OPENBLAS_NUM_THREADS=1;OMP_NUM_THREADS=1")
add_executable(make_tiny_bundle capi/tiny_bundle/make_tiny_bundle.cpp)
target_link_libraries(make_tiny_bundle PRIVATE coamd_test_common)
add_test(NAME capi_tiny_bundle COMMAND make_tiny_bundle ${COAMD_CAPI_BUNDLE} 7)
set_tests_properties(capi_tiny_bundle PROPERTIES FIXTURES_SETUP capi_bundle ENVIRONMENT "${COAMD_CAPI_ENV}"
                                                 RESOURCE_LOCK opencl)
file(GLOB COAMD_CAPI_C_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/capi/test_*.c)
add_custom_target(capi_tests DEPENDS coamd_shared make_tiny_bundle example_generate test_capi test_capi_c)  # what these tests need
foreach(source IN LISTS COAMD_CAPI_C_TESTS)
  get_filename_component(name ${source} NAME_WE)
  add_dependencies(capi_tests ${name})
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE coamd_shared Threads::Threads m)  # m: the checks use sqrt
  set_target_properties(${name} PROPERTIES C_STANDARD 99 C_EXTENSIONS OFF)
  target_compile_options(${name} PRIVATE -Wall -Wextra)
  add_test(NAME ${name} COMMAND ${name} ${COAMD_CAPI_BUNDLE} ${CMAKE_CURRENT_BINARY_DIR}/${name}-out)
  set_tests_properties(${name} PROPERTIES FIXTURES_REQUIRED capi_bundle ENVIRONMENT "${COAMD_CAPI_ENV}"
                                          RESOURCE_LOCK opencl SKIP_RETURN_CODE 77 TIMEOUT 600)
endforeach()

# The model checks again on the tiny bundle stored as float16 (`coamd bundle`'s default): the C
# API reads it through the same converting reader.
set(COAMD_CAPI_BUNDLE_F16 ${COAMD_CAPI_BUNDLE}-f16)
add_test(NAME capi_tiny_bundle_f16 COMMAND coamd_cli bundle --ae ${COAMD_CAPI_BUNDLE}/ae.safetensors
                                           --recognizer ${COAMD_CAPI_BUNDLE}/recognizer.safetensors
                                           --generator ${COAMD_CAPI_BUNDLE}/generator.safetensors
                                           --out ${COAMD_CAPI_BUNDLE_F16} --dtype f16)
set_tests_properties(capi_tiny_bundle_f16 PROPERTIES FIXTURES_REQUIRED capi_bundle FIXTURES_SETUP capi_bundle_f16)
add_test(NAME test_capi_model_f16 COMMAND test_capi_model ${COAMD_CAPI_BUNDLE_F16}
                                          ${CMAKE_CURRENT_BINARY_DIR}/test_capi_model_f16-out)
set_tests_properties(test_capi_model_f16 PROPERTIES FIXTURES_REQUIRED capi_bundle_f16 ENVIRONMENT "${COAMD_CAPI_ENV}"
                                                    RESOURCE_LOCK opencl SKIP_RETURN_CODE 77 TIMEOUT 600)
add_dependencies(capi_tests coamd_cli)

# The example program on the tiny bundle: exit 0 only when every call succeeded.
add_test(NAME capi_example COMMAND example_generate "a person walks forward"
                                   ${CMAKE_CURRENT_BINARY_DIR}/capi-example-walk ${COAMD_CAPI_BUNDLE})
set_tests_properties(capi_example PROPERTIES FIXTURES_REQUIRED capi_bundle ENVIRONMENT "${COAMD_CAPI_ENV}"
                     RESOURCE_LOCK opencl)

# The Python binding (python/coamd) over the same library, with Debian's python3-numpy. The first
# interpreter that imports numpy runs it (pyenv's may lack it).
find_package(Python3 COMPONENTS Interpreter)
set(COAMD_PYTHON "")
foreach(candidate ${Python3_EXECUTABLE} /usr/bin/python3)
  if(NOT COAMD_PYTHON AND EXISTS ${candidate})
    execute_process(COMMAND ${candidate} -c "import numpy" RESULT_VARIABLE no_numpy OUTPUT_QUIET ERROR_QUIET)
    if(no_numpy EQUAL 0)
      set(COAMD_PYTHON ${candidate})
    endif()
  endif()
endforeach()
if(COAMD_PYTHON)
  add_test(NAME python COMMAND ${COAMD_PYTHON} -m unittest discover -v -s ${CMAKE_SOURCE_DIR}/python/tests)
  set_tests_properties(python PROPERTIES FIXTURES_REQUIRED capi_bundle RESOURCE_LOCK opencl TIMEOUT 600
    ENVIRONMENT "${COAMD_CAPI_ENV};COAMD_LIBRARY=$<TARGET_FILE:coamd_shared>;COAMD_TEST_BUNDLE=${COAMD_CAPI_BUNDLE};PYTHONPATH=${CMAKE_SOURCE_DIR}/python")
else()
  message(STATUS "coamd: no Python 3 with numpy (apt-get install python3-numpy): the Python test is off")
endif()

# The installed package: install into a fresh prefix and build consumers against it (C and C++,
# find_package and pkg-config), and pip-install the Python package beside it. Needs the libraries and the CLI built (the default build).
add_test(NAME install COMMAND ${CMAKE_COMMAND}
  -DBUILD_DIR=${CMAKE_BINARY_DIR} -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/install-test
  -DVERSION=${PROJECT_VERSION} -DC_COMPILER=${CMAKE_C_COMPILER} -DCXX_COMPILER=${CMAKE_CXX_COMPILER}
  -DPKG_CONFIG=${PKG_CONFIG_EXECUTABLE} -DNM=${CMAKE_NM} -DMODEL_DIR=${COAMD_MODEL_DIR}
  -DBINDIR=${CMAKE_INSTALL_BINDIR} -DLIBDIR=${CMAKE_INSTALL_LIBDIR}
  -DINCLUDEDIR=${CMAKE_INSTALL_INCLUDEDIR} -DDATADIR=${CMAKE_INSTALL_DATADIR}
  -DPYTHON=${COAMD_PYTHON} -DPYTHON_SOURCE=${CMAKE_SOURCE_DIR}/python
  -P ${CMAKE_CURRENT_SOURCE_DIR}/install/install_test.cmake)
set_tests_properties(install PROPERTIES ENVIRONMENT "POCL_CACHE_DIR=${COAMD_POCL_CACHE}" TIMEOUT 300)

# Data-parallel training (issue 17): test_parallel (ctest `parallel`) runs its replicas as threads
# of one process; parallel_mpi2 runs it as the two ranks of an MPI job over loopback, and
# parallel_mpi2_stalled_rank stops one rank of `mpirun coamd train ae` mid-run: the other must fail
# with the peer-timeout error instead of hanging.
if(COAMD_MPI)
  set(COAMD_MPIEXEC ${MPIEXEC_EXECUTABLE} --oversubscribe)
  execute_process(COMMAND id -u OUTPUT_VARIABLE COAMD_UID OUTPUT_STRIP_TRAILING_WHITESPACE)
  if(COAMD_UID STREQUAL "0")
    list(APPEND COAMD_MPIEXEC --allow-run-as-root)  # CI runs as root
  endif()
  set(COAMD_MPI_ENV "POCL_CACHE_DIR=${COAMD_POCL_CACHE};OPENBLAS_NUM_THREADS=1;OMP_NUM_THREADS=1")
  add_test(NAME parallel_mpi2 COMMAND ${COAMD_MPIEXEC} -np 2 $<TARGET_FILE:test_parallel>)
  set_tests_properties(parallel_mpi2 PROPERTIES ENVIRONMENT "${COAMD_MPI_ENV}" RESOURCE_LOCK opencl TIMEOUT 600)

  set(COAMD_STALL_DIR ${CMAKE_CURRENT_BINARY_DIR}/parallel-stalled-rank)
  add_test(NAME parallel_mpi2_synth COMMAND coamd_cli synth --out ${COAMD_STALL_DIR}/synth --clips 24 --max-frames 64)
  set_tests_properties(parallel_mpi2_synth PROPERTIES FIXTURES_SETUP parallel_stall_data)
  set(COAMD_STALL_TRAIN train ae --data ${COAMD_STALL_DIR}/synth --preset tiny --batch 4 --window 16 --steps 1000000
                        --log-every 0 --peer-timeout 5 --out ${COAMD_STALL_DIR}/stalled.safetensors)
  add_test(NAME parallel_mpi2_stalled_rank
           COMMAND ${COAMD_MPIEXEC} -np 1 $<TARGET_FILE:coamd_cli> ${COAMD_STALL_TRAIN}
                   : -np 1 sh ${CMAKE_CURRENT_SOURCE_DIR}/parallel/stalled_rank.sh 20 $<TARGET_FILE:coamd_cli>
                   ${COAMD_STALL_TRAIN})
  set_tests_properties(parallel_mpi2_stalled_rank PROPERTIES FIXTURES_REQUIRED parallel_stall_data
                       ENVIRONMENT "${COAMD_MPI_ENV}" RESOURCE_LOCK opencl TIMEOUT 180
                       PASS_REGULAR_EXPRESSION "replica 0 of 2 waited [0-9.]+ s for the others")
endif()

# The host-side tests: data, io, runtime, procedural data, trainer logic and checkpoints, the C API.
# scripts/sanitize.sh builds `host_tests` with ASan + UBSan and runs `ctest -L host`.
set(COAMD_HOST_TESTS data io runtime synth train capi capi_c capi_tiny_bundle capi_example)
foreach(source IN LISTS COAMD_CAPI_C_TESTS)
  get_filename_component(name ${source} NAME_WE)
  list(APPEND COAMD_HOST_TESTS ${name})
endforeach()
set_tests_properties(${COAMD_HOST_TESTS} PROPERTIES LABELS host)
add_custom_target(host_tests DEPENDS test_data test_io test_runtime test_synth test_train coamd_cli capi_tests)
