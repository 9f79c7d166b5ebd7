// The coamd command-line tool. CLI11 is included here only (it is slow to compile); each command's
// work lives in the library, so the C API and the tests reach the same code.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <exception>
#include <iostream>
#include <string>

#include "runtime/context.h"
#include "runtime/device.h"
#include "ops/selftest.h"

namespace {

int run_devices() {
  const auto devices = coamd::list_devices();
  std::cout << devices.size() << " OpenCL device(s):\n" << coamd::describe_devices(devices);
  return devices.empty() ? 1 : 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"coamd: text-to-motion generation and action recognition on OpenCL"};
  app.require_subcommand(1);
  std::string device;
  app.add_option("--device", device,
                 "OpenCL device: index from `coamd devices` or part of its name (default: "
                 "COAMD_DEVICE, else the first GPU, else the first device)");

  int exit_code = 0;
  auto* devices_cmd = app.add_subcommand("devices", "List every OpenCL platform and device");
  devices_cmd->callback([&] { exit_code = run_devices(); });

  auto* selftest_cmd =
      app.add_subcommand("selftest", "Check the ops on the selected device against the CPU reference");
  selftest_cmd->callback([&] {
    coamd::Context ctx(coamd::ContextOptions{device, false});
    exit_code = coamd::ops::selftest(ctx, std::cout) ? 0 : 1;
  });

  // --- data commands ---
  // --- model commands ---

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const coamd::Error& e) {
    std::cerr << "coamd: " << coamd::status_name(e.status()) << ": " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "coamd: error: " << e.what() << "\n";
    return 2;
  }
  return exit_code;
}
