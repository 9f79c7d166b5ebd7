// The CLBlast tuning file (`coamd tune-gemm --out`, COAMD_CLBLAST_TUNING).
#include "blas/clblast_tuning_file.h"
#include "fuzz_common.h"

using namespace coamd;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fuzz::accepts([&] { parse_clblast_tuning(fuzz::bytes_of(data, size), "fuzz.json"); });
  return 0;
}
