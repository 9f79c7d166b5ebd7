// Writes the seed corpora (fuzz/corpus/<fuzzer>/) with the library's own writers where it has
// them, else tiny hand-made files: `fuzz_make_seeds <fuzz/corpus>` (scripts/fuzz.sh --seeds).
#include <cstdio>
#include <filesystem>

#include "data/files.h"
#include "data/humanml3d.h"
#include "data/npy.h"
#include "io/atomic_file.h"
#include "io/safetensors.h"
#include "runtime/error.h"

using namespace coamd;

namespace {

void put(const std::string& dir, const std::string& name, const std::string& bytes) {
  data::make_dirs(dir);
  io::write_file_atomic(dir + "/" + name, bytes);
}

const char* kBvh =
    "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation "
    "Yrotation\n  JOINT Spine\n  {\n    OFFSET 0 10 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n"
    "    End Site\n    {\n      OFFSET 0 5 0\n    }\n  }\n  JOINT Leg_L\n  {\n    OFFSET 4 -2 0\n"
    "    CHANNELS 1 Xrotation\n    End Site\n    {\n      OFFSET 0 -40 0\n    }\n  }\n}\nMOTION\n"
    "Frames: 3\nFrame Time: 0.0333333\n0 90 0 0 0 0 10 20 30 5\n1 91 0 5 0 0 11 21 31 -5\n2 92 1 10 0 0 12 22 32 0\n";

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: %s <corpus dir> <repository root>\n", argv[0]);
    return 2;
  }
  const std::string out = argv[1], root = argv[2];
  try {
    // NPY: both element types, a 0-d array, an empty axis, a clip-shaped array.
    const std::string npy = out + "/npy";
    data::make_dirs(npy);
    const float f[6] = {1.5f, -2.f, 0.f, 3.25f, 1e-3f, -7.f};
    const double d[4] = {1.0, -0.5, 2.25, 1e100};
    data::write_npy(npy + "/f32_2x3.npy", f, {2, 3});
    data::write_npy(npy + "/f64_4.npy", d, {4});
    data::write_npy(npy + "/scalar.npy", f, {});
    data::write_npy(npy + "/empty.npy", f, {0, 22, 3});
    data::write_npy(npy + "/clip.npy", f, {1, 2, 3});

    io::Safetensors st;
    st.put("enc.w", {2, 3}, {1, 2, 3, 4, 5, 6});
    st.put("enc.b", {3}, {0.5f, -1, 2});
    st.put_i32("step", {1}, {42});
    st.put("empty", {0, 4}, {});
    st.metadata["config"] = "{\"preset\": \"tiny\"}";
    st.metadata["train.step"] = "42";
    put(out + "/safetensors", "checkpoint.safetensors", st.serialize());
    put(out + "/safetensors", "empty.safetensors", io::Safetensors().serialize());

    put(out + "/bvh", "three_joints.bvh", kBvh);
    put(out + "/joint_map", "bandai.map", io::read_file(root + "/data/bandai.map"));

    // HumanML3D texts: whole-clip and timed lines, as written by write_humanml3d_clip and by hand.
    const std::string tmp = out + "/.clip";
    data::write_humanml3d_clip(tmp, "c", {40, 22, std::vector<float>(40 * 22 * 3, 0.f)},
                               {{"a person walks forward", {"a/DET", "person/NOUN", "walk/VERB", "forward/ADV"}},
                                {"someone waves the left hand.", {"someone/PRON", "wave/VERB", "the/DET",
                                                                  "left/ADJ", "hand/NOUN"}}});
    const std::string texts = io::read_file(tmp + "/texts/c.txt");
    const std::string timed = "a man jumps up#a/DET man/NOUN jump/VERB up/ADP#0.5#2.5\n"
                              "the figure runs then turns left#the/DET figure/NOUN run/VERB then/ADV turn/VERB left/ADV#nan#nan\n";
    put(out + "/captions", "whole.txt", texts);
    put(out + "/captions", "timed.txt", timed);
    put(out + "/labels", "captions.txt", std::string(1, '\0') + texts + timed);
    put(out + "/labels", "index.tsv",
        "\x01"
        "clip_id\tstart_frame\tnum_frames\tcontent\tsource\tsrc_fps\tsrc_frames\tstyle\ttake\ttpose_dropped\n"
        "dataset-2_walk_active_001\t0\t40\twalk\tx.bvh\t30\t60\tactive\t001\t0\n"
        "dataset-2_run_elderly_002\t40\t52\trun\ty.bvh\t30\t78\telderly\t002\t1\n");
    std::error_code ignored;
    std::filesystem::remove_all(tmp, ignored);

    put(out + "/glove", "small.txt", "walk 0.1 -0.2 0.3\nthe 1e-3 2.5 -4\nrun -0.5 0.25 1\n");
    put(out + "/clblast_tuning", "tuning.json",
        "{\"format\": \"coamd-clblast-tuning\", \"version\": 1, \"entries\": [{\"device\": \"cpu\", \"driver\": "
        "\"3.1\", \"kernels\": {\"XgemmDirect\": {\"WGD\": 64, \"MDIMCD\": 8, \"NDIMCD\": 8, \"MDIMAD\": 8, "
        "\"NDIMBD\": 8, \"KWID\": 2, \"VWMD\": 8, \"VWND\": 8, \"PADA\": 1, \"PADB\": 1}, \"GemmRoutine\": "
        "{\"XGEMM_MIN_INDIRECT_SIZE\": 2048}}, \"measurements\": [{\"shape\": \"49x512x1536:NT\", "
        "\"tuned_gflops\": 22.5}]}]}\n");
  } catch (const Error& e) {
    std::fprintf(stderr, "fuzz_make_seeds: %s\n", e.what());
    return 1;
  }
  return 0;
}
