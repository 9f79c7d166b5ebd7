// The gradient sum of data-parallel training (train/replicas.h) at the gradient sizes of the
// paper's networks: `mpirun -np N bench_replicas_sum [--params M,...] [--repeats R]` times
// Replicas::sum (MPI_Iallreduce polled, the loop's path) of M million floats, and prints the
// bandwidth as a ring all-reduce counts it (2 (N-1) / N bytes per rank) for docs/scale-out.md.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <string>
#include <vector>

#include "runtime/error.h"
#include "train/replicas.h"

int main(int argc, char** argv) {
  std::vector<double> millions = {19, 70, 385};  // the AE, recognizer and generator of the paper
  int repeats = 5;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string flag = argv[i];
    if (flag == "--repeats") {
      repeats = std::atoi(argv[i + 1]);
    } else if (flag == "--params") {
      millions.clear();
      std::stringstream list(argv[i + 1]);
      for (std::string item; std::getline(list, item, ',');) millions.push_back(std::atof(item.c_str()));
    } else {
      std::fprintf(stderr, "usage: mpirun -np N bench_replicas_sum [--params M,...] [--repeats R]\n");
      return 2;
    }
  }
  try {
    const auto world = coamd::train::join_mpi(600);
    const int n = world->count();
    if (world->rank() == 0)
      std::printf("%-10s %-6s %-12s %-12s %s\n", "params", "ranks", "bytes", "sum ms", "ring GB/s");
    for (const double m : millions) {
      std::vector<float> values(static_cast<size_t>(m * 1e6), 1.0f);
      std::vector<double> times;
      for (int r = 0; r <= repeats; ++r) {  // the first is a warm-up (pages, connections)
        const auto start = std::chrono::steady_clock::now();
        world->sum(values, "bench");
        const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        if (r > 0) times.push_back(s);
      }
      std::sort(times.begin(), times.end());
      const double median = times[times.size() / 2], bytes = 4.0 * values.size();
      if (world->rank() == 0)
        std::printf("%-10.0fM %-6d %-12.3g %-12.1f %.2f\n", m, n, bytes, 1e3 * median,
                    2.0 * (n - 1) / n * bytes / median / 1e9);
    }
  } catch (const coamd::Error& e) {
    std::fprintf(stderr, "bench_replicas_sum: %s\n", e.what());
    return 2;
  }
  return 0;
}
