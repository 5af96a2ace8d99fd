#pragma once
// A standard FITS WCS for a solved frame: the TAN (gnomonic) projection about the principal
// point, with the radial distortion as SIP polynomials, as astrometry.net writes `<frame>.wcs`.
// astropy, DS9, WCSLIB and astrometry.net's own tools read it.
#include <string>

#include "starcal/attitude.hpp"
#include "starcal/camera.hpp"
#include "starcal/files.hpp"

namespace starcal {

// The header cards (80 characters each, ending in END). CRPIX is 1-based (FITS pixel = starcal
// pixel + 1). A pinhole camera's projection is TAN, a fisheye's ARC (zenithal equidistant). A
// camera without distortion gives plain TAN (or ARC); otherwise A/B map distorted pixel
// offsets to undistorted ones (fitted, order 3-9, to 0.002 px over the detector) and AP/BP the
// reverse (exact for the radial model, a polynomial in that direction; fitted for the others).
std::string tanSipHeader(const CameraModel& camera, const Attitude& attitude);
// The header as a FITS file with no data (padded to 2880-byte blocks), written atomically.
void writeWcsFile(const std::string& path, const CameraModel& camera, const Attitude& attitude,
                  Durability durability = Durability::kSynced);

}  // namespace starcal
