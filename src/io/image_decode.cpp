#include "io/image_decode.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <png.h>

#include <cerrno>
#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <vector>

namespace sphered {

namespace {

std::string size_text(long long w, long long h) { return std::to_string(w) + "x" + std::to_string(h); }

// The header's size against the limits; "" when acceptable.
std::string check_size(long long w, long long h, const ImageLimits& lim) {
  if (w < 1 || h < 1) return "image header gives an empty size " + size_text(w, h);
  if (lim.exact && (w != lim.exact->width || h != lim.exact->height))
    return "wrong frame size " + size_text(w, h) + " (from the file header), calibration is for " +
           size_text(lim.exact->width, lim.exact->height);
  if (w > lim.max_width || h > lim.max_height)
    return "frame size " + size_text(w, h) + " (from the file header) exceeds the maximum " +
           size_text(lim.max_width, lim.max_height) + " (set calibration.image_size for the exact size)";
  return {};
}

// ---------------------------------------------------------------- PNG

struct PngErr {
  std::jmp_buf jmp;
  char msg[256] = {};
};

void png_error_fn(png_structp png, png_const_charp text) {
  auto* e = static_cast<PngErr*>(png_get_error_ptr(png));
  std::snprintf(e->msg, sizeof e->msg, "%s", text ? text : "libpng error");
  std::longjmp(e->jmp, 1);
}
void png_warning_fn(png_structp, png_const_charp) {}  // e.g. bad CRC in an ancillary chunk: decode on

// Everything libpng touches lives in the caller's frame (`out`, `rows`), and
// nothing with a destructor is created between setjmp and a possible longjmp
// here, so the longjmp out of libpng skips no C++ destructor.
// png_decode holds a setjmp: no std::string may live in its frame (GCC's
// -Wclobbered at -O1, and a longjmp over a string's construction would leak
// it), so the messages are built in these out-of-line helpers.
[[gnu::noinline]] bool png_size_refused(png_uint_32 w, png_uint_32 h, const ImageLimits& lim, std::string& err) {
  err = check_size(w, h, lim);
  return !err.empty();
}
[[gnu::noinline]] void png_failed(int stage, const char* msg, std::string& err) {
  err = std::string(stage == 0 ? "corrupt PNG header: " : "corrupt PNG data: ") + msg;
}
[[gnu::noinline]] void set_error(std::string& err, const char* msg) { err = msg; }

bool png_decode(std::FILE* f, const ImageLimits& lim, cv::Mat& out, std::vector<png_bytep>& rows, std::string& err) {
  PngErr e;
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &e, png_error_fn, png_warning_fn);
  if (!png) {
    set_error(err, "libpng: out of memory");
    return false;
  }
  png_infop info = png_create_info_struct(png);
  if (!info) {
    png_destroy_read_struct(&png, nullptr, nullptr);
    set_error(err, "libpng: out of memory");
    return false;
  }
  // libpng's own IHDR limit stays at its default (1e6 a side) so that
  // check_size() below gives the message; ancillary chunks (zTXt, iCCP bombs)
  // are capped.
  png_set_chunk_cache_max(png, 128);
  png_set_chunk_malloc_max(png, 1u << 20);
  volatile int stage = 0;  // 0 = header, 1 = size refused, 2 = pixels
  if (setjmp(e.jmp)) {
    png_destroy_read_struct(&png, &info, nullptr);
    if (stage != 1) png_failed(stage, e.msg, err);
    out.release();
    return false;
  }
  png_init_io(png, f);
  png_read_info(png, info);
  const png_uint_32 w = png_get_image_width(png, info), h = png_get_image_height(png, info);
  if (png_size_refused(w, h, lim, err)) {
    stage = 1;
    png_destroy_read_struct(&png, &info, nullptr);
    return false;
  }
  const int color = png_get_color_type(png, info);
  // To 8-bit grey: palettes and low bit depths expanded, alpha dropped, RGB
  // weighted as OpenCV's IMREAD_GRAYSCALE does (BT.601: 0.299, 0.587, 0.114),
  // 16 bit scaled (not truncated) to 8.
  png_set_expand(png);
  png_set_strip_alpha(png);
  if (color & PNG_COLOR_MASK_COLOR) png_set_rgb_to_gray_fixed(png, 1, 29900, 58700);
  png_set_scale_16(png);
  png_set_interlace_handling(png);
  png_read_update_info(png, info);
  if (png_get_channels(png, info) != 1 || png_get_bit_depth(png, info) != 8 ||
      png_get_rowbytes(png, info) != static_cast<png_size_t>(w)) {
    png_destroy_read_struct(&png, &info, nullptr);
    set_error(err, "PNG layout not convertible to 8-bit grey");
    return false;
  }
  stage = 2;
  out.create(static_cast<int>(h), static_cast<int>(w), CV_8UC1);
  rows.resize(h);
  for (png_uint_32 y = 0; y < h; ++y) rows[y] = out.ptr<png_byte>(static_cast<int>(y));
  png_read_image(png, rows.data());
  png_read_end(png, nullptr);
  png_destroy_read_struct(&png, &info, nullptr);
  return true;
}

// ---------------------------------------------------------------- PGM / PPM

class PnmReader {
 public:
  explicit PnmReader(std::FILE* f) : f_(f) {}
  int get() { return std::fgetc(f_); }
  // Skips whitespace and '#' comments (comments run to the end of the line).
  bool skip_space() {
    for (;;) {
      int c = get();
      if (c == EOF) return false;
      if (c == '#') {
        do c = get();
        while (c != EOF && c != '\n' && c != '\r');
        if (c == EOF) return false;
        continue;
      }
      if (c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f') continue;
      std::ungetc(c, f_);
      return true;
    }
  }
  // A decimal number of at most 9 digits (bounded: no overflow, no endless
  // digit string); -1 when there is none.
  long long number() {
    if (!skip_space()) return -1;
    long long v = 0;
    int digits = 0;
    for (;;) {
      const int c = get();
      if (c >= '0' && c <= '9') {
        if (++digits > 9) return -1;
        v = v * 10 + (c - '0');
        continue;
      }
      if (c != EOF) std::ungetc(c, f_);
      break;
    }
    return digits ? v : -1;
  }
  std::size_t read(void* dst, std::size_t n) { return std::fread(dst, 1, n, f_); }

 private:
  std::FILE* f_;
};

bool pnm_decode(std::FILE* f, char kind, const ImageLimits& lim, cv::Mat& out, std::string& err) {
  PnmReader r(f);
  const long long w = r.number(), h = r.number(), maxval = r.number();
  if (w < 0 || h < 0 || maxval < 0) {
    err = std::string("corrupt P") + kind + " header: width, height and maxval must be decimal numbers";
    return false;
  }
  if (std::string s = check_size(w, h, lim); !s.empty()) {
    err = s;
    return false;
  }
  if (maxval < 1 || maxval > 65535) {
    err = std::string("corrupt P") + kind + " header: maxval " + std::to_string(maxval) + " not in [1, 65535]";
    return false;
  }
  const bool ascii = kind == '2' || kind == '3';
  const int channels = (kind == '3' || kind == '6') ? 3 : 1;
  const int bytes = maxval > 255 ? 2 : 1;
  if (!ascii) {
    // Exactly one whitespace byte separates the header from the samples.
    const int c = r.get();
    if (!(c == ' ' || c == '\t' || c == '\n' || c == '\r')) {
      err = std::string("corrupt P") + kind + " header: no whitespace before the samples";
      return false;
    }
  }
  out.create(static_cast<int>(h), static_cast<int>(w), CV_8UC1);
  const auto to8 = [maxval](long long v) { return static_cast<std::uint8_t>((v * 255 + maxval / 2) / maxval); };
  std::vector<std::uint8_t> row(static_cast<std::size_t>(w) * channels * bytes);
  for (int y = 0; y < h; ++y) {
    std::uint8_t* dst = out.ptr<std::uint8_t>(y);
    long long sample[3] = {0, 0, 0};
    for (int x = 0; x < w; ++x) {
      for (int ch = 0; ch < channels; ++ch) {
        long long v;
        if (ascii) {
          v = r.number();
        } else {
          if (x == 0 && ch == 0 && r.read(row.data(), row.size()) != row.size()) {
            err = std::string("truncated P") + kind + " data: row " + std::to_string(y) + " of " + std::to_string(h) +
                  " missing";
            out.release();
            return false;
          }
          const std::size_t i = (static_cast<std::size_t>(x) * channels + ch) * bytes;
          v = bytes == 2 ? (row[i] << 8 | row[i + 1]) : row[i];
        }
        if (v < 0 || v > maxval) {
          err = std::string(ascii && v < 0 ? "truncated or corrupt P" : "corrupt P") + kind + " data at row " +
                std::to_string(y) + ": sample " + (v < 0 ? "missing" : std::to_string(v) + " > maxval");
          out.release();
          return false;
        }
        sample[ch] = v;
      }
      dst[x] = channels == 1 ? to8(sample[0])
                             : static_cast<std::uint8_t>(
                                   (299 * to8(sample[0]) + 587 * to8(sample[1]) + 114 * to8(sample[2]) + 500) / 1000);
    }
  }
  return true;
}

// ---------------------------------------------------------------- dispatch

DecodedImage decode_stream(std::FILE* f, const ImageLimits& lim) {
  DecodedImage d;
  unsigned char head[8] = {};
  const std::size_t n = std::fread(head, 1, sizeof head, f);
  static constexpr unsigned char kPng[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (n == 8 && std::memcmp(head, kPng, 8) == 0) {
    std::rewind(f);
    std::vector<png_bytep> rows;
    png_decode(f, lim, d.image, rows, d.error);
  } else if (n >= 2 && head[0] == 'P' && (head[1] == '2' || head[1] == '3' || head[1] == '5' || head[1] == '6')) {
    std::rewind(f);
    std::fgetc(f);
    std::fgetc(f);
    pnm_decode(f, static_cast<char>(head[1]), lim, d.image, d.error);
  } else if (n == 0) {
    d.error = "empty file";
  } else {
    const char* what = (n >= 3 && head[0] == 0xFF && head[1] == 0xD8 && head[2] == 0xFF)                        ? "JPEG"
                       : (n >= 4 && (std::memcmp(head, "II*\0", 4) == 0 || std::memcmp(head, "MM\0*", 4) == 0)) ? "TIFF"
                       : (n >= 2 && head[0] == 'B' && head[1] == 'M')                                           ? "BMP"
                                                                      : nullptr;
    d.error = what ? std::string("unsupported image format ") + what + " (sphered reads PNG and PGM/PPM)"
                   : "not a PNG or PGM/PPM file (unknown signature)";
  }
  if (!d.error.empty())
    d.image.release();
  else if (d.image.empty())
    d.error = "image decoded to nothing";
  return d;
}

}  // namespace

DecodedImage decode_image_file(const std::filesystem::path& path, const ImageLimits& limits) {
  DecodedImage d;
  // O_NONBLOCK: opening a FIFO must not wait for a writer; fstat then refuses it.
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
  if (fd < 0) {
    d.error = std::string("cannot open: ") + std::strerror(errno);
    return d;
  }
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    d.error = "not a regular file";
    return d;
  }
  // Regular files never block; blocking reads keep stdio simple.
  ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) & ~O_NONBLOCK);
  std::FILE* f = ::fdopen(fd, "rb");
  if (!f) {
    ::close(fd);
    d.error = std::string("cannot open: ") + std::strerror(errno);
    return d;
  }
  d = decode_stream(f, limits);
  std::fclose(f);
  return d;
}

DecodedImage decode_image_buffer(std::span<const std::uint8_t> bytes, const ImageLimits& limits) {
  DecodedImage d;
  if (bytes.empty()) {
    d.error = "empty file";
    return d;
  }
  // fmemopen in "r" mode never writes to the buffer.
  std::FILE* f = ::fmemopen(const_cast<std::uint8_t*>(bytes.data()), bytes.size(), "rb");
  if (!f) {
    d.error = "fmemopen failed";
    return d;
  }
  d = decode_stream(f, limits);
  std::fclose(f);
  return d;
}

}  // namespace sphered
