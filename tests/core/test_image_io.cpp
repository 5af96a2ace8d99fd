#include <gtest/gtest.h>

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>

#include "scratch_folder.hpp"
#include "starcal/error.hpp"
#include "starcal/image_io.hpp"

namespace starcal {
namespace {

namespace fs = std::filesystem;

std::string scratchPath(const std::string& name) {
  static const testing_support::ScratchFolder folder("starcal_image_io");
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

// PNG, JPEG and TIFF are decoded in core (libpng, libjpeg, libtiff), every other format by
// OpenImageIO in the plugin. The two must give the same frame, to the bit, or the same data in
// two formats would calibrate differently: files of each sample layout, written and read back
// by OpenImageIO here.
void expectSameAsOpenImageIo(const std::string& path) {
  OIIO::ImageSpec config;
  config.attribute("oiio:UnassociatedAlpha", 1);  // colour as stored, as starcal reads it
  auto input = OIIO::ImageInput::open(path, &config);
  ASSERT_TRUE(input) << path;
  const OIIO::ImageSpec spec = input->spec();
  const int colour = std::min(spec.nchannels, 3);
  std::vector<float> samples(static_cast<std::size_t>(spec.width) * spec.height * colour);
  ASSERT_TRUE(input->read_image(0, 0, 0, colour, OIIO::TypeDesc::FLOAT, samples.data()));
  const bool integer = spec.format.basetype != OIIO::TypeDesc::FLOAT;
  const double scale = integer ? std::ldexp(1.0, static_cast<int>(spec.format.size() * 8)) - 1.0 : 1.0;
  const LoadedImage loaded = loadImage(path);
  ASSERT_EQ(loaded.image.width, spec.width);
  ASSERT_EQ(loaded.image.height, spec.height);
  EXPECT_EQ(loaded.channels, spec.nchannels);
  EXPECT_EQ(loaded.bits, static_cast<int>(spec.format.size() * 8));
  for (std::size_t i = 0; i < loaded.image.pixels.size(); ++i) {
    const float* px = &samples[i * colour];
    const double value = colour == 3 ? 0.2126 * px[0] + 0.7152 * px[1] + 0.0722 * px[2] : px[0];
    // Integer grey files hold counts: OpenImageIO's float of them times (2^bits - 1) rounds to them.
    const float expected = static_cast<float>(colour == 3 || !integer ? value * scale : std::round(value * scale));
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

// The real cameras' PNG frames (8-bit RGB), when the real frames at hand include PNG (the shared
// set beside the checkout does; the frames in assets/real-frames are JPEG).
// A real camera's colour photograph as PNG, written by OpenImageIO from the JPEG it was shipped as.
std::string realPhotographAsPng(const fs::path& jpeg) {
  auto input = OIIO::ImageInput::open(jpeg.string());
  if (!input) return "";
  const OIIO::ImageSpec spec = input->spec();
  std::vector<std::uint8_t> pixels(static_cast<std::size_t>(spec.width) * spec.height * spec.nchannels);
  if (!input->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::UINT8, pixels.data())) return "";
  const std::string path = scratchPath(jpeg.stem().string() + ".png");
  auto output = OIIO::ImageOutput::create(path);
  if (!output || !output->open(path, OIIO::ImageSpec(spec.width, spec.height, spec.nchannels, OIIO::TypeDesc::UINT8)) ||
      !output->write_image(OIIO::TypeDesc::UINT8, pixels.data()) || !output->close()) {
    return "";
  }
  return path;
}

// The real cameras' PNG frames (8-bit RGB): those of the full set when it is there, else a shipped
// JPEG frame written as PNG, so that every clone checks real-camera pixels through both readers.
TEST(ImageIo, RealPngFramesDecodeAsOpenImageIoDecodesThem) {
  const fs::path dir = STARCAL_REAL_FRAMES_DEFAULT;
  ASSERT_TRUE(fs::is_directory(dir)) << "no real frames at " << dir;
  int checked = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() != ".png") continue;
    expectSameAsOpenImageIo(entry.path().string());
    ++checked;
  }
  if (checked == 0) {
    const std::string png = realPhotographAsPng(dir / "cedar_orion_belt.jpg");
    ASSERT_FALSE(png.empty()) << "could not write " << dir / "cedar_orion_belt.jpg" << " as PNG";
    expectSameAsOpenImageIo(png);
  }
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

// ---------------------------------------------------------------- JPEG and TIFF, decoded in core

// Random samples for a file of `spec`: integers over their whole range (given as [0, 1]),
// floats off the whole numbers and below zero too.
std::vector<float> randomSamples(const OIIO::ImageSpec& spec, unsigned seed) {
  std::mt19937 rng(seed);
  std::vector<float> values(static_cast<std::size_t>(spec.width) * spec.height * spec.nchannels);
  const bool floating = spec.format.basetype == OIIO::TypeDesc::FLOAT;
  std::uniform_real_distribution<float> uniform(floating ? -50.0f : 0.0f, floating ? 5000.0f : 1.0f);
  for (auto& v : values) v = uniform(rng);
  return values;
}

void writeWithOpenImageIo(const std::string& path, const OIIO::ImageSpec& spec, const std::vector<float>& values) {
  auto output = OIIO::ImageOutput::create(path);
  ASSERT_TRUE(output && output->open(path, spec)) << path << ": " << OIIO::geterror();
  ASSERT_TRUE(output->write_image(OIIO::TypeDesc::FLOAT, values.data())) << path << ": " << output->geterror();
  ASSERT_TRUE(output->close()) << path;
}

// 37 x 23 pixels: neither a multiple of the 16-pixel tiles nor of the strips.
TEST(ImageIo, TiffDecodesToTheSameFrameAsOpenImageIoForEveryLayoutStarcalMeets) {
  unsigned seed = 1;
  for (int channels : {1, 2, 3, 4}) {
    for (OIIO::TypeDesc type : {OIIO::TypeDesc(OIIO::TypeDesc::UINT8), OIIO::TypeDesc(OIIO::TypeDesc::UINT16),
                                OIIO::TypeDesc(OIIO::TypeDesc::FLOAT)}) {
      for (const char* compression : {"none", "lzw", "zip"}) {
        for (bool tiled : {false, true}) {
          OIIO::ImageSpec spec(37, 23, channels, type);
          spec.attribute("compression", compression);
          if (tiled) spec.tile_width = spec.tile_height = 16;
          const std::string path = scratchPath("layout_" + std::to_string(channels) + "_" + type.c_str() + "_" + compression +
                                               (tiled ? "_tiled" : "") + ".tif");
          writeWithOpenImageIo(path, spec, randomSamples(spec, seed++));
          expectSameAsOpenImageIo(path);
        }
      }
    }
  }
}

// Grey and colour, baseline and progressive, and each chroma subsampling libjpeg upsamples in
// its own way; 61 x 43 pixels, so that the last blocks are partial.
TEST(ImageIo, JpegDecodesToTheSameFrameAsOpenImageIoForGreyColourAndProgressive) {
  unsigned seed = 100;
  for (int channels : {1, 3}) {
    for (bool progressive : {false, true}) {
      for (const char* subsampling : {"4:2:0", "4:2:2", "4:4:4"}) {
        if (channels == 1 && std::string(subsampling) != "4:2:0") continue;
        OIIO::ImageSpec spec(61, 43, channels, OIIO::TypeDesc::UINT8);
        spec.attribute("jpeg:progressive", progressive ? 1 : 0);
        spec.attribute("jpeg:subsampling", subsampling);
        std::string name =
            "jpeg_" + std::to_string(channels) + (progressive ? "_progressive_" : "_baseline_") + subsampling + ".jpg";
        std::replace(name.begin(), name.end(), ':', '-');
        const std::string path = scratchPath(name);
        writeWithOpenImageIo(path, spec, randomSamples(spec, seed++));
        expectSameAsOpenImageIo(path);
      }
    }
  }
}

// The real cameras' JPEG frames (8-bit grey and colour): the shared set beside the checkout, or
// the frames in assets/real-frames.
TEST(ImageIo, RealJpegFramesDecodeAsOpenImageIoDecodesThem) {
  const fs::path dir = STARCAL_REAL_FRAMES_DEFAULT;
  if (!fs::is_directory(dir)) GTEST_SKIP() << "no real frames at " << dir;
  int checked = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() != ".jpg") continue;
    expectSameAsOpenImageIo(entry.path().string());
    ++checked;
  }
  if (checked == 0) GTEST_SKIP() << "no real JPEG frames in " << dir;
}

std::string colourJpeg(const std::string& name) {
  OIIO::ImageSpec spec(64, 48, 3, OIIO::TypeDesc::UINT8);
  const std::string path = scratchPath(name);
  writeWithOpenImageIo(path, spec, randomSamples(spec, 7));
  return path;
}

// `whole` cut to `bytes`, as a new file.
std::string cutCopy(const std::string& whole, std::uintmax_t bytes, const std::string& name) {
  const std::string path = scratchPath(name);
  fs::copy_file(whole, path, fs::copy_options::overwrite_existing);
  fs::resize_file(path, bytes);
  return path;
}

void expectRefusedAsTruncated(const std::string& path) {
  try {
    loadImage(path);
    ADD_FAILURE() << "a truncated file was read: " << path;
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()).rfind(path + ": truncated or corrupt image (", 0), 0u) << e.what();
  }
}

// libjpeg only warns at a JPEG that ends early, and libtiff leaves missing strips black; core's
// readers refuse both, naming the file, and say what libjpeg or libtiff found.
TEST(ImageIo, TruncatedJpegAndTiffAreRefusedWithTheFileNamed) {
  const std::string jpeg = colourJpeg("whole.jpg");
  EXPECT_EQ(loadImage(jpeg).image.width, 64);
  const std::uintmax_t jpeg_size = fs::file_size(jpeg);
  expectRefusedAsTruncated(cutCopy(jpeg, jpeg_size / 2, "half.jpg"));
  expectRefusedAsTruncated(cutCopy(jpeg, jpeg_size - 2, "no_end_marker.jpg"));
  expectRefusedAsTruncated(cutCopy(jpeg, 200, "header_only.jpg"));
  std::vector<std::uint16_t> counts(256 * 192);
  std::mt19937 rng(13);
  for (auto& count : counts) count = static_cast<std::uint16_t>(rng());
  const std::string tiff = scratchPath("whole.tif");
  writeImage16(tiff, 256, 192, counts);
  EXPECT_EQ(loadImage(tiff).counts.pixels, counts);
  expectSameAsOpenImageIo(tiff);  // starcal's TIFF, written by libtiff, reads the same in OpenImageIO
  expectRefusedAsTruncated(cutCopy(tiff, fs::file_size(tiff) / 2, "half.tif"));
  OIIO::ImageSpec spec(256, 192, 1, OIIO::TypeDesc::UINT16);
  spec.attribute("compression", "lzw");
  const std::string lzw = scratchPath("whole_lzw.tif");
  writeWithOpenImageIo(lzw, spec, randomSamples(spec, 17));
  expectRefusedAsTruncated(cutCopy(lzw, fs::file_size(lzw) * 3 / 4, "most_lzw.tif"));
}

std::string writeBytes(const std::string& name, const std::string& bytes) {
  const std::string path = scratchPath(name);
  std::ofstream(path, std::ios::binary) << bytes;
  return path;
}

void expectTooLarge(const std::string& path) {
  try {
    loadImage(path);
    ADD_FAILURE() << "a 60000 x 60000 header was accepted: " << path;
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              path + ": image of 60000x60000 pixels is larger than starcal accepts (50000 px a side, 400 Mpx)");
  }
}

// Headers that claim 60000 x 60000 pixels and hold none are refused before anything is allocated.
TEST(ImageIo, JpegAndTiffHeadersClaimingAHugeImageAreRefusedBeforeDecoding) {
  // Start of image, a baseline frame header (8 bits, 60000 x 60000, one component), start of scan.
  const std::string jpeg("\xFF\xD8"
                         "\xFF\xC0\x00\x0B\x08\xEA\x60\xEA\x60\x01\x01\x11\x00"
                         "\xFF\xDA\x00\x08\x01\x01\x00\x00\x3F\x00"
                         "\x00\x00\xFF\xD9",
                         29);
  expectTooLarge(writeBytes("huge.jpg", jpeg));
  // Little-endian TIFF, one directory: 8-bit grey, 60000 x 60000, one strip of 3.6 GB.
  auto le16 = [](unsigned v) { return std::string{char(v & 0xFF), char(v >> 8)}; };
  auto le32 = [&](unsigned long v) { return le16(v & 0xFFFF) + le16(v >> 16); };
  auto entry = [&](unsigned tag, unsigned type, unsigned long value) {
    return le16(tag) + le16(type) + le32(1) + (type == 3 ? le16(value) + le16(0) : le32(value));
  };
  const std::string tiff = std::string("II*\0", 4) + le32(8) + le16(8) + entry(256, 4, 60000) + entry(257, 4, 60000) +
                           entry(258, 3, 8) + entry(259, 3, 1) + entry(262, 3, 1) + entry(273, 4, 122) +
                           entry(278, 4, 60000) + entry(279, 4, 3600000000UL) + le32(0) + std::string(16, '\0');
  expectTooLarge(writeBytes("huge.tif", tiff));
}

// Reads a PNG, a TIFF and a JPEG, says on stderr whether their pixels came right and whether
// the plugin was loaded, and ends the process.
[[noreturn]] void readEachFormatAndSayWhetherThePluginLoaded() {
  const std::string png = scratchPath("no_plugin.png");
  const std::string tiff = scratchPath("no_plugin.tif");
  writeImage16(png, 4, 3, kCounts);
  writeImage16(tiff, 4, 3, kCounts);
  const bool right = loadImage(png).counts.pixels == kCounts && loadImage(tiff).counts.pixels == kCounts &&
                     loadImage(colourJpeg("no_plugin.jpg")).image.width == 64;
  std::fprintf(stderr, "pixels %s, plugin %s\n", right ? "right" : "wrong", imagePluginLoaded() ? "loaded" : "not loaded");
  std::exit(0);
}

// A one-shot `starcal detect x.jpg` must not load OpenImageIO's 250 libraries. Run in a fresh
// process of its own ("threadsafe" death test), so that no earlier test has loaded the plugin.
TEST(ImageIo, ReadingPngJpegAndTiffNeverLoadsThePlugin) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_EXIT(readEachFormatAndSayWhetherThePluginLoaded(), ::testing::ExitedWithCode(0), "pixels right, plugin not loaded");
}

}  // namespace
}  // namespace starcal
