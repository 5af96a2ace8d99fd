#include <gtest/gtest.h>

#include <OpenImageIO/imageio.h>

#include <filesystem>
#include <random>

#include "starcal/error.hpp"
#include "starcal/image_io.hpp"

namespace starcal {
namespace {

namespace fs = std::filesystem;

// One scratch folder per test process, removed when the process ends (so that no run leaves
// files in /tmp behind).
class ScratchFolder {
 public:
  ScratchFolder() : path_(fs::temp_directory_path() / ("starcal_image_io_" + std::to_string(::getpid()))) {
    fs::create_directories(path_);
  }
  ~ScratchFolder() {
    std::error_code ignored;
    fs::remove_all(path_, ignored);
  }
  ScratchFolder(const ScratchFolder&) = delete;
  ScratchFolder& operator=(const ScratchFolder&) = delete;
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

std::string scratchPath(const std::string& name) {
  static const ScratchFolder folder;
  return (folder.path() / name).string();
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

// PNG is decoded by libpng in core, every other format by OpenImageIO in the plugin. The two
// must give the same frame, to the bit, or a PNG and a TIFF of the same data would calibrate
// differently: PNG files of each sample layout, written and read back by OpenImageIO here.
void expectSameAsOpenImageIo(const std::string& path) {
  OIIO::ImageSpec config;
  config.attribute("oiio:UnassociatedAlpha", 1);  // colour as stored, as starcal reads it
  auto input = OIIO::ImageInput::open(path, &config);
  ASSERT_TRUE(input) << path;
  const OIIO::ImageSpec spec = input->spec();
  const int colour = std::min(spec.nchannels, 3);
  std::vector<float> samples(static_cast<std::size_t>(spec.width) * spec.height * colour);
  ASSERT_TRUE(input->read_image(0, 0, 0, colour, OIIO::TypeDesc::FLOAT, samples.data()));
  const double scale = std::ldexp(1.0, static_cast<int>(spec.format.size() * 8)) - 1.0;
  const LoadedImage loaded = loadImage(path);
  ASSERT_EQ(loaded.image.width, spec.width);
  ASSERT_EQ(loaded.image.height, spec.height);
  EXPECT_EQ(loaded.channels, spec.nchannels);
  EXPECT_EQ(loaded.bits, static_cast<int>(spec.format.size() * 8));
  for (std::size_t i = 0; i < loaded.image.pixels.size(); ++i) {
    const float* px = &samples[i * colour];
    const double value = colour == 3 ? 0.2126 * px[0] + 0.7152 * px[1] + 0.0722 * px[2] : px[0];
    // Grey files hold counts: OpenImageIO's float of them times (2^bits - 1) rounds to them.
    const float expected = static_cast<float>(colour == 3 ? value * scale : std::round(value * scale));
    ASSERT_EQ(loaded.image.pixels[i], expected) << path << " pixel " << i;
  }
}

TEST(ImageIo, PngDecodesToTheSameFrameAsOpenImageIoForEverySampleLayout) {
  std::mt19937 rng(3);
  for (int channels : {1, 2, 3, 4}) {
    for (OIIO::TypeDesc type : {OIIO::TypeDesc(OIIO::TypeDesc::UINT8), OIIO::TypeDesc(OIIO::TypeDesc::UINT16)}) {
      const int width = 37, height = 23;
      const std::string path = scratchPath("layout_" + std::to_string(channels) + "_" + std::to_string(type.size()) + ".png");
      std::vector<std::uint16_t> data(static_cast<std::size_t>(width) * height * channels);
      const unsigned top = type == OIIO::TypeDesc::UINT8 ? 255 : 65535;
      for (auto& v : data) v = static_cast<std::uint16_t>(rng() % (top + 1));
      std::vector<std::uint8_t> bytes(data.begin(), data.end());
      auto output = OIIO::ImageOutput::create(path);
      ASSERT_TRUE(output && output->open(path, OIIO::ImageSpec(width, height, channels, type)));
      ASSERT_TRUE(type == OIIO::TypeDesc::UINT8 ? output->write_image(type, bytes.data()) : output->write_image(type, data.data()));
      ASSERT_TRUE(output->close());
      expectSameAsOpenImageIo(path);
    }
  }
}

// The real cameras' PNG frames (8-bit RGB), when the shared frames are beside the checkout.
TEST(ImageIo, RealPngFramesDecodeAsOpenImageIoDecodesThem) {
  const fs::path dir = STARCAL_REAL_FRAMES_DEFAULT;
  if (!fs::is_directory(dir)) GTEST_SKIP() << "no real frames at " << dir;
  int checked = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() != ".png") continue;
    expectSameAsOpenImageIo(entry.path().string());
    ++checked;
  }
  EXPECT_GT(checked, 0);
}

TEST(ImageIo, FramesWrittenAsPngReadBackExactlyAndACorruptOneIsNamed) {
  std::vector<std::uint16_t> frame(64 * 48);
  std::mt19937 rng(5);
  for (auto& v : frame) v = static_cast<std::uint16_t>(rng());
  const std::string path = scratchPath("frame.png");
  writeImage16(path, 64, 48, frame);
  EXPECT_EQ(loadImage(path).counts.pixels, frame);
  expectSameAsOpenImageIo(path);
  fs::resize_file(path, fs::file_size(path) / 2);
  try {
    loadImage(path);
    FAIL() << "a truncated PNG was read";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()).rfind(path + ": truncated or corrupt image", 0), 0u) << e.what();
  }
}

}  // namespace
}  // namespace starcal
