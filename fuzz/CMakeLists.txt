# libFuzzer harnesses (-DCOAMD_FUZZ=ON, clang): each links only the parser sources it needs,
# built with ASan + UBSan, so the fuzz build is a few dozen files, not the library. None needs an
# OpenCL device; the ICD loader is linked only because the headers' cl.hpp wrappers reference
# its release functions. scripts/fuzz.sh builds and runs them. They live in fuzz/, not tests/fuzz/,
# because tests/CMakeLists.txt turns every tests/<area>/*.cpp into a gtest executable.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "COAMD_FUZZ needs clang for libFuzzer: configure with CC=clang-15 CXX=clang++-15")
endif()

set(COAMD_FUZZ_SANITIZE -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
set(src ${PROJECT_SOURCE_DIR}/src)
add_library(coamd_fuzz_parsers STATIC
  ${src}/blas/clblast_tuning_file.cpp ${src}/data/bandai.cpp ${src}/data/bvh.cpp ${src}/data/canonicalize.cpp ${src}/data/dataset.cpp
  ${src}/data/files.cpp ${src}/data/glove.cpp ${src}/data/humanml3d.cpp ${src}/data/kmeans.cpp
  ${src}/data/labels.cpp ${src}/data/motion.cpp ${src}/data/npy.cpp ${src}/data/skeleton.cpp ${src}/io/atomic_file.cpp
  ${src}/io/safetensors.cpp ${src}/runtime/error.cpp ${src}/runtime/tensor.cpp)
target_include_directories(coamd_fuzz_parsers PUBLIC ${src})
target_compile_definitions(coamd_fuzz_parsers PUBLIC CL_HPP_TARGET_OPENCL_VERSION=120
                                                     CL_HPP_MINIMUM_OPENCL_VERSION=120 CL_TARGET_OPENCL_VERSION=120)
# -O1 and line tables only: sanitizer reports keep file:line, and the build stays cheap.
target_compile_options(coamd_fuzz_parsers PUBLIC -O1 -gline-tables-only ${COAMD_FUZZ_SANITIZE} -fsanitize=fuzzer-no-link)
target_link_options(coamd_fuzz_parsers PUBLIC ${COAMD_FUZZ_SANITIZE})
target_link_libraries(coamd_fuzz_parsers PUBLIC OpenCL::Headers OpenCL::HeadersCpp OpenCL::OpenCL
                                                Eigen3::Eigen nlohmann_json::nlohmann_json)

set(COAMD_FUZZERS npy bvh joint_map safetensors captions glove labels clblast_tuning)
add_custom_target(fuzzers)
foreach(name IN LISTS COAMD_FUZZERS)
  add_executable(fuzz_${name} fuzz_${name}.cpp)
  target_link_libraries(fuzz_${name} PRIVATE coamd_fuzz_parsers)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  add_dependencies(fuzzers fuzz_${name})
endforeach()

# Writes the seed corpora with the library's own writers (fuzz/corpus/ holds its output).
add_executable(fuzz_make_seeds make_seeds.cpp)
target_link_libraries(fuzz_make_seeds PRIVATE coamd_fuzz_parsers)
