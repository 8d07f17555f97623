// The backend registry: camera.backend -> factory. Backends that need an
// optional package are compiled only when CMake found it; their factories are
// then defined in their own folder and the fallbacks here name the option.
#include "sphered/capture/frame_source.hpp"
#include "capture/frame_source_factory.hpp"

#include "sphered/error.hpp"

namespace sphered {

#if !SPHERED_HAVE_ARAVIS
std::unique_ptr<FrameSource> make_aravis_source(const CameraConfig&) {
  throw StartupError(
      "camera.backend 'aravis': this sphered was built without the Aravis backend "
      "(configure with -DSPHERED_WITH_ARAVIS=ON and install libaravis-dev)");
}
#endif

#if !SPHERED_HAVE_V4L2
std::unique_ptr<FrameSource> make_v4l2_source(const CameraConfig&) {
  throw StartupError(
      "camera.backend 'v4l2': this sphered was built without the V4L2 backend (configure with -DSPHERED_WITH_V4L2=ON)");
}
#endif

std::unique_ptr<FrameSource> make_frame_source(const CameraConfig& cfg) {
  switch (cfg.backend) {
    case Backend::aravis: return make_aravis_source(cfg);
    case Backend::v4l2: return make_v4l2_source(cfg);
    case Backend::sim: return make_sim_source(cfg);
    case Backend::folder: return make_folder_source(cfg);
  }
  throw StartupError("camera.backend is not a known backend");
}

}  // namespace sphered
