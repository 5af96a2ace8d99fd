#pragma once
// Reader for the star catalogues Stellarium 0.22 installs (Debian bookworm's stellarium-data, in
// /usr/share/stellarium/stars/default/): the Hipparcos files stars_0..2_0v0_8.cat and the
// Tycho-2 file stars_3_1v0_4.cat, together every star to V 10.5.
//
// Each file covers one level of Stellarium's geodesic grid (a subdivided icosahedron) and one
// magnitude range; a star is stored as an offset from its zone's centre in the zone's tangent
// plane, so the zone geometry is rebuilt here exactly as Stellarium builds it.
#include <cstdint>
#include <string>
#include <vector>

namespace starcal {

struct StellariumStar {
  std::int32_t hip = 0;            // Hipparcos number, 0 when the record has none (Tycho-only)
  double ra_deg = 0, dec_deg = 0;  // ICRS/J2000 position at epoch J2000.0
  double pm_ra_mas_per_year = 0;   // proper motion in RA, times cos(dec) (mas/yr)
  double pm_dec_mas_per_year = 0;  // mas/yr
  double vmag = 0;                 // as Stellarium shows it: the file's 0.05 mag steps
  int level = 0;                   // the file's geodesic level (0..3 for the installed files)
  // 0-based index of the record in its file, counting every record (skipped ones too): with
  // `level`, an id for a star without a HIP number that does not depend on max_vmag.
  std::int64_t record = 0;
};

// Reads every stars_<level>_<type>v<major>_<minor>.cat file in `dir` whose level's stars can be
// as bright as max_vmag (files whose magnitude range starts fainter are skipped after their
// header) and returns the stars no fainter than max_vmag, ordered by level, then zone, then as
// stored. Proper motions are the catalogue's own (mostly Tycho-2's for stars in Tycho-2, else
// Hipparcos'). Caveat of the data, not the reader: positions are J2000.0 for nearly all stars,
// but a few Hipparcos-only stars were stored at the Hipparcos epoch J1991.25 (61 Cyg A,
// Groombridge 1830: 46" and 58" off at J2000).
// Throws InputError naming the file and the problem on a missing folder, a folder without
// catalogue files, two files for one level, a bad magic, a byte order or record layout this
// reader does not decode (big-endian or native-layout files; Star3 records of levels 5-8 when
// max_vmag reaches them; the Gaia-era format of Stellarium 24+), an unknown data type or
// version, a truncated file or bytes past its end.
std::vector<StellariumStar> readStellariumStars(const std::string& dir, double max_vmag);

}  // namespace starcal
