// libFuzzer target: the graph loader (runtime/src/graph.cpp) on one graph file. Its contract:
// bad input never throws and never crashes; every problem is a diagnostic with a message.
#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include "fovea/graph.hpp"
#include "fuzz_util.hpp"

namespace fs = std::filesystem;

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  // The shipped graphs beside the input, so that <include file="..."> of a seed resolves.
  for (const auto& dir : {FOVEA_SOURCE_DIR "/tests/graphs", FOVEA_SOURCE_DIR "/config"}) {
    for (const auto& e : fs::directory_iterator(dir)) {
      if (e.path().extension() != ".xml") continue;
      std::error_code ec;
      fs::copy_file(e.path(), fs::path(fovea::fuzz::scratch_dir()) / e.path().filename(),
                    fs::copy_options::skip_existing, ec);
    }
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = fovea::fuzz::write_input("fuzzed_graph.xml", data, size);
  std::vector<fovea::Diagnostic> diagnostics;
  const fovea::GraphSpec graph = fovea::read_graph(path, {}, diagnostics);
  for (const auto& d : diagnostics) {
    if (d.message.empty()) {
      std::fprintf(stderr, "a diagnostic without a message at %s\n", d.where.str().c_str());
      std::abort();
    }
  }
  return 0;
}
