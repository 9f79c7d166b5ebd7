// The coamd command-line tool. CLI11 is included here only (it is slow to compile); each command's
// work lives in the library, so the C API and the tests reach the same code.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <exception>
#include <iostream>
#include <string>

#include "runtime/context.h"
#include "runtime/device.h"
#include "ops/selftest.h"
#include "data/glove.h"
#include "data/labels.h"
#include "data/synth.h"
#include "io/atomic_file.h"
#include "data/skeleton.h"
#include "data/bvh.h"
#include "data/humanml3d.h"
#include "data/normalization.h"
#include "eval/ae_eval.h"
#include "train/ae_trainer.h"
#include "blas/clblast_tuning.h"

namespace {

int run_devices() {
  const auto devices = coamd::list_devices();
  std::cout << devices.size() << " OpenCL device(s):\n" << coamd::describe_devices(devices);
  return devices.empty() ? 1 : 0;
}

// Start-up of a command (issue 5): from main() to the context, and the context's own record.
void print_startup(const coamd::Context& ctx, std::chrono::steady_clock::time_point process_start,
                   std::chrono::steady_clock::time_point context_start) {
  const auto s = ctx.startup();
  const double before = std::chrono::duration<double>(context_start - process_start).count();
  char first[64] = "never";
  if (s.first_launch_seconds >= 0)
    std::snprintf(first, sizeof first, "%.3f s after start", before + s.first_launch_seconds);
  std::fprintf(stderr,
               "timing: context ready %.3f s after start (device %.3f s); %d programs built in "
               "%.3f s; first kernel %s; %llu launches\n",
               before + s.context_seconds, s.context_seconds, s.programs_built, s.build_seconds,
               first, static_cast<unsigned long long>(ctx.launch_count()));
}

}  // namespace

int main(int argc, char** argv) {
  const auto process_start = std::chrono::steady_clock::now();
  CLI::App app{"coamd: text-to-motion generation and action recognition on OpenCL"};
  app.require_subcommand(1);
  std::string device;
  app.add_option("--device", device,
                 "OpenCL device: index from `coamd devices` or part of its name (default: "
                 "COAMD_DEVICE, else the first GPU, else the first device)");
  // Unreadable clips and caption lines: a warning on stderr, or with --strict an error (issue 15).
  coamd::data::set_bad_data_policy({false, &std::cerr});
  app.add_flag_callback("--strict", [] { coamd::data::set_bad_data_policy({true, &std::cerr}); },
                        "Fail on any unreadable clip or caption line instead of skipping it with a warning");
  bool timing = false;
  app.add_flag("--timing", timing,
               "Print start-up times (context, kernel builds, first kernel) to stderr at the end");
  // Every device command runs its body on one context made here, so --timing covers them all.
  auto with_context = [&](const auto& body) {
    const auto context_start = std::chrono::steady_clock::now();
    coamd::Context ctx(coamd::ContextOptions{device, false});
    body(ctx);
    if (timing) print_startup(ctx, process_start, context_start);
  };

  int exit_code = 0;
  auto* devices_cmd = app.add_subcommand("devices", "List every OpenCL platform and device");
  devices_cmd->callback([&] { exit_code = run_devices(); });

  auto* selftest_cmd =
      app.add_subcommand("selftest", "Check the ops on the selected device against the CPU reference");
  selftest_cmd->callback([&] {
    with_context([&](coamd::Context& ctx) { exit_code = coamd::ops::selftest(ctx, std::cout) ? 0 : 1; });
  });

  // --- data commands ---
  coamd::data::SynthDatasetOptions synth_options;
  auto* synth_cmd = app.add_subcommand("synth", "Write a procedural text-motion dataset (HumanML3D layout)");
  synth_cmd->add_option("--out", synth_options.out, "Output directory")->required();
  synth_cmd->add_option("--clips", synth_options.clips, "Number of clips")->capture_default_str();
  synth_cmd->add_option("--seed", synth_options.seed, "Dataset seed")->capture_default_str();
  synth_cmd->add_option("--min-frames", synth_options.clip.min_frames, "Shortest clip")->capture_default_str();
  synth_cmd->add_option("--max-frames", synth_options.clip.max_frames, "Longest clip")->capture_default_str();
  synth_cmd->add_option("--threads", synth_options.threads, "Worker threads (0: 4 per core, at least 8)")->capture_default_str();
  synth_cmd->callback([&] {
    const auto stats = coamd::data::write_synth_dataset(synth_options);
    std::printf("wrote %d clips (%lld frames) to %s in %.2f s: %.0f clips/s\n", stats.clips,
                static_cast<long long>(stats.frames), synth_options.out.c_str(), stats.seconds,
                stats.clips / std::max(stats.seconds, 1e-9));
  });

  std::string labels_data, labels_glove, labels_out, labels_truth;
  coamd::data::LabelOptions labels_options;
  auto* labels_cmd = app.add_subcommand("labels", "Extract action classes from captions (verb phrases, GloVe, balanced k-means)");
  labels_cmd->add_option("--data", labels_data, "Dataset directory (HumanML3D layout)")->required();
  labels_cmd->add_option("--glove", labels_glove, "GloVe vectors (text format)")->required();
  labels_cmd->add_option("--out", labels_out, "Label file to write (JSON)")->required();
  labels_cmd->add_option("--classes", labels_options.classes, "Number of classes K")->capture_default_str();
  labels_cmd->add_option("--seed", labels_options.seed, "Clustering seed")->capture_default_str();
  labels_cmd->add_option("--truth", labels_truth, "Ground-truth labels.json of `coamd synth`: report agreement");
  labels_cmd->callback([&] {
    std::vector<std::string> skipped;
    const auto clips = coamd::data::read_dataset_captions(labels_data, skipped);  // warns of what it skips
    const auto words = coamd::data::phrase_words(clips);
    const auto glove = coamd::data::read_glove(labels_glove, &words);
    const auto set = coamd::data::build_action_labels(clips, glove, labels_options);
    coamd::io::write_file_atomic(labels_out, coamd::data::action_labels_json(set, labels_options));
    int groups[3] = {0, 0, 0};
    for (const auto& c : set.classes) ++groups[c.group == "head" ? 0 : c.group == "medium" ? 1 : 2];
    std::printf("wrote %s: %zu clips, %d phrases (%zu without vectors) in %zu classes (%d head, %d medium, %d tail)\n",
                labels_out.c_str(), set.clips.size(), set.phrases, set.unembedded.size(), set.classes.size(),
                groups[0], groups[1], groups[2]);
    if (!labels_truth.empty()) {
      const auto a = coamd::data::label_agreement(set, coamd::data::read_synth_labels(labels_truth),
                                                  coamd::data::synth_label_key);
      std::printf("agreement over %d clips: recall %.3f (%lld truth labels), precision %.3f (%lld predicted), "
                  "phrase recall %.3f\n", a.clips, a.recall, static_cast<long long>(a.truth), a.precision,
                  static_cast<long long>(a.predicted), a.phrase_recall);
    }
  });

  std::string stats_data, stats_split = "train", stats_out, stats_skeleton = "smpl22";
  float stats_floor = coamd::data::kDefaultStdFloor;
  auto* stats_cmd = app.add_subcommand("stats", "Per-dimension mean/std of a split's joint positions");
  stats_cmd->add_option("--data", stats_data, "Dataset directory (HumanML3D layout)")->required();
  stats_cmd->add_option("--split", stats_split, "Split file to read (<data>/<split>.txt)")->capture_default_str();
  stats_cmd->add_option("--skeleton", stats_skeleton, "smpl22 (HumanML3D) or kit21 (KIT-ML)")->capture_default_str();
  stats_cmd->add_option("--std-floor", stats_floor, "Smallest std kept")->capture_default_str();
  stats_cmd->add_option("--out", stats_out, "Statistics file (.json, else a (2, dims) .npy)")->required();
  stats_cmd->callback([&] {
    coamd::data::HumanML3DOptions options;
    options.skeleton = &coamd::data::skeleton_by_name(stats_skeleton);
    options.split = stats_split;
    const auto data = coamd::data::load_humanml3d(stats_data, options);
    std::cerr << coamd::data::describe(data.report);
    if (data.clips.empty()) coamd::fail(coamd::Status::invalid_argument, "stats: no clip of the split loaded");
    const auto stats = coamd::data::dataset_stats(data, stats_floor);
    coamd::data::save_stats(stats_out, stats);
    std::cout << "wrote " << stats_out << ": " << stats.dims() << " dims over " << data.clips.size() << " clips, "
              << stats.frames << " frames\n";
  });

  std::string bvh_in, bvh_map, bvh_out, bvh_id, bvh_split;
  std::vector<std::string> bvh_captions;
  coamd::data::BvhImportOptions bvh_options;
  bool bvh_no_floor = false;
  auto* bvh_cmd = app.add_subcommand("import-bvh", "Convert a BVH file to 22 SMPL joints (HumanML3D layout)");
  bvh_cmd->add_option("--in", bvh_in, "BVH file")->required();
  bvh_cmd->add_option("--map", bvh_map, "Joint map (e.g. data/bandai.map)")->required();
  bvh_cmd->add_option("--out", bvh_out, "Dataset directory to write new_joints/<id>.npy into")->required();
  bvh_cmd->add_option("--id", bvh_id, "Clip id (default: the file name without .bvh)");
  bvh_cmd->add_option("--scale", bvh_options.scale, "File units to metres")->capture_default_str();
  bvh_cmd->add_option("--fps", bvh_options.fps, "Output frame rate")->capture_default_str();
  bvh_cmd->add_flag("--no-floor", bvh_no_floor, "Keep the file's heights (no shift to y = 0)");
  bvh_cmd->add_flag("--canonicalize", bvh_options.canonicalize, "Root at the origin, frame 0 facing +Z");
  bvh_cmd->add_option("--caption", bvh_captions, "Whole-clip caption(s) for texts/<id>.txt");
  bvh_cmd->add_option("--split", bvh_split, "Also list the id in <out>/<split>.txt");
  bvh_cmd->callback([&] {
    bvh_options.floor = !bvh_no_floor;
    const auto& skeleton = coamd::data::smpl22();
    const auto motion = coamd::data::import_bvh(coamd::data::read_bvh(bvh_in),
                                                coamd::data::read_joint_map(bvh_map, skeleton), skeleton, bvh_options);
    if (bvh_id.empty()) {
      bvh_id = bvh_in.substr(bvh_in.find_last_of('/') + 1);
      if (bvh_id.size() > 4 && bvh_id.compare(bvh_id.size() - 4, 4, ".bvh") == 0) bvh_id.resize(bvh_id.size() - 4);
    }
    std::vector<coamd::data::Caption> captions;
    for (const auto& text : bvh_captions) captions.push_back({text, {}});
    coamd::data::write_humanml3d_clip(bvh_out, bvh_id, motion, captions);
    if (!bvh_split.empty()) coamd::data::add_to_split(bvh_out, bvh_split, bvh_id);
    std::cout << "wrote " << bvh_out << "/new_joints/" << bvh_id << ".npy: " << motion.frames << " frames at "
              << bvh_options.fps << " fps\n";
  });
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
  train_ae->add_option("--loss", ae_train.loss,
                       "Per-stream loss: l1 (the paper's eq. 2, default) or smooth_l1 (the released code's)");
  train_ae->add_option("--seed", ae_train.seed, "Seed of init, sampling and dropout")->capture_default_str();
  train_ae->add_option("--split", ae_train.split, "Training split")->capture_default_str();
  train_ae->add_option("--limit", ae_train.limit, "Use only the first N ids of the split (0: all)");
  train_ae->add_option("--out", ae_train.out, "Checkpoint to write (.safetensors)")->required();
  train_ae->add_option("--checkpoint-every", ae_train.checkpoint_every, "Also checkpoint every N steps");
  train_ae->add_option("--resume", ae_train.resume, "Checkpoint to continue from");
  train_ae->add_option("--log", ae_train.log_csv, "CSV log of every logged step");
  train_ae->add_option("--log-every", ae_train.log_every, "Steps between progress lines")->capture_default_str();
  train_ae->callback([&] { with_context([&](coamd::Context& ctx) {
    const auto report = coamd::train::train_autoencoder(ctx, ae_train, &std::cout);
    std::printf("trained steps %lld..%lld on %lld windows of %d clips in %.1f s (%.2f steps/s); wrote %s\n",
                static_cast<long long>(report.first_step), static_cast<long long>(report.steps),
                static_cast<long long>(report.windows), report.clips, report.seconds,
                report.steps_per_second, ae_train.out.c_str());
  }); });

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
  eval_ae->callback([&] { with_context([&](coamd::Context& ctx) {
    ae_eval.ema = !ae_no_ema;
    const auto report = coamd::eval::evaluate_autoencoder(ctx, ae_eval);
    std::cout << coamd::eval::format_report(report, coamd::data::smpl22().joint_names);
  }); });

  // `tune-gemm`: searches CLBlast's GEMM parameters on the device (COAMD_CLBLAST_TUNING=<out> uses them).
  coamd::TuneGemmOptions tune_options;
  std::vector<std::string> tune_shapes;
  std::string tune_out;
  auto* tune_cmd = app.add_subcommand("tune-gemm", "Tune CLBlast's GEMM kernels on the device, write the best parameters as JSON");
  tune_cmd->add_option("--budget-s", tune_options.budget_s, "Wall time of the search in seconds")->capture_default_str();
  tune_cmd->add_option("--shape", tune_shapes, "MxNxK[:TT] to time (repeatable; default 6272x1024x1024, 49x512x1536, 1024x1024x1024, all NT)");
  tune_cmd->add_option("--seed", tune_options.seed, "Seed of the candidate sampling")->capture_default_str();
  tune_cmd->add_option("--out", tune_out, "JSON file to add this device's entry to (written atomically)");
  tune_cmd->callback([&] {
    coamd::Context ctx(coamd::ContextOptions{device, false});
    if (!tune_shapes.empty()) tune_options.shapes.clear();
    for (const auto& s : tune_shapes) tune_options.shapes.push_back(coamd::parse_tune_shape(s));
    const auto report = coamd::tune_gemm(ctx, tune_options, &std::cout);
    std::printf("%d candidates timed (%d refused by CLBlast) in %.1f s on %s (driver %s)\n", report.tried,
                report.skipped, report.seconds, report.tuning.device.c_str(), report.tuning.driver.c_str());
    for (const auto& t : report.shapes)
      std::printf("  %-18s %-11s CLBlast database %7.1f GFLOP/s, tuned %7.1f GFLOP/s (x%.2f)\n",
                  coamd::tune_shape_name(t.shape).c_str(), t.direct ? "XgemmDirect" : "Xgemm", t.database_gflops,
                  t.tuned_gflops, t.database_gflops > 0 ? t.tuned_gflops / t.database_gflops : 0.0);
    for (const auto& [kernel, params] : report.tuning.kernels) {
      std::printf("  %s:", kernel.c_str());
      for (const auto& [name, value] : params) std::printf(" %s=%zu", name.c_str(), value);
      std::printf("\n");
    }
    if (!tune_out.empty()) {
      coamd::write_clblast_tuning_file(tune_out, report);
      std::printf("wrote %s\n", tune_out.c_str());
    }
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
