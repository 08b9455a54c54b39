// libFuzzer harness: tests/fuzz/targets.h says what one input does.
#include "tests/fuzz/targets.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  // Rejected inputs are as welcome as accepted ones: only a crash is a finding.
  prism::fuzz::requestInput(data, size);
  return 0;
}
