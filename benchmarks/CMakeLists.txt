find_package(benchmark REQUIRED)
set(BLA_VENDOR OpenBLAS)
find_package(BLAS REQUIRED)

# One executable for all op benchmarks: benchmarks/bench_<op>.cpp, named after the op they time.
file(GLOB COAMD_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(COAMD_BENCH_SOURCES)
  add_executable(coamd_bench ${COAMD_BENCH_SOURCES})
  target_link_libraries(coamd_bench PRIVATE coamd_internal benchmark::benchmark benchmark::benchmark_main ${BLAS_LIBRARIES})
endif()

# The data-parallel gradient sum over MPI at the paper networks' sizes (docs/scale-out.md).
if(COAMD_MPI)
  add_executable(bench_replicas_sum mpi/bench_replicas_sum.cpp)
  target_link_libraries(bench_replicas_sum PRIVATE coamd_internal)
endif()
