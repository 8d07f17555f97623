// Aravis 0.8 backend: GigE Vision and USB3 Vision cameras.
//
// Threading (see FrameSource): the capture thread calls start(), next(),
// software_trigger(), reopen() and stop(); stats() may be called from any
// thread. Aravis runs its own threads: the stream thread fills buffers and the
// device's heartbeat thread emits "control-lost". That signal handler only sets
// an atomic flag; the capture thread notices it in next(), tears the
// connection down, and reconnects with exponential backoff, re-applying every
// setting (a camera keeps its own register state across our reconnects, and a
// power-cycled one has lost it: either way we write everything again).
//
// Buffer ownership: each delivered Frame wraps the ArvBuffer's memory without
// copying. Its keepalive holds a BufferLease; when the last copy of the Frame
// dies the lease pushes the buffer back into the stream, or frees it if that
// stream has been torn down meanwhile (reconnect, stop). So a buffer is
// requeued only after the pipeline is done with it, and none leaks.
#include <arv.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <sstream>
#include <thread>

#include <spdlog/spdlog.h>

#include "buffer_status.hpp"
#include "frame_id.hpp"
#include "gobject_ptr.hpp"
#include "sphered/capture/frame_source.hpp"
#include "capture/frame_source_factory.hpp"
#include "sphered/error.hpp"

namespace sphered {
namespace aravis {
namespace {

// The camera was found but refused (or cannot honour) a configured setting:
// at start-up that is a configuration problem (StartupError); after a
// reconnect it is logged and retried like any other failure.
class SettingsError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};
// The camera could not be opened or streamed (absent, busy, network).
class OpenError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

std::string fmt_double(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

// Shared by the connection and every outstanding frame of that connection.
class BufferPool {
 public:
  explicit BufferPool(ArvStream* stream) : stream_(stream) {}

  // Called from whichever thread drops the last copy of a Frame.
  void give_back(ArvBuffer* buffer) noexcept {
    std::lock_guard lock(m_);
    if (stream_ != nullptr) {
      arv_stream_push_buffer(stream_, buffer);  // transfers our reference to the stream
    } else {
      g_object_unref(buffer);
    }
  }
  // After retire() returns, no push reaches the stream, so the connection may
  // unref it. Buffers still lent out are freed by give_back().
  void retire() noexcept {
    std::lock_guard lock(m_);
    stream_ = nullptr;
  }

 private:
  std::mutex m_;
  ArvStream* stream_;  // borrowed: the Connection owns it and retires us first
};

// One open camera + stream. Built and destroyed on the capture thread.
struct Connection {
  GPtr<ArvCamera> camera;
  GPtr<ArvStream> stream;
  std::shared_ptr<BufferPool> pool;
  // control-lost user data: the heartbeat thread writes, the capture thread
  // reads. Heap-allocated so its address is stable; it outlives the device
  // because the camera (and with it the heartbeat thread) is released first.
  std::unique_ptr<std::atomic<bool>> lost = std::make_unique<std::atomic<bool>>(false);
  gulong lost_handler = 0;
  bool acquiring = false;
  bool is_gv = false;
  std::string model, serial, device_id;
  int width = 0, height = 0;
  std::uint64_t underruns_logged = 0;

  Connection() = default;
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;

  ~Connection() {
    // With control lost every register write would only time out after the
    // GVCP retries; skip the stop and just release.
    if (acquiring && camera && !lost->load()) {
      GErrorBox err;
      arv_camera_stop_acquisition(camera.get(), err.out());
      if (err) spdlog::warn("aravis: AcquisitionStop failed: {}", err.message());
    }
    if (pool) pool->retire();
    stream.reset();  // frees the buffers still queued in the stream
    if (lost_handler != 0 && camera) {
      g_signal_handler_disconnect(arv_camera_get_device(camera.get()), lost_handler);
    }
    camera.reset();  // joins the heartbeat thread
  }
};

// Runs on the stream's receive thread. A starved receive thread lets the
// kernel socket buffer overflow (whole frames lost), so it asks for real-time
// scheduling (root / CAP_SYS_NICE / rtkit), else a raised nice level.
void on_stream_event(void* /*user_data*/, ArvStreamCallbackType type, ArvBuffer* /*buffer*/) {
  if (type != ARV_STREAM_CALLBACK_TYPE_INIT) return;
  if (arv_make_thread_realtime(10)) {
    spdlog::debug("aravis: stream thread runs SCHED_RR priority 10");
  } else if (arv_make_thread_high_priority(-10)) {
    spdlog::debug("aravis: stream thread runs at nice -10");
  } else {
    spdlog::info(
        "aravis: stream thread keeps normal priority (no CAP_SYS_NICE / rtkit); frames may be lost under load");
  }
}

void on_control_lost(ArvDevice* /*device*/, gpointer user_data) {
  // Runs on an Aravis thread: no teardown here (it would join this very thread).
  static_cast<std::atomic<bool>*>(user_data)->store(true);
}

std::int64_t steady_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

class AravisSource final : public FrameSource {
 public:
  explicit AravisSource(const CameraConfig& cfg) : cfg_(cfg), a_(cfg_.aravis) {}
  ~AravisSource() override { stop(); }

  std::string describe() const override {
    std::lock_guard lock(stats_m_);
    return describe_;
  }

  void start() override {
    validate();
    started_ = true;
    try {
      connect();
      ever_connected_ = true;
    } catch (const SettingsError& e) {
      started_ = false;
      throw StartupError(std::string("aravis: ") + e.what());
    } catch (const OpenError& e) {
      // Absent at start-up is not fatal: next() keeps trying.
      spdlog::warn("aravis: cannot open '{}' yet: {} (retrying in the background)", device_label(), e.what());
      mark_disconnected(e.what());
      schedule_retry();
    }
  }

  std::optional<Frame> next(std::chrono::milliseconds timeout) override {
    if (!started_) return std::nullopt;
    const std::int64_t deadline = steady_ns() + std::chrono::nanoseconds(timeout).count();

    if (conn_ && conn_->lost->load()) handle_loss("control lost (GigE heartbeat failed or USB device unplugged)");
    if (!conn_) {
      if (steady_ns() >= next_attempt_ns_) try_reconnect();
      if (!conn_) {
        const std::int64_t wake = std::min(deadline, next_attempt_ns_);
        const std::int64_t wait = wake - steady_ns();
        if (wait > 0) std::this_thread::sleep_for(std::chrono::nanoseconds(wait));
        count_timeout();
        return std::nullopt;
      }
    }

    const std::int64_t remaining_us = std::max<std::int64_t>(0, (deadline - steady_ns()) / 1000);
    ArvBuffer* buffer = arv_stream_timeout_pop_buffer(conn_->stream.get(), static_cast<guint64>(remaining_us));
    watch_underruns();
    if (buffer == nullptr) {
      if (conn_->lost->load()) handle_loss("control lost (GigE heartbeat failed or USB device unplugged)");
      count_timeout();
      return std::nullopt;
    }
    return make_frame(buffer);
  }

  void software_trigger() override {
    if (a_.trigger != Trigger::software || !conn_ || conn_->lost->load()) return;
    GErrorBox err;
    arv_camera_software_trigger(conn_->camera.get(), err.out());
    if (err) {
      spdlog::warn("aravis: TriggerSoftware failed: {}", err.message());
      note_error("trigger_failed", err.message());
    }
  }

  void reopen() override {
    if (!started_) return;
    spdlog::info("aravis: reopening {}", device_label());
    close_connection();
    mark_disconnected("reopen requested");
    backoff_ms_ = 0;
    next_attempt_ns_ = 0;
    try_reconnect();
  }

  void stop() override {
    if (!started_) return;
    started_ = false;
    close_connection();
    std::lock_guard lock(stats_m_);
    stats_.connected = false;
  }

  SourceStats stats() const override {
    std::lock_guard lock(stats_m_);
    return stats_;
  }

 private:
  std::string device_label() const { return a_.device.empty() ? std::string("(first camera found)") : a_.device; }

  // The same checks as the config parser (one definition of each rule), for
  // a programmatic AravisConfig; the camera-dependent ranges are checked in apply().
  void validate() const {
    if (const std::string e = aravis_config_error(a_); !e.empty()) throw StartupError("aravis: " + e);
  }

  // Opens, configures and starts the camera; on success conn_ is set.
  void connect() {
    auto c = std::make_unique<Connection>();
    GErrorBox err;
    c->camera.reset(arv_camera_new(a_.device.empty() ? nullptr : a_.device.c_str(), err.out()));
    if (!c->camera && !a_.device.empty()) {
      // Aravis opens by IP address, device id (vendor-model-serial) or
      // physical id; a bare serial number is matched here from discovery.
      const std::string by_serial = find_device_id_by_serial(a_.device);
      if (!by_serial.empty()) c->camera.reset(arv_camera_new(by_serial.c_str(), err.out()));
    }
    if (!c->camera) {
      throw OpenError(err ? err.message() : std::string("no camera found"));
    }
    ArvCamera* cam = c->camera.get();
    c->is_gv = arv_camera_is_gv_device(cam);
    auto str = [&](const char* s) { return std::string(s != nullptr ? s : ""); };
    c->model = str(arv_camera_get_model_name(cam, nullptr));
    c->serial = str(arv_camera_get_device_serial_number(cam, nullptr));
    c->device_id = str(arv_camera_get_device_id(cam, nullptr));

    // The camera's GenICam ranges are then enforced by Aravis too, and its
    // error text (feature name, value, range) comes back in the GError.
    arv_camera_set_range_check_policy(cam, ARV_RANGE_CHECK_POLICY_ENABLE);

    apply_settings(*c);

    // Control-lost first, so a loss during stream set-up is not missed.
    c->lost_handler =
        g_signal_connect(arv_camera_get_device(cam), "control-lost", G_CALLBACK(on_control_lost), c->lost.get());

    const guint payload = arv_camera_get_payload(cam, err.out());
    if (err || payload == 0) throw OpenError("cannot read PayloadSize: " + err.message());
    c->stream.reset(arv_camera_create_stream(cam, &on_stream_event, nullptr, err.out()));
    if (!c->stream) throw OpenError("cannot create stream: " + err.message());
    if (c->is_gv) tune_gige_stream(c->stream.get());
    for (int i = 0; i < a_.buffer_count; ++i) {
      arv_stream_push_buffer(c->stream.get(), arv_buffer_new_allocate(payload));
    }
    c->pool = std::make_shared<BufferPool>(c->stream.get());

    arv_camera_start_acquisition(cam, err.out());
    if (err) throw OpenError("AcquisitionStart failed: " + err.message());
    c->acquiring = true;

    std::string desc = "aravis " + (a_.device.empty() ? c->device_id : a_.device) + " (" + c->model +
                       (c->serial.empty() ? "" : ", serial " + c->serial) + ")";
    spdlog::info("aravis: streaming from {}: {}x{} Mono8, {} buffers of {} bytes, trigger {}", desc, c->width,
                 c->height, a_.buffer_count, payload, enum_name(kTriggerNames, a_.trigger));
    conn_ = std::move(c);
    ids_.rebase();
    newest_id_.reset();
    backoff_ms_ = 0;
    std::lock_guard lock(stats_m_);
    describe_ = desc;
    stats_.connected = true;
    stats_.last_error.clear();
  }

  static std::string find_device_id_by_serial(const std::string& serial) {
    arv_update_device_list();
    const unsigned n = arv_get_n_devices();
    for (unsigned i = 0; i < n; ++i) {
      const char* s = arv_get_device_serial_nbr(i);
      const char* id = arv_get_device_id(i);
      if (s != nullptr && id != nullptr && serial == s) return id;
    }
    return {};
  }

  // --- settings -------------------------------------------------------------

  // Throws SettingsError naming the key, the value, and the camera's range or
  // its own error text.
  static void check(GErrorBox& err, const std::string& what) {
    if (err) throw SettingsError(what + ": camera said: " + err.message());
  }

  void apply_settings(Connection& c) {
    ArvCamera* cam = c.camera.get();
    GErrorBox err;

    // A camera left acquiring by a previous session locks its
    // transport-layer parameters; stopping an idle camera is harmless.
    arv_camera_stop_acquisition(cam, err.out());
    if (err) spdlog::debug("aravis: AcquisitionStop before configuration: {}", err.message());

    arv_camera_set_acquisition_mode(cam, ARV_ACQUISITION_MODE_CONTINUOUS, err.out());
    check(err, "AcquisitionMode = Continuous");
    arv_camera_set_pixel_format(cam, ARV_PIXEL_FORMAT_MONO_8, err.out());
    check(err, "PixelFormat = Mono8 (sphered measures 8-bit mono images)");

    apply_region(c);

    if (arv_camera_is_exposure_auto_available(cam, nullptr)) {
      arv_camera_set_exposure_time_auto(cam, ARV_AUTO_OFF, err.out());
      check(err, "ExposureAuto = Off");
    }
    double lo = 0, hi = 0;
    arv_camera_get_exposure_time_bounds(cam, &lo, &hi, err.out());
    check(err, "reading the exposure range");
    if (a_.exposure_us < lo || a_.exposure_us > hi) {
      throw SettingsError("camera.exposure_us = " + fmt_double(a_.exposure_us) + ": outside the camera's range [" +
                          fmt_double(lo) + ", " + fmt_double(hi) + "] us");
    }
    arv_camera_set_exposure_time(cam, a_.exposure_us, err.out());
    check(err, "camera.exposure_us = " + fmt_double(a_.exposure_us));

    if (arv_camera_is_gain_available(cam, nullptr)) {
      if (arv_camera_is_gain_auto_available(cam, nullptr)) {
        arv_camera_set_gain_auto(cam, ARV_AUTO_OFF, err.out());
        check(err, "GainAuto = Off");
      }
      arv_camera_get_gain_bounds(cam, &lo, &hi, err.out());
      check(err, "reading the gain range");
      if (a_.gain_db < lo || a_.gain_db > hi) {
        throw SettingsError("camera.gain_db = " + fmt_double(a_.gain_db) + ": outside the camera's range [" +
                            fmt_double(lo) + ", " + fmt_double(hi) + "]");
      }
      arv_camera_set_gain(cam, a_.gain_db, err.out());
      check(err, "camera.gain_db = " + fmt_double(a_.gain_db));
    } else if (a_.gain_db != 0) {
      throw SettingsError("camera.gain_db = " + fmt_double(a_.gain_db) + ": this camera has no gain control");
    }

    apply_trigger(cam);

    if (c.is_gv) {
      if (a_.packet_size == 0) {
        // Negotiates the largest packet that passes the path (jumbo frames
        // where the NIC allows them).
        const guint size = arv_camera_gv_auto_packet_size(cam, err.out());
        if (err) {
          spdlog::warn("aravis: packet size negotiation failed ({}); keeping the camera's {}", err.message(),
                       arv_camera_gv_get_packet_size(cam, nullptr));
          err.clear();
        } else {
          spdlog::debug("aravis: negotiated GVSP packet size {}", size);
        }
      } else {
        arv_camera_gv_set_packet_size(cam, a_.packet_size, err.out());
        check(err, "camera.gige.packet_size = " + std::to_string(a_.packet_size));
      }
    }

    // Read back what the camera made of it (cameras round to increments).
    const double exp_now = arv_camera_get_exposure_time(cam, nullptr);
    if (std::abs(exp_now - a_.exposure_us) > 0.01 * a_.exposure_us + 1) {
      spdlog::warn("aravis: camera.exposure_us {} became {} us on the camera", a_.exposure_us, exp_now);
    }
  }

  void apply_region(Connection& c) {
    ArvCamera* cam = c.camera.get();
    GErrorBox err;
    gint sensor_w = 0, sensor_h = 0;
    arv_camera_get_sensor_size(cam, &sensor_w, &sensor_h, err.out());
    gint wmin = 1, wmax = 0, hmin = 1, hmax = 0;
    if (err || sensor_w <= 0 || sensor_h <= 0) {
      err.clear();
      // No SensorWidth/Height feature: the largest Width/Height is the sensor.
      arv_camera_get_width_bounds(cam, &wmin, &sensor_w, err.out());
      check(err, "reading the Width range");
      arv_camera_get_height_bounds(cam, &hmin, &sensor_h, err.out());
      check(err, "reading the Height range");
    }
    const int x = a_.roi_x, y = a_.roi_y;
    const int w = a_.roi_width > 0 ? a_.roi_width : sensor_w - x;
    const int h = a_.roi_height > 0 ? a_.roi_height : sensor_h - y;
    auto roi_text = [&] {
      return "camera.roi = [" + std::to_string(x) + ", " + std::to_string(y) + ", " + std::to_string(w) + ", " +
             std::to_string(h) + "]";
    };
    if (w <= 0 || h <= 0 || x + w > sensor_w || y + h > sensor_h) {
      throw SettingsError(roi_text() + ": does not fit the " + std::to_string(sensor_w) + "x" +
                          std::to_string(sensor_h) + " sensor");
    }
    // Bounds of Width/Height with the offsets at 0 (they shrink as offsets grow).
    arv_camera_get_width_bounds(cam, &wmin, &wmax, nullptr);
    arv_camera_get_height_bounds(cam, &hmin, &hmax, nullptr);
    if (w < wmin || h < hmin) {
      throw SettingsError(roi_text() + ": below the camera's minimum " + std::to_string(wmin) + "x" +
                          std::to_string(hmin));
    }
    auto aligned = [](int v, gint inc) { return inc <= 1 || v % inc == 0; };
    const gint winc = arv_camera_get_width_increment(cam, nullptr);
    const gint hinc = arv_camera_get_height_increment(cam, nullptr);
    if (!aligned(w, winc) || !aligned(h, hinc)) {
      throw SettingsError(roi_text() + ": width must be a multiple of " + std::to_string(winc) + " and height of " +
                          std::to_string(hinc) + " on this camera");
    }
    if (x != 0 || y != 0) {
      if (!arv_camera_is_region_offset_available(cam, nullptr)) {
        throw SettingsError(roi_text() + ": this camera has no OffsetX/OffsetY");
      }
      const gint xinc = arv_camera_get_x_offset_increment(cam, nullptr);
      const gint yinc = arv_camera_get_y_offset_increment(cam, nullptr);
      if (!aligned(x, xinc) || !aligned(y, yinc)) {
        throw SettingsError(roi_text() + ": x must be a multiple of " + std::to_string(xinc) + " and y of " +
                            std::to_string(yinc) + " on this camera");
      }
    }
    // arv_camera_set_region zeroes the offsets first, so a smaller region can
    // be moved anywhere regardless of the previous one.
    arv_camera_set_region(cam, x, y, w, h, err.out());
    check(err, roi_text());
    gint rx = 0, ry = 0, rw = 0, rh = 0;
    arv_camera_get_region(cam, &rx, &ry, &rw, &rh, err.out());
    check(err, "reading the region back");
    if (rx != x || ry != y || rw != w || rh != h) {
      throw SettingsError(roi_text() + ": the camera applied [" + std::to_string(rx) + ", " + std::to_string(ry) +
                          ", " + std::to_string(rw) + ", " + std::to_string(rh) + "] instead");
    }
    c.width = rw;
    c.height = rh;
  }

  void apply_trigger(ArvCamera* cam) {
    GErrorBox err;
    if (a_.trigger == Trigger::free_run) {
      arv_camera_clear_triggers(cam, err.out());
      check(err, "camera.trigger = free_run (TriggerMode = Off)");
      if (arv_camera_is_frame_rate_available(cam, nullptr)) {
        double lo = 0, hi = 0;
        arv_camera_get_frame_rate_bounds(cam, &lo, &hi, err.out());
        check(err, "reading the frame rate range");
        if (a_.frame_rate_hz < lo || a_.frame_rate_hz > hi) {
          throw SettingsError("camera.frame_rate_hz = " + fmt_double(a_.frame_rate_hz) +
                              ": outside the camera's range [" + fmt_double(lo) + ", " + fmt_double(hi) + "] Hz");
        }
        arv_camera_set_frame_rate(cam, a_.frame_rate_hz, err.out());
        check(err, "camera.frame_rate_hz = " + fmt_double(a_.frame_rate_hz));
      } else {
        spdlog::warn("aravis: camera has no frame rate control; it runs at its own rate");
      }
      return;
    }
    const std::string source = a_.trigger == Trigger::software ? std::string("Software") : a_.trigger_line;
    if (a_.trigger == Trigger::software && !arv_camera_is_software_trigger_supported(cam, nullptr)) {
      throw SettingsError("camera.trigger = software: this camera has no TriggerSoftware");
    }
    guint n = 0;
    // Owned from here on: the list is freed on every path, the throwing ones included.
    const std::unique_ptr<const char*, GFree> sources(arv_camera_dup_available_trigger_sources(cam, &n, err.out()));
    check(err, "reading the trigger sources");
    bool found = false;
    std::string list;
    for (guint i = 0; i < n; ++i) {
      if (source == sources.get()[i]) found = true;
      list += (i != 0 ? ", " : "") + std::string(sources.get()[i]);
    }
    if (!found) {
      throw SettingsError("camera.trigger" + std::string(a_.trigger == Trigger::line ? "_line = " : " = ") + source +
                          ": not a trigger source of this camera (it has: " + list + ")");
    }
    // FrameStart, TriggerMode On, rising edge, the source; frame rate control off.
    arv_camera_set_trigger(cam, source.c_str(), err.out());
    check(err, "camera.trigger = " + std::string(enum_name(kTriggerNames, a_.trigger)) + " (TriggerSource = " + source +
                   ")");
  }

  void tune_gige_stream(ArvStream* stream) const {
    // Aravis' stream properties are in microseconds.
    const guint packet_timeout_us = static_cast<guint>(a_.packet_timeout_ms) * 1000u;
    const guint retention_us = static_cast<guint>(a_.frame_retention_ms) * 1000u;
    g_object_set(stream, "packet-timeout", packet_timeout_us, "frame-retention", retention_us, "packet-resend",
                 a_.packet_resend ? ARV_GV_STREAM_PACKET_RESEND_ALWAYS : ARV_GV_STREAM_PACKET_RESEND_NEVER, nullptr);
    if (a_.socket_buffer_bytes > 0) {
      g_object_set(stream, "socket-buffer", ARV_GV_STREAM_SOCKET_BUFFER_FIXED, "socket-buffer-size",
                   static_cast<gint>(a_.socket_buffer_bytes), nullptr);
    } else {
      // Sized by Aravis to the payload: one whole frame fits in the kernel buffer.
      g_object_set(stream, "socket-buffer", ARV_GV_STREAM_SOCKET_BUFFER_AUTO, nullptr);
    }
  }

  // --- frames ---------------------------------------------------------------

  Frame make_frame(ArvBuffer* buffer) {
    Frame f;
    f.meta.t_monotonic_ns = now_monotonic_ns();
    const guint64 sys_ts = arv_buffer_get_system_timestamp(buffer);
    f.meta.t_realtime_ns = sys_ts != 0 ? static_cast<std::int64_t>(sys_ts) : now_realtime_ns();
    f.meta.sequence = sequence_++;
    f.meta.source_frame_id = ids_.unwrap(arv_buffer_get_frame_id(buffer));
    // Frames the camera numbered but we never saw (no free buffer, or lost
    // whole on the network): counted, because the pipeline never knew them.
    std::uint64_t missed = 0;
    if (newest_id_ && f.meta.source_frame_id > *newest_id_ + 1) missed = f.meta.source_frame_id - *newest_id_ - 1;
    if (!newest_id_ || f.meta.source_frame_id > *newest_id_) newest_id_ = f.meta.source_frame_id;

    const BufferStatusInfo info = describe_buffer_status(static_cast<int>(arv_buffer_get_status(buffer)));
    std::string reason;
    FrameStatus status = info.status;
    std::string kind(info.name);
    if (status == FrameStatus::ok) {
      size_t size = 0;
      const void* data = arv_buffer_get_data(buffer, &size);
      const int w = arv_buffer_get_image_width(buffer);
      const int h = arv_buffer_get_image_height(buffer);
      gint pad_x = 0, pad_y = 0;
      arv_buffer_get_image_padding(buffer, &pad_x, &pad_y);
      const size_t stride = static_cast<size_t>(w) + static_cast<size_t>(std::max(0, pad_x));
      if (arv_buffer_get_payload_type(buffer) != ARV_BUFFER_PAYLOAD_TYPE_IMAGE &&
          arv_buffer_get_payload_type(buffer) != ARV_BUFFER_PAYLOAD_TYPE_EXTENDED_CHUNK_DATA &&
          arv_buffer_get_payload_type(buffer) != ARV_BUFFER_PAYLOAD_TYPE_CHUNK_DATA) {
        status = FrameStatus::corrupt;
        kind = "payload_not_image";
        reason = "payload is not an image";
      } else if (arv_buffer_get_image_pixel_format(buffer) != ARV_PIXEL_FORMAT_MONO_8) {
        status = FrameStatus::corrupt;
        kind = "pixel_format";
        reason = "pixel format is not Mono8";
      } else if (data == nullptr || w <= 0 || h <= 0 || size < stride * static_cast<size_t>(h - 1) + w) {
        status = FrameStatus::corrupt;
        kind = "size";
        reason = "image " + std::to_string(w) + "x" + std::to_string(h) + " does not fit the " + std::to_string(size) +
                 "-byte buffer";
      } else {
        // Zero copy: the Mat views the buffer; the lease requeues it later.
        f.image = cv::Mat(h, w, CV_8UC1, const_cast<void*>(data), stride);
        auto pool = conn_->pool;
        f.keepalive = std::shared_ptr<void>(buffer, [pool](void* b) { pool->give_back(static_cast<ArvBuffer*>(b)); });
      }
    } else {
      reason = "aravis buffer status " + kind;
    }

    if (status != FrameStatus::ok) {
      // Not measured: hand the buffer straight back so the pool stays full.
      conn_->pool->give_back(buffer);
      f.meta.status = status;
      f.meta.error = reason;
    }
    std::lock_guard lock(stats_m_);
    ++stats_.frames;
    if (missed > 0) {
      const std::uint64_t before = stats_.errors["missed_frames"];
      stats_.errors["missed_frames"] = before + missed;
      if (before == 0 || (before + missed) / 2 >= before) {
        spdlog::warn("aravis: {} camera frame(s) missed before frame id {} ({} so far)", missed, f.meta.source_frame_id,
                     before + missed);
      }
    }
    if (status == FrameStatus::incomplete) ++stats_.incomplete;
    if (status == FrameStatus::corrupt) ++stats_.corrupt;
    if (status != FrameStatus::ok) {
      const std::uint64_t n = ++stats_.errors[kind];
      stats_.last_error = reason;
      // Log the first of a kind and then at powers of two, not every frame.
      if ((n & (n - 1)) == 0) spdlog::warn("aravis: frame {}: {} ({} so far)", f.meta.sequence, reason, n);
    }
    return f;
  }

  // Aravis counts an underrun for every packet that finds no free buffer, so
  // its figure is only a hint (logged); the frames lost that way are counted
  // as missed_frames from the camera's frame ids.
  void watch_underruns() {
    guint64 completed = 0, failures = 0, underruns = 0;
    arv_stream_get_statistics(conn_->stream.get(), &completed, &failures, &underruns);
    if (underruns > conn_->underruns_logged) {
      if (conn_->underruns_logged == 0 || underruns >= 2 * conn_->underruns_logged) {
        spdlog::warn(
            "aravis: stream underruns ({} packets found no free buffer): frames are held too long or "
            "camera.buffer_count ({}) is too small",
            underruns, a_.buffer_count);
        conn_->underruns_logged = underruns;
      }
    }
  }

  // --- connection loss ------------------------------------------------------

  void handle_loss(const std::string& why) {
    spdlog::error("aravis: {}: {}; reconnecting", describe(), why);
    // Reported before the teardown, which waits out the GVCP retries of the
    // writes Aravis makes when releasing a device (about 5 s when it is gone).
    mark_disconnected(why);
    {
      std::lock_guard lock(stats_m_);
      ++stats_.errors["control_lost"];
    }
    close_connection();
    backoff_ms_ = 0;
    schedule_retry();
  }

  void close_connection() {
    if (!conn_) return;
    conn_.reset();
  }

  void try_reconnect() {
    try {
      connect();
      std::lock_guard lock(stats_m_);
      if (ever_connected_) {
        ++stats_.reconnects;
        spdlog::info("aravis: reconnected to {} (every setting re-applied)", describe_);
      }
    } catch (const std::exception& e) {
      // Settings errors after a reconnect are retried too: the camera may
      // have come back in a state that needs a power cycle, or a different
      // camera answered at that address; the log says which.
      conn_.reset();
      mark_disconnected(e.what());
      schedule_retry();
      return;
    }
    ever_connected_ = true;
  }

  void schedule_retry() {
    // Exponential from 100 ms to camera.reconnect_backoff_max_ms.
    const int cap = std::max(100, cfg_.reconnect_backoff_max_ms);
    backoff_ms_ = backoff_ms_ == 0 ? 100 : std::min(cap, backoff_ms_ * 2);
    next_attempt_ns_ = steady_ns() + static_cast<std::int64_t>(backoff_ms_) * 1'000'000;
    spdlog::debug("aravis: next connection attempt in {} ms", backoff_ms_);
  }

  void mark_disconnected(const std::string& why) {
    std::lock_guard lock(stats_m_);
    if (stats_.connected || stats_.last_error != why) {
      spdlog::warn("aravis: {} not connected: {}", device_label(), why);
    }
    stats_.connected = false;
    stats_.last_error = why;
  }

  void note_error(const std::string& kind, const std::string& text) {
    std::lock_guard lock(stats_m_);
    ++stats_.errors[kind];
    stats_.last_error = text;
  }

  void count_timeout() {
    std::lock_guard lock(stats_m_);
    ++stats_.timeouts;
  }

  const CameraConfig cfg_;
  const AravisConfig& a_;
  std::unique_ptr<Connection> conn_;
  FrameIdUnwrapper ids_;
  std::uint64_t sequence_ = 0;
  bool started_ = false;
  bool ever_connected_ = false;
  int backoff_ms_ = 0;
  std::int64_t next_attempt_ns_ = 0;
  // Newest unwrapped frame id of this connection (continuity is not
  // expected across a reconnect: the camera's counter may have moved on).
  std::optional<std::uint64_t> newest_id_;

  mutable std::mutex stats_m_;
  SourceStats stats_;
  std::string describe_ = "aravis (not connected)";
};

}  // namespace
}  // namespace aravis

std::unique_ptr<FrameSource> make_aravis_source(const CameraConfig& cfg) {
  return std::make_unique<aravis::AravisSource>(cfg);
}

}  // namespace sphered
