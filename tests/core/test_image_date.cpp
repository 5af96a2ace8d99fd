// The date a frame was taken, from files built here byte by byte (EXIF in JPEG both byte orders,
// TIFF, FITS), hostile variants that must find nothing without reading out of bounds, and the
// real frames, which must not crash the reader.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include "scratch_folder.hpp"
#include "starcal/image_date.hpp"

namespace starcal {
namespace {

namespace fs = std::filesystem;

// A string literal's bytes, NULs included, without counting them by hand.
template <std::size_t N>
std::string raw(const char (&text)[N]) {
  return std::string(text, N - 1);
}

std::string writeFile(const std::string& name, const std::string& bytes) {
  static const testing_support::ScratchFolder folder("starcal_image_date");
  const std::string path = (folder.path() / name).string();
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  return path;
}

// ---- Building TIFF structures, EXIF segments and JPEGs ------------------------------------------

constexpr std::uint16_t kAscii = 2;
constexpr std::uint16_t kShort = 3;

struct Tag {
  std::uint16_t tag;
  std::string text;  // written with its NUL
  std::uint16_t type = kAscii;
};

void put(std::string& out, std::size_t at, std::uint32_t value, int width, bool little) {
  for (int i = 0; i < width; ++i) {
    const int shift = 8 * (little ? i : width - 1 - i);
    out[at + i] = static_cast<char>((value >> shift) & 0xFF);
  }
}

void append(std::string& out, std::uint32_t value, int width, bool little) {
  out.append(width, '\0');
  put(out, out.size() - width, value, width, little);
}

// Where the builder put things, for the tests that then corrupt them.
struct Tiff {
  std::string bytes;
  bool little = true;
  std::size_t ifd0 = 8;
  std::size_t exif_ifd = 0;                                  // 0: none
  std::size_t exifPointerEntry() const { return ifd0 + 2; }  // the ExifIFD entry comes first
};

// Header, IFD0 (with an ExifIFD pointer when `exif` has tags), the Exif IFD, then the values.
Tiff buildTiff(bool little, const std::vector<Tag>& ifd0, const std::vector<Tag>& exif) {
  Tiff tiff;
  tiff.little = little;
  const std::size_t ifd0_entries = ifd0.size() + (exif.empty() ? 0 : 1);
  const auto ifdBytes = [](std::size_t entries) { return 2 + 12 * entries + 4; };
  tiff.exif_ifd = exif.empty() ? 0 : tiff.ifd0 + ifdBytes(ifd0_entries);
  std::size_t data =
      tiff.ifd0 + ifdBytes(ifd0_entries) + (exif.empty() ? 0 : ifdBytes(exif.size()));
  std::string values;
  std::string& out = tiff.bytes;
  out = little ? raw("II*\0") : raw("MM\0*");
  append(out, static_cast<std::uint32_t>(tiff.ifd0), 4, little);
  const auto writeIfd = [&](const std::vector<Tag>& tags, bool with_pointer) {
    append(out, static_cast<std::uint32_t>(tags.size() + (with_pointer ? 1 : 0)), 2, little);
    if (with_pointer) {
      append(out, 0x8769, 2, little);
      append(out, 4, 2, little);  // LONG
      append(out, 1, 4, little);
      append(out, static_cast<std::uint32_t>(tiff.exif_ifd), 4, little);
    }
    for (const Tag& tag : tags) {
      const std::string value = tag.text + '\0';
      append(out, tag.tag, 2, little);
      append(out, tag.type, 2, little);
      append(out, static_cast<std::uint32_t>(value.size()), 4, little);
      if (value.size() <= 4) {
        out += value + std::string(4 - value.size(), '\0');
      } else {
        append(out, static_cast<std::uint32_t>(data + values.size()), 4, little);
        values += value;
      }
    }
    append(out, 0, 4, little);  // no next IFD
  };
  writeIfd(ifd0, !exif.empty());
  if (!exif.empty()) writeIfd(exif, false);
  out += values;
  return tiff;
}

std::string app1(const std::string& tiff_bytes) {
  const std::string payload = raw("Exif\0\0") + tiff_bytes;
  std::string segment = "\xFF\xE1";
  append(segment, static_cast<std::uint32_t>(payload.size() + 2), 2, false);
  return segment + payload;
}

// SOI, a JFIF APP0 as cameras and editors write it, the EXIF APP1, then a token scan and EOI.
std::string jpegWith(const std::string& segments) {
  const std::string jfif = raw("\xFF\xE0\x00\x10JFIF\x00\x01\x01\x00\x00\x01\x00\x01\x00\x00");
  return std::string("\xFF\xD8") + jfif + segments + raw("\xFF\xDA\x00\x02\x12\x34\xFF\xD9");
}

const std::string kOriginal = "2023:01:01 21:03:44";
const std::string kDigitized = "2023:01:01 21:03:45";
const std::string kModified = "2024:06:30 10:00:00";

Tiff exifTiff(bool little) {
  return buildTiff(little, {{0x0132, kModified}}, {{0x9003, kOriginal}, {0x9004, kDigitized}});
}

// ---- julianYear ---------------------------------------------------------------------------------

TEST(JulianYear, J2000IsExactAndKnownDatesAgree) {
  EXPECT_EQ(julianYear(2000, 1, 1, 12, 0, 0), 2000.0);
  EXPECT_NEAR(julianYear(2026, 7, 2, 0, 0, 0), 2026.5, 0.01);
  // Expected values from Python's datetime (days since 2000-01-01 12:00 / 365.25 + 2000).
  EXPECT_NEAR(julianYear(2026, 7, 2, 0, 0, 0), 2026.498288843258, 1e-9);
  EXPECT_NEAR(julianYear(2024, 2, 29, 6, 30, 0), 2024.1609057723022, 1e-9);
  EXPECT_NEAR(julianYear(1900, 1, 1, 12, 0, 0), 1900.002737850787, 1e-9);
  // Meeus, Astronomical Algorithms, example 7.a: 1987 January 27.0 = JD 2446822.5.
  EXPECT_NEAR(julianYear(1987, 1, 27, 0, 0, 0), 2000.0 + (2446822.5 - 2451545.0) / 365.25, 1e-12);
  // A day is 1/365.25 of a Julian year (to the spacing of doubles near 2000, 2.3e-13).
  EXPECT_NEAR(julianYear(2000, 1, 2, 12, 0, 0) - 2000.0, 1.0 / 365.25, 1e-12);
}

// ---- EXIF in JPEG -------------------------------------------------------------------------------

TEST(ImageDate, JpegExifDateTimeOriginalInBothByteOrders) {
  for (const bool little : {true, false}) {
    SCOPED_TRACE(little ? "II" : "MM");
    const auto date =
        imageDate(writeFile(little ? "ii.jpg" : "mm.jpg", jpegWith(app1(exifTiff(little).bytes))));
    ASSERT_TRUE(date);
    EXPECT_EQ(date->source, "EXIF DateTimeOriginal 2023:01:01 21:03:44");
    EXPECT_NEAR(date->julian_year, 2023.0017182548736, 1e-9);
  }
}

TEST(ImageDate, JpegFallsBackToDateTimeDigitizedThenToIfd0DateTime) {
  const Tiff digitized = buildTiff(false, {{0x0132, kModified}}, {{0x9004, kDigitized}});
  const auto from_digitized =
      imageDate(writeFile("digitized.jpg", jpegWith(app1(digitized.bytes))));
  ASSERT_TRUE(from_digitized);
  EXPECT_EQ(from_digitized->source, "EXIF DateTimeDigitized 2023:01:01 21:03:45");

  const Tiff only_ifd0 = buildTiff(true, {{0x010F, "Maker"}, {0x0132, kModified}}, {});
  const auto from_ifd0 = imageDate(writeFile("ifd0.jpg", jpegWith(app1(only_ifd0.bytes))));
  ASSERT_TRUE(from_ifd0);
  EXPECT_EQ(from_ifd0->source, "EXIF DateTime 2024:06:30 10:00:00");
  EXPECT_NEAR(from_ifd0->julian_year, julianYear(2024, 6, 30, 10, 0, 0), 0.0);
}

TEST(ImageDate, JpegExifAfterOtherSegmentsAndFillBytesIsFound) {
  const std::string xmp = raw("\xFF\xE1\x00\x0Ahttp://n");  // an APP1 that is not EXIF
  const std::string comment = raw("\xFF\xFE\x00\x05hi!");
  const auto date = imageDate(
      writeFile("later.jpg", jpegWith(xmp + comment + "\xFF\xFF" + app1(exifTiff(true).bytes))));
  ASSERT_TRUE(date);
  EXPECT_EQ(date->source, "EXIF DateTimeOriginal 2023:01:01 21:03:44");
}

TEST(ImageDate, JpegWithoutExifOrWithoutDateHasNone) {
  EXPECT_FALSE(imageDate(writeFile("plain.jpg", jpegWith(""))));
  const Tiff no_date = buildTiff(true, {{0x010F, "Maker"}}, {{0x9000 + 0x0286, "x"}});
  EXPECT_FALSE(imageDate(writeFile("nodate.jpg", jpegWith(app1(no_date.bytes)))));
  // EXIF after the scan data is not EXIF: the walk ends at SOS.
  const std::string after_scan = jpegWith("") + app1(exifTiff(true).bytes);
  EXPECT_FALSE(imageDate(writeFile("afterscan.jpg", after_scan)));
}

TEST(ImageDate, MalformedDatesGiveNone) {
  const std::vector<std::string> bad = {
      "2023:13:01 21:03:44",   // month 13
      "2023:02:29 21:03:44",   // not a leap year
      "2023:01:01 24:00:00",   // hour 24
      "2023:01:01 21:60:00",   // minute 60
      "2023-01-01 21:03:44",   // FITS separators in EXIF
      "2023:01:01 21:03",      // too short
      "2023:01:01 21:03:44 ",  // too long
      "    :  :     :  :  ",   // blank, as the EXIF standard says to write an unknown date
      "0000:00:00 00:00:00",   // what cameras without a set clock write
      "1899:12:31 23:59:59",   // before 1900
      "2201:01:01 00:00:00",   // after 2200
      "abc",                   // short enough to sit in the entry itself
      ""};
  int n = 0;
  for (const std::string& text : bad) {
    SCOPED_TRACE("'" + text + "'");
    const Tiff tiff = buildTiff(true, {}, {{0x9003, text}});
    EXPECT_FALSE(
        imageDate(writeFile("bad" + std::to_string(n++) + ".jpg", jpegWith(app1(tiff.bytes)))));
  }
  // The extremes of the range are dates, as is a leap day and a leap second.
  for (const char* text : {"1900:01:01 00:00:00", "2200:12:31 23:59:59", "2024:02:29 06:30:00",
                           "2016:12:31 23:59:60"}) {
    SCOPED_TRACE(text);
    const Tiff tiff = buildTiff(true, {}, {{0x9003, text}});
    EXPECT_TRUE(
        imageDate(writeFile("good" + std::to_string(n++) + ".jpg", jpegWith(app1(tiff.bytes)))));
  }
}

// A DateTimeOriginal that is there but blank means the camera did not know the time; a later
// DateTime is then an edit's date and must not stand for the exposure.
TEST(ImageDate, APresentButBlankDateTimeOriginalIsNotReplacedByDateTime) {
  const Tiff tiff = buildTiff(true, {{0x0132, kModified}}, {{0x9003, "    :  :     :  :  "}});
  EXPECT_FALSE(imageDate(writeFile("blank_original.jpg", jpegWith(app1(tiff.bytes)))));
}

TEST(ImageDate, ADateOfAnotherTypeThanAsciiIsNotRead) {
  const Tiff tiff = buildTiff(false, {}, {{0x9003, kOriginal, kShort}});
  EXPECT_FALSE(imageDate(writeFile("short_type.jpg", jpegWith(app1(tiff.bytes)))));
}

// ---- Truncated and hostile EXIF -----------------------------------------------------------------

std::optional<ImageDate> dateOfExif(const std::string& name, const std::string& tiff_bytes) {
  return imageDate(writeFile(name, jpegWith(app1(tiff_bytes))));
}

TEST(ImageDate, OffsetsPastTheEndGiveNone) {
  for (const bool little : {true, false}) {
    SCOPED_TRACE(little ? "II" : "MM");
    const Tiff good = exifTiff(little);
    ASSERT_TRUE(dateOfExif("good.jpg", good.bytes));
    const std::size_t original_value =
        good.exif_ifd + 2 + 8;  // DateTimeOriginal is the first Exif entry

    for (const std::uint32_t offset :
         {0xFFFFFFF0u, 0xFFFFFFFFu, static_cast<std::uint32_t>(good.bytes.size() - 10)}) {
      std::string bytes = good.bytes;
      put(bytes, original_value, offset, 4, little);
      EXPECT_FALSE(dateOfExif("value.jpg", bytes)) << "DateTimeOriginal at " << offset;
    }
    std::string huge_count = good.bytes;
    put(huge_count, good.exif_ifd + 2 + 4, 0xFFFFFFFFu, 4, little);
    EXPECT_FALSE(dateOfExif("count.jpg", huge_count));

    std::string exif_pointer = good.bytes;
    put(exif_pointer, good.exifPointerEntry() + 8, 0xFFFFFFF0u, 4, little);
    EXPECT_FALSE(dateOfExif("pointer.jpg", exif_pointer))
        << "an Exif IFD out of reach ends the search";

    std::string ifd0 = good.bytes;
    put(ifd0, 4, static_cast<std::uint32_t>(good.bytes.size()), 4, little);
    EXPECT_FALSE(dateOfExif("ifd0.jpg", ifd0));

    std::string entries = good.bytes;
    put(entries, good.exif_ifd, 0xFFFF, 2, little);
    EXPECT_FALSE(dateOfExif("entries.jpg", entries));

    // An Exif IFD pointing back at IFD0 must not loop: IFD0 has no DateTimeOriginal, so its
    // DateTime is found.
    std::string cycle = good.bytes;
    put(cycle, good.exifPointerEntry() + 8, static_cast<std::uint32_t>(good.ifd0), 4, little);
    const auto date = dateOfExif("cycle.jpg", cycle);
    ASSERT_TRUE(date);
    EXPECT_EQ(date->source, "EXIF DateTime 2024:06:30 10:00:00");
  }
}

TEST(ImageDate, AnExifSegmentLongerThanTheFileGivesNone) {
  const Tiff tiff = exifTiff(true);
  const std::string segment = app1(tiff.bytes);
  const std::string head = std::string("\xFF\xD8") + segment;
  // Cut everywhere inside the segment: its length then claims more than the file holds.
  for (std::size_t size = 0; size < head.size(); ++size) {
    EXPECT_FALSE(imageDate(writeFile("cut.jpg", head.substr(0, size)))) << size << " bytes";
  }
  EXPECT_TRUE(imageDate(writeFile("cut.jpg", head)));  // the whole segment, even without a scan
  std::string too_long = jpegWith(segment);
  put(too_long, 2 + 18 + 2, 0xFFFF, 2, false);
  EXPECT_FALSE(imageDate(writeFile("too_long.jpg", too_long)));
}

// Random damage anywhere in the EXIF: whatever the reader answers, AddressSanitizer and
// UBSan (the standalone build) see no read out of bounds.
TEST(ImageDate, RandomlyDamagedExifNeverReadsOutOfBounds) {
  std::mt19937 random(20240630);
  for (const bool little : {true, false}) {
    const std::string good = exifTiff(little).bytes;
    for (int trial = 0; trial < 400; ++trial) {
      std::string bytes = good;
      const int flips = 1 + static_cast<int>(random() % 4);
      for (int i = 0; i < flips; ++i)
        bytes[random() % bytes.size()] = static_cast<char>(random() & 0xFF);
      if (random() % 3 == 0) bytes.resize(random() % bytes.size());
      const auto date = dateOfExif("damaged.jpg", bytes);
      if (date) {
        EXPECT_GE(date->julian_year, 1900.0);
      }
    }
  }
}

// ---- TIFF ---------------------------------------------------------------------------------------

TEST(ImageDate, TiffFileDateTimeAndExifIfd) {
  const Tiff plain = buildTiff(true, {{0x0100, "w"}, {0x0132, kModified}}, {});
  const auto date = imageDate(writeFile("plain.tif", plain.bytes));
  ASSERT_TRUE(date);
  EXPECT_EQ(date->source, "TIFF DateTime 2024:06:30 10:00:00");

  const auto original = imageDate(writeFile("exif.tif", exifTiff(false).bytes));
  ASSERT_TRUE(original);
  EXPECT_EQ(original->source, "TIFF DateTimeOriginal 2023:01:01 21:03:44");

  EXPECT_FALSE(imageDate(writeFile("nodate.tif", buildTiff(false, {{0x0100, "w"}}, {}).bytes)));
  EXPECT_FALSE(imageDate(writeFile("header.tif", raw("II*\0"))));
}

// ---- FITS ---------------------------------------------------------------------------------------

std::string fitsHeader(const std::vector<std::string>& cards) {
  std::string header;
  for (const std::string& card : cards)
    header += card.substr(0, 80) + std::string(80 - std::min<std::size_t>(card.size(), 80), ' ');
  header += "END" + std::string(77, ' ');
  header.append((2880 - header.size() % 2880) % 2880, ' ');
  return header;
}

std::string fitsWith(const std::string& date_card) {
  return fitsHeader({"SIMPLE  =                    T / conforms to FITS",
                     "BITPIX  =                   16", "NAXIS   =                    0",
                     "DATE    = '2024-01-15T08:00:00' / file written", date_card});
}

TEST(ImageDate, FitsDateObsWithAndWithoutFractionAndDateAlone) {
  const auto fraction =
      imageDate(writeFile("frac.fits", fitsWith("DATE-OBS= '2019-05-08T03:12:45.5' / start")));
  ASSERT_TRUE(fraction);
  EXPECT_EQ(fraction->source, "FITS DATE-OBS 2019-05-08T03:12:45.5");
  EXPECT_NEAR(fraction->julian_year, 2019.3473890758487, 1e-9);

  const auto whole =
      imageDate(writeFile("whole.fits", fitsWith("DATE-OBS= '2019-05-08T03:12:45'")));
  ASSERT_TRUE(whole);
  EXPECT_EQ(whole->source, "FITS DATE-OBS 2019-05-08T03:12:45");
  EXPECT_NEAR(whole->julian_year, 2019.3473890600046, 1e-9);

  // Trailing blanks inside the quotes are not significant in FITS.
  const auto day = imageDate(writeFile("day.fits", fitsWith("DATE-OBS= '2019-05-08  '")));
  ASSERT_TRUE(day);
  EXPECT_EQ(day->source, "FITS DATE-OBS 2019-05-08");
  EXPECT_NEAR(day->julian_year, 2019.347022587269, 1e-9);
}

TEST(ImageDate, FitsWithoutAGoodDateObsHasNone) {
  // DATE is when the file was written, not the exposure: it is not a fallback.
  EXPECT_FALSE(imageDate(writeFile("date_only.fits", fitsWith("COMMENT no exposure date"))));
  for (const char* card :
       {"DATE-OBS= '2019-02-30T03:12:45'", "DATE-OBS= '2019-05-08T03:12'",
        "DATE-OBS= '2019-05-08T03:12:45.'", "DATE-OBS= '2019-05-08T03:12:45.5x'",
        "DATE-OBS= '08/05/19'", "DATE-OBS= 2019", "DATE-OBS= '2019-05-08",
        "DATE-OBS= '2019-05-08''T'", "DATE-OBS  '2019-05-08'", "DATE-OBS= ' 2019-05-08'"}) {
    SCOPED_TRACE(card);
    EXPECT_FALSE(imageDate(writeFile("bad.fits", fitsWith(card))));
  }
  // A DATE-OBS after END belongs to no header.
  std::string after_end = fitsWith("COMMENT x");
  after_end.replace(after_end.find("END "), 80,
                    "END" + std::string(77, ' ') + "DATE-OBS= '2019-05-08'");
  after_end.resize(2880, ' ');
  EXPECT_FALSE(imageDate(writeFile("after_end.fits", after_end)));
}

// ---- Neither
// -------------------------------------------------------------------------------------

TEST(ImageDate, OtherFilesAndUnreadablePathsHaveNone) {
  const std::string png = raw(
      "\x89PNG\r\n\x1A\n\x00\x00\x00\x0DIHDR\x00\x00\x00\x01\x00\x00\x00\x01\x08\x00\x00\x00\x00");
  EXPECT_FALSE(imageDate(writeFile("frame.png", png + kOriginal)));
  EXPECT_FALSE(imageDate(writeFile("empty.jpg", "")));
  EXPECT_FALSE(imageDate(writeFile("soi.jpg", "\xFF\xD8")));
  EXPECT_FALSE(imageDate(writeFile("text.txt", "DateTimeOriginal " + kOriginal)));
  const std::string missing =
      (fs::temp_directory_path() / "starcal_image_date_no_such_file.jpg").string();
  EXPECT_FALSE(imageDate(missing));
  EXPECT_FALSE(imageDate(fs::temp_directory_path().string()));  // a folder
}

// ---- Real frames --------------------------------------------------------------------------------

std::string realFramesDir() {
  if (const char* dir = std::getenv("STARCAL_REAL_FRAMES")) return dir;
#ifdef STARCAL_REAL_FRAMES_DEFAULT
  return STARCAL_REAL_FRAMES_DEFAULT;
#else
  return "../shared/real-frames";
#endif
}

// Only that nothing crashes and any date is in range: the dates themselves (none, when this was
// written) were not checked with an independent reader.
TEST(ImageDate, RealFramesDoNotCrashTheReader) {
  const fs::path dir = realFramesDir();
  if (!fs::is_directory(dir)) GTEST_SKIP() << "no real frames at " << dir;
  int read = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::string extension = entry.path().extension().string();
    if (extension != ".jpg" && extension != ".png" && extension != ".tif" && extension != ".fits")
      continue;
    const auto date = imageDate(entry.path().string());
    std::cout << "  " << entry.path().filename().string() << ": "
              << (date ? date->source + " (" + std::to_string(date->julian_year) + ")" : "no date")
              << "\n";
    if (date) {
      EXPECT_GE(date->julian_year, 1900.0);
      EXPECT_LE(date->julian_year, 2201.0);
    }
    ++read;
  }
  EXPECT_GT(read, 0);
}

}  // namespace
}  // namespace starcal
