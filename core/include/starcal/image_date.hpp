#pragma once
// When a frame was taken, from its own file: EXIF DateTimeOriginal (JPEG, TIFF), FITS DATE-OBS.
#include <optional>
#include <string>

namespace starcal {

struct ImageDate {
  // 2000.0 + (JD - 2451545.0) / 365.25 (UTC taken as TT: the difference is negligible here).
  double julian_year = 2000.0;
  // e.g. "EXIF DateTimeOriginal 2023:01:01 21:03:44", "FITS DATE-OBS 2019-05-08T03:12:45.5".
  std::string source;
  // The same time as "YYYY-MM-DDThh:mm:ss", the time scale taken as UTC: what the frame's sky
  // (sky.hpp) is computed for. EXIF gives no time zone: a camera set to local time is off by it.
  std::string utc_iso;
};

// Reads only the file's header bytes (first 256 kB at most). Nothing (nullopt) when the file has no
// such date, the date is malformed or outside years 1900..2200, or the file cannot be read: an
// absent date is not an error (the caller then assumes J2000.0 and says so).
std::optional<ImageDate> imageDate(const std::string& path);

// The Julian year of a calendar date and time (UTC): julianYear(2000, 1, 1, 12, 0, 0) == 2000.0.
double julianYear(int year, int month, int day, int hour, int minute, double second);

}  // namespace starcal
