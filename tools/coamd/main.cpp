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
#include "data/skeleton.h"
#include "eval/ae_eval.h"
#include "train/ae_trainer.h"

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
  // `train` and `eval` group one subcommand per model; whichever model registers first creates them.
  auto group = [&](const std::string& name, const std::string& description) {
    for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; }))
      if (sub->get_name() == name) return sub;
    CLI::App* sub = app.add_subcommand(name, description);
    sub->require_subcommand(1);
    return sub;
  };
  coamd::train::AeTrainOptions ae_train;
  auto* train_ae = group("train", "Train a model")->add_subcommand("ae", "Train the three-stream autoencoder");
  train_ae->add_option("--data", ae_train.data_dir, "Dataset directory (HumanML3D layout)")->required();
  train_ae->add_option("--preset", ae_train.preset, "tiny | small | paper")->capture_default_str();
  train_ae->add_option("--steps", ae_train.steps, "Total steps")->capture_default_str();
  train_ae->add_option("--batch", ae_train.batch, "Windows per step")->capture_default_str();
  train_ae->add_option("--window", ae_train.window, "Frames per window (multiple of 4)")->capture_default_str();
  train_ae->add_option("--lr", ae_train.lr, "Base learning rate")->capture_default_str();
  train_ae->add_option("--warmup", ae_train.warmup, "Linear warm-up steps")->capture_default_str();
  train_ae->add_option("--milestones", ae_train.milestones, "Steps where the lr is multiplied by --gamma")
      ->capture_default_str();
  train_ae->add_option("--gamma", ae_train.gamma, "Multistep decay factor")->capture_default_str();
  train_ae->add_option("--clip-grad", ae_train.max_grad_norm, "Max global gradient norm (0: off)")
      ->capture_default_str();
  train_ae->add_option("--ema", ae_train.ema_decay, "Parameter EMA decay (0: off)")->capture_default_str();
  train_ae->add_option("--dropout", ae_train.dropout, "Residual dropout (default: the preset's)");
  train_ae->add_option("--seed", ae_train.seed, "Seed of init, sampling and dropout")->capture_default_str();
  train_ae->add_option("--split", ae_train.split, "Training split")->capture_default_str();
  train_ae->add_option("--limit", ae_train.limit, "Use only the first N ids of the split (0: all)");
  train_ae->add_option("--out", ae_train.out, "Checkpoint to write (.safetensors)")->required();
  train_ae->add_option("--checkpoint-every", ae_train.checkpoint_every, "Also checkpoint every N steps");
  train_ae->add_option("--resume", ae_train.resume, "Checkpoint to continue from");
  train_ae->add_option("--log", ae_train.log_csv, "CSV log of every logged step");
  train_ae->add_option("--log-every", ae_train.log_every, "Steps between progress lines")->capture_default_str();
  train_ae->callback([&] {
    coamd::Context ctx(coamd::ContextOptions{device, false});
    const auto report = coamd::train::train_autoencoder(ctx, ae_train, &std::cout);
    std::printf("trained steps %lld..%lld on %lld windows of %d clips in %.1f s (%.2f steps/s); wrote %s\n",
                static_cast<long long>(report.first_step), static_cast<long long>(report.steps),
                static_cast<long long>(report.windows), report.clips, report.seconds,
                report.steps_per_second, ae_train.out.c_str());
  });

  coamd::eval::AeEvalOptions ae_eval;
  bool ae_no_ema = false;
  auto* eval_ae = group("eval", "Evaluate a model")->add_subcommand("ae", "Reconstruction errors of the autoencoder");
  eval_ae->add_option("--data", ae_eval.data_dir, "Dataset directory (HumanML3D layout)")->required();
  eval_ae->add_option("--ckpt", ae_eval.checkpoint, "Autoencoder checkpoint")->required();
  eval_ae->add_option("--split", ae_eval.split, "Split to evaluate")->capture_default_str();
  eval_ae->add_option("--limit", ae_eval.limit, "Use only the first N ids of the split (0: all)");
  eval_ae->add_option("--batch", ae_eval.batch, "Clips per batch")->capture_default_str();
  eval_ae->add_option("--pad-to", ae_eval.pad_to, "Frames of the zero-padded encoding")->capture_default_str();
  eval_ae->add_flag("--no-ema", ae_no_ema, "Use the raw parameters even when the checkpoint has an EMA");
  eval_ae->callback([&] {
    coamd::Context ctx(coamd::ContextOptions{device, false});
    ae_eval.ema = !ae_no_ema;
    const auto report = coamd::eval::evaluate_autoencoder(ctx, ae_eval);
    std::cout << coamd::eval::format_report(report, coamd::data::smpl22().joint_names);
  });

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
