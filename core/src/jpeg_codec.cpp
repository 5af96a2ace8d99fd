#include "jpeg_codec.hpp"

#include <cerrno>
#include <csetjmp>
#include <cstdio>  // before jpeglib.h, which uses FILE and size_t without including them
#include <memory>
#include <vector>

#include <jpeglib.h>

#include "starcal/files.hpp"

namespace starcal::jpeg {
namespace {

// libjpeg reports a fatal error through error_exit, which must not return: it longjmps back to
// the setjmp of the stage that called libjpeg (readHeader, decodeRows). Everything that must
// survive the jump lives in this heap object, and the stages keep no C++ objects of their own
// on the stack across a libjpeg call.
struct Decoder {
  jpeg_decompress_struct info{};
  jpeg_error_mgr errors{};
  std::jmp_buf jump{};
  std::string message;  // libjpeg's own words for what is wrong with the file
  std::FILE* file = nullptr;
  bool created = false;
  std::vector<JSAMPLE> samples;  // the decoded rows, channels interleaved
  std::vector<JSAMPROW> rows;

  Decoder();
  Decoder(const Decoder&) = delete;  // libjpeg holds pointers into it
  Decoder& operator=(const Decoder&) = delete;
  ~Decoder() {
    if (created) jpeg_destroy_decompress(&info);
    if (file) std::fclose(file);
  }
};

Decoder& decoderOf(j_common_ptr info) { return *static_cast<Decoder*>(info->client_data); }

[[noreturn]] void onError(j_common_ptr info) {
  char text[JMSG_LENGTH_MAX];
  (*info->err->format_message)(info, text);
  decoderOf(info).message = text;
  std::longjmp(decoderOf(info).jump, 1);
}

// libjpeg only warns (level -1) at data it cannot decode and fills the rest of the frame with
// grey: a frame read that way loses its stars without a word, so a warning refuses the file, as
// the plugin's reader does. Trace messages (level 0 and up) only narrate.
void onMessage(j_common_ptr info, int level) {
  if (level < 0) onError(info);
}

void printNothing(j_common_ptr) {}  // libjpeg's default writes to stderr

Decoder::Decoder() {
  info.err = jpeg_std_error(&errors);
  errors.error_exit = onError;
  errors.emit_message = onMessage;
  errors.output_message = printNothing;
  info.client_data = this;  // jpeg_create_decompress keeps err and client_data
}

// The file's size and colour space. False on a damaged header (the reason in decoder.message).
bool readHeader(Decoder& decoder) {
  if (setjmp(decoder.jump)) return false;
  jpeg_create_decompress(&decoder.info);
  decoder.created = true;
  jpeg_stdio_src(&decoder.info, decoder.file);
  jpeg_read_header(&decoder.info, TRUE);
  return true;
}

// Every row, with libjpeg's defaults as OpenImageIO leaves them: the accurate integer DCT
// (JDCT_ISLOW), fancy upsampling of subsampled chroma, libjpeg's own YCbCr -> RGB. Other
// settings (JDCT_IFAST, merged upsampling) give other bytes. False on damaged data.
bool decodeRows(Decoder& decoder) {
  jpeg_decompress_struct& info = decoder.info;
  if (setjmp(decoder.jump)) return false;
  info.dct_method = JDCT_ISLOW;
  info.do_fancy_upsampling = TRUE;
  jpeg_start_decompress(&info);
  const std::size_t row_samples = static_cast<std::size_t>(info.output_width) * info.output_components;
  decoder.samples.resize(row_samples * info.output_height);
  decoder.rows.resize(info.output_height);
  for (std::size_t y = 0; y < decoder.rows.size(); ++y) decoder.rows[y] = decoder.samples.data() + y * row_samples;
  while (info.output_scanline < info.output_height) {
    jpeg_read_scanlines(&info, decoder.rows.data() + info.output_scanline, info.output_height - info.output_scanline);
  }
  // Not jpeg_finish_decompress: it reads on to the end-of-image marker and warns at bytes left
  // over before it ("N extraneous bytes before marker 0xd9"), as padding leaves them in files
  // whose frame is whole. OpenImageIO finishes only when its reader closes, after the plugin has
  // asked for errors, so the plugin accepts such files; so does this reader. A file cut short,
  // even just before the marker, warns while its last rows decode.
  return true;
}

// The colour spaces that libjpeg turns into grey or RGB by itself. CMYK and YCCK need a
// conversion of their own, and the plugin has OpenImageIO's.
bool decodedHere(J_COLOR_SPACE colour_space) {
  return colour_space == JCS_GRAYSCALE || colour_space == JCS_YCbCr || colour_space == JCS_RGB;
}

// As the plugin gives them (image_plugin.hpp): grey as its counts, RGB normalised to [0, 1]
// (the same float, to the bit, as OpenImageIO's conversion of the same byte).
void toDecoded(const Decoder& decoder, plugin::DecodedImage& out) {
  out = {};
  out.width = static_cast<int>(decoder.info.output_width);
  out.height = static_cast<int>(decoder.info.output_height);
  out.channels = decoder.info.output_components;
  out.bits = 8;
  out.is_integer = true;
  if (out.channels == 1) {
    out.grey_counts.assign(decoder.samples.begin(), decoder.samples.end());
    return;
  }
  constexpr float kScale = 1.0f / 255.0f;
  out.samples.resize(decoder.samples.size());
  for (std::size_t i = 0; i < decoder.samples.size(); ++i) out.samples[i] = static_cast<float>(decoder.samples[i]) * kScale;
}

}  // namespace

bool isJpegStart(const unsigned char* start, std::size_t size) {
  return size >= 3 && start[0] == 0xFF && start[1] == 0xD8 && start[2] == 0xFF;
}

std::optional<std::pair<int, int>> size(const std::string& path) {
  const auto decoder = std::make_unique<Decoder>();
  decoder->file = std::fopen(path.c_str(), "rb");
  if (!decoder->file || !readHeader(*decoder)) return std::nullopt;
  return std::pair{static_cast<int>(decoder->info.image_width), static_cast<int>(decoder->info.image_height)};
}

std::optional<std::string> read(const std::string& path, const plugin::SizeLimits& limits, plugin::DecodedImage& out) {
  const auto decoder = std::make_unique<Decoder>();
  decoder->file = std::fopen(path.c_str(), "rb");
  if (!decoder->file) return path + ": cannot open file (" + errnoInWords(errno) + ")";
  const auto corrupt = [&] { return path + ": truncated or corrupt image (" + decoder->message + ")"; };
  if (!readHeader(*decoder)) return corrupt();
  if (!decodedHere(decoder->info.jpeg_color_space)) return std::nullopt;
  const long long width = decoder->info.image_width;
  const long long height = decoder->info.image_height;
  if (!limits.admits(width, height)) return limits.refusal(path, "image", width, height);
  if (!decodeRows(*decoder)) return corrupt();
  toDecoded(*decoder, out);
  return "";
}

}  // namespace starcal::jpeg
