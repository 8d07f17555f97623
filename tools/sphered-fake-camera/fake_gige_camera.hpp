#pragma once
// A GigE Vision camera simulated in-process with Aravis' ArvGvFakeCamera:
// real GVCP (control, UDP 3956) and GVSP (stream) on the network, so a client
// talks to it exactly as to a hardware camera. Shared by the standalone
// sphered-fake-camera tool and the Aravis backend tests.
//
// The sensor size registers are set to the requested size (2592x1944 by
// default) and every frame is copied from the current sensor image (the
// client's region selects a window of it).
//
// Threading: Aravis serves GVCP/GVSP on its own thread, which calls the fill
// callback. set_image(), set_loss_ratio() and the readers may be called from
// any thread. Only one instance per address at a time (the GVCP port is
// fixed); the constructor throws StartupError when the port is taken.
#include <cstdint>
#include <memory>
#include <string>

#include <opencv2/core.hpp>

namespace sphered::fake_gige {

struct Options {
  std::string address = "127.0.0.1";  // interface name or IPv4 address to serve on
  std::string serial = "SPHERED-FAKE";
  cv::Size sensor{2592, 1944};  // SensorWidth/SensorHeight; also the initial region
  double frame_rate_hz = 25;    // initial AcquisitionFrameRate (clients may change it)
  double gvsp_loss_ratio = 0;   // fraction of GVSP packets dropped, [0, 1]
};

// Register values as the camera holds them (what a client wrote).
struct Registers {
  std::uint32_t width = 0, height = 0, x_offset = 0, y_offset = 0;
  std::uint32_t sensor_width = 0, sensor_height = 0;
  std::uint32_t exposure_us = 0, gain_raw = 0;
  std::uint32_t frame_period_us = 0;
  std::uint32_t trigger_mode = 0, trigger_source = 0;
  std::uint32_t pixel_format = 0, acquisition = 0;
};

class FakeGigeCamera {
 public:
  // `image`: the full-sensor CV_8UC1 scene; empty = a mid-grey frame until set_image().
  explicit FakeGigeCamera(const Options& options, cv::Mat image = {});
  ~FakeGigeCamera();
  FakeGigeCamera(const FakeGigeCamera&) = delete;
  FakeGigeCamera& operator=(const FakeGigeCamera&) = delete;

  // Served from the next frame on. Must be CV_8UC1 of the sensor size.
  void set_image(const cv::Mat& image);
  cv::Mat image() const;  // a copy of the current sensor image
  void set_loss_ratio(double ratio);

  Registers registers() const;
  std::uint64_t frames_filled() const;  // frames rendered into GVSP buffers
  const Options& options() const { return options_; }

  struct Impl;

 private:
  Options options_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace sphered::fake_gige
