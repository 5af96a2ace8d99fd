#include <gtest/gtest.h>

#include <OpenImageIO/imageio.h>

#include <filesystem>

#include "starcal/image_io.hpp"

namespace starcal {
namespace {

namespace fs = std::filesystem;

std::string scratchPath(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("starcal_image_io_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return (dir / name).string();
}

void writeGrey8(const std::string& path, int width, int height, const std::vector<std::uint8_t>& pixels) {
  auto output = OIIO::ImageOutput::create(path);
  ASSERT_TRUE(output);
  ASSERT_TRUE(output->open(path, OIIO::ImageSpec(width, height, 1, OIIO::TypeDesc::UINT8)));
  ASSERT_TRUE(output->write_image(OIIO::TypeDesc::UINT8, pixels.data()));
  ASSERT_TRUE(output->close());
}

const std::vector<std::uint16_t> kCounts = {0, 1, 99, 100, 4095, 32767, 32768, 65535, 1234, 7, 4000, 12};

TEST(ImageIo, SixteenBitPngAndTiffKeepTheirExactCountsAlongsideTheFloatFrame) {
  for (const char* name : {"counts.png", "counts.tif"}) {
    const std::string path = scratchPath(name);
    writeImage16(path, 4, 3, kCounts);
    const LoadedImage loaded = loadImage(path);
    EXPECT_EQ(loaded.bits, 16) << name;
    ASSERT_EQ(loaded.counts.width, 4) << name;
    ASSERT_EQ(loaded.counts.height, 3) << name;
    EXPECT_EQ(loaded.counts.pixels, kCounts) << name;
    for (std::size_t i = 0; i < kCounts.size(); ++i) EXPECT_EQ(loaded.image.pixels[i], float(kCounts[i])) << name;
  }
}

TEST(ImageIo, EightBitGreyCountsAreTheStoredBytesNotRescaled) {
  const std::string path = scratchPath("grey8.png");
  writeGrey8(path, 3, 2, {0, 1, 127, 128, 254, 255});
  const LoadedImage loaded = loadImage(path);
  EXPECT_EQ(loaded.max_value, 255.0);
  EXPECT_EQ(loaded.counts.pixels, (std::vector<std::uint16_t>{0, 1, 127, 128, 254, 255}));
  EXPECT_EQ(loaded.image.pixels, (std::vector<float>{0, 1, 127, 128, 254, 255}));
}

void writeFloatFits(const std::string& path, const std::vector<float>& pixels) {
  auto output = OIIO::ImageOutput::create(path);
  ASSERT_TRUE(output);
  ASSERT_TRUE(output->open(path, OIIO::ImageSpec(static_cast<int>(pixels.size()), 1, 1, OIIO::TypeDesc::FLOAT)));
  ASSERT_TRUE(output->write_image(OIIO::TypeDesc::FLOAT, pixels.data()));
  ASSERT_TRUE(output->close());
}

TEST(ImageIo, FloatFitsOfWholeCountsAlsoGivesCountsOtherFloatFilesDoNot) {
  const std::string fits = scratchPath("counts.fits");
  writeImage16(fits, 4, 3, kCounts);  // starcal writes FITS as float32 counts
  const LoadedImage from_fits = loadImage(fits);
  EXPECT_EQ(from_fits.counts.pixels, kCounts);
  for (std::size_t i = 0; i < kCounts.size(); ++i) EXPECT_EQ(from_fits.image.pixels[i], float(kCounts[i]));
  for (const std::vector<float>& not_counts : {std::vector<float>{1.0f, 2.5f, 3.0f}, std::vector<float>{1.0f, -1.0f},
                                               std::vector<float>{1.0f, 70000.0f}}) {
    const std::string path = scratchPath("not_counts.fits");
    writeFloatFits(path, not_counts);
    const LoadedImage loaded = loadImage(path);
    EXPECT_TRUE(loaded.counts.pixels.empty()) << not_counts[1];
    EXPECT_EQ(loaded.image.pixels, not_counts);
  }
}

TEST(ImageIo, ColourFilesHaveNoCounts) {

  const std::string colour = scratchPath("colour.png");
  writeImageRgb8(colour, 2, 1, {10, 10, 10, 200, 200, 200});
  const LoadedImage from_colour = loadImage(colour);
  EXPECT_TRUE(from_colour.counts.pixels.empty());
  EXPECT_NEAR(from_colour.image.pixels[0], 10.0f, 1e-3);
  EXPECT_NEAR(from_colour.image.pixels[1], 200.0f, 1e-3);
}

TEST(ImageIo, SaturationComesFromAFlatTopInTheDataOrElseTheFileType) {
  LoadedImage frame;
  frame.max_value = 255.0;
  frame.image = {4, 4, std::vector<float>(16, 20.0f)};
  frame.image.pixels[5] = 200.0f;  // one star peak: a top, not a clip
  EXPECT_EQ(saturationLevelOf(frame), 255.0);
  frame.image.pixels[6] = frame.image.pixels[9] = 199.0f;  // three pixels within 1 % of the top
  EXPECT_NEAR(saturationLevelOf(frame), 198.0, 1e-9);
  frame.max_value = 0.0;  // float data without a clip: never saturated
  frame.image.pixels[6] = frame.image.pixels[9] = 20.0f;
  EXPECT_EQ(saturationLevelOf(frame), 0.0);
}

}  // namespace
}  // namespace starcal
