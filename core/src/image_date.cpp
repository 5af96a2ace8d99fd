// When a frame was taken, from the file's own header and nothing but the standard library: EXIF
// (a JPEG's APP1 segment, or a TIFF file's own IFDs) and FITS DATE-OBS. Every offset and count in
// these headers comes from the file, so every read is checked against the bytes actually read: a
// truncated or hostile file finds no date, it never reads outside them.
#include "starcal/image_date.hpp"

#include <cstddef>
#include <cstdio>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string_view>
#include <utility>
#include <vector>

namespace starcal {
namespace {

// EXIF comes before the image data (an APP1 segment holds at most 64 kB) and a FITS primary
// header is a few 2880-byte blocks: the first 256 kB hold both without reading a large frame.
constexpr std::size_t kHeaderBytes = 256 * 1024;
// Outside these years a date is a wrong clock or a corrupt field, not an epoch to move stars to.
constexpr int kFirstYear = 1900;
constexpr int kLastYear = 2200;

// The first kHeaderBytes of the file; empty when it cannot be read.
std::vector<unsigned char> readHeader(const std::string& path) {
  std::error_code error;
  // Only a regular file: opening a FIFO waits for a writer, and a device may never end.
  if (!std::filesystem::is_regular_file(path, error)) return {};
  std::ifstream in(path, std::ios::binary);
  std::vector<unsigned char> bytes(kHeaderBytes);
  in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  bytes.resize(static_cast<std::size_t>(in.gcount()));  // 0 when the file did not open
  return bytes;
}

// A view of bytes whose every read is bounds-checked.
class Bytes {
 public:
  Bytes() = default;
  Bytes(const unsigned char* data, std::size_t size) : data_(data), size_(size) {}

  // Written so that a huge offset or count cannot overflow into a small one.
  bool fits(std::size_t offset, std::size_t count) const {
    return offset <= size_ && count <= size_ - offset;
  }
  // The `count` bytes at `offset`; call only after fits(offset, count).
  Bytes window(std::size_t offset, std::size_t count) const { return Bytes(data_ + offset, count); }
  // Everything from `offset` on; empty past the end.
  Bytes from(std::size_t offset) const {
    return offset <= size_ ? Bytes(data_ + offset, size_ - offset) : Bytes();
  }
  std::string_view text() const { return {reinterpret_cast<const char*>(data_), size_}; }
  bool startsWith(std::string_view prefix) const {
    return text().substr(0, prefix.size()) == prefix;
  }

  // The unsigned integer of `width` (at most 4) bytes at `offset`; nothing past the end.
  std::optional<std::uint32_t> number(std::size_t offset, std::size_t width,
                                      bool little_endian) const {
    if (!fits(offset, width)) return std::nullopt;
    std::uint32_t value = 0;
    for (std::size_t i = 0; i < width; ++i) {
      value = (value << 8) | data_[little_endian ? offset + width - 1 - i : offset + i];
    }
    return value;
  }

 private:
  const unsigned char* data_ = nullptr;
  std::size_t size_ = 0;
};

// ---- Calendar dates ----------------------------------------------------------------------------

struct CalendarTime {
  int year = 0, month = 0, day = 0, hour = 0, minute = 0;
  double second = 0.0;
};

bool isLeapYear(int year) { return (year % 4 == 0 && year % 100 != 0) || year % 400 == 0; }

int daysInMonth(int year, int month) {
  constexpr int kDays[12] = {31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31};
  return month == 2 && isLeapYear(year) ? 29 : kDays[month - 1];
}

// Month 13 or 30 February is a corrupt field, and the zeros or blanks a camera writes when its
// clock was never set fail here too. A second up to 60.999 is a leap second.
bool isValid(const CalendarTime& t) {
  return t.year >= kFirstYear && t.year <= kLastYear && t.month >= 1 && t.month <= 12 &&
         t.day >= 1 && t.day <= daysInMonth(t.year, t.month) && t.hour <= 23 && t.minute <= 59 &&
         t.second < 61.0;
}

// Whether `text` has the shape of `pattern`: 'd' stands for one decimal digit, anything else for
// itself. Checking the shape first lets the fields be read at fixed positions.
bool hasShape(std::string_view text, std::string_view pattern) {
  if (text.size() != pattern.size()) return false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const bool digit = text[i] >= '0' && text[i] <= '9';
    if (pattern[i] == 'd' ? !digit : text[i] != pattern[i]) return false;
  }
  return true;
}

// The number in text[offset, offset + count), digits that hasShape() has checked.
int digitsAt(std::string_view text, std::size_t offset, std::size_t count) {
  int value = 0;
  for (const char c : text.substr(offset, count)) value = value * 10 + (c - '0');
  return value;
}

// EXIF "YYYY:MM:DD HH:MM:SS" and FITS "YYYY-MM-DDThh:mm:ss" keep their fields at the same
// positions; a text of 10 characters is a date alone (midnight).
CalendarTime calendarFields(std::string_view text) {
  CalendarTime time;
  time.year = digitsAt(text, 0, 4);
  time.month = digitsAt(text, 5, 2);
  time.day = digitsAt(text, 8, 2);
  if (text.size() >= 19) {
    time.hour = digitsAt(text, 11, 2);
    time.minute = digitsAt(text, 14, 2);
    time.second = digitsAt(text, 17, 2);
  }
  return time;
}

std::optional<ImageDate> dated(const CalendarTime& t, std::string source) {
  if (!isValid(t)) return std::nullopt;
  char iso[64];
  std::snprintf(iso, sizeof iso, "%04d-%02d-%02dT%02d:%02d:%02d", t.year, t.month, t.day, t.hour, t.minute,
                static_cast<int>(t.second));
  return ImageDate{julianYear(t.year, t.month, t.day, t.hour, t.minute, t.second), std::move(source), iso};
}

// ---- EXIF and TIFF -----------------------------------------------------------------------------

// Tags and types of TIFF 6.0 and EXIF 2.3.
constexpr std::uint16_t kTagDateTime = 0x0132;
constexpr std::uint16_t kTagExifIfd = 0x8769;
constexpr std::uint16_t kTagDateTimeOriginal = 0x9003;
constexpr std::uint16_t kTagDateTimeDigitized = 0x9004;
constexpr std::uint32_t kTypeAscii = 2;
constexpr std::uint32_t kTypeLong = 4;
constexpr std::uint32_t kTypeIfd = 13;
constexpr std::size_t kEntryBytes = 12;  // tag, type, count, value or offset of the value

bool isTiffHeader(Bytes bytes) {
  return bytes.startsWith(std::string_view("II*\0", 4)) ||
         bytes.startsWith(std::string_view("MM\0*", 4));
}

// A TIFF structure, a TIFF file or the body of an EXIF segment: its offsets count from its header.
class TiffView {
 public:
  explicit TiffView(Bytes bytes) : bytes_(bytes), little_endian_(bytes.startsWith("II")) {}

  std::optional<std::uint32_t> u16(std::size_t offset) const {
    return bytes_.number(offset, 2, little_endian_);
  }
  std::optional<std::uint32_t> u32(std::size_t offset) const {
    return bytes_.number(offset, 4, little_endian_);
  }
  std::optional<std::uint32_t> firstIfd() const { return u32(4); }

  // Whether the whole IFD at `ifd` (its count and entries) lies within the bytes.
  bool fits(std::size_t ifd) const {
    const auto count = u16(ifd);
    return count && bytes_.fits(ifd + 2, *count * kEntryBytes);
  }

  // The offset of `tag`'s entry in the IFD at `ifd`; nothing when it has none or does not fit.
  std::optional<std::size_t> entry(std::size_t ifd, std::uint16_t tag) const {
    if (!fits(ifd)) return std::nullopt;
    const std::uint32_t count = *u16(ifd);
    for (std::size_t i = 0; i < count; ++i) {
      const std::size_t at = ifd + 2 + i * kEntryBytes;
      if (u16(at) == tag) return at;
    }
    return std::nullopt;
  }

  // The IFD an entry points to (ExifIFD: one LONG or IFD); nothing for any other type or count.
  std::optional<std::size_t> pointer(std::size_t entry) const {
    const auto type = u16(entry + 2);
    if ((type != kTypeLong && type != kTypeIfd) || u32(entry + 4) != 1u) return std::nullopt;
    return u32(entry + 8);
  }

  // An ASCII entry's text up to its NUL (a value of 4 bytes or fewer sits in the entry itself);
  // nothing for another type or a value that does not lie within the bytes.
  std::optional<std::string_view> ascii(std::size_t entry) const {
    const auto type = u16(entry + 2);
    const auto count = u32(entry + 4);
    if (type != kTypeAscii || !count) return std::nullopt;
    std::size_t at = entry + 8;
    if (*count > 4) {
      const auto offset = u32(at);
      if (!offset) return std::nullopt;
      at = *offset;
    }
    if (!bytes_.fits(at, *count)) return std::nullopt;
    const std::string_view text = bytes_.window(at, *count).text();
    return text.substr(0, text.find('\0'));
  }

 private:
  Bytes bytes_;
  bool little_endian_;
};

// EXIF "YYYY:MM:DD HH:MM:SS" is the camera's local time; its zone (OffsetTimeOriginal, when
// written at all) is not read: half a day is 0.0014 year, nothing for proper motion.
std::optional<ImageDate> exifDate(std::string_view value, const std::string& label) {
  if (!hasShape(value, "dddd:dd:dd dd:dd:dd")) return std::nullopt;
  return dated(calendarFields(value), label + " " + std::string(value));
}

// DateTimeOriginal, else DateTimeDigitized (both in the Exif IFD), else IFD0's DateTime. The
// first of them present decides: a DateTimeOriginal present but blank says that the camera did
// not know the time, and a DateTime that software wrote later would date an edit, not the
// exposure. For the same reason an Exif IFD that does not fit (truncated) ends the search.
std::optional<ImageDate> tiffDate(Bytes bytes, const std::string& kind) {
  if (!isTiffHeader(bytes)) return std::nullopt;
  const TiffView tiff(bytes);
  const auto ifd0 = tiff.firstIfd();
  if (!ifd0 || !tiff.fits(*ifd0)) return std::nullopt;
  std::optional<std::size_t> exif_ifd;
  if (const auto entry = tiff.entry(*ifd0, kTagExifIfd)) {
    exif_ifd = tiff.pointer(*entry);
    if (!exif_ifd || !tiff.fits(*exif_ifd)) return std::nullopt;
  }
  const struct {
    std::optional<std::size_t> ifd;
    std::uint16_t tag;
    const char* name;
  } candidates[] = {{exif_ifd, kTagDateTimeOriginal, "DateTimeOriginal"},
                    {exif_ifd, kTagDateTimeDigitized, "DateTimeDigitized"},
                    {*ifd0, kTagDateTime, "DateTime"}};
  for (const auto& candidate : candidates) {
    if (!candidate.ifd) continue;
    const auto entry = tiff.entry(*candidate.ifd, candidate.tag);
    if (!entry) continue;
    const auto value = tiff.ascii(*entry);
    return value ? exifDate(*value, kind + " " + candidate.name) : std::nullopt;
  }
  return std::nullopt;
}

// ---- JPEG --------------------------------------------------------------------------------------

constexpr std::uint32_t kMarkerPrefix = 0xFF;
constexpr std::uint32_t kMarkerApp1 = 0xE1;
constexpr std::uint32_t kMarkerStartOfScan = 0xDA;
constexpr std::uint32_t kMarkerEndOfImage = 0xD9;

// Markers without a length field: TEM, RST0..RST7 and SOI.
bool isStandalone(std::uint32_t marker) {
  return marker == 0x01 || (marker >= 0xD0 && marker <= 0xD8);
}

// Walks the marker segments after SOI up to the image data, which EXIF always precedes. The first
// EXIF segment decides (the standard allows one).
std::optional<ImageDate> jpegDate(Bytes bytes) {
  std::size_t at = 2;
  while (bytes.fits(at, 2)) {
    const std::uint32_t prefix = *bytes.number(at, 1, false);
    const std::uint32_t marker = *bytes.number(at + 1, 1, false);
    if (prefix != kMarkerPrefix) return std::nullopt;  // no marker where one must be: corrupt
    if (marker == kMarkerPrefix) {                     // a fill byte before the marker
      ++at;
      continue;
    }
    if (isStandalone(marker)) {
      at += 2;
      continue;
    }
    if (marker == kMarkerStartOfScan || marker == kMarkerEndOfImage) return std::nullopt;
    const auto length = bytes.number(at + 2, 2, false);  // counts itself, not the marker
    if (!length || *length < 2 || !bytes.fits(at + 2, *length)) return std::nullopt;
    const Bytes segment = bytes.window(at + 4, *length - 2);
    if (marker == kMarkerApp1 && segment.startsWith(std::string_view("Exif\0\0", 6))) {
      return tiffDate(segment.from(6), "EXIF");
    }
    at += 2 + *length;
  }
  return std::nullopt;
}

// ---- FITS --------------------------------------------------------------------------------------

constexpr std::size_t kCardBytes = 80;

// A quoted FITS string value ("KEYWORD = 'text'   / comment") without its trailing blanks, which
// FITS says are not significant; nothing when the value is not a string.
std::optional<std::string_view> fitsString(std::string_view card) {
  if (card.substr(8, 2) != "= ") return std::nullopt;
  const std::string_view value = card.substr(10);
  const std::size_t open = value.find_first_not_of(' ');
  if (open == std::string_view::npos || value[open] != '\'') return std::nullopt;
  const std::size_t close = value.find('\'', open + 1);
  // A doubled quote ('') is a quote inside the string: never part of a date.
  if (close == std::string_view::npos || (close + 1 < value.size() && value[close + 1] == '\''))
    return std::nullopt;
  const std::string_view text = value.substr(open + 1, close - open - 1);
  const std::size_t last = text.find_last_not_of(' ');
  return text.substr(0, last == std::string_view::npos ? 0 : last + 1);
}

// "" -> 0, ".5" -> 0.5: the fraction of a second after "ss"; nothing for anything else.
std::optional<double> secondFraction(std::string_view text) {
  if (text.empty()) return 0.0;
  if (text.size() < 2 || text[0] != '.') return std::nullopt;
  double value = 0.0;
  double scale = 0.1;
  for (const char c : text.substr(1)) {
    if (c < '0' || c > '9') return std::nullopt;
    value += (c - '0') * scale;
    scale /= 10.0;
  }
  return value;
}

// 'YYYY-MM-DD' or 'YYYY-MM-DDThh:mm:ss[.sss]' (FITS 4.0, section 9.1.1). The older 'DD/MM/YY'
// form is not read. The time scale (TIMESYS, UTC by default) is not either: TT is a minute away.
std::optional<ImageDate> fitsDateValue(std::string_view value) {
  const std::string source = "FITS DATE-OBS " + std::string(value);
  if (hasShape(value, "dddd-dd-dd")) return dated(calendarFields(value), source);
  if (value.size() < 19 || !hasShape(value.substr(0, 19), "dddd-dd-ddTdd:dd:dd"))
    return std::nullopt;
  const auto fraction = secondFraction(value.substr(19));
  if (!fraction) return std::nullopt;
  CalendarTime time = calendarFields(value);
  time.second += *fraction;
  return dated(time, source);
}

// The primary header's 80-character cards up to END. DATE is deliberately not a fallback: in FITS
// it is the date the file was written, which may be years after the exposure.
std::optional<ImageDate> fitsDate(Bytes bytes) {
  for (std::size_t at = 0; bytes.fits(at, kCardBytes); at += kCardBytes) {
    const std::string_view card = bytes.window(at, kCardBytes).text();
    const std::string_view keyword = card.substr(0, 8);
    if (keyword == "END     ") return std::nullopt;
    if (keyword == "DATE-OBS") {
      const auto value = fitsString(card);
      return value ? fitsDateValue(*value) : std::nullopt;
    }
  }
  return std::nullopt;
}

}  // namespace

std::optional<ImageDate> imageDate(const std::string& path) {
  const std::vector<unsigned char> header = readHeader(path);
  const Bytes bytes(header.data(), header.size());
  if (bytes.startsWith("\xFF\xD8")) return jpegDate(bytes);
  if (isTiffHeader(bytes)) return tiffDate(bytes, "TIFF");
  if (bytes.startsWith("SIMPLE  =")) return fitsDate(bytes);
  return std::nullopt;  // PNG and every other format: no date read
}

double julianYear(int year, int month, int day, int hour, int minute, double second) {
  // The Gregorian day number (Fliegel and Van Flandern) in integers, so that J2000.0 itself,
  // 2000-01-01 12:00, comes out exactly: JD 2451545 at noon.
  const long a = (14 - month) / 12;
  const long y = year + 4800L - a;
  const long m = month + 12 * a - 3;
  const long day_number = day + (153 * m + 2) / 5 + 365 * y + y / 4 - y / 100 + y / 400 - 32045;
  const double day_fraction = ((hour - 12) * 3600.0 + minute * 60.0 + second) / 86400.0;
  return 2000.0 + (static_cast<double>(day_number - 2451545L) + day_fraction) / 365.25;
}

}  // namespace starcal
