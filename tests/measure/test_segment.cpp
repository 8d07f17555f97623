#include <gtest/gtest.h>

#include <cmath>

#include <opencv2/imgproc.hpp>

#include "measure/segment.hpp"

using namespace sphered;

namespace {

// Anti-aliased discs drawn with OpenCV (sub-pixel centres via shift): enough
// for segmentation, which only needs to find blobs to about a pixel.
cv::Mat discs(cv::Size size, const std::vector<cv::Vec3d>& circles, int bg, int fg) {
  cv::Mat img(size, CV_8UC1, cv::Scalar(bg));
  const int shift = 4;
  for (const auto& c : circles)
    cv::circle(img, cv::Point(cvRound(c[0] * 16), cvRound(c[1] * 16)), cvRound(c[2] * 16), cv::Scalar(fg), cv::FILLED,
               cv::LINE_AA, shift);
  return img;
}

void salt_pepper(cv::Mat& img, double density, unsigned seed) {
  cv::RNG rng(seed);
  const int n = static_cast<int>(density * static_cast<double>(img.total()));
  for (int i = 0; i < n; ++i)
    img.at<std::uint8_t>(rng.uniform(0, img.rows), rng.uniform(0, img.cols)) = (i & 1) ? 255 : 0;
}

const std::vector<cv::Vec3d> kThree = {{400.3, 300.7, 60}, {900.6, 520.2, 90}, {1500.1, 700.9, 120}};

}  // namespace

TEST(Segment, FindsBrightSpheresSortedLeftToRight) {
  const cv::Mat img = discs({2000, 1200}, kThree, 20, 200);
  const auto blobs = segment_frame(img, {});
  ASSERT_EQ(blobs.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_NEAR(blobs[i].center_px.x, kThree[i][0], 1.5);
    EXPECT_NEAR(blobs[i].center_px.y, kThree[i][1], 1.5);
    EXPECT_NEAR(blobs[i].radius_px, kThree[i][2], 4.5);
    EXPECT_TRUE(blobs[i].bright);
    EXPECT_FALSE(blobs[i].touches_border);
    EXPECT_NEAR(blobs[i].level_in, 200, 2);
    EXPECT_NEAR(blobs[i].level_out, 20, 2);
    EXPECT_TRUE(blobs[i].roi.contains(cv::Point(cvRound(kThree[i][0] + kThree[i][2] + 3), cvRound(kThree[i][1]))));
  }
}

TEST(Segment, BacklitPolarityIsFoundAutomatically) {
  const cv::Mat img = discs({2000, 1200}, kThree, 220, 30);
  const auto blobs = segment_frame(img, {});
  ASSERT_EQ(blobs.size(), 3u);
  for (const auto& b : blobs) EXPECT_FALSE(b.bright);
  SegmentParams forced;
  forced.polarity = Polarity::bright;
  // Forced to the wrong polarity the background is one huge blob, which no
  // sphere-radius limit accepts.
  EXPECT_TRUE(segment_frame(img, forced).empty());
}

TEST(Segment, SphereCutByBorderIsFlagged) {
  const cv::Mat img = discs({1200, 800}, {{30, 400, 80}, {600, 400, 80}}, 20, 200);
  const auto blobs = segment_frame(img, {});
  ASSERT_EQ(blobs.size(), 2u);
  EXPECT_TRUE(blobs[0].touches_border);
  EXPECT_FALSE(blobs[1].touches_border);
}

TEST(Segment, SurvivesSaltAndPepperWithoutSpuriousBlobs) {
  cv::Mat img = discs({2000, 1200}, kThree, 20, 200);
  salt_pepper(img, 0.2, 7);
  const auto blobs = segment_frame(img, {});
  ASSERT_EQ(blobs.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) EXPECT_NEAR(blobs[i].center_px.x, kThree[i][0], 2.0);
}

TEST(Segment, RejectsNonRoundBlobs) {
  cv::Mat img = discs({1200, 800}, {{300, 400, 80}}, 20, 200);
  cv::rectangle(img, cv::Rect(700, 390, 400, 20), cv::Scalar(200), cv::FILLED);  // a long thin bar
  const auto blobs = segment_frame(img, {});
  ASSERT_EQ(blobs.size(), 1u);
  EXPECT_NEAR(blobs[0].center_px.x, 300, 1.5);
}

TEST(Segment, TrackingFollowsMovedSpheresAndReportsLoss) {
  const cv::Mat a = discs({2000, 1200}, kThree, 20, 200);
  const auto prior = segment_frame(a, {});
  ASSERT_EQ(prior.size(), 3u);
  std::vector<cv::Vec3d> moved = kThree;
  for (auto& c : moved) c[0] += 9, c[1] -= 6;
  const cv::Mat b = discs({2000, 1200}, moved, 20, 200);
  const auto tracked = segment_tracked(b, {}, prior);
  ASSERT_EQ(tracked.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_NEAR(tracked[i].center_px.x, moved[i][0], 1.0);
    EXPECT_NEAR(tracked[i].center_px.y, moved[i][1], 1.0);
  }
  const cv::Mat c = discs({2000, 1200}, {kThree[0], kThree[1]}, 20, 200);
  EXPECT_TRUE(segment_tracked(c, {}, prior).empty()) << "a lost sphere must force the cold search";
}

TEST(Segment, BandCoversTheBoundaryAndNothingElse) {
  const cv::Vec3d circle{500.37, 400.81, 100.0};
  const cv::Mat img = discs({1000, 800}, {circle}, 20, 200);
  const auto blobs = segment_frame(img, {});
  ASSERT_EQ(blobs.size(), 1u);
  std::vector<cv::Point> band;
  const int hw = 3;
  boundary_band(img, blobs[0], hw, band);
  ASSERT_FALSE(band.empty());
  cv::Mat mark = cv::Mat::zeros(img.size(), CV_8UC1);
  for (const auto& p : band) {
    const double r = std::hypot(p.x - circle[0], p.y - circle[1]);
    EXPECT_NEAR(r, circle[2], hw + 1.0) << p;
    mark.at<std::uint8_t>(p) = 1;
  }
  // Every pixel whose centre is within 1 px of the true circle is a candidate.
  for (int k = 0; k < 720; ++k) {
    const double t = k * M_PI / 360;
    const cv::Point q(cvRound(circle[0] + circle[2] * std::cos(t)), cvRound(circle[1] + circle[2] * std::sin(t)));
    EXPECT_TRUE(mark.at<std::uint8_t>(q)) << q;
  }
  EXPECT_LT(band.size(), static_cast<std::size_t>(2 * M_PI * circle[2] * (2 * hw + 2)));
}

// The tracked path builds the band from the contour the tracker traced: the
// same band as tracing again, each pixel once, in raster order.
TEST(Segment, BandFromTheTrackedContourMatchesTracingAgain) {
  const cv::Vec3d circle{500.37, 400.81, 100.0};
  const cv::Mat img = discs({1000, 800}, {circle}, 20, 200);
  const auto prior = segment_frame(img, {});
  ASSERT_EQ(prior.size(), 1u);
  const auto tracked = segment_tracked(img, {}, prior);
  ASSERT_EQ(tracked.size(), 1u);
  ASSERT_FALSE(tracked[0].contour.empty());
  std::vector<cv::Point> from_contour, traced;
  band_from_contour(tracked[0].contour, tracked[0].roi, 3, from_contour);
  Blob fresh = tracked[0];
  fresh.contour.clear();
  boundary_band(img, fresh, 3, traced);
  EXPECT_EQ(from_contour, traced);
  for (std::size_t i = 1; i < from_contour.size(); ++i) {
    const cv::Point a = from_contour[i - 1], b = from_contour[i];
    EXPECT_TRUE(a.y < b.y || (a.y == b.y && a.x < b.x)) << "raster order, no duplicates at " << i;
  }
  std::vector<cv::Point> none;
  band_from_contour({}, tracked[0].roi, 3, none);
  EXPECT_TRUE(none.empty());
}

TEST(Segment, ThinningKeepsALatticeAboveTheLimit) {
  std::vector<cv::Point> band;
  for (int y = 0; y < 40; ++y)
    for (int x = 0; x < 50; ++x) band.emplace_back(x, y);  // 2000 pixels
  std::vector<cv::Point> same = band;
  thin_band(same, 2000);
  EXPECT_EQ(same.size(), 2000u) << "at the limit: untouched";
  thin_band(same, 0);
  EXPECT_EQ(same.size(), 2000u) << "0: never thin";
  std::vector<cv::Point> half = band;
  thin_band(half, 1500);
  EXPECT_EQ(half.size(), 1000u);
  for (const auto& p : half) EXPECT_EQ((p.x + p.y) % 2, 0) << p;
  std::vector<cv::Point> quarter = band;
  thin_band(quarter, 900);
  EXPECT_EQ(quarter.size(), 500u);
  for (const auto& p : quarter) EXPECT_TRUE(p.x % 2 == 0 && p.y % 2 == 0) << p;
}

TEST(Segment, EmptyOrWrongTypeImagesGiveNoBlobs) {
  EXPECT_TRUE(segment_frame(cv::Mat(), {}).empty());
  EXPECT_TRUE(segment_frame(cv::Mat(100, 100, CV_16UC1, cv::Scalar(0)), {}).empty());
  EXPECT_TRUE(segment_frame(cv::Mat(600, 800, CV_8UC1, cv::Scalar(90)), {}).empty());
}
