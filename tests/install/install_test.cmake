# ctest "install": installs the build into a fresh prefix, checks what landed there, then builds and
# runs the consumer project against it twice: with find_package(coamd), and by hand with the flags
# pkg-config gives (shared, and static with --static). Run as
#   cmake -DBUILD_DIR=... -DWORK_DIR=... -DVERSION=... -DC_COMPILER=... -DCXX_COMPILER=...
#         -DPKG_CONFIG=... -DNM=... -DMODEL_DIR=... -DBINDIR=bin -DLIBDIR=lib -DINCLUDEDIR=include
#         -DDATADIR=share [-DPYTHON=... -DPYTHON_SOURCE=python] -P install_test.cmake
# (BINDIR to DATADIR: the build's GNUInstallDirs)
cmake_minimum_required(VERSION 3.16)
set(consumer_source ${CMAKE_CURRENT_LIST_DIR}/consumer)
set(prefix ${WORK_DIR}/prefix)
string(REGEX MATCH "^[0-9]+" major ${VERSION})

# Runs a command; a failure stops the test with the command and everything it printed.
function(run out_var)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    string(REPLACE ";" " " command "${ARGN}")
    message(FATAL_ERROR "failed (${rc}): ${command}\n${out}${err}")
  endif()
  set(${out_var} "${out}" PARENT_SCOPE)
endfunction()

file(REMOVE_RECURSE ${WORK_DIR})
run(out ${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${prefix})

# What the install promises.
set(expected ${INCLUDEDIR}/coamd/coamd.h ${INCLUDEDIR}/coamd/coamd.hpp ${BINDIR}/coamd
    ${LIBDIR}/libcoamd.a ${LIBDIR}/libcoamd.so ${LIBDIR}/libcoamd.so.${major}
    ${LIBDIR}/libcoamd.so.${VERSION} ${LIBDIR}/cmake/coamd/coamdConfig.cmake
    ${LIBDIR}/cmake/coamd/coamdConfigVersion.cmake ${LIBDIR}/cmake/coamd/coamdTargets.cmake
    ${LIBDIR}/pkgconfig/coamd.pc)
file(GLOB model_files ${MODEL_DIR}/*.safetensors)
foreach(model_file IN LISTS model_files)
  get_filename_component(name ${model_file} NAME)
  list(APPEND expected ${DATADIR}/coamd/model/${name})
endforeach()
foreach(path IN LISTS expected)
  if(NOT EXISTS ${prefix}/${path})
    message(FATAL_ERROR "cmake --install did not write ${path}")
  endif()
endforeach()

# The shared library exports the C API only.
run(symbols ${NM} -D --defined-only --format=posix ${prefix}/${LIBDIR}/libcoamd.so)
string(REGEX MATCHALL "[^\n]+" symbols "${symbols}")
set(api_count 0)
foreach(line IN LISTS symbols)
  string(REGEX MATCH "^[^ ]+" symbol "${line}")
  if(NOT symbol MATCHES "^coamd_")
    message(FATAL_ERROR "libcoamd.so exports ${symbol}, which is not part of the C API")
  endif()
  math(EXPR api_count "${api_count} + 1")
endforeach()
# ... and every function coamd.h declares (one without COAMD_API would be hidden).
file(READ ${prefix}/${INCLUDEDIR}/coamd/coamd.h header)
string(REGEX MATCHALL "coamd_[a-z0-9_]+\\(" declared "${header}")
list(REMOVE_DUPLICATES declared)
foreach(function IN LISTS declared)
  string(REPLACE "(" "" function ${function})
  if(NOT symbols MATCHES "(^|;)${function} ")
    message(FATAL_ERROR "coamd.h declares ${function}, which libcoamd.so does not export")
  endif()
endforeach()
list(LENGTH declared declared_count)
if(declared_count EQUAL 0 OR NOT declared_count EQUAL api_count)
  message(FATAL_ERROR "coamd.h declares ${declared_count} functions, libcoamd.so exports ${api_count}")
endif()
message(STATUS "libcoamd.so exports the ${api_count} functions of coamd.h and nothing else")

run(out ${prefix}/${BINDIR}/coamd devices)

# find_package(coamd) from the prefix only.
run(out ${CMAKE_COMMAND} -S ${consumer_source} -B ${WORK_DIR}/consumer -DCMAKE_BUILD_TYPE=Release
    -DCMAKE_PREFIX_PATH=${prefix} -DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF
    -DCMAKE_C_COMPILER=${C_COMPILER} -DCMAKE_CXX_COMPILER=${CXX_COMPILER})
run(out ${CMAKE_COMMAND} --build ${WORK_DIR}/consumer)
foreach(exe consumer_c consumer_c_static consumer_cpp)
  run(out ${WORK_DIR}/consumer/${exe})
  message(STATUS "${exe}: ${out}")
endforeach()

# pkg-config, by hand as a Makefile would.
set(ENV{PKG_CONFIG_PATH} ${prefix}/${LIBDIR}/pkgconfig)
run(pc_version ${PKG_CONFIG} --modversion coamd)
string(STRIP "${pc_version}" pc_version)
if(NOT pc_version STREQUAL VERSION)
  message(FATAL_ERROR "pkg-config says coamd ${pc_version}, the project is ${VERSION}")
endif()
run(pc_cflags ${PKG_CONFIG} --cflags coamd)
run(pc_libs ${PKG_CONFIG} --libs coamd)
run(pc_static_libs ${PKG_CONFIG} --static --libs coamd)
separate_arguments(pc_cflags UNIX_COMMAND "${pc_cflags}")
separate_arguments(pc_libs UNIX_COMMAND "${pc_libs}")
separate_arguments(pc_static_libs UNIX_COMMAND "${pc_static_libs}")
# The static archive by name, so that the linker cannot take the shared library instead.
list(TRANSFORM pc_static_libs REPLACE "^-lcoamd$" "-l:libcoamd.a")
set(define "-DEXPECTED_VERSION=\"${VERSION}\"")
run(out ${C_COMPILER} ${define} ${pc_cflags} ${consumer_source}/consumer.c -o
    ${WORK_DIR}/pc_consumer_c ${pc_libs})
run(out ${C_COMPILER} ${define} ${pc_cflags} ${consumer_source}/consumer.c -o
    ${WORK_DIR}/pc_consumer_c_static ${pc_static_libs})
run(out ${CMAKE_COMMAND} -E env LD_LIBRARY_PATH=${prefix}/${LIBDIR} ${WORK_DIR}/pc_consumer_c)
message(STATUS "pc_consumer_c: ${out}")
run(out ${WORK_DIR}/pc_consumer_c_static)
message(STATUS "pc_consumer_c_static: ${out}")

# The Python package (python/pyproject.toml) installed by pip into a folder of its own, then used
# from outside the checkout, with the library found by the dynamic linker in the prefix. pip builds
# in the source tree, so it builds a copy. Skipped where there is no Python with numpy and pip.
if(PYTHON AND PYTHON_SOURCE)
  execute_process(COMMAND ${PYTHON} -m pip --version RESULT_VARIABLE no_pip OUTPUT_QUIET ERROR_QUIET)
  if(no_pip EQUAL 0)
    file(COPY ${PYTHON_SOURCE}/ DESTINATION ${WORK_DIR}/python-source PATTERN tests EXCLUDE
         PATTERN __pycache__ EXCLUDE)
    run(out ${PYTHON} -m pip install --quiet --no-build-isolation --no-deps --no-index
        --target ${WORK_DIR}/python-site ${WORK_DIR}/python-source)
    set(script "import coamd, os, sys
assert coamd.__file__.startswith(sys.argv[1]), coamd.__file__
assert coamd.version() == sys.argv[2], coamd.version()
from importlib.metadata import version
assert version('coamd') == sys.argv[2], 'python/pyproject.toml says ' + version('coamd')
assert coamd.has_default_model()
walk, = coamd.Model().generate(['a person walks forward'], seconds=1, seed=1)
assert walk.shape == (20, 22, 3), walk.shape
print(coamd.version(), walk.shape)")
    run(out ${CMAKE_COMMAND} -E env --unset=COAMD_LIBRARY --unset=PYTHONPATH
        LD_LIBRARY_PATH=${prefix}/${LIBDIR} PYTHONPATH=${WORK_DIR}/python-site
        ${PYTHON} -c "${script}" ${WORK_DIR}/python-site ${VERSION})
    message(STATUS "pip-installed python package: ${out}")
  else()
    message(STATUS "no pip for ${PYTHON}: the Python package's install is not checked")
  endif()
endif()
