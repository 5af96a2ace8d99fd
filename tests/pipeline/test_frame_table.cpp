// frames.csv: a run's frames, one row each, read back exactly (merge evaluates a campaign from
// its shards' tables).
#include <gtest/gtest.h>

#include <fstream>

#include "../core/scratch_folder.hpp"
#include "starcal/error.hpp"
#include "starcal/frame_table.hpp"

namespace starcal {
namespace {

const std::string& scratch() {
  static const testing_support::ScratchFolder folder("starcal_frame_table");
  static const std::string path = folder.path().string();
  return path;
}

std::string writeText(const std::string& name, const std::string& text) {
  const std::string path = scratch() + "/" + name;
  std::ofstream(path) << text;
  return path;
}

TEST(FrameTable, EveryRowReadsBackExactlyWithAwkwardNames) {
  IdentificationOutcome right;
  right.solved = true;
  right.matches = 58;
  right.boresight_error_arcsec = 14.580321214757889;
  right.roll_error_arcsec = 0.1 + 0.2;
  right.focal_scale_error = -3.2613514131529797e-06;
  IdentificationOutcome wrong;
  wrong.solved = true;
  wrong.matches = 12;
  wrong.wrong_matches = 2;
  std::vector<FrameTableRow> rows(4);
  const FramePointing pointing{83.84031234567891, -5.301123456789012, 359.99999999999994, 20.610000000000003, 30, 0.1 + 0.7};
  rows[0] = {7, "frame_0007.png", FrameStatus::kIdentified, 58, pointing, right, "lost_in_space", std::nullopt, std::nullopt};
  rows[1] = {8, "night, 2026 \"M42\".jpg", FrameStatus::kIdentified, 12, pointing, wrong, "tracking", 0.1 + 0.2, 1.0 / 3.0};
  rows[2] = {9, "empty.png", FrameStatus::kNotIdentified, 0, std::nullopt, IdentificationOutcome{}, "", std::nullopt, std::nullopt};
  rows[3] = {10, "broken.png", FrameStatus::kNotProcessed, 0, std::nullopt, std::nullopt, "", std::nullopt, std::nullopt};
  const std::string path = scratch() + "/frames.csv";
  writeFrameTable(path, rows);
  const std::vector<FrameTableRow> read = readFrameTable(path);
  ASSERT_EQ(read.size(), rows.size());
  for (std::size_t k = 0; k < rows.size(); ++k) {
    EXPECT_EQ(read[k].index, rows[k].index);
    EXPECT_EQ(read[k].image, rows[k].image);
    EXPECT_EQ(read[k].status, rows[k].status);
    EXPECT_EQ(read[k].matches, rows[k].matches);
    ASSERT_EQ(read[k].truth_check.has_value(), rows[k].truth_check.has_value()) << k;
    ASSERT_EQ(read[k].pointing.has_value(), rows[k].pointing.has_value()) << k;
  }
  // Where a frame points, bit for bit too.
  EXPECT_EQ(read[1].pointing->centre_ra_deg, pointing.centre_ra_deg);
  EXPECT_EQ(read[1].pointing->centre_dec_deg, pointing.centre_dec_deg);
  EXPECT_EQ(read[1].pointing->roll_deg, pointing.roll_deg);
  EXPECT_EQ(read[1].pointing->pixel_scale_arcsec, pointing.pixel_scale_arcsec);
  EXPECT_EQ(read[1].pointing->predicted_stars, 30);
  EXPECT_EQ(read[1].pointing->residual_rms_px, 0.1 + 0.7);
  // Bit for bit: medians of a merged campaign come from these values.
  EXPECT_EQ(read[0].truth_check->boresight_error_arcsec, 14.580321214757889);
  EXPECT_EQ(read[0].truth_check->roll_error_arcsec, 0.1 + 0.2);
  EXPECT_EQ(read[0].truth_check->focal_scale_error, -3.2613514131529797e-06);
  EXPECT_TRUE(read[0].truth_check->allRight());
  EXPECT_EQ(read[1].truth_check->wrong_matches, 2);
  EXPECT_FALSE(read[2].truth_check->solved);
  // How each was identified, and the turn and rate from the frame before.
  EXPECT_EQ(read[0].mode, "lost_in_space");
  EXPECT_FALSE(read[0].truth_check->tracked);
  EXPECT_EQ(read[1].mode, "tracking");
  EXPECT_TRUE(read[1].truth_check->tracked);
  EXPECT_EQ(read[1].turn_deg, 0.1 + 0.2);
  EXPECT_EQ(read[1].rate_deg_per_s, 1.0 / 3.0);
  EXPECT_FALSE(read[0].turn_deg.has_value());
  EXPECT_FALSE(read[2].rate_deg_per_s.has_value());
}

TEST(FrameTable, TurnsAndRatesComeFromConsecutiveIdentifiedFramesAndTheirTimes) {
  std::vector<FrameTableRow> rows(4);
  const Attitude first{10.0, 20.0, 30.0};
  const Eigen::Vector3d rate{0.0, 1.0, 0.0};  // deg/s about the camera's y
  const std::vector<std::optional<Attitude>> attitudes = {first, attitudeTurned(first, rate, 0.1), std::nullopt,
                                                          attitudeTurned(first, rate, 0.3)};
  setTurnsAndRates(rows, attitudes, {0.0, 0.1, 0.2, 0.3});
  EXPECT_FALSE(rows[0].turn_deg.has_value());  // nothing before it
  ASSERT_TRUE(rows[1].rate_deg_per_s.has_value());
  EXPECT_NEAR(*rows[1].turn_deg, 0.1, 1e-9);
  EXPECT_NEAR(*rows[1].rate_deg_per_s, 1.0, 1e-7);
  EXPECT_FALSE(rows[2].turn_deg.has_value());  // not identified
  EXPECT_FALSE(rows[3].turn_deg.has_value());  // the frame before it was not
  // Without times, the turn alone.
  std::vector<FrameTableRow> untimed(2);
  setTurnsAndRates(untimed, {first, attitudeTurned(first, rate, 0.1)}, {std::nan(""), std::nan("")});
  EXPECT_NEAR(*untimed[1].turn_deg, 0.1, 1e-9);
  EXPECT_FALSE(untimed[1].rate_deg_per_s.has_value());
}

TEST(FrameTable, ATableWrittenBeforeThePointingColumnsStillReads) {
  const std::string path = writeText("older.csv",
                                     "index,image,status,matches,wrong_matches,boresight_error_arcsec,roll_error_arcsec,focal_scale_error\n"
                                     "0,a.png,identified,5,0,1.5,2.5,0.001\n1,b.png,not identified,0,,,,\n");
  const std::vector<FrameTableRow> rows = readFrameTable(path);
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_FALSE(rows[0].pointing.has_value());
  ASSERT_TRUE(rows[0].truth_check.has_value());
  EXPECT_EQ(rows[0].truth_check->boresight_error_arcsec, 1.5);
  EXPECT_FALSE(rows[1].truth_check.has_value());
}

TEST(FrameTable, AnythingElseIsRefusedNamingTheFileAndLine) {
  const std::string header = "index,image,status,matches,wrong_matches,boresight_error_arcsec,roll_error_arcsec,focal_scale_error\n";
  const auto refusal = [](const std::string& path) {
    try {
      readFrameTable(path);
    } catch (const InputError& error) {
      return std::string(error.what());
    }
    return std::string("read without complaint");
  };
  EXPECT_NE(refusal(writeText("other.csv", "a,b\n1,2\n")).find("other.csv: not a starcal frame table"), std::string::npos);
  EXPECT_NE(refusal(writeText("short.csv", header + "0,a.png,identified,5\n")).find("short.csv: line 2: 4 fields, not 8"), std::string::npos);
  EXPECT_NE(refusal(writeText("status.csv", header + "0,a.png,solved,5,0,1,1,0\n")).find("line 2: status 'solved'"), std::string::npos);
  EXPECT_NE(refusal(writeText("nan.csv", header + "0,a.png,identified,5,0,nan,1,0\n")).find("line 2: boresight_error_arcsec 'nan'"),
            std::string::npos);
  EXPECT_NE(refusal(writeText("count.csv", header + "0,a.png,identified,-5,0,1,1,0\n")).find("matches '-5' is not a whole number"),
            std::string::npos);
}

}  // namespace
}  // namespace starcal
