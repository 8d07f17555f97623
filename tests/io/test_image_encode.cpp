// PNG / JPEG encoding without imgcodecs (io/image_encode.hpp): the PNG round
// trip through the daemon's own decoder is exact, and both formats agree with
// what OpenCV's imgcodecs (linked by the tests only) reads back.
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "io/image_decode.hpp"
#include "io/image_encode.hpp"

using namespace sphered;

namespace {

cv::Mat grey_pattern() {
  cv::Mat g(37, 53, CV_8UC1);  // odd sizes: no row padding assumptions
  for (int y = 0; y < g.rows; ++y)
    for (int x = 0; x < g.cols; ++x) g.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>((x * 7 + y * 13) % 256);
  return g;
}

}  // namespace

TEST(ImageEncode, GreyPngRoundTripsExactlyThroughTheDaemonsDecoder) {
  const cv::Mat g = grey_pattern();
  std::vector<std::uint8_t> png;
  std::string err;
  ASSERT_TRUE(encode_png(g, png, 1, &err)) << err;
  const DecodedImage d = decode_image_buffer(png, ImageLimits{});
  ASSERT_TRUE(d.ok()) << d.error;
  EXPECT_EQ(cv::norm(d.image, g, cv::NORM_INF), 0.0);
}

TEST(ImageEncode, ColourPngKeepsOpenCvsChannelOrder) {
  cv::Mat bgr(20, 30, CV_8UC3, cv::Scalar(10, 120, 240));  // B, G, R
  bgr(cv::Rect(5, 5, 10, 10)).setTo(cv::Scalar(200, 0, 50));
  std::vector<std::uint8_t> png;
  ASSERT_TRUE(encode_png(bgr, png, 6, nullptr));
  const cv::Mat back = cv::imdecode(png, cv::IMREAD_COLOR);
  ASSERT_FALSE(back.empty());
  EXPECT_EQ(cv::norm(back, bgr, cv::NORM_INF), 0.0);
}

TEST(ImageEncode, JpegDecodesToTheSameImageWithinItsLoss) {
  cv::Mat bgr(96, 128, CV_8UC3);
  cv::cvtColor(grey_pattern(), bgr, cv::COLOR_GRAY2BGR);
  cv::resize(bgr, bgr, cv::Size(128, 96), 0, 0, cv::INTER_LINEAR);
  cv::GaussianBlur(bgr, bgr, cv::Size(0, 0), 2.0);  // JPEG is for smooth images; compare like with like
  bgr(cv::Rect(10, 10, 40, 30)).setTo(cv::Scalar(0, 0, 255));
  std::vector<std::uint8_t> jpg;
  std::string err;
  ASSERT_TRUE(encode_jpeg(bgr, jpg, 90, &err)) << err;
  ASSERT_GT(jpg.size(), 2u);
  EXPECT_EQ(jpg[0], 0xFF);
  EXPECT_EQ(jpg[1], 0xD8);  // SOI
  const cv::Mat back = cv::imdecode(jpg, cv::IMREAD_COLOR);
  ASSERT_EQ(back.size(), bgr.size());
  // Mean absolute error of a quality-90 JPEG of a smooth image: a few grey levels.
  EXPECT_LT(cv::norm(back, bgr, cv::NORM_L1) / static_cast<double>(bgr.total() * 3), 3.0);
  // The red block stays red (channel order: BGR in, BGR out).
  const cv::Vec3b c = back.at<cv::Vec3b>(25, 30);
  EXPECT_GT(c[2], 200);
  EXPECT_LT(c[0], 50);
  const cv::Mat grey_back = cv::imdecode(jpg, cv::IMREAD_GRAYSCALE);
  EXPECT_FALSE(grey_back.empty());
}

TEST(ImageEncode, UnsupportedImagesAreErrorsNotExceptions) {
  std::vector<std::uint8_t> out;
  std::string err;
  EXPECT_FALSE(encode_png(cv::Mat(), out, 1, &err));
  EXPECT_FALSE(err.empty());
  EXPECT_FALSE(encode_jpeg(cv::Mat(4, 4, CV_16UC1, cv::Scalar(0)), out, 80, &err));
  EXPECT_NE(err.find("8-bit"), std::string::npos) << err;
  EXPECT_FALSE(write_png_file("/nonexistent-dir/x.png", cv::Mat(4, 4, CV_8UC1, cv::Scalar(0)), 1, &err));
  EXPECT_NE(err.find("/nonexistent-dir/x.png"), std::string::npos) << err;
}
