// The coamd command-line tool. CLI11 is included here only (it is slow to compile); each command's
// work lives in the library, so the C API and the tests reach the same code.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <functional>
#include <memory>
#include <optional>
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
#include "data/motion_file.h"
#include "render/stick_figure.h"
#include "data/normalization.h"
#include "eval/ae_eval.h"
#include "eval/synth_report.h"
#include "train/ae_trainer.h"
#include "data/motion_split.h"
#include "data/npy.h"
#include "eval/kinematics.h"
#include "eval/linear_probe.h"
#include "eval/recognition.h"
#include "train/mar_trainer.h"
#include "train/gen_trainer.h"
#include "blas/clblast_tuning.h"
#include "generate/edit.h"
#include "generate/pipeline.h"
#include "train/evaluator_trainer.h"
#include "eval/generation_eval.h"
#include "io/sha256.h"
#include "eval/edit_eval.h"
#include "train/replicas.h"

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

// The JSON of every `coamd eval` command, written atomically with what makes results compare
// across versions: the command line and each checkpoint's path and SHA-256 (an empty path: the
// built-in model's part `part`, its path "default").
struct CheckpointFile {
  std::string key, path, part;
};
void write_eval_json(nlohmann::json j, const std::string& out, int argc, char** argv,
                     const std::vector<CheckpointFile>& files) {
  std::string command;
  for (int i = 0; i < argc; ++i) command += (i ? " " : "") + std::string(argv[i]);
  j["command"] = command;
  for (const CheckpointFile& f : files)
    j["checkpoints"][f.key] = {{"path", f.path.empty() ? "default" : f.path},
                               {"sha256", coamd::io::sha256_hex(coamd::generate::bundle_file_bytes(f.path, f.part))}};
  coamd::io::write_file_atomic(out, j.dump(2) + "\n");
  std::printf("wrote %s\n", out.c_str());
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

  coamd::eval::SynthReportOptions synth_report_options;
  auto* synth_report_cmd = app.add_subcommand(
      "synth-report", "Kinematic statistics of a `coamd synth` dataset beside motion capture, per action");
  synth_report_cmd->add_option("--data", synth_report_options.data_dir, "Directory written by `coamd synth`")->required();
  synth_report_cmd->add_option("--real", synth_report_options.real_dir, "Bandai-2 directory (joints.npy, index.tsv)");
  synth_report_cmd->callback([&] { std::cout << coamd::eval::synth_report(synth_report_options); });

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
  bvh_cmd->add_option("--map", bvh_map,
                      "Joint map (e.g. data/bandai.map); without it the joints must have coamd's SMPL-22 names (a "
                      "file `coamd export-bvh` wrote), whose heights are kept (no flooring)");
  bvh_cmd->add_option("--out", bvh_out, "Dataset directory to write new_joints/<id>.npy into")->required();
  bvh_cmd->add_option("--id", bvh_id, "Clip id (default: the file name without .bvh)");
  bvh_cmd->add_option("--scale", bvh_options.scale, "File units to metres")->capture_default_str();
  bvh_cmd->add_option("--fps", bvh_options.fps, "Output frame rate")->capture_default_str();
  bvh_cmd->add_flag("--no-floor", bvh_no_floor, "Keep the file's heights (no shift to y = 0)");
  bvh_cmd->add_flag("--canonicalize", bvh_options.canonicalize, "Root at the origin, frame 0 facing +Z");
  bvh_cmd->add_option("--caption", bvh_captions, "Whole-clip caption(s) for texts/<id>.txt");
  bvh_cmd->add_option("--split", bvh_split, "Also list the id in <out>/<split>.txt");
  bvh_cmd->callback([&] {
    bvh_options.floor = !bvh_no_floor && !bvh_map.empty();
    const auto& skeleton = coamd::data::smpl22();
    const auto bvh = coamd::data::read_bvh(bvh_in);
    const auto motion = coamd::data::import_bvh(bvh, coamd::data::bvh_joint_map(bvh, bvh_in, bvh_map, skeleton),
                                                skeleton, bvh_options);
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

  // `render` and `export-bvh`: a (T, 22, 3) motion (.npy, or .bvh through the importer) as
  // pictures or as joint rotations. The motion is read and checked before anything is written.
  std::string render_in, render_gif, render_png, render_camera = "follow", render_map;
  coamd::render::RenderOptions render_options;
  int render_key_frames = 6;
  auto* render_cmd = app.add_subcommand("render", "Draw a motion as an animated GIF and/or a PNG strip of key frames");
  render_cmd->add_option("motion", render_in, "Motion: (T, 22, 3) .npy in metres, or .bvh")->required();
  render_cmd->add_option("-o,--out", render_gif, "Animated GIF to write");
  render_cmd->add_option("--png", render_png, "PNG strip of key frames to write");
  render_cmd->add_option("--frames", render_key_frames, "Key frames in the PNG strip")->capture_default_str();
  render_cmd->add_option("--caption", render_options.caption, "Text drawn at the top");
  render_cmd->add_option("--width", render_options.width, "Width of the GIF, and of each strip panel")->capture_default_str();
  render_cmd->add_option("--height", render_options.height, "Height in pixels")->capture_default_str();
  render_cmd->add_option("--camera", render_camera, "follow (the root, smoothly) or whole (frames all the motion)")
      ->capture_default_str();
  render_cmd->add_option("--map", render_map, "Joint map for a .bvh whose joints are not coamd's (e.g. data/bandai.map)");
  render_cmd->callback([&] {
    if (render_gif.empty() && render_png.empty())
      coamd::fail(coamd::Status::invalid_argument, "render: give -o out.gif and/or --png strip.png");
    const auto& skeleton = coamd::data::smpl22();
    const auto motion = coamd::data::read_motion_file(render_in, skeleton, render_map);
    render_options.camera = coamd::render::camera_mode_by_name(render_camera);
    render_options.fps = skeleton.fps;
    // Both pictures are made before either is written, so a bad option writes nothing.
    const auto start = std::chrono::steady_clock::now();
    const std::string gif = render_gif.empty() ? "" : coamd::render::render_gif(motion, skeleton, render_options);
    const double gif_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const std::string png =
        render_png.empty() ? "" : coamd::render::render_png_strip(motion, skeleton, render_options, render_key_frames);
    if (!render_gif.empty()) {
      coamd::io::write_file_atomic(render_gif, gif);
      std::printf("wrote %s: %d frames of %dx%d, %.1f kB, rendered at %.0f frames/s\n", render_gif.c_str(),
                  motion.frames, render_options.width, render_options.height, gif.size() / 1e3,
                  motion.frames / std::max(gif_seconds, 1e-9));
    }
    if (!render_png.empty()) {
      coamd::io::write_file_atomic(render_png, png);
      std::printf("wrote %s: %d key frames, %dx%d\n", render_png.c_str(), render_key_frames,
                  render_key_frames * render_options.width, render_options.height);
    }
  });

  std::string export_in, export_out, export_map;
  auto* export_cmd = app.add_subcommand("export-bvh", "Write a motion as BVH joint rotations on an SMPL-22 skeleton (opens in Blender)");
  export_cmd->add_option("motion", export_in, "Motion: (T, 22, 3) .npy in metres, or .bvh")->required();
  export_cmd->add_option("-o,--out", export_out, "BVH file to write (centimetres, 20 fps)")->required();
  export_cmd->add_option("--map", export_map, "Joint map for a .bvh input whose joints are not coamd's");
  coamd::data::BvhExportOptions export_options;
  export_cmd->add_flag("--stretch", export_options.stretch,
                       "Position channels on every joint too: exact for any motion, but bones change length");
  export_cmd->callback([&] {
    const auto& skeleton = coamd::data::smpl22();
    const auto motion = coamd::data::read_motion_file(export_in, skeleton, export_map);
    export_options.fps = skeleton.fps;
    coamd::data::write_bvh(export_out, coamd::data::motion_to_bvh(motion, skeleton, export_options));
    std::printf("wrote %s: %d frames at %.0f fps, 22 joints\n", export_out.c_str(), motion.frames, skeleton.fps);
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
  // The flags every `train` subcommand shares (train::TrainOptions), with the trainer's defaults.
  auto add_train_options = [](CLI::App* sub, coamd::train::TrainOptions& o) {
    sub->add_option("--data", o.data_dir, "Dataset directory (HumanML3D layout or Bandai-2)")->required();
    sub->add_option("--preset", o.preset, "tiny | small | paper")->capture_default_str();
    sub->add_option("--steps", o.steps, "Total steps")->capture_default_str();
    sub->add_option("--batch", o.batch, "Samples per step")->capture_default_str();
    sub->add_option("--lr", o.lr, "Base learning rate")->capture_default_str();
    sub->add_option("--warmup", o.warmup, "Linear warm-up steps")->capture_default_str();
    sub->add_option("--schedule", o.schedule, "After the warm-up: constant | multistep | cosine")->capture_default_str();
    sub->add_option("--milestones", o.milestones, "Steps where the lr is multiplied by --gamma")->capture_default_str();
    sub->add_option("--gamma", o.gamma, "Multistep decay factor")->capture_default_str();
    sub->add_option("--clip-grad", o.max_grad_norm, "Max global gradient norm (0: off)")->capture_default_str();
    sub->add_option("--ema", o.ema_decay, "Parameter EMA decay (0: off)")->capture_default_str();
    sub->add_option("--dropout", o.dropout, "Dropout (default: the preset's)");
    sub->add_option("--seed", o.seed, "Seed of init, sampling and dropout")->capture_default_str();
    sub->add_option("--split", o.split, "Training split")->capture_default_str();
    sub->add_option("--limit", o.limit, "Use only the first N ids of the split (0: all)");
    sub->add_option("--held-out-styles", o.held_out_styles, "Bandai-2: styles left out of train and val (the test split is theirs)")
        ->delimiter(',');
    sub->add_option("--out", o.out, "Checkpoint to write (.safetensors)")->required();
    sub->add_option("--checkpoint-every", o.checkpoint_every, "Also checkpoint every N steps");
    sub->add_option("--resume", o.resume, "Checkpoint to continue from");
    sub->add_option("--log", o.log_csv, "CSV log of every logged step");
    sub->add_option("--log-every", o.log_every, "Steps between progress lines")->capture_default_str();
  };
  // --- data-parallel training (issue 17, train/replicas.h): under mpirun every rank is one replica
  // (`mpirun -np N coamd train ae ...`); --devices lists one device per replica: inside one process
  // without mpirun, or spread over each node's ranks under it. Replica 0 prints and writes; the
  // others are silent. `train(ctx, options, progress)` runs one replica's training.
  std::vector<std::string> replica_devices;
  double peer_timeout = coamd::train::kDefaultPeerTimeoutSeconds;
  auto replicated = [&](auto& options, const auto& train) {
    if (coamd::train::launched_by_mpi()) {
      const std::unique_ptr<coamd::train::Replicas> world = coamd::train::join_mpi(peer_timeout);
      options.replicas = world.get();
      const char* local_rank = std::getenv("OMPI_COMM_WORLD_LOCAL_RANK");
      if (!replica_devices.empty())
        device = replica_devices[size_t(local_rank ? std::atoi(local_rank) : world->rank()) % replica_devices.size()];
      if (world->rank() != 0 && !std::freopen("/dev/null", "w", stdout))
        coamd::fail(coamd::Status::io_error, "rank " + std::to_string(world->rank()) + ": cannot silence stdout");
      with_context([&](coamd::Context& ctx) { train(ctx, options, world->rank() == 0 ? &std::cout : nullptr); });
      return;
    }
    if (replica_devices.size() <= 1) {
      if (!replica_devices.empty()) device = replica_devices.front();
      with_context([&](coamd::Context& ctx) { train(ctx, options, &std::cout); });
      return;
    }
    const auto errors = coamd::train::run_local_replicas(
        replica_devices, peer_timeout, [&](coamd::train::Replicas& replica, coamd::Context& ctx) {
          auto own = options;
          own.replicas = &replica;
          train(ctx, own, replica.rank() == 0 ? &std::cout : nullptr);
        });
    for (const std::exception_ptr& e : errors)  // the first replica's error: the others' follow from it
      if (e) std::rethrow_exception(e);
  };

  auto print_replicas = [](const coamd::train::LoopReport& report) {
    if (report.replicas > 1)
      std::printf("data-parallel over %d replicas: %.1f ms per step summing gradients (after the first step)\n", report.replicas,
                  1e3 * report.sum_seconds / std::max<int64_t>(1, report.steps - report.first_step - 1));
  };

  coamd::train::AeTrainOptions ae_train;
  auto* train_ae = group("train", "Train a model")->add_subcommand("ae", "Train the three-stream autoencoder");
  add_train_options(train_ae, ae_train);
  train_ae->add_option("--window", ae_train.window, "Frames per window (multiple of 4)")->capture_default_str();
  train_ae->add_option("--width", ae_train.width, "Hidden conv channels (default: the preset's)");
  train_ae->add_option("--latent", ae_train.latent,
                       "Latent channels (default: the preset's; the generator's preset must have as many)");
  train_ae->add_option("--loss", ae_train.loss,
                       "Per-stream loss: l1 (the paper's eq. 2, default) or smooth_l1 (the released code's)");
  train_ae->callback([&] { replicated(ae_train, [&](coamd::Context& ctx, const auto& o, std::ostream* progress) {
    const auto report = coamd::train::train_autoencoder(ctx, o, progress);
    if (!progress) return;
    std::printf("trained steps %lld..%lld on %lld windows of %d clips in %.1f s (%.2f steps/s); wrote %s\n",
                static_cast<long long>(report.first_step), static_cast<long long>(report.steps),
                static_cast<long long>(report.windows), report.clips, report.seconds,
                report.steps_per_second, o.out.c_str());
    print_replicas(report);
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
  std::string ae_eval_json;
  eval_ae->add_option("--json", ae_eval_json, "Also write the results as JSON (with the command line and the checkpoint's SHA-256)");
  eval_ae->callback([&] { with_context([&](coamd::Context& ctx) {
    ae_eval.ema = !ae_no_ema;
    const auto report = coamd::eval::evaluate_autoencoder(ctx, ae_eval);
    std::cout << coamd::eval::format_report(report, coamd::data::smpl22().joint_names);
    if (!ae_eval_json.empty())
      write_eval_json(coamd::eval::json_report(report, coamd::data::smpl22().joint_names), ae_eval_json, argc, argv,
                      {{"ae", ae_eval.checkpoint, "ae"}});
  }); });

  // --- the recognizer (issue 9): train, eval, recognize, retrieve, embed ---
  coamd::train::MarTrainOptions mar_train;
  auto* train_mar = group("train", "Train a model")->add_subcommand("recognizer", "Train the action recognizer and its text encoder");
  add_train_options(train_mar, mar_train);
  train_mar->add_option("--labels", mar_train.labels, "Class file (coamd synth's labels.json or coamd labels' output; default: Bandai's contents or <data>/labels.json)");
  train_mar->add_option("--word-vectors", mar_train.word_vectors, "GloVe text file initialising the word table");
  train_mar->add_flag("--freeze-words", mar_train.freeze_words, "Keep the GloVe word table fixed");
  train_mar->add_option("--max-frames", mar_train.max_frames, "Longest clip (longer ones are cropped)")->capture_default_str();
  train_mar->add_option("--weight-decay", mar_train.weight_decay, "AdamW weight decay")->capture_default_str();
  train_mar->add_option("--false-negatives", mar_train.false_negative_threshold,
                        "Caption similarity above which in-batch captions are no negatives (default: 0.8; > 1: off)");
  train_mar->callback([&] { replicated(mar_train, [&](coamd::Context& ctx, const auto& o, std::ostream* progress) {
    const auto report = coamd::train::train_recognizer(ctx, o, progress);
    if (!progress) return;
    std::printf("trained steps %lld..%lld on %d clips (%d labelled, %d classes, %d words) in %.1f s (%.2f steps/s); wrote %s\n",
                static_cast<long long>(report.first_step), static_cast<long long>(report.steps), report.entries,
                report.labelled, report.classes, report.vocabulary, report.seconds, report.steps_per_second,
                o.out.c_str());
    print_replicas(report);
  }); });

  // `eval recognition` (table 3) and `eval retrieval` (table 5) as Markdown, `eval recognizer`
  // both as plain text: one evaluation, three views.
  coamd::eval::MarEvalOptions mar_eval;
  bool mar_no_ema = false;
  std::string mar_eval_json;
  auto add_mar_eval = [&](const std::string& name, const std::string& description,
                          const std::function<std::string(const coamd::eval::MarEvalReport&)>& print) {
    auto* eval_mar = group("eval", "Evaluate a model")->add_subcommand(name, description);
    eval_mar->add_option("--data", mar_eval.data_dir, "Dataset directory")->required();
    eval_mar->add_option("--ckpt", mar_eval.checkpoint, "Recognizer checkpoint (default: the default model's)");
    eval_mar->add_option("--split", mar_eval.split, "Split to evaluate")->capture_default_str();
    eval_mar->add_option("--limit", mar_eval.limit, "Use only the first N ids of the split (0: all)");
    eval_mar->add_option("--labels", mar_eval.labels, "Class file (default: as for training)");
    eval_mar->add_option("--held-out-styles", mar_eval.held_out_styles, "Bandai-2: the leave-styles-out split")->delimiter(',');
    eval_mar->add_option("--batch", mar_eval.batch, "Retrieval batch size")->capture_default_str();
    eval_mar->add_option("--seed", mar_eval.seed, "Which clips share a retrieval batch")->capture_default_str();
    eval_mar->add_flag("--no-ema", mar_no_ema, "Use the raw parameters even when the checkpoint has an EMA");
    eval_mar->add_option("--json", mar_eval_json, "Also write the results as JSON (with the command line and the checkpoint's SHA-256)");
    eval_mar->callback([&, print] { with_context([&](coamd::Context& ctx) {
      mar_eval.ema = !mar_no_ema;
      const auto report = coamd::eval::evaluate_recognizer(ctx, mar_eval);
      std::cout << print(report);
      if (!mar_eval_json.empty())
        write_eval_json(coamd::eval::json_report(report, mar_eval.batch), mar_eval_json, argc, argv,
                        {{"recognizer", mar_eval.checkpoint, "recognizer"}});
    }); });
  };
  add_mar_eval("recognition", "Table 3: zero-shot recognition top-1 of the recognizer (J+B+M and J only)",
               [](const coamd::eval::MarEvalReport& r) { return coamd::eval::recognition_markdown(r); });
  add_mar_eval("retrieval", "Table 5: text->motion and motion->text retrieval R@k of the recognizer",
               [&](const coamd::eval::MarEvalReport& r) { return coamd::eval::retrieval_markdown(r, mar_eval.batch); });
  add_mar_eval("recognizer", "Recognition and retrieval of the recognizer as plain text",
               [&](const coamd::eval::MarEvalReport& r) { return coamd::eval::format_report(r, mar_eval.batch); });

  // `eval probe` (table 4): a linear classifier on the frozen recognizer's embeddings.
  coamd::eval::ProbeOptions probe;
  bool probe_no_ema = false;
  std::string probe_json;
  auto* eval_probe = group("eval", "Evaluate a model")->add_subcommand(
      "probe", "Table 4: linear probe of the frozen recognizer's J and J+B+M embeddings on a labelled dataset");
  eval_probe->add_option("--data", probe.data_dir, "Labelled dataset directory (Bandai-2, or with labels.json)")->required();
  eval_probe->add_option("--ckpt", probe.checkpoint, "Recognizer checkpoint (default: the default model's)");
  eval_probe->add_option("--train-split", probe.train_split, "Split the probe is trained on")->capture_default_str();
  eval_probe->add_option("--test-split", probe.test_split, "Split it is measured on")->capture_default_str();
  eval_probe->add_option("--limit", probe.limit, "Use only the first N entries of each split (0: all)");
  eval_probe->add_option("--labels", probe.labels, "Class file (default: the directory's)");
  eval_probe->add_option("--held-out-styles", probe.held_out_styles, "Bandai-2: the leave-styles-out split")->delimiter(',');
  eval_probe->add_option("--l2", probe.selection.l2, "Weight decays to choose from by cross-validation on the train split (one: no choice)")
      ->delimiter(',')->capture_default_str();
  eval_probe->add_option("--folds", probe.selection.folds, "Folds of the cross-validation")->capture_default_str();
  eval_probe->add_option("--baseline-seed", probe.baseline_seed, "Initial parameters of the untrained baseline")->capture_default_str();
  eval_probe->add_flag("--no-ema", probe_no_ema, "Use the raw parameters even when the checkpoint has an EMA");
  eval_probe->add_option("--json", probe_json, "Also write the results as JSON (with the command line and the checkpoint's SHA-256)");
  eval_probe->callback([&] { with_context([&](coamd::Context& ctx) {
    probe.ema = !probe_no_ema;
    const auto report = coamd::eval::evaluate_linear_probe(ctx, probe);
    std::cout << coamd::eval::probe_markdown(report);
    if (!probe_json.empty())
      write_eval_json(coamd::eval::json_report(report), probe_json, argc, argv, {{"recognizer", probe.checkpoint, "recognizer"}});
  }); });

  // Shared by recognize / retrieve / embed: the checkpoint (the default bundle's recognizer when
  // neither --ckpt nor --model is given), and motion files' BVH joint map.
  std::string mar_ckpt, mar_model, mar_map, mar_labels, mar_labels_file, mar_data, mar_split = "test", mar_text, mar_motion;
  int mar_top = 5;
  auto add_mar_source = [&](CLI::App* sub) {
    auto* ckpt = sub->add_option("--ckpt", mar_ckpt, "Recognizer checkpoint (default: the default model's)");
    sub->add_option("--model", mar_model, "Model bundle directory (coamd bundle): its recognizer")->excludes(ckpt);
  };
  auto load_mar = [&](coamd::Context& ctx) {
    const std::string path = mar_model.empty() ? mar_ckpt : coamd::generate::bundle_in(mar_model).recognizer;
    auto checkpoint = std::make_unique<coamd::train::MarCheckpoint>(coamd::generate::read_bundle_recognizer(path));
    auto model = coamd::train::load_recognizer(ctx, *checkpoint);
    return std::make_pair(std::move(checkpoint), std::move(model));
  };
  auto read_motion = [&](const coamd::train::MarCheckpoint& c, const std::string& path) {
    return coamd::eval::read_motion_file(path, c.config.joints, coamd::eval::recognizer_max_frames(c), mar_map);
  };
  auto print_matches = [](const std::vector<coamd::eval::Match>& matches, const std::vector<std::string>& names) {
    for (const auto& m : matches) std::printf("%8.4f  %s\n", m.score, names[m.index].c_str());
  };

  auto* recognize_cmd = app.add_subcommand("recognize", "Top-k action classes of a motion (zero-shot against label texts)");
  recognize_cmd->add_option("motion", mar_motion, "Motion: .npy (T, 22, 3) or .bvh (with --map)")->required();
  add_mar_source(recognize_cmd);
  recognize_cmd->add_option("--labels", mar_labels, "Comma-separated label texts (default: the training classes)");
  recognize_cmd->add_option("--labels-file", mar_labels_file, "Label texts, one a line");
  recognize_cmd->add_option("--map", mar_map, "BVH joint map (data/bandai.map for the Bandai-Namco rig)");
  recognize_cmd->add_option("--top", mar_top, "How many classes")->capture_default_str();
  recognize_cmd->callback([&] { with_context([&](coamd::Context& ctx) {
    auto [checkpoint, mar] = load_mar(ctx);
    const coamd::data::Motion motion = read_motion(*checkpoint, mar_motion);
    const std::vector<std::string> labels = !mar_labels.empty() ? coamd::eval::parse_label_list(mar_labels)
                                            : !mar_labels_file.empty() ? coamd::eval::read_label_file(mar_labels_file)
                                                                       : checkpoint->classes;
    print_matches(coamd::eval::recognize(ctx, *mar, *checkpoint, motion, labels, mar_top), labels);
  }); });

  auto* retrieve_cmd = app.add_subcommand("retrieve", "Top-k motions of a split for a text, or top-k captions for a motion");
  add_mar_source(retrieve_cmd);
  retrieve_cmd->add_option("--data", mar_data, "Dataset directory")->required();
  retrieve_cmd->add_option("--split", mar_split, "Split to search")->capture_default_str();
  auto* retrieve_text = retrieve_cmd->add_option("--text", mar_text, "Query text: the best motions");
  retrieve_cmd->add_option("--motion", mar_motion, "Query motion (.npy or .bvh): the best captions")->excludes(retrieve_text);
  retrieve_cmd->add_option("--map", mar_map, "BVH joint map");
  retrieve_cmd->add_option("--top", mar_top, "How many results")->capture_default_str();
  retrieve_cmd->callback([&] { with_context([&](coamd::Context& ctx) {
    coamd::require(mar_text.empty() != mar_motion.empty(), "retrieve: give --text or --motion");
    auto [checkpoint, mar] = load_mar(ctx);
    const coamd::data::Dataset data = coamd::data::load_motion_split(mar_data, mar_split, 0);
    coamd::require(!data.entries.empty(), "retrieve: no clips in split '" + mar_split + "' of '" + mar_data + "'");
    if (!mar_text.empty()) {
      std::vector<coamd::data::Motion> clips;
      std::vector<std::string> names;
      for (const auto& e : data.entries) {
        coamd::data::Motion m;
        m.joints = data.clips[e.clip].joints;
        m.frames = std::min(e.frames, checkpoint->max_frames);
        const float* first = data.clips[e.clip].at(e.start, 0);
        m.xyz.assign(first, first + size_t(m.frames) * m.joints * 3);
        clips.push_back(std::move(m));
        names.push_back(e.name + "  " + (e.captions.empty() ? "" : e.captions.front().text));
      }
      std::vector<const coamd::data::Motion*> motions;
      for (const auto& m : clips) motions.push_back(&m);
      print_matches(coamd::eval::retrieve_motions(ctx, *mar, *checkpoint, mar_text, motions, mar_top), names);
    } else {
      const coamd::data::Motion motion = read_motion(*checkpoint, mar_motion);
      std::vector<std::string> captions;
      for (const auto& e : data.entries)
        for (const auto& c : e.captions) captions.push_back(c.text);
      std::sort(captions.begin(), captions.end());
      captions.erase(std::unique(captions.begin(), captions.end()), captions.end());
      const auto query = coamd::eval::embed_motions(ctx, *mar, checkpoint->stats, {&motion}, coamd::models::kFused);
      print_matches(coamd::eval::top_matches(query, 0, coamd::eval::embed_texts(ctx, *mar, captions), mar_top), captions);
    }
  }); });

  std::vector<std::string> embed_texts, embed_motions;
  std::string embed_out, embed_stream = "fused";
  auto* embed_cmd = app.add_subcommand("embed", "Embeddings of texts or motions as .npy (N, E), unit length");
  embed_cmd->require_subcommand(1);
  auto* embed_text_cmd = embed_cmd->add_subcommand("text", "Embed texts");
  embed_text_cmd->add_option("texts", embed_texts, "Texts (one row each)")->required();
  auto* embed_motion_cmd = embed_cmd->add_subcommand("motion", "Embed motions");
  embed_motion_cmd->add_option("motions", embed_motions, "Motion files (.npy or .bvh with --map)")->required();
  embed_motion_cmd->add_option("--stream", embed_stream, "fused | joint | bone | motion")->capture_default_str();
  embed_motion_cmd->add_option("--map", mar_map, "BVH joint map");
  for (CLI::App* sub : {embed_text_cmd, embed_motion_cmd}) {
    add_mar_source(sub);
    sub->add_option("--out", embed_out, "Output .npy")->required();
  }
  auto write_embeddings = [&](const coamd::eval::Embeddings& e) {
    coamd::data::write_npy(embed_out, e.values.data(), {e.rows, e.dims});
    std::printf("wrote %s: %d x %d\n", embed_out.c_str(), e.rows, e.dims);
  };
  embed_text_cmd->callback([&] { with_context([&](coamd::Context& ctx) {
    auto [checkpoint, mar] = load_mar(ctx);
    write_embeddings(coamd::eval::embed_texts(ctx, *mar, embed_texts));
  }); });
  embed_motion_cmd->callback([&] { with_context([&](coamd::Context& ctx) {
    const std::vector<std::string> streams = {"fused", "joint", "bone", "motion"};
    const auto which = std::find(streams.begin(), streams.end(), embed_stream);
    coamd::require(which != streams.end(), "embed motion: unknown --stream '" + embed_stream + "' (fused, joint, bone or motion)");
    auto [checkpoint, mar] = load_mar(ctx);
    std::vector<coamd::data::Motion> clips;  // every file is checked before anything is written
    for (const auto& path : embed_motions) clips.push_back(read_motion(*checkpoint, path));
    std::vector<const coamd::data::Motion*> motions;
    for (const auto& m : clips) motions.push_back(&m);
    write_embeddings(coamd::eval::embed_motions(ctx, *mar, checkpoint->stats, motions,
                                                static_cast<coamd::models::MarEmbedding>(which - streams.begin())));
  }); });

  // --- the generator (issue 10): train ---
  coamd::train::GenTrainOptions gen_train;
  bool gen_no_length = false;
  auto* train_gen = group("train", "Train a model")->add_subcommand("generator", "Train the generator (masked transformer + flow head) and its length predictor");
  add_train_options(train_gen, gen_train);
  train_gen->add_option("--ae", gen_train.ae, "Frozen autoencoder checkpoint (coamd train ae)")->required();
  train_gen->add_option("--text", gen_train.text, "Frozen recognizer checkpoint whose text tower conditions (coamd train recognizer)")->required();
  train_gen->add_option("--ema-decay", gen_train.ema_decay, "Parameter EMA decay, what is saved for sampling (same as --ema)");
  train_gen->add_option("--max-grad-norm", gen_train.max_grad_norm, "Max global gradient norm (same as --clip-grad)");
  train_gen->add_option("--weight-decay", gen_train.weight_decay, "AdamW weight decay")->capture_default_str();
  train_gen->add_option("--max-frames", gen_train.max_frames, "Longest entry (longer ones are cut)")->capture_default_str();
  train_gen->add_flag("--no-length-predictor", gen_no_length, "Do not train the length predictor beside the generator");
  train_gen->add_option("--eval-every", gen_train.eval_every, "Steps between held-out flow losses (0: none)")->capture_default_str();
  train_gen->add_option("--eval-split", gen_train.eval_split, "Held-out split (missing or empty: test)")->capture_default_str();
  train_gen->add_option("--eval-samples", gen_train.eval_samples, "Held-out entries per evaluation")->capture_default_str();
  train_gen->add_option("--cache", gen_train.cache_dir, "Directory of the latent and text caches (default: <out>.cache)");
  train_gen->callback([&] {
    gen_train.length_predictor = !gen_no_length;
    replicated(gen_train, [&](coamd::Context& ctx, const auto& o, std::ostream* progress) {
      const auto report = coamd::train::train_generator(ctx, o, progress);
      if (!progress) return;
      std::printf("trained steps %lld..%lld on %d entries (generator %lld + %lld parameters, length predictor %lld) "
                  "in %.1f s (%.2f steps/s); wrote %s\n",
                  static_cast<long long>(report.first_step), static_cast<long long>(report.steps), report.entries,
                  static_cast<long long>(report.transformer_parameters), static_cast<long long>(report.head_parameters),
                  static_cast<long long>(report.length_parameters), report.seconds, report.steps_per_second,
                  o.out.c_str());
      print_replicas(report);
    });
  });
  // --- generation and editing (issue 11): generate, edit ---
  struct GenerateCli {
    std::vector<std::string> texts;
    std::string prompts_file, model, ae, recognizer, generator, ode = "heun", weights = "jbm", motion, mode, regenerate, map;
    double seconds = 0;
    int frames = 0;
    bool no_guidance = false, quiet = false, raw = false;
    coamd::generate::GenerateOptions options;
    coamd::generate::OutputPaths out;
  } gen;
  auto add_generate_options = [&](CLI::App* sub) {
    sub->add_option("--model", gen.model, "Model bundle directory (coamd bundle; default: the model built into coamd)");
    sub->add_option("--ae", gen.ae, "Autoencoder checkpoint instead of the bundle's (carries the motion statistics)");
    sub->add_option("--recognizer", gen.recognizer, "Recognizer checkpoint instead of the bundle's (text encoder, guidance)");
    sub->add_option("--generator", gen.generator, "Generator checkpoint instead of the bundle's");
    sub->add_option("--steps", gen.options.steps, "Masked generation steps K")->capture_default_str();
    sub->add_option("--ode", gen.ode, "Flow ODE solver: euler or heun")->capture_default_str();
    sub->add_option("--ode-steps", gen.options.flow.steps, "ODE steps per prediction")->capture_default_str();
    sub->add_option("--cfg", gen.options.flow.guidance_scale, "Classifier-free guidance scale s (default: the model's own; 4.5 when its bundle names none)");
    sub->add_option("--gamma", gen.options.gamma, "Recognizer guidance step gamma")->capture_default_str();
    sub->add_flag("--no-guidance", gen.no_guidance, "No recognizer guidance");
    sub->add_flag("--guidance-once", gen.options.guidance_at_end, "Guide once after the last step (table 8's w/o autoregression)");
    sub->add_option("--weights", gen.weights, "Guidance embeddings: jbm (0.7 fused + 0.1 each stream), or the streams j, jb, jm alone (equal weights)")
        ->capture_default_str();
    sub->add_option("--seed", gen.options.seed, "Seed: the same seed gives the same motion")->capture_default_str();
    sub->add_option("-o,--out", gen.out.npy, "Motion(s) to write: (T, 22, 3) .npy in metres; several prompts: out_1.npy, ...")
        ->required();
    sub->add_option("--gif", gen.out.gif, "Also an animated stick figure");
    sub->add_option("--bvh", gen.out.bvh, "Also BVH joint rotations on an SMPL-22 skeleton");
    sub->add_option("--json", gen.out.json, "Also the joints and the settings as JSON");
    sub->add_flag("--raw", gen.raw, "The network's own joints: no bone-length fit, no foot locking");
    sub->add_flag("--quiet", gen.quiet, "No progress on stderr");
  };
  // The bundle's files with --ae / --recognizer / --generator in place of its own.
  auto bundle_files = [&] {
    coamd::generate::BundleFiles files = gen.model.empty() ? coamd::generate::BundleFiles{} : coamd::generate::bundle_in(gen.model);
    for (auto [flag, path] : {std::pair{&files.ae, &gen.ae}, {&files.recognizer, &gen.recognizer}, {&files.generator, &gen.generator}})
      if (!path->empty()) *flag = *path;
    return files;
  };
  // --ode's value as the solver; `command` names the command in the error.
  auto ode_solver = [](const std::string& name, const std::string& command) {
    coamd::require(name == "euler" || name == "heun", command + ": --ode must be euler or heun, got '" + name + "'");
    return name == "heun" ? coamd::models::OdeSolver::heun : coamd::models::OdeSolver::euler;
  };
  // The options as the loop takes them; checked before any model is loaded.
  auto generate_options = [&] {
    coamd::generate::GenerateOptions o = gen.options;
    o.flow.solver = ode_solver(gen.ode, "generate");
    o.guidance = !gen.no_guidance;
    o.cleanup = !gen.raw;
    o.weights = coamd::generate::guidance_weights_by_name(gen.weights);
    if (!gen.quiet) o.progress = [](int k, int steps) { std::fprintf(stderr, "step %d/%d\n", k + 1, steps); };
    return o;
  };
  auto settings_json = [&](const coamd::generate::GenerateOptions& o, const coamd::generate::Models& models) {
    return nlohmann::json{{"steps", o.steps}, {"ode", gen.ode}, {"ode_steps", o.flow.steps}, {"cfg", coamd::generate::cfg_scale(o, models)},
                          {"guidance", o.guidance}, {"gamma", o.gamma}, {"guidance_once", o.guidance_at_end},
                          {"weights", gen.weights}, {"seed", o.seed}, {"cleanup", o.cleanup}, {"model", gen.model.empty() ? "default" : gen.model},
                          {"ae", gen.ae}, {"recognizer", gen.recognizer}, {"generator", gen.generator}};
  };
  // eval/kinematics.h's measures, the ones synth-report prints for datasets.
  auto print_quality = [](const std::string& what, const coamd::data::Motion& m) {
    namespace ev = coamd::eval;
    const auto k = ev::clip_kinematics(m, coamd::data::smpl22().fps);
    std::printf("%s: %d frames; bone length variation max %.1f mm; frames below the floor %d, floating %d; "
                "skating %.3f m/s mean, %.0f%% of low foot steps over %.1f m/s; one-frame spikes %d of %d; "
                "mean joint speed median %.3f m/s, max %.3f m/s\n",
                what.c_str(), m.frames, 1000 * k.bone_variation, k.penetrating_frames, k.floating_frames,
                ev::mean_of(k.skate_speeds), 100 * ev::share_above(k.skate_speeds, ev::kSkateSpeed), ev::kSkateSpeed,
                k.spike_frames, k.spike_candidates, ev::percentile(k.mean_joint_speed, 50),
                ev::percentile(k.mean_joint_speed, 100));
  };

  auto print_cleanup = [](const coamd::generate::CleanupReport& c, bool applied) {
    if (!applied) return;
    std::printf("  clean-up: bone lengths fixed (largest change %.1f mm); %d foot-frames planted, feet moved up "
                "to %.1f mm, %d beyond the leg's reach\n",
                1000 * c.bone_change, c.locked_frames, 1000 * c.foot_shift, c.out_of_reach);
  };

  auto* generate_cmd = app.add_subcommand("generate", "Generate motions from texts (guided masked autoregression)");
  generate_cmd->add_option("text", gen.texts, "Prompt(s): one motion each");
  generate_cmd->add_option("--prompts-file", gen.prompts_file, "Prompts, one a line");
  generate_cmd->add_option("--seconds", gen.seconds, "Length in seconds (default: drawn by the length predictor, else 6)");
  generate_cmd->add_option("--frames", gen.frames, "Length in frames (4 to 196; rounded down to a multiple of 4)");
  add_generate_options(generate_cmd);
  generate_cmd->callback([&] {
    std::vector<std::string> texts = gen.texts;
    if (!gen.prompts_file.empty())
      for (const auto& line : coamd::eval::read_label_file(gen.prompts_file)) texts.push_back(line);
    coamd::require(!texts.empty(), "generate: give a prompt (text or --prompts-file)");
    const bool by_frames = generate_cmd->count("--frames") > 0, by_seconds = generate_cmd->count("--seconds") > 0;
    coamd::require(!(by_frames && by_seconds), "generate: give --seconds or --frames, not both");
    const bool predict_length = !by_frames && !by_seconds;
    // 0: the length predictor's draw. A fractional frame count rounds down to whole tokens as
    // tokens_for rounds it.
    const int frames = predict_length ? 0
                                      : 4 * coamd::generate::tokens_for(by_frames ? gen.frames
                                                                                  : gen.seconds * coamd::data::smpl22().fps);
    const auto options = generate_options();
    with_context([&](coamd::Context& ctx) {
      const auto loaded = coamd::generate::load_bundle(ctx, bundle_files());
      if (predict_length && !loaded.length_predictor)
        std::fprintf(stderr, "generate: the generator has no length predictor; %g s each\n", coamd::generate::kDefaultSeconds);
      const auto requests = coamd::generate::text_requests(ctx, loaded, texts, std::vector<int>(texts.size(), frames), options.seed);
      const auto samples = coamd::generate::generate(ctx, loaded.models(), requests, options);
      std::vector<coamd::data::Motion> motions;
      for (size_t i = 0; i < samples.size(); ++i) {
        motions.push_back(samples[i].motion);
        print_quality("prompt " + std::to_string(i + 1) + " '" + texts[i] + "'", samples[i].motion);
        print_cleanup(samples[i].cleanup, options.cleanup);
        if (!samples[i].scores.empty())
          std::printf("  guidance S: %.4f before the first update, %.4f before the last\n", samples[i].scores.front(),
                      samples[i].scores.back());
      }
      for (const auto& path : coamd::generate::write_motions(gen.out, motions, texts, settings_json(options, loaded.models())))
        std::printf("wrote %s\n", path.c_str());
    });
  });

  auto* edit_cmd = app.add_subcommand("edit", "Regenerate part of a motion from a text (inpaint, outpaint, prefix, suffix, time ranges)");
  edit_cmd->add_option("motion", gen.motion, "Motion: (T, 22, 3) .npy in metres, or .bvh")->required();
  edit_cmd->add_option("text", gen.texts, "What the edited part should show")->required()->expected(1);
  auto* edit_mode = edit_cmd->add_option("--mode", gen.mode, "inpaint (the middle), outpaint (both ends), prefix (first half given), suffix (last half given)");
  edit_cmd->add_option("--regenerate", gen.regenerate, "Time ranges to regenerate, e.g. 1.5s-3.0s,4s-5s")->excludes(edit_mode);
  edit_cmd->add_option("--map", gen.map, "Joint map for a .bvh whose joints are not coamd's");
  add_generate_options(edit_cmd);
  edit_cmd->callback([&] {
    coamd::require(gen.mode.empty() != gen.regenerate.empty(), "edit: give --mode or --regenerate");
    const auto& skeleton = coamd::data::smpl22();
    const auto motion = coamd::data::read_motion_file(gen.motion, skeleton, gen.map);
    const auto edited = coamd::generate::edit_region(motion, gen.mode, gen.regenerate, skeleton.fps);
    coamd::require(gen.texts.front().find_first_not_of(" \t\r\n") != std::string::npos, "edit: the text is empty");
    const auto options = generate_options();
    with_context([&](coamd::Context& ctx) {
      const auto loaded = coamd::generate::load_bundle(ctx, bundle_files());
      const auto r = coamd::generate::edit_motion(ctx, loaded.models(), motion, gen.texts.front(), edited, options);
      print_quality("edited", r.motion);
      print_cleanup(r.cleanup, options.cleanup);
      for (const auto& s : r.seams)
        std::printf("  seam at frame %d: mean joint speed %.3f m/s (%.2fx the input's median %.3f m/s)\n", s.frame,
                    s.speed, r.typical_speed > 0 ? s.speed / r.typical_speed : 0.0, r.typical_speed);
      auto settings = settings_json(options, loaded.models());
      settings["input"] = gen.motion;
      settings["edited_tokens"] = r.edited;
      for (const auto& path : coamd::generate::write_motions(gen.out, {r.motion}, {gen.texts.front()}, settings))
        std::printf("wrote %s\n", path.c_str());
    });
  });

  // --- the evaluation suite (issue 12): train evaluator, eval generation ---
  coamd::train::EvaluatorTrainOptions evaluator_train;
  auto* train_evaluator = group("train", "Train a model")->add_subcommand("evaluator", "Train the text-motion evaluator of `coamd eval generation` (contrastive, training split only)");
  add_train_options(train_evaluator, evaluator_train);
  train_evaluator->add_option("--word-vectors", evaluator_train.word_vectors, "GloVe text file (default: a fixed hashed vector per word)");
  train_evaluator->add_option("--max-frames", evaluator_train.max_frames, "Longest clip (longer ones are cropped; a multiple of 4)")->capture_default_str();
  train_evaluator->add_option("--margin", evaluator_train.margin, "Margin of the mismatched pairs' hinge")->capture_default_str();
  train_evaluator->callback([&] { replicated(evaluator_train, [&](coamd::Context& ctx, const auto& o, std::ostream* progress) {
    const auto report = coamd::train::train_evaluator(ctx, o, progress);
    if (!progress) return;
    std::printf("trained steps %lld..%lld on %d clips (%d GloVe words) in %.1f s (%.2f steps/s); wrote %s\n",
                static_cast<long long>(report.first_step), static_cast<long long>(report.steps), report.entries,
                report.table_words, report.seconds, report.steps_per_second, o.out.c_str());
    print_replicas(report);
  }); });

  // `eval generation` (tables 1, 7, 8) and `eval edit` (table 6) share the set they score against
  // and the sampling flags.
  std::string eval_model, eval_json, eval_weights = "jbm", eval_ode = "heun";
  bool eval_no_guidance = false, eval_cleanup = false;
  auto add_eval_set_options = [&](CLI::App* sub, coamd::eval::EvalSetOptions& o) {
    sub->add_option("--data", o.data_dir, "Dataset directory")->required();
    sub->add_option("--evaluator", o.evaluator, "Evaluator checkpoint (coamd train evaluator)")->required();
    sub->add_option("--model", eval_model, "Model bundle directory (default: the model built into coamd)");
    sub->add_option("--split", o.split, "Split to evaluate")->capture_default_str();
    sub->add_option("--limit", o.limit, "Use only the first N ids of the split (0: all)");
    sub->add_option("--held-out-styles", o.held_out_styles, "Bandai-2: the leave-styles-out split")->delimiter(',');
    sub->add_option("--repeats", o.repeats, "Repetitions (mean and 95 % CI over them)")->capture_default_str();
    sub->add_option("--batch", o.batch, "R-precision batch size")->capture_default_str();
    sub->add_option("--seed", o.seed, "Seed of captions, shuffles and generation")->capture_default_str();
    sub->add_option("--steps", o.generation.steps, "Masked generation steps K")->capture_default_str();
    sub->add_option("--ode", eval_ode, "Flow ODE solver: euler or heun")->capture_default_str();
    sub->add_option("--ode-steps", o.generation.flow.steps, "ODE steps per prediction")->capture_default_str();
    sub->add_flag("--no-guidance", eval_no_guidance, "No recognizer guidance (the w/o MAR row)");
    sub->add_option("--weights", eval_weights, "Guidance embeddings: jbm (0.7 fused + 0.1 each stream), or the streams j, jb, jm alone")
        ->capture_default_str();
    sub->add_flag("--cleanup", eval_cleanup, "Judge the motions as coamd generate writes them (bone lengths fixed, feet locked), not the network's own");
    sub->add_option("--json", eval_json, "Also write the results as JSON (with the command line and the checkpoints' SHA-256)");
  };
  // The options as the evaluations take them, checked before anything is loaded.
  auto finish_eval_set_options = [&](coamd::eval::EvalSetOptions& o) {
    o.generation.guidance = !eval_no_guidance;
    o.generation.cleanup = eval_cleanup;
    o.generation.flow.solver = ode_solver(eval_ode, "eval");
    o.generation.weights = coamd::generate::guidance_weights_by_name(eval_weights);
    if (!eval_model.empty()) o.bundle = coamd::generate::bundle_in(eval_model);
    o.progress = &std::cerr;
  };
  auto write_eval_set_json = [&](const nlohmann::json& j, const coamd::eval::EvalSetOptions& o) {
    if (eval_json.empty()) return;
    nlohmann::json with_model = j;
    with_model["model"] = eval_model.empty() ? "default" : eval_model;
    write_eval_json(with_model, eval_json, argc, argv,
                    {{"evaluator", o.evaluator, ""}, {"ae", o.bundle.ae, "ae"},
                     {"recognizer", o.bundle.recognizer, "recognizer"}, {"generator", o.bundle.generator, "generator"}});
  };

  coamd::eval::GenerationEvalOptions gen_eval;
  std::vector<std::string> gen_eval_rows;
  std::vector<float> gen_eval_cfg, gen_eval_gamma;
  bool gen_eval_ablations = false;
  auto* eval_generation = group("eval", "Evaluate a model")->add_subcommand("generation", "Tables 1, 7, 8: R-precision, FID, MM-Dist, Diversity, CLIP-score and physical plausibility of generated vs real test motions, with ablation rows and sweeps");
  add_eval_set_options(eval_generation, gen_eval);
  eval_generation->add_option("--multimodality", gen_eval.multimodality_prompts, "MultiModality over the first N captions, 30 generations each (0: off; the protocol: 96)")->capture_default_str();
  eval_generation->add_option("--cfg", gen_eval_cfg, "Classifier-free guidance scale s; several (1,2,4): a row for each (default: the model's own; 4.5 when its bundle names none)")->delimiter(',');
  eval_generation->add_option("--gamma", gen_eval_gamma, "Recognizer guidance step gamma; several: a row for each guided row and value (default 1)")->delimiter(',');
  eval_generation->add_flag("--guidance-once", gen_eval.generation.guidance_at_end, "Guide once after the last step (w/o autoregression)");
  auto* rows_option = eval_generation->add_option("--rows", gen_eval_rows, "Generated rows: guided, no-mar, once, mar-j, mar-jb, mar-jm, mar-jbm (comma-separated)")->delimiter(',');
  eval_generation->add_flag("--ablations", gen_eval_ablations, "The rows of tables 7 and 8: no-mar, once, mar-j, mar-jb, mar-jm, mar-jbm")->excludes(rows_option);
  eval_generation->callback([&] {
    finish_eval_set_options(gen_eval);
    const bool by_rows = gen_eval_ablations || !gen_eval_rows.empty();
    coamd::require(!by_rows || (!eval_no_guidance && !gen_eval.generation.guidance_at_end),
                   "eval generation: --rows / --ablations name the rows; --no-guidance and --guidance-once are rows no-mar and once");
    const std::vector<std::string> keys = gen_eval_ablations ? coamd::eval::kAblationRows
                                          : !gen_eval_rows.empty() ? gen_eval_rows
                                          : std::vector<std::string>{eval_no_guidance ? "no-mar"
                                                                     : gen_eval.generation.guidance_at_end ? "once" : "guided"};
    gen_eval.variants = coamd::eval::generation_variants(keys, gen_eval_cfg, gen_eval_gamma, gen_eval.generation);
    with_context([&](coamd::Context& ctx) {
      const auto report = coamd::eval::evaluate_generation(ctx, gen_eval);
      std::cout << coamd::eval::markdown_report(report);
      write_eval_set_json(coamd::eval::json_report(report), gen_eval);
    });
  });

  coamd::eval::EditEvalOptions edit_eval;
  auto* eval_edit = group("eval", "Evaluate a model")->add_subcommand("edit", "Table 6: temporal inpainting, outpainting, prefix and suffix of real test motions, table-1 scores and the seams");
  add_eval_set_options(eval_edit, edit_eval);
  eval_edit->add_option("--tasks", edit_eval.tasks, "Editing tasks (inpaint, outpaint, prefix, suffix)")->delimiter(',')->capture_default_str();
  eval_edit->add_option("--cfg", edit_eval.generation.flow.guidance_scale, "Classifier-free guidance scale s (default: the model's own; 4.5 when its bundle names none)");
  eval_edit->add_option("--gamma", edit_eval.generation.gamma, "Recognizer guidance step gamma")->capture_default_str();
  eval_edit->callback([&] {
    finish_eval_set_options(edit_eval);
    for (const auto& task : edit_eval.tasks) coamd::generate::edit_mode_by_name(task);
    with_context([&](coamd::Context& ctx) {
      const auto report = coamd::eval::evaluate_editing(ctx, edit_eval);
      std::cout << coamd::eval::markdown_report(report);
      write_eval_set_json(coamd::eval::json_report(report), edit_eval);
    });
  });

  // `bundle`: the three training checkpoints as one model directory of inference weights (what
  // --model takes, and what model/ holds for the default model).
  coamd::generate::BundleFiles bundle_checkpoints;
  std::string bundle_out;
  auto* bundle_cmd = app.add_subcommand("bundle", "Pack trained AE, recognizer and generator checkpoints into a model bundle (inference weights only)");
  bundle_cmd->add_option("--ae", bundle_checkpoints.ae, "Autoencoder checkpoint (coamd train ae)")->required();
  bundle_cmd->add_option("--recognizer", bundle_checkpoints.recognizer, "Recognizer checkpoint (coamd train recognizer)")->required();
  bundle_cmd->add_option("--generator", bundle_checkpoints.generator, "Generator checkpoint (coamd train generator)")->required();
  bundle_cmd->add_option("--out", bundle_out, "Bundle directory (ae, recognizer, generator .safetensors)")->required();
  // f16 by default: a bundle is for inference, half the size, and the default model's outputs
  // move by millimetres and its recognition not at all (README); f32 keeps the exact weights.
  std::string bundle_dtype = "f16";
  bundle_cmd->add_option("--dtype", bundle_dtype, "Weight storage: f16 (half the size) or f32 (exact)")->capture_default_str();
  std::optional<float> bundle_cfg;
  bundle_cmd->add_option("--cfg", bundle_cfg, "CFG scale generation uses with this bundle unless given another (default: an input bundle's, else 4.5)");
  bundle_cmd->callback([&] {
    coamd::require(bundle_dtype == "f16" || bundle_dtype == "f32", "bundle: --dtype must be f16 or f32, got '" + bundle_dtype + "'");
    const auto storage = bundle_dtype == "f16" ? coamd::io::FloatStorage::f16 : coamd::io::FloatStorage::f32;
    for (const auto& path : coamd::generate::pack_bundle(bundle_checkpoints, bundle_out, storage, bundle_cfg)) std::printf("wrote %s\n", path.c_str());
  });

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

  // Data-parallel flags on every `train` subcommand (every trainer is built for shards).
  for (CLI::App* sub : group("train", "Train a model")->get_subcommands([](CLI::App*) { return true; })) {
    sub->add_option("--devices", replica_devices,
                    "Data-parallel replicas, one per device (index or name): in this process, or under mpirun "
                    "spread over each node's ranks")->delimiter(',');
    sub->add_option("--peer-timeout", peer_timeout,
                    "Data-parallel: seconds a replica waits for the others before failing")->capture_default_str();
  }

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
