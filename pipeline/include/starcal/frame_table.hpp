#pragma once
// frames.csv: one row per frame of a run (or merged campaign), in the run's frame order: what
// became of it, where an identified frame points, and, for rendered frames, how far its
// identification was from the truth. Numbers
// are written to round-trip exactly (%.17g), so that `merge` evaluates a campaign from its
// shards' tables exactly as from their frames.
#include <optional>
#include <string>
#include <vector>

#include "starcal/identify_eval.hpp"

namespace starcal {

enum class FrameStatus { kIdentified, kNotIdentified, kNotProcessed };
std::string toString(FrameStatus status);  // "identified", "not identified", "not processed"

// Where an identified frame looks: the sky position of the image centre, the roll of the
// boresight, the pixel scale there, the catalog stars expected on the frame and the position
// residual of the identification's fit.
struct FramePointing {
  double centre_ra_deg = 0.0, centre_dec_deg = 0.0, roll_deg = 0.0, pixel_scale_arcsec = 0.0;
  int predicted_stars = 0;
  double residual_rms_px = 0.0;
};
FramePointing framePointing(const Identification& id);

struct FrameTableRow {
  int index = 0;      // in the whole run, whichever shard holds it
  std::string image;  // file name
  FrameStatus status = FrameStatus::kNotProcessed;
  int matches = 0;
  std::optional<FramePointing> pointing;  // identified frames
  // Rendered frames that were processed: the identification against the truth (its failure
  // text is not in the table).
  std::optional<IdentificationOutcome> truth_check;
  // How it was identified (Identification::mode: "tracking", "lost_in_space", or empty when no
  // hint was tried), and, in a sequence (run --track, or rendered with --interval-ms) when the
  // frame before it was identified too, how far the camera turned between them and at what rate
  // (when their times are known: a rendered sequence's interval, or both images' dates).
  std::string mode;
  std::optional<double> turn_deg, rate_deg_per_s;
};
// The turn and rate of each row from the one before it (rows in run order; `interval_s`: the
// frames' spacing when known, else `times_s[k]`, each frame's time in seconds, NaN when unknown).
void setTurnsAndRates(std::vector<FrameTableRow>& rows, const std::vector<std::optional<Attitude>>& attitudes,
                      const std::vector<double>& times_s);

inline constexpr const char* kFrameTableFile = "frames.csv";
void writeFrameTable(const std::string& path, const std::vector<FrameTableRow>& rows);
// InputError naming the file and line for anything but what writeFrameTable writes (or wrote
// before the pointing or the mode columns, whose rows then have none).
std::vector<FrameTableRow> readFrameTable(const std::string& path);

}  // namespace starcal
