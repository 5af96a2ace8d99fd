// `starcal experiment he2016` writes the paper's own computation beside the default table, and
// --deep-magnitude is what the deep-catalog variant calibrates with.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "starcal/json_io.hpp"
#include "starcal_process.hpp"

namespace starcal {
namespace {

namespace fs = std::filesystem;

TEST(ExperimentCommand, WritesThePapersComputationWithTheDeepMagnitudeAsked) {
  const fs::path dir = fs::temp_directory_path() / ("starcal_experiment_cli_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const Outcome outcome = starcal("experiment he2016 --frames 2 --seeds 1 --deep-magnitude 7.5 --out " + (dir / "out").string(),
                                  "STARCAL_CACHE_DIR=" + (dir / "cache").string() + " ");
  ASSERT_EQ(outcome.exit_code, 0) << outcome.output;
  for (const char* file : {"table.md", "table.json", "paper.md", "paper.json", "bands.svg", "bands-joint.svg", "report.html"}) {
    EXPECT_TRUE(fs::exists(dir / "out" / file)) << file;
  }
  const Json paper = readJsonFile((dir / "out" / "paper.json").string());
  EXPECT_DOUBLE_EQ(paper["deep_magnitude"].get<double>(), 7.5);
  EXPECT_DOUBLE_EQ(paper["variants"][1]["magnitude_limit"].get<double>(), 7.5);
  EXPECT_NE(outcome.output.find("as the paper computed it"), std::string::npos);  // printed after the default table
  EXPECT_EQ(starcal("experiment he2016 --deep-magnitude 5 --out " + (dir / "refused").string()).exit_code, 2);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace starcal
