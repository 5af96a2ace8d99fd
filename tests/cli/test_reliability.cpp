// Reliability of the commands a user runs: starcal never deletes what a user owns, never calls a
// wrong answer good, never hangs, never mixes two runs in one folder, and maps every user mistake
// to exit 2 or 3 with a line naming the file or option.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

#include "starcal/catalog.hpp"
#include "starcal/files.hpp"
#include "starcal/json_io.hpp"
#include "starcal_process.hpp"
#include "../core/scratch_folder.hpp"

namespace starcal {
namespace {

namespace fs = std::filesystem;

class Reliability : public testing_support::ScratchFolderTest {
 protected:
  Reliability() : ScratchFolderTest("starcal_reliability_") {}
  void write(const std::string& name, const std::string& content) const { std::ofstream(path(name)) << content; }
  static void expectError(const Outcome& outcome, int code, const std::string& fragment) {
    EXPECT_EQ(outcome.exit_code, code) << outcome.output;
    EXPECT_NE(outcome.output.find(fragment), std::string::npos) << outcome.output;
    EXPECT_EQ(outcome.output.find("internal error"), std::string::npos) << outcome.output;
  }
  // A small rendered run whose frames are also a folder of images.
  void renderedRun(const std::string& out, int frames = 3) const {
    const Outcome run = starcal("run --quiet --frames " + std::to_string(frames) + " --seed 5 --out " + path(out));
    ASSERT_EQ(run.exit_code, 0) << run.output;
  }
  // The he2016 sensor told a nominal focal length `factor` times its own (the truth stays).
  void writeLongSensor(const std::string& name, double factor) const {
    Json sensor = readJsonFile(assetPath("sensors/he2016.json"));
    sensor["nominal_camera"]["focal_mm"] = sensor["nominal_camera"]["focal_mm"].get<double>() * factor;
    write(name, sensor.dump());
  }
  // Frame `frame` of a `frames`-frame run (seed 1) of that sensor, run alone as its shard into
  // run/: the run's outcome and the frame's identification.
  struct OneFrame {
    Outcome run;
    Json id;
  };
  OneFrame oneFrameWithLongSensor(double factor, int frames, int frame) const {
    writeLongSensor("long.json", factor);
    const std::string shard = std::to_string(frame + 1) + "/" + std::to_string(frames);
    Outcome run = starcal("run --quiet --frames " + std::to_string(frames) + " --seed 1 --shard " + shard +
                          " --save-frames none --sensor " + path("long.json") + " --out " + path("run"));
    char name[32];
    std::snprintf(name, sizeof name, "run/frame_%04d.id.json", frame);
    return {std::move(run), readJsonFile(path(name))};
  }
};

TEST_F(Reliability, AnOutThatIsInsideOrHoldsTheImageFolderIsRefusedBeforeAnythingIsDone) {
  renderedRun("images");
  const auto before = std::distance(fs::directory_iterator(path("images")), fs::directory_iterator{});
  for (const std::string& out : {path("images"), path("images/sub"), path("")}) {
    expectError(starcal("run --from-images " + path("images") + " --sensor " + assetPath("sensors/he2016.json") + " --force --out " + out),
                3, "--out must be a folder apart from --from-images");
  }
  EXPECT_EQ(std::distance(fs::directory_iterator(path("images")), fs::directory_iterator{}), before);
  EXPECT_TRUE(fs::exists(path("images/frame_0000.png")));
}

TEST_F(Reliability, ForceRemovesOnlyTheFilesStarcalRecordedWriting) {
  renderedRun("run");
  // Files of the user's that look like starcal's outputs: --force must not take them.
  write("run/frame_9999.id.json", "{}");
  write("run/calibration_mine_x.json", "{}");
  expectError(starcal("run --quiet --frames 2 --seed 6 --force --out " + path("run")), 3, "is not one of them; nothing was removed");
  EXPECT_TRUE(fs::exists(path("run/frame_9999.id.json")));
  EXPECT_TRUE(fs::exists(path("run/calibration_mine_x.json")));
  EXPECT_TRUE(fs::exists(path("run/frame_0002.png")));  // nothing of the old run removed either
  fs::remove(path("run/frame_9999.id.json"));
  fs::remove(path("run/calibration_mine_x.json"));
  // A folder of starcal's own files alone is emptied and reused.
  const Outcome forced = starcal("run --quiet --frames 2 --seed 6 --force --out " + path("run"));
  ASSERT_EQ(forced.exit_code, 0) << forced.output;
  EXPECT_FALSE(fs::exists(path("run/frame_0002.png")));
  EXPECT_EQ(readJsonFile(path("run/run.json"))["seed"], 6);
}

TEST_F(Reliability, AFolderWithoutAManifestIsNeverEmptiedByForce) {
  fs::create_directories(path("mine"));
  write("mine/frame_0000.png", "my photograph");
  write("mine/summary.json", "{}");
  expectError(starcal("run --quiet --frames 1 --force --out " + path("mine")), 3, "nothing was removed");
  EXPECT_TRUE(fs::exists(path("mine/frame_0000.png")));
  EXPECT_TRUE(fs::exists(path("mine/summary.json")));
}

TEST_F(Reliability, ResumeRemovesTheTemporariesAKilledRunLeft) {
  renderedRun("run");
  write("run/.frame_0001.id.tmp-99999-3.json", "half");
  write("run/.notes.tmp-1-1.txt", "a user's hidden file that only looks like a temporary");
  const Outcome resumed = starcal("run --quiet --frames 3 --seed 5 --resume --out " + path("run"));
  ASSERT_EQ(resumed.exit_code, 0) << resumed.output;
  EXPECT_FALSE(fs::exists(path("run/.frame_0001.id.tmp-99999-3.json")));
  EXPECT_TRUE(fs::exists(path("run/.notes.tmp-1-1.txt")));
}

// What a shard killed between creating its folder and writing run.json leaves: the lock and a
// half-written manifest, or the manifest and a half-written run.json.
TEST_F(Reliability, AShardKilledWhileClaimingItsFolderIsNamedByMergeAndFinishedByResume) {
  const std::string shard = "run --quiet --frames 4 --seed 5 --save-frames none --shard ";
  ASSERT_EQ(starcal(shard + "1/2 --out " + path("s1")).exit_code, 0);
  fs::create_directories(path("s2"));
  write("s2/.starcal-lock", "99999\n");
  write("s2/..starcal-manifest.tmp-99999-0", "run.json\nsumm");
  expectError(starcal("merge " + path("s1") + " " + path("s2") + " --out " + path("m")), 3,
              "s2: not started or killed while starting (it holds no run.json): rerun it (the same line with --resume)");
  const Outcome resumed = starcal(shard + "2/2 --resume --out " + path("s2"));
  ASSERT_EQ(resumed.exit_code, 0) << resumed.output;
  EXPECT_FALSE(fs::exists(path("s2/..starcal-manifest.tmp-99999-0")));
  const Outcome merged = starcal("merge " + path("s1") + " " + path("s2") + " --out " + path("m"));
  EXPECT_EQ(merged.exit_code, 0) << merged.output;
}

TEST_F(Reliability, AClaimKilledBeforeItsRunJsonWasRenamedIsClearedByResumeAndByForce) {
  const std::string run = "run --quiet --frames 2 --seed 5 --save-frames none --out " + path("run");
  for (const char* flag : {" --resume", " --force"}) {
    fs::create_directories(path("run"));
    write("run/.starcal-manifest", "run.json\nsummary.json\n");
    write("run/.run.tmp-99999-1.json", "{\"sens");
    const Outcome outcome = starcal(run + flag);
    ASSERT_EQ(outcome.exit_code, 0) << flag << ": " << outcome.output;
    EXPECT_FALSE(fs::exists(path("run/.run.tmp-99999-1.json")));
    fs::remove_all(path("run"));
  }
}

TEST_F(Reliability, AFolderHoldingAUsersFileBesideAnUnfinishedClaimIsStillRefused) {
  fs::create_directories(path("run"));
  write("run/..starcal-manifest.tmp-99999-0", "run.json\n");
  write("run/notes.txt", "mine");
  expectError(starcal("run --quiet --frames 2 --seed 5 --resume --out " + path("run")), 3, "the folder is not this run's");
  EXPECT_TRUE(fs::exists(path("run/notes.txt")));
}

TEST_F(Reliability, ResumeWithAnotherCatalogOfTheSameNameIsRefused) {
  renderedRun("run");
  fs::create_directories(path("other"));
  fs::copy_file(defaultCatalogPath(), path("other/bsc5.csv"));
  std::ofstream(path("other/bsc5.csv"), std::ios::app) << "\n";  // the same stars, other bytes
  expectError(starcal("run --quiet --frames 3 --seed 5 --resume --catalog " + path("other/bsc5.csv") + " --out " + path("run")), 3,
              "catalog_checksum");
  expectError(starcal("calibrate " + path("run") + " --catalog " + path("other/bsc5.csv") + " --out " + path("cal.json")), 3,
              "identified with another catalog");
}

TEST_F(Reliability, ASecondWriterIsRefusedNamingTheHoldersPid) {
  renderedRun("run");
  // Another process holds the folder's lock (as a running starcal does), its PID in the file.
  std::ofstream(path("run/.starcal-lock")) << "4242\n";
  // flock -o: the lock is held by flock itself (not passed on to sleep), so killing it releases it.
  const std::string holder = "flock -o " + path("run/.starcal-lock") + " sleep 20 & echo $! > " + path("holder.pid");
  ASSERT_EQ(std::system(holder.c_str()), 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  expectError(starcal("run --quiet --frames 3 --seed 5 --force --out " + path("run")), 3, "another starcal (PID 4242) is writing");
  expectError(starcal("calibrate " + path("run") + " --out " + path("cal.json")), 3, "(PID 4242) is still writing into this folder");
  // calibrate --out into the held folder: refused as a second writer, nothing written there.
  renderedRun("other");
  expectError(starcal("calibrate " + path("other") + " --out " + path("run/mine.json")), 3, "another starcal (PID 4242) is writing");
  EXPECT_FALSE(fs::exists(path("run/mine.json")));
  std::system(("kill $(cat " + path("holder.pid") + ") 2>/dev/null").c_str());
}

// The lock is the folder's own: deleting .starcal-lock while a run writes (a clean-up script, a
// user tidying up) lets no second run in to mix its frames with the first's.
TEST_F(Reliability, DeletingTheLockFileDuringARunLetsNoSecondRunIntoItsFolder) {
  // A run far longer than the test, in the background; its PID kept, to end it.
  const std::string slow = std::string(STARCAL_BINARY) + " run --quiet --frames 20000 --seed 5 --save-frames none --out " +
                           path("run") + " >/dev/null 2>&1 & echo $! > " + path("slow.pid");
  ASSERT_EQ(std::system(slow.c_str()), 0);
  const auto writesFrames = [&] {
    std::error_code error;
    for (const auto& entry : fs::directory_iterator(path("run"), error)) {
      if (entry.path().string().ends_with(".id.json")) return true;
    }
    return false;
  };
  for (int k = 0; k < 600 && !writesFrames(); ++k) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_TRUE(writesFrames()) << "the first run wrote no frame in 60 s";
  ASSERT_TRUE(fs::remove(path("run/.starcal-lock")));
  expectError(starcal("run --quiet --frames 3 --seed 9 --out " + path("run")), 3,
              path("run") + ": another starcal is writing into this folder; wait for it to finish or choose another --out");
  expectError(starcal("calibrate " + path("run") + " --out " + path("cal.json")), 3, path("run") + ": a starcal run is still writing into this folder");
  std::string pid = readTextFile(path("slow.pid"));
  while (!pid.empty() && pid.back() == '\n') pid.pop_back();
  EXPECT_EQ(std::system(("kill -0 " + pid).c_str()), 0) << "the first run ended before the second was tried";
  EXPECT_EQ(readJsonFile(path("run/run.json"))["seed"], 5) << "the second run wrote into the first's folder";
  std::system(("kill -TERM " + pid).c_str());
  for (int k = 0; k < 300 && std::system(("kill -0 " + pid + " 2>/dev/null").c_str()) == 0; ++k) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
}

TEST_F(Reliability, UserMistakesAreUsageOrBadInputNeverInternalErrors) {
  write("file", "x");
  expectError(starcal("run --quiet --frames 1 --force --out " + path("file")), 3, "--out is a file, not a folder");
  fs::create_directories(path("folder"));
  renderedRun("run", 2);
  expectError(starcal("calibrate " + path("run") + " --out " + path("folder")), 3, "--out is a folder");
  expectError(starcal("eval-real " + path("run") + " --out " + path("folder")), 3, "--out is a folder");
  expectError(starcal("run --quiet --frames 4 --shard 3/2 --out " + path("s")), 2, "not K/N");
}

// A camera by its field of view or focal length describes photographs: without --from-images
// the command line is wrong (exit 2), not the input.
TEST_F(Reliability, AFieldOfViewOrFocalLengthWithoutImagesToRunIsAUsageError) {
  expectError(starcal("run --quiet --frames 1 --fov-deg 10 --out " + path("a")), 2, "rendering needs a --sensor file");
  expectError(starcal("run --quiet --frames 1 --focal-mm 35 --pitch-mm 0.005 --out " + path("b")), 2,
              "rendering needs a --sensor file");
  EXPECT_FALSE(fs::exists(path("a")));
}

// CLI::PositiveNumber printed the largest double, 309 digits, as the upper bound.
TEST_F(Reliability, ANonPositiveEpsilonOrGammaIsRefusedWithItsRangeInWords) {
  for (const char* value : {"-1", "0", "inf", "x"}) {
    const Outcome epsilon = starcal("calibrate x.id.json --epsilon " + std::string(value) + " --out " + path("c.json"));
    expectError(epsilon, 2, "--epsilon: '" + std::string(value) + "' must be a positive number (mm)");
    EXPECT_EQ(epsilon.output.find("1797693"), std::string::npos) << epsilon.output;
    expectError(starcal("calibrate x.id.json --gamma " + std::string(value) + " --out " + path("c.json")), 2,
                "--gamma: '" + std::string(value) + "' must be a positive number (deg)");
  }
}

// A cache file left behind is not "removed 0 files": clear fails naming it. (Root removes files
// from a read-only folder, so the test needs an ordinary user.)
TEST_F(Reliability, CacheClearOfAReadOnlyFolderFailsNamingTheFileItCannotRemove) {
  if (::geteuid() == 0) GTEST_SKIP() << "root may remove files from a read-only folder";
  fs::create_directories(path("cache"));
  write("cache/patterns-v4-0123456789abcdef.bin", std::string(100, 'x'));
  fs::permissions(path("cache"), fs::perms::owner_write | fs::perms::group_write | fs::perms::others_write,
                  fs::perm_options::remove);
  const Outcome clear = starcal("cache clear --cache-dir " + path("cache"));
  fs::permissions(path("cache"), fs::perms::owner_write, fs::perm_options::add);
  expectError(clear, 3, path("cache/patterns-v4-0123456789abcdef.bin") + ": cannot remove this cache file");
  EXPECT_EQ(clear.output.find("removed 0 files"), std::string::npos) << clear.output;
}

TEST_F(Reliability, AnUnknownStarIsBlamedOnTheIdentificationFile) {
  renderedRun("run", 1);
  Json id = readJsonFile(path("run/frame_0000.id.json"));
  id["matches"][0]["catalog_id"] = 99999;
  std::ofstream(path("run/frame_0000.id.json")) << id.dump();
  expectError(starcal("calibrate " + path("run/frame_0000.id.json") + " --out " + path("cal.json")), 3,
              "frame_0000.id.json: matches HR 99999, which is not in the catalog");
}

TEST_F(Reliability, AFifoAmongTheImagesNeverBlocks) {
  renderedRun("images", 2);
  ASSERT_EQ(::mkfifo(path("images/x.png").c_str(), 0644), 0);
  const auto start = std::chrono::steady_clock::now();
  const Outcome run = starcal("run --quiet --from-images " + path("images") + " --sensor " + assetPath("sensors/he2016.json") +
                                  " --out " + path("out"),
                              "timeout 60 ");
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(50)) << run.output;
  EXPECT_NE(run.exit_code, 124) << "run blocked on a FIFO: " << run.output;
  // The FIFO is skipped with a line naming it (exit 3, a bad frame); the real frames are done.
  EXPECT_EQ(run.exit_code, 3) << run.output;
  EXPECT_NE(run.output.find("x.png: not a regular file (a FIFO) (frame skipped)"), std::string::npos) << run.output;
  EXPECT_TRUE(fs::exists(path("out/frame_0001.id.json"))) << run.output;
}

// Through the binary, what the identification regressions (tests/identify/test_regressions.cpp)
// check in process: frame 837 of a run whose nominal focal length is 14 % long is refused, and
// the frame's file says which focal length it fits.
TEST_F(Reliability, ARunsFrameBeyondTheToleranceIsRefusedNamingTheFocalLengthItFits) {
  const auto [run, id] = oneFrameWithLongSensor(1.14, 1000, 837);
  EXPECT_EQ(id["status"], "failed") << run.output;
  EXPECT_EQ(id.value("failure", ""), "focal_beyond_tolerance") << id.dump();
  EXPECT_NE(id.value("reason", "").find("one fits 44.4"), std::string::npos) << id.dump();
}

// SIGTERM (as SIGINT) ends every command with exit 130: a batch finishes its frames in hand and
// says how far it got; any other phase stops at once (its files are written atomically).
int exitAfterSigterm(const std::string& arguments, double after_s) {
  const std::string script = std::string(STARCAL_BINARY) + " " + arguments + " >/dev/null 2>&1 & pid=$!; sleep " +
                             std::to_string(after_s) + "; kill -TERM $pid; wait $pid; exit $?";
  const int status = std::system(("bash -c '" + script + "'").c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST_F(Reliability, SigtermEndsABatchAndEveryOtherPhaseWithExit130) {
  EXPECT_EQ(exitAfterSigterm("render --random 5000 --quiet --out " + path("frames"), 1.0), 130);
  EXPECT_EQ(exitAfterSigterm("eval-identify --random 100000", 2.0), 130);
  EXPECT_EQ(exitAfterSigterm("experiment he2016 --frames 200 --seeds 20 --out " + path("experiment"), 2.0), 130);
}

// merge --combine takes the shards' summaries on trust no more: each tampered shard is refused,
// naming the shard's file and the field.
class CombinedMerge : public Reliability {
 protected:
  void SetUp() override {
    Reliability::SetUp();
    for (int k = 1; k <= 4; ++k) shard(k, 21, "shard" + std::to_string(k));
  }
  void shard(int k, int seed, const std::string& out) const {
    const Outcome run = starcal("run --quiet --frames 14 --seed " + std::to_string(seed) + " --shard " + std::to_string(k) + "/4 --out " + path(out));
    ASSERT_EQ(run.exit_code, 0) << run.output;
  }
  std::string merge(const std::string& flags = "") const {
    return "merge " + path("shard1") + " " + path("shard2") + " " + path("shard3") + " " + path("shard4") + " --combine --out " +
           path("merged") + flags;
  }
  Json summary(int k) const { return readJsonFile(path("shard" + std::to_string(k) + "/summary.json")); }
  void rewrite(int k, const Json& value) const { std::ofstream(path("shard" + std::to_string(k) + "/summary.json")) << value.dump(1); }
  // Every determined fit's information matrix of shard k replaced by change(matrix).
  template <class Change>
  void changeInformation(int k, Change change) const {
    Json s = summary(k);
    for (auto& fit : s["calibrations"]) {
      if (fit.value("determined", true)) fit["information_matrix"] = change(fit["information_matrix"]);
    }
    rewrite(k, s);
  }
  void expectRefused(const std::string& fragment) const {
    expectError(starcal(merge()), 3, fragment);
    EXPECT_FALSE(fs::exists(path("merged"))) << "a refused merge wrote its folder";
  }
};

TEST_F(CombinedMerge, UntamperedShardsAreCombined) {
  const Outcome merged = starcal(merge());
  ASSERT_EQ(merged.exit_code, 0) << merged.output;
  EXPECT_EQ(readJsonFile(path("merged/summary.json"))["calibrations"][0]["quality"]["verdict"], "good");
}

TEST_F(CombinedMerge, AnInformationMatrixOfZerosIsRefused) {
  for (int k = 1; k <= 4; ++k) changeInformation(k, [](Json m) {
    for (auto& row : m) for (auto& value : row) value = 0.0;
    return m;
  });
  expectRefused("shard1/summary.json: calibrations[0]: information_matrix is not positive definite (its diagonal entry for f_mm is 0)");
}

TEST_F(CombinedMerge, ANegatedSingularRankOneOrAsymmetricInformationMatrixIsRefused) {
  const Json original = summary(2);
  changeInformation(2, [](Json m) {
    for (auto& row : m) for (auto& value : row) value = -value.get<double>();
    return m;
  });
  expectRefused("shard2/summary.json: calibrations[0]: information_matrix is not positive definite");
  rewrite(2, original);
  changeInformation(2, [](Json m) {  // rank 1: the first row's outer product with itself over its diagonal entry
    Json rank_one = m;
    for (std::size_t a = 0; a < m.size(); ++a)
      for (std::size_t b = 0; b < m.size(); ++b) rank_one[a][b] = m[0][a].get<double>() * m[0][b].get<double>() / m[0][0].get<double>();
    return rank_one;
  });
  expectRefused("shard2/summary.json: calibrations[0]: information_matrix is not positive definite (smallest eigenvalue");
  rewrite(2, original);
  changeInformation(2, [](Json m) {  // singular: the last row and column a copy of the first
    const std::size_t n = m.size();
    for (std::size_t a = 0; a < n; ++a) m[a][n - 1] = m[a][0];
    m[n - 1] = m[0];
    m[n - 1][n - 1] = m[0][0];
    return m;
  });
  expectRefused("shard2/summary.json: calibrations[0]: information_matrix is not positive definite");
  rewrite(2, original);
  changeInformation(2, [](Json m) {
    m[0][1] = 2.0 * m[0][1].get<double>();
    return m;
  });
  expectRefused("shard2/summary.json: calibrations[0]: information_matrix is not symmetric (row 0 column 1");
  rewrite(2, original);
  changeInformation(2, [](Json m) {  // scaled in one parameter only: no longer the standard errors' matrix
    for (std::size_t a = 0; a < m.size(); ++a) {
      m[a][0] = 1e4 * m[a][0].get<double>();
      m[0][a] = 1e4 * m[0][a].get<double>();
    }
    return m;
  });
  expectRefused("shard2/summary.json: calibrations[0]: information_matrix is not consistent with the standard errors");
}

TEST_F(CombinedMerge, AShardWhoseFitDisagreesIsRefusedUnlessAllowedAndThenTheCalibrationIsWeak) {
  Json s = summary(3);
  Json& f = s["calibrations"][0]["parameters"]["f_mm"]["value"];
  f = f.get<double>() + 1.0;
  rewrite(3, s);
  expectRefused("shard3/summary.json: calibrations[0] (calibration_joint_all) disagrees with the other shards' combined fit: chi-square");
  expectError(starcal(merge()), 3, "its f_mm is");
  const Outcome allowed = starcal(merge(" --allow-disagreement"));
  ASSERT_EQ(allowed.exit_code, 0) << allowed.output;
  EXPECT_NE(allowed.output.find("WARNING: combined from shards that disagree (--allow-disagreement)"), std::string::npos) << allowed.output;
  const Json joint = readJsonFile(path("merged/summary.json"))["calibrations"][0];
  EXPECT_EQ(joint["quality"]["verdict"], "weak");
}

TEST_F(CombinedMerge, ACountOutOfRangeOrNotTheFrameTablesIsRefused) {
  const Json original = summary(2);
  Json s = original;
  s["frames_identified"] = 1e15;
  rewrite(2, s);
  expectRefused("shard2/summary.json: field 'frames_identified' must be an integer");
  s["frames_identified"] = original["frames_identified"].get<int>() + 1;
  rewrite(2, s);
  expectRefused("shard2/summary.json: field 'frames_identified' is " + std::to_string(original["frames_identified"].get<int>() + 1) +
                ", but the shard's frames.csv lists");
  s = original;
  s["calibrations"][0]["frames"] = 1000;
  rewrite(2, s);
  expectRefused("shard2/summary.json: calibrations[0]: frames 1000");
}

TEST_F(CombinedMerge, ASummaryOfAnotherShardOrRunOrBesideAnotherFrameTableIsRefused) {
  fs::copy_file(path("shard1/summary.json"), path("shard2/summary.json"), fs::copy_options::overwrite_existing);
  expectRefused("shard2/summary.json: field 'shard.label' is 1/4, but the folder's run.json is of shard 2/4");
  shard(2, 22, "other2");  // the same shard of another run
  fs::copy_file(path("other2/summary.json"), path("shard2/summary.json"), fs::copy_options::overwrite_existing);
  expectRefused("shard2/summary.json: field 'shard.run_json_checksum' is not the folder's run.json's");
  fs::remove_all(path("shard2"));
  shard(2, 21, "shard2");
  fs::copy_file(path("other2/frames.csv"), path("shard2/frames.csv"), fs::copy_options::overwrite_existing);
  expectRefused("shard2/summary.json: field 'shard.frames_csv_checksum' is not the folder's frames.csv's");
  Json s = summary(4);
  s.erase("shard");
  rewrite(4, s);
  fs::remove_all(path("shard2"));
  shard(2, 21, "shard2");
  expectRefused("shard4/summary.json: field 'shard' is missing");
}

}  // namespace
}  // namespace starcal
