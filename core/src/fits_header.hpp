#pragma once
// The FITS primary header checked before a reader is handed the file: the readers that follow
// (OpenImageIO's) trust a header's numbers, and a damaged one made one of them ask for 8 GB.
#include <optional>
#include <string>

namespace starcal::fits {

// True for a name a FITS file goes by (.fits, .fit, .fts) or bytes that begin like one.
bool looksLikeFits(const std::string& path, const unsigned char* start, std::size_t size);
// Why the file is not a FITS file a reader may be given (the file not named), or nothing:
// the header's 80-character cards are printable ASCII from "SIMPLE  =" to an END card, BITPIX
// is one of FITS's six, and the NAXISn it gives fit in the file after the header.
std::optional<std::string> headerProblem(const std::string& path);

}  // namespace starcal::fits
