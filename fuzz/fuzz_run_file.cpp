// libFuzzer harness of the run-file opener (scripts/fuzz.sh): the input's bytes are written
// to RUN.h5 and read as `metro query RUN.h5 summary` and `--partial` readers read one: the
// summary, each side's chunks, a block of samples, the histogram and the faces. A
// metro::Error is the expected answer to a damaged file; anything else is a finding.

#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz_input.h"
#include "metro/core/error.h"
#include "metro/run/run_file.h"


extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = metro::fuzz::write_input("run.h5", data, size);
  try {
    const auto run = metro::RunFile::open_read(path);
    (void)run->summary();
    for (metro::Side side : {metro::Side::forward, metro::Side::backward}) {
      const std::uint64_t n = run->samples(side);
      (void)run->chunks(side);
      metro::SampleColumns c;
      run->read_samples(side, 0, static_cast<std::size_t>(n < 1024 ? n : 1024), c, metro::Column::position | metro::Column::distance | metro::Column::weight | metro::Column::face | metro::Column::raster);
      (void)run->histogram(side);
    }
  } catch (const metro::Error&) {
  }
  return 0;
}
