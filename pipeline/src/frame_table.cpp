#include "starcal/frame_table.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>

#include "starcal/error.hpp"
#include "starcal/files.hpp"

namespace starcal {
namespace {

constexpr const char* kHeader =
    "index,image,status,matches,predicted_stars,centre_ra_deg,centre_dec_deg,roll_deg,pixel_scale_arcsec,residual_rms_px,"
    "wrong_matches,boresight_error_arcsec,roll_error_arcsec,focal_scale_error,mode,turn_deg,rate_deg_per_s";
constexpr std::size_t kColumns = 17;
// The table before its mode columns, still read.
constexpr const char* kHeaderWithoutModes =
    "index,image,status,matches,predicted_stars,centre_ra_deg,centre_dec_deg,roll_deg,pixel_scale_arcsec,residual_rms_px,"
    "wrong_matches,boresight_error_arcsec,roll_error_arcsec,focal_scale_error";
constexpr std::size_t kColumnsWithoutModes = 14;
// The table before its pointing columns, still read (a campaign's older shards).
constexpr const char* kHeaderWithoutPointings =
    "index,image,status,matches,wrong_matches,boresight_error_arcsec,roll_error_arcsec,focal_scale_error";
constexpr std::size_t kColumnsWithoutPointings = 8;

std::string exact(double value) {
  char text[40];
  std::snprintf(text, sizeof text, "%.17g", value);
  return text;
}

// RFC 4180 quoting: only a name with a comma, quote or line break is quoted.
std::string csvField(const std::string& text) {
  if (text.find_first_of(",\"\r\n") == std::string::npos) return text;
  std::string quoted(1, '"');
  for (char c : text) {
    quoted.push_back(c);
    if (c == '"') quoted.push_back('"');  // a quote inside is doubled
  }
  quoted.push_back('"');
  return quoted;
}

// The fields of one record starting at `at`, which is left after its line break.
std::vector<std::string> csvRecord(const std::string& text, std::size_t& at) {
  std::vector<std::string> fields(1);
  bool quoted = false;
  for (; at < text.size(); ++at) {
    const char c = text[at];
    if (quoted) {
      if (c == '"' && at + 1 < text.size() && text[at + 1] == '"') {
        fields.back() += '"';
        ++at;
      } else if (c == '"') {
        quoted = false;
      } else {
        fields.back() += c;
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      fields.emplace_back();
    } else if (c == '\n') {
      ++at;
      break;
    } else {
      fields.back() += c;
    }
  }
  return fields;
}

FrameStatus statusFromString(const std::string& text, const std::string& where) {
  for (FrameStatus status : {FrameStatus::kIdentified, FrameStatus::kNotIdentified, FrameStatus::kNotProcessed}) {
    if (text == toString(status)) return status;
  }
  throw InputError(where + ": status '" + text + "' is not identified, not identified or not processed");
}

double numberFrom(const std::string& text, const std::string& where, const char* column) {
  errno = 0;
  char* end = nullptr;
  const double value = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0' || errno == ERANGE || !std::isfinite(value)) {
    throw InputError(where + ": " + column + " '" + text + "' is not a finite number");
  }
  return value;
}

int countFrom(const std::string& text, const std::string& where, const char* column) {
  const double value = numberFrom(text, where, column);
  if (value < 0 || value > 2e9 || value != static_cast<double>(static_cast<long long>(value))) {
    throw InputError(where + ": " + column + " '" + text + "' is not a whole number");
  }
  return static_cast<int>(value);
}

// Columns 4-9 of a row with pointings.
FramePointing pointingFrom(const std::vector<std::string>& fields, const std::string& where) {
  FramePointing p;
  p.predicted_stars = countFrom(fields[4], where, "predicted_stars");
  p.centre_ra_deg = numberFrom(fields[5], where, "centre_ra_deg");
  p.centre_dec_deg = numberFrom(fields[6], where, "centre_dec_deg");
  p.roll_deg = numberFrom(fields[7], where, "roll_deg");
  p.pixel_scale_arcsec = numberFrom(fields[8], where, "pixel_scale_arcsec");
  p.residual_rms_px = numberFrom(fields[9], where, "residual_rms_px");
  return p;
}

}  // namespace

FramePointing framePointing(const Identification& id) {
  return {id.centre_ra_deg, id.centre_dec_deg, id.attitude.roll_deg, id.pixel_scale_arcsec, id.predicted_stars, id.residual_rms_px};
}

std::string toString(FrameStatus status) {
  switch (status) {
    case FrameStatus::kIdentified: return "identified";
    case FrameStatus::kNotIdentified: return "not identified";
    case FrameStatus::kNotProcessed: return "not processed";
  }
  return "not processed";
}

// Written as a stream: a campaign's table is hundreds of MB, not to be held as one string too.
void writeFrameTable(const std::string& path, const std::vector<FrameTableRow>& rows) {
  writeAtomicallyWith(path, [&](const std::string& temporary) {
    std::ofstream out(temporary, std::ios::binary);
    out << kHeader << '\n';
    for (const FrameTableRow& row : rows) {
      out << row.index << ',' << csvField(row.image) << ',' << toString(row.status) << ',' << row.matches << ',';
      if (row.pointing) {
        const FramePointing& p = *row.pointing;
        out << p.predicted_stars << ',' << exact(p.centre_ra_deg) << ',' << exact(p.centre_dec_deg) << ',' << exact(p.roll_deg) << ','
            << exact(p.pixel_scale_arcsec) << ',' << exact(p.residual_rms_px) << ',';
      } else {
        out << ",,,,,,";
      }
      if (row.truth_check) {
        const IdentificationOutcome& check = *row.truth_check;
        out << check.wrong_matches;
        if (check.allRight()) {
          out << ',' << exact(check.boresight_error_arcsec) << ',' << exact(check.roll_error_arcsec) << ',' << exact(check.focal_scale_error);
        } else {
          out << ",,,";
        }
      } else {
        out << ",,,";
      }
      out << ',' << csvField(row.mode) << ',' << (row.turn_deg ? exact(*row.turn_deg) : "") << ','
          << (row.rate_deg_per_s ? exact(*row.rate_deg_per_s) : "");
      out << '\n';
    }
    out.close();
    if (!out) throw InputError(path + ": cannot write the frame table (disk full?)");
  });
  // On the disk before the summary that says the run is complete.
  syncFolder(parentDirectory(path));
}

void setTurnsAndRates(std::vector<FrameTableRow>& rows, const std::vector<std::optional<Attitude>>& attitudes,
                      const std::vector<double>& times_s) {
  for (std::size_t k = 1; k < rows.size() && k < attitudes.size(); ++k) {
    if (!attitudes[k] || !attitudes[k - 1]) continue;
    const Eigen::Matrix3d turn = cameraFromInertial(*attitudes[k]) * cameraFromInertial(*attitudes[k - 1]).transpose();
    rows[k].turn_deg = Eigen::AngleAxisd(turn).angle() * kRadToDeg;
    const double elapsed = k < times_s.size() ? times_s[k] - times_s[k - 1] : std::nan("");
    if (elapsed > 0.0) rows[k].rate_deg_per_s = *rows[k].turn_deg / elapsed;
  }
}

std::vector<FrameTableRow> readFrameTable(const std::string& path) {
  const std::string text = readTextFile(path);
  std::size_t at = 0;
  std::vector<std::string> header = csvRecord(text, at);
  std::string first;
  for (const auto& field : header) first += (first.empty() ? "" : ",") + field;
  const bool with_modes = first == kHeader;
  const bool with_pointings = with_modes || first == kHeaderWithoutModes;
  if (!with_pointings && first != kHeaderWithoutPointings) {
    throw InputError(path + ": not a starcal frame table (its first line is not '" + std::string(kHeader) + "')");
  }
  const std::size_t columns = with_modes ? kColumns : with_pointings ? kColumnsWithoutModes : kColumnsWithoutPointings;
  std::vector<FrameTableRow> rows;
  for (int line = 2; at < text.size(); ++line) {
    const std::vector<std::string> fields = csvRecord(text, at);
    const std::string where = path + ": line " + std::to_string(line);
    if (fields.size() != columns) {
      throw InputError(where + ": " + std::to_string(fields.size()) + " fields, not " + std::to_string(columns));
    }
    FrameTableRow& row = rows.emplace_back();
    row.index = countFrom(fields[0], where, "index");
    row.image = fields[1];
    row.status = statusFromString(fields[2], where);
    row.matches = countFrom(fields[3], where, "matches");
    std::size_t truth_column = 4;
    if (with_pointings) {
      if (!fields[4].empty()) row.pointing = pointingFrom(fields, where);
      truth_column = 10;
    }
    if (with_modes) {
      row.mode = fields[14];
      if (!fields[15].empty()) row.turn_deg = numberFrom(fields[15], where, "turn_deg");
      if (!fields[16].empty()) row.rate_deg_per_s = numberFrom(fields[16], where, "rate_deg_per_s");
    }
    if (fields[truth_column].empty()) continue;  // no truth
    IdentificationOutcome& check = row.truth_check.emplace();
    check.solved = row.status == FrameStatus::kIdentified;
    check.tracked = row.mode == "tracking";
    check.matches = row.matches;
    check.wrong_matches = countFrom(fields[truth_column], where, "wrong_matches");
    if (!check.allRight()) continue;
    check.boresight_error_arcsec = numberFrom(fields[truth_column + 1], where, "boresight_error_arcsec");
    check.roll_error_arcsec = numberFrom(fields[truth_column + 2], where, "roll_error_arcsec");
    check.focal_scale_error = numberFrom(fields[truth_column + 3], where, "focal_scale_error");
  }
  return rows;
}

}  // namespace starcal
