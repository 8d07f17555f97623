#include "io/image_encode.hpp"

#include <algorithm>
#include <csetjmp>
#include <cstdlib>
#include <cstdio>
#include <fstream>

#include <jpeglib.h>
#include <png.h>

namespace sphered {

namespace {

bool fail(std::string* error, std::string why) {
  if (error) *error = std::move(why);
  return false;
}

bool supported(const cv::Mat& img, std::string* error) {
  if (img.empty()) return fail(error, "empty image");
  if (img.depth() != CV_8U || (img.channels() != 1 && img.channels() != 3))
    return fail(error, "only 8-bit grey or BGR images are encoded");
  return true;
}

void png_append(png_structp p, png_bytep data, png_size_t n) {
  auto* out = static_cast<std::vector<std::uint8_t>*>(png_get_io_ptr(p));
  out->insert(out->end(), data, data + n);
}

void png_no_flush(png_structp) {}

// libpng reports errors by longjmp; the message is kept for the caller.
struct PngError {
  std::string text;
};

void png_on_error(png_structp p, png_const_charp msg) {
  static_cast<PngError*>(png_get_error_ptr(p))->text = msg ? msg : "libpng error";
  png_longjmp(p, 1);
}

void png_on_warning(png_structp, png_const_charp) {}

struct JpegError {
  jpeg_error_mgr mgr{};
  std::jmp_buf jump{};
  char text[JMSG_LENGTH_MAX] = {};
};

void jpeg_on_error(j_common_ptr c) {
  auto* e = reinterpret_cast<JpegError*>(c->err);
  (*c->err->format_message)(c, e->text);
  std::longjmp(e->jump, 1);
}

}  // namespace

bool encode_png(const cv::Mat& img, std::vector<std::uint8_t>& out, int compression, std::string* error) {
  if (!supported(img, error)) return false;
  out.clear();
  PngError perr;
  png_structp p = png_create_write_struct(PNG_LIBPNG_VER_STRING, &perr, png_on_error, png_on_warning);
  if (!p) return fail(error, "libpng: out of memory");
  png_infop info = png_create_info_struct(p);
  if (!info) {
    png_destroy_write_struct(&p, nullptr);
    return fail(error, "libpng: out of memory");
  }
  // Nothing with a destructor lives between here and the longjmp target.
  if (setjmp(png_jmpbuf(p))) {
    png_destroy_write_struct(&p, &info);
    out.clear();
    return fail(error, "libpng: " + perr.text);
  }
  png_set_write_fn(p, &out, png_append, png_no_flush);
  png_set_compression_level(p, std::clamp(compression, 0, 9));
  const bool color = img.channels() == 3;
  png_set_IHDR(p, info, static_cast<png_uint_32>(img.cols), static_cast<png_uint_32>(img.rows), 8,
               color ? PNG_COLOR_TYPE_RGB : PNG_COLOR_TYPE_GRAY, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  png_write_info(p, info);
  if (color) png_set_bgr(p);  // OpenCV's BGR order, written as RGB
  for (int y = 0; y < img.rows; ++y) png_write_row(p, const_cast<png_bytep>(img.ptr<std::uint8_t>(y)));
  png_write_end(p, nullptr);
  png_destroy_write_struct(&p, &info);
  return true;
}

bool encode_jpeg(const cv::Mat& img, std::vector<std::uint8_t>& out, int quality, std::string* error) {
  if (!supported(img, error)) return false;
  out.clear();
  jpeg_compress_struct c{};
  JpegError jerr;
  c.err = jpeg_std_error(&jerr.mgr);
  jerr.mgr.error_exit = jpeg_on_error;
  unsigned char* mem = nullptr;
  unsigned long mem_size = 0;
  if (setjmp(jerr.jump)) {
    jpeg_destroy_compress(&c);
    std::free(mem);
    return fail(error, std::string("libjpeg: ") + jerr.text);
  }
  jpeg_create_compress(&c);
  jpeg_mem_dest(&c, &mem, &mem_size);
  c.image_width = static_cast<JDIMENSION>(img.cols);
  c.image_height = static_cast<JDIMENSION>(img.rows);
  const bool color = img.channels() == 3;
  c.input_components = color ? 3 : 1;
  c.in_color_space = color ? JCS_EXT_BGR : JCS_GRAYSCALE;  // libjpeg-turbo reads OpenCV's order
  jpeg_set_defaults(&c);
  jpeg_set_quality(&c, std::clamp(quality, 1, 100), TRUE);
  jpeg_start_compress(&c, TRUE);
  while (c.next_scanline < c.image_height) {
    JSAMPROW row = const_cast<JSAMPROW>(img.ptr<std::uint8_t>(static_cast<int>(c.next_scanline)));
    jpeg_write_scanlines(&c, &row, 1);
  }
  jpeg_finish_compress(&c);
  out.assign(mem, mem + mem_size);
  jpeg_destroy_compress(&c);
  std::free(mem);
  return true;
}

bool write_png_file(const std::string& path, const cv::Mat& img, int compression, std::string* error) {
  std::vector<std::uint8_t> bytes;
  if (!encode_png(img, bytes, compression, error)) return false;
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) return fail(error, "cannot open '" + path + "' for writing");
  f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  f.close();
  if (!f) return fail(error, "writing '" + path + "' failed");
  return true;
}

}  // namespace sphered
