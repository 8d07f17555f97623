#include "fake_gige_camera.hpp"

#include <arv.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <mutex>

#include "sphered/error.hpp"

namespace sphered::fake_gige {

struct FakeGigeCamera::Impl {
  ArvGvFakeCamera* gv = nullptr;  // owned (one reference)
  ArvFakeCamera* fake = nullptr;  // borrowed from gv
  mutable std::mutex image_m;
  cv::Mat image;  // full sensor, CV_8UC1
  std::atomic<std::uint64_t> filled{0};

  std::uint32_t reg(std::uint32_t address) const {
    guint32 v = 0;
    arv_fake_camera_read_register(fake, address, &v);
    return v;
  }

  // Runs on the fake camera's GVSP thread with Aravis' fill-pattern mutex held.
  static void fill(ArvBuffer* buffer, void* user, guint32 /*exposure_us*/, guint32 /*gain*/,
                   ArvPixelFormat pixel_format) {
    auto* self = static_cast<Impl*>(user);
    if (pixel_format != ARV_PIXEL_FORMAT_MONO_8) return;  // payload would not be w x h bytes
    const int w = arv_buffer_get_image_width(buffer);
    const int h = arv_buffer_get_image_height(buffer);
    // The region's offsets, straight from the registers the client wrote.
    const int x0 = static_cast<int>(self->reg(ARV_FAKE_CAMERA_REGISTER_X_OFFSET));
    const int y0 = static_cast<int>(self->reg(ARV_FAKE_CAMERA_REGISTER_Y_OFFSET));
    // Inside the fill callback arv_buffer_get_data() reports a size of 0 (the
    // received size is set after the callback): the buffer holds the payload,
    // width x height bytes for Mono8, which the camera checked before calling.
    auto* dst = static_cast<std::uint8_t*>(const_cast<void*>(arv_buffer_get_data(buffer, nullptr)));
    if (dst == nullptr || w <= 0 || h <= 0) return;
    std::lock_guard lock(self->image_m);
    const cv::Mat& src = self->image;
    for (int r = 0; r < h; ++r) {
      std::uint8_t* row = dst + static_cast<std::size_t>(r) * w;
      const int sy = y0 + r;
      if (src.empty() || sy >= src.rows) {
        std::memset(row, 0, static_cast<std::size_t>(w));
        continue;
      }
      const int n = std::clamp(src.cols - x0, 0, w);
      if (n > 0) std::memcpy(row, src.ptr<std::uint8_t>(sy) + x0, static_cast<std::size_t>(n));
      if (n < w) std::memset(row + n, 0, static_cast<std::size_t>(w - n));
    }
    self->filled.fetch_add(1, std::memory_order_relaxed);
  }
};

FakeGigeCamera::FakeGigeCamera(const Options& options, cv::Mat image) : options_(options), impl_(new Impl) {
  if (options_.sensor.width <= 0 || options_.sensor.height <= 0) {
    throw StartupError("fake camera: sensor size must be positive");
  }
  if (!(options_.frame_rate_hz > 0)) throw StartupError("fake camera: frame rate must be > 0");
  if (image.empty()) image = cv::Mat(options_.sensor, CV_8UC1, cv::Scalar(128));
  set_image(image);

  impl_->gv = arv_gv_fake_camera_new(options_.address.c_str(), options_.serial.c_str());
  if (impl_->gv == nullptr || !arv_gv_fake_camera_is_running(impl_->gv)) {
    if (impl_->gv != nullptr) g_object_unref(impl_->gv);
    throw StartupError("fake camera: cannot serve GigE Vision on '" + options_.address +
                       "' (no such interface/address, or UDP port 3956 is taken by another camera tool)");
  }
  impl_->fake = arv_gv_fake_camera_get_fake_camera(impl_->gv);
  ArvFakeCamera* f = impl_->fake;
  const auto w = static_cast<guint32>(options_.sensor.width);
  const auto h = static_cast<guint32>(options_.sensor.height);
  // The GenICam Width/Height maxima follow these registers.
  arv_fake_camera_write_register(f, ARV_FAKE_CAMERA_REGISTER_SENSOR_WIDTH, w);
  arv_fake_camera_write_register(f, ARV_FAKE_CAMERA_REGISTER_SENSOR_HEIGHT, h);
  arv_fake_camera_write_register(f, ARV_FAKE_CAMERA_REGISTER_X_OFFSET, 0);
  arv_fake_camera_write_register(f, ARV_FAKE_CAMERA_REGISTER_Y_OFFSET, 0);
  arv_fake_camera_write_register(f, ARV_FAKE_CAMERA_REGISTER_WIDTH, w);
  arv_fake_camera_write_register(f, ARV_FAKE_CAMERA_REGISTER_HEIGHT, h);
  arv_fake_camera_write_register(f, ARV_FAKE_CAMERA_REGISTER_ACQUISITION_FRAME_PERIOD_US,
                                 static_cast<guint32>(std::lround(1e6 / options_.frame_rate_hz)));
  arv_fake_camera_set_fill_pattern(f, &Impl::fill, impl_.get());
  set_loss_ratio(options_.gvsp_loss_ratio);
}

FakeGigeCamera::~FakeGigeCamera() {
  // Joins the GVSP thread, so the fill callback cannot run on a dead Impl.
  if (impl_->gv != nullptr) g_object_unref(impl_->gv);
}

void FakeGigeCamera::set_image(const cv::Mat& image) {
  if (image.type() != CV_8UC1 || image.size() != options_.sensor) {
    throw StartupError("fake camera: image must be CV_8UC1 " + std::to_string(options_.sensor.width) + "x" +
                       std::to_string(options_.sensor.height));
  }
  cv::Mat copy = image.clone();
  std::lock_guard lock(impl_->image_m);
  impl_->image = std::move(copy);
}

cv::Mat FakeGigeCamera::image() const {
  std::lock_guard lock(impl_->image_m);
  return impl_->image.clone();
}

void FakeGigeCamera::set_loss_ratio(double ratio) {
  if (!(ratio >= 0 && ratio <= 1)) throw StartupError("fake camera: GVSP loss ratio must be in [0, 1]");
  options_.gvsp_loss_ratio = ratio;
  if (impl_->gv != nullptr) g_object_set(impl_->gv, "gvsp-lost-ratio", ratio, nullptr);
}

Registers FakeGigeCamera::registers() const {
  Registers r;
  r.width = impl_->reg(ARV_FAKE_CAMERA_REGISTER_WIDTH);
  r.height = impl_->reg(ARV_FAKE_CAMERA_REGISTER_HEIGHT);
  r.x_offset = impl_->reg(ARV_FAKE_CAMERA_REGISTER_X_OFFSET);
  r.y_offset = impl_->reg(ARV_FAKE_CAMERA_REGISTER_Y_OFFSET);
  r.sensor_width = impl_->reg(ARV_FAKE_CAMERA_REGISTER_SENSOR_WIDTH);
  r.sensor_height = impl_->reg(ARV_FAKE_CAMERA_REGISTER_SENSOR_HEIGHT);
  r.exposure_us = impl_->reg(ARV_FAKE_CAMERA_REGISTER_EXPOSURE_TIME_US);
  r.gain_raw = impl_->reg(ARV_FAKE_CAMERA_REGISTER_GAIN_RAW);
  r.frame_period_us = impl_->reg(ARV_FAKE_CAMERA_REGISTER_ACQUISITION_FRAME_PERIOD_US);
  r.trigger_mode = impl_->reg(ARV_FAKE_CAMERA_REGISTER_TRIGGER_MODE);
  r.trigger_source = impl_->reg(ARV_FAKE_CAMERA_REGISTER_TRIGGER_SOURCE);
  r.pixel_format = impl_->reg(ARV_FAKE_CAMERA_REGISTER_PIXEL_FORMAT);
  r.acquisition = impl_->reg(ARV_FAKE_CAMERA_REGISTER_ACQUISITION);
  return r;
}

std::uint64_t FakeGigeCamera::frames_filled() const { return impl_->filled.load(); }

}  // namespace sphered::fake_gige
